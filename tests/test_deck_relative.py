"""The deck predictor fed the pilot's own relative readings (heli_mj.estimation.deck.relative):
the pad heights from the altimeter and the tag camera are exact on exact readings, the ar
predictor forecasts better with them, one ship link serves the observation and the predictor,
and the terminal press of the uncertain landing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from heli_mj.estimation.deck import DeckFeed, make_predictor
from heli_mj.estimation.deck.relative import RelativeDeckReadings, planned_deck_state
from heli_mj.missions.landing_config import DeckPredictionConfig, LandingConfig
from heli_mj.missions.landing_pilot import LandingPilot
from heli_mj.model.dynamics import rotation
from heli_mj.model.params import HeliParams
from heli_mj.sensing.altimeter import deck_range
from heli_mj.sensing.base import Measurement
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig
from heli_mj.sensing.vision import VisionConfig, tag_in_camera
from heli_mj.world.deck import DeckState, SinusoidDeck

ALT_BODY = (0.0, 0.0, 0.1)


def _deck(z: float, euler=(0.02, -0.03, 0.1), t: float = 1.0) -> DeckState:
    return DeckState(t=t, position=np.array([0.2, -0.1, z]), euler=np.array(euler),
                     velocity=np.array([0.0, 0.0, 0.15]), euler_rate=np.zeros(3),
                     acceleration=np.zeros(3), euler_acc=np.zeros(3))


def _heli(t_valid: float, latency: float) -> tuple[np.ndarray, np.ndarray]:
    """A helicopter 1.2 m above the pad, tilted and rotating, at t_valid; its state one latency
    later (what the pilot holds when the reading arrives)."""
    x = np.zeros(12)
    x[0:3] = (0.5, 0.3, -1.2)
    x[3:6] = (0.3, -0.2, 0.1)
    x[6:9] = (0.08, -0.05, 0.2)
    x[9:12] = (0.4, -0.3, 0.1)
    later = x.copy()
    later[0:3] += x[3:6] * latency
    later[6:9] += x[9:12] * latency
    return x, later


@pytest.mark.parametrize("kind", ["altimeter", "vision"])
def test_pad_height_is_exact_on_exact_readings_despite_a_wrong_prediction(kind):
    vc = VisionConfig()
    true = _deck(0.02)
    wrong = _deck(0.05)  # the prediction puts the pad 3 cm too high (NED z is down)
    latency = 0.06
    x_then, x_now = _heli(1.0, latency)
    R = rotation(x_then[6:9])
    if kind == "altimeter":
        value = np.array([deck_range(x_then[0:3], R, np.array(ALT_BODY), true)])
        cov = np.array([[0.025**2]])
    else:
        R_ct, t_ct = tag_in_camera(x_then[0:3], R, true, vc.camera, vc.tag)
        value = np.concatenate([t_ct, np.zeros(3)])
        cov = np.eye(6) * 1e-6
    rel = RelativeDeckReadings(ALT_BODY, vc)
    # the estimate as it was at the reading's time of validity is kept by the reader
    rel.heave(1.0, x_then, {}, None)
    m = Measurement(kind, 1.0, 1.0 + latency, value, cov)
    out = rel.heave(1.0 + latency, x_now, {kind: m}, lambda tv: (wrong, 0.05))
    assert len(out) == 1 and out[0].kind == kind
    # parallel planes 3 cm apart in z: the predicted pad moved along N_pf onto the true plane
    n = true.normal_up
    expect = wrong.position[2] - float((wrong.position - true.position) @ n) * n[2]
    assert out[0].z == pytest.approx(expect, abs=1e-9)
    assert abs(out[0].z - 0.02) < 1e-4
    if kind == "altimeter":
        assert out[0].var == pytest.approx(0.025**2 * n[2] ** 2, rel=1e-9)
    # a reading is used once
    assert rel.heave(1.0 + latency + 0.004, x_now, {kind: m}, lambda tv: (wrong, 0.05)) == []
    # far beyond the prediction's sigma: not used
    rel2 = RelativeDeckReadings(ALT_BODY, vc)
    rel2.heave(1.0, x_then, {}, None)
    far = _deck(0.6)
    assert rel2.heave(1.0 + latency, x_now, {kind: m}, lambda tv: (far, 0.01)) == []
    assert rel2.rejected == 1


def _rolling_heave_errors(seed: int, fed: bool) -> dict[float, float]:
    """RMS heave error (m) of the ar predictor's nowcast and 1 s forecast, taken every 0.25 s
    over 25 s, fed the link (and, if `fed`, 1 mm pad heights at 20 Hz arriving 60 ms late, the
    tag camera's class), in order of arrival as the loop hands them over."""
    deck = SinusoidDeck(dt_pf=2.5)
    link = ShipLinkConfig(seed=seed)
    msgs = ShipLink(deck, link, t_start=-60.0).poll(30.0)
    rng = np.random.default_rng(1)
    p = make_predictor("ar", link=link)
    events = [(m.t_arrival, 0, m) for m in msgs]
    if fed:
        events += [(tv + 0.06, 1, tv) for tv in np.arange(0.0, 29.94, 0.05)]
    errs: dict[float, list] = {0.0: [], 1.0: []}
    nxt, used = 5.0, 0
    for ta, kind, item in sorted(events, key=lambda ev: (ev[0], ev[1])):
        while ta > nxt:
            for h, e in errs.items():
                e.append(p.predict(np.array([nxt + h])).position[0, 2]
                         - deck.state(nxt + h).position[2])
            nxt += 0.25
        if kind == 0:
            p.update(item)
        else:
            ds = deck.state(item)
            used += p.update_relative(item, 2, ds.position[2] + 0.001 * rng.standard_normal(),
                                      1e-6, ds.velocity[2])
    # (a reading whose bin the link has closed meanwhile is too late for the filter)
    assert used >= 0.85 * 599 if fed else used == 0
    return {h: float(np.sqrt(np.mean(np.square(e)))) for h, e in errs.items()}


@pytest.mark.parametrize("seed", [4, 5])
def test_ar_predicts_better_with_the_pads_heights_from_the_helicopter(seed):
    alone, fed = _rolling_heave_errors(seed, False), _rolling_heave_errors(seed, True)
    # measured: nowcast 7.2 -> 3.0 mm (seed 4), 8.3 -> 2.7 mm (seed 5); 1 s ahead 5.4 -> 5.4,
    # 6.7 -> 3.6 mm (the AR model, fitted on the noisy link, limits the forecast)
    assert fed[0.0] < 0.5 * alone[0.0], (alone, fed)
    assert fed[1.0] < 1.02 * alone[1.0], (alone, fed)


def test_harmonic_ignores_what_it_cannot_use():
    assert make_predictor("harmonic").update_relative(1.0, 2, 0.1, 1e-6, 0.0) is False


def test_one_link_for_the_observation_and_the_predictor():
    deck = SinusoidDeck()
    feed = DeckFeed(deck, make_predictor("ar"), ShipLinkConfig(seed=3), observe_s=5.0, t0=0.0)
    tap = feed.tap()
    assert tap.config is feed.link_config
    feed.warm_up(0.0)
    got = tap.poll(0.0)
    assert len(got) == feed.n_messages > 0
    for t in (0.004, 0.06, 0.5):
        before = feed.n_messages
        feed.poll(t)
        new = tap.poll(t)
        assert len(new) == feed.n_messages - before
        if new:
            assert all(m is r for m, r in zip(new, list(feed.recent)[-len(new):], strict=True))
    assert tap.poll(1.0) == []
    late = feed.tap(since=0.7)  # the run's own messages only, not the observation before it
    feed.poll(1.0)
    got = late.poll(1.0)
    assert got and min(m.t_valid for m in got) >= 0.7 - 1e-9


def _pilot(predictor: str) -> LandingPilot:
    cfg = LandingConfig(prediction=DeckPredictionConfig(predictor=predictor, press_m=0.02,
                                                        press_s=0.5))
    return LandingPilot(HeliParams(), cfg, SinusoidDeck(), 0.004)


class _Plan:
    deck = SinusoidDeck()


def test_press_sinks_the_reference_smoothly_below_the_deck_under_uncertainty():
    p = _pilot("ar")
    p.phase, p.t_m, p.plan = "touchdown", 10.0, _Plan()
    n = planned_deck_state(SinusoidDeck(), 10.0).normal_up
    assert p._press(9.4) is None
    mid, v_mid = p._press(9.75)
    end, v_end = p._press(10.0)
    np.testing.assert_allclose(end, -0.02 * n, atol=1e-12)
    # from t_m on the press deepens at press_rate (below)
    np.testing.assert_allclose(v_end, -p.pcfg.press_rate * n, atol=1e-12)
    np.testing.assert_allclose(mid, -0.01 * planned_deck_state(SinusoidDeck(), 9.75).normal_up)
    assert float(v_mid @ -n) == pytest.approx(0.02 * 1.5 / 0.5, rel=0.05)  # peak of the ramp
    # after t_m, still without weight on skids, deeper at press_rate
    after, v_after = p._press(10.3)
    np.testing.assert_allclose(after, -(0.02 + 0.3 * p.pcfg.press_rate) * n, atol=1e-12)
    np.testing.assert_allclose(v_after, -p.pcfg.press_rate * n, atol=1e-12)
    # the oracle's (nominal) landing has none: the thesis's reference
    q = _pilot("oracle")
    q.phase, q.t_m, q.plan = "touchdown", 10.0, _Plan()
    assert q._press(10.0) is None
    assert dataclasses.replace(q.pcfg, decision="uncertain").uncertain


def test_realistic_landing_feeds_its_readings_and_lands_within_the_goal():
    from heli_mj.missions.landing import fly_sim
    from heli_mj.missions.presets import preset

    # dt_pf = 2.5 touched down 0.08 s late at v_norm 0.439 m/s on the link alone
    r, pilot, sim = fly_sim(preset("realistic", dt_pf=2.5))
    rel = pilot.relative
    assert rel is not None and rel.used["vision"] > 50 and rel.used["altimeter"] > 200, rel.used
    assert r["safe"] is True and r["attempts"] == []
    assert r["v_norm"] <= 0.3, r["v_norm"]  # measured 0.172
    assert r["t_touchdown"] <= pilot.t_m  # the press: early rather than late (measured -0.067)
    # one ship link: the observation's latest message is the predictor's
    assert any(m is sim.perception.latest_ship for m in sim.deck_feed.recent)
    # the thesis's preset reads no relative readings and presses nothing
    q = LandingPilot(HeliParams(), preset("thesis"), SinusoidDeck(), 0.004)
    assert q.relative is None and not q.uncertain
