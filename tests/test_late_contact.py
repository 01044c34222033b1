"""The landing pilot's contact logic past t_m under the uncertain decision: the let-down (a skid
grazing the deck below the weight-on-skids threshold is pressed onto it by the collective) and
the pad tracking (a late contact meets the pad where the newest nowcast has it, not where the
plan's older prediction did)."""

import dataclasses

import numpy as np
import pytest

from heli_mj.errors import ConfigError
from heli_mj.missions.landing_config import DeckPredictionConfig, LandingConfig
from heli_mj.missions.landing_pilot import LandingPilot
from heli_mj.model.params import HeliParams
from heli_mj.model.rotor import reaction_torque
from heli_mj.model.state import EUL, POS
from heli_mj.model.trim import trim
from heli_mj.sim.observation import Observation
from heli_mj.world.deck import SinusoidDeck

DT = 0.004


def _pilot(**prediction) -> LandingPilot:
    # the uncertain decision on the oracle: its nowcast is the true deck, so the state below
    # is exactly where the test puts it
    pc = DeckPredictionConfig(decision="uncertain", **prediction)
    p = LandingPilot(HeliParams(), LandingConfig(prediction=pc), SinusoidDeck(), DT)
    p.phase, p.t_m = "touchdown", 10.0
    return p


def _on_deck(p: LandingPilot, t: float, height: float) -> np.ndarray:
    """The trim state with the deck's attitude, its skid bottoms `height` above the deck."""
    ds = p.deck.state(t)
    x = trim(p.params).x0.copy()
    x[EUL] = ds.euler
    x[POS] = ds.position + (p.cfg.mpc.skid_offset + height) * ds.normal_up
    return x


def test_let_down_sinks_the_collective_past_t_m_while_the_skids_are_at_the_deck():
    p = _pilot()
    rate, params = p.pcfg.let_down_rate, p.params
    assert rate > 0.0 and p.pcfg.let_down_gap > 0.0
    u = np.array([0.01, -0.02, 80.0, 1.5])
    # before t_m: the cascade's inputs untouched
    assert p._let_down_step(9.9, _on_deck(p, 9.9, 0.0), u) is u
    # clearance is measured on the lowest corner: level skids 1 cm up
    assert p._skid_clearance(10.0, _on_deck(p, 10.0, 0.01)) == pytest.approx(0.01, abs=1e-9)
    t = 10.0
    for _ in range(50):  # 0.2 s past t_m with the skids 5 mm above the deck
        out = p._let_down_step(t, _on_deck(p, t, 0.005), u)
        t += DT
    assert out[2] == pytest.approx(80.0 - 50 * rate * DT, rel=1e-12)  # 4 N below at 20 N/s
    np.testing.assert_array_equal(out[:2], u[:2])
    # the tail rotor follows the main rotor's reaction torque (sec. 2.2.2)
    dq = reaction_torque(params, out[2]) - reaction_torque(params, 80.0)
    assert out[3] == pytest.approx(1.5 + dq / -params.x_t, rel=1e-12)
    assert out[3] < 1.5
    # off the deck (10 cm up: the deck fell away) the deficit returns to zero at the same rate
    deficit = p._let_down
    out = p._let_down_step(t, _on_deck(p, t, 0.1), u)
    assert p._let_down == pytest.approx(deficit - rate * DT, rel=1e-12)
    for _ in range(60):
        p._let_down_step(t, _on_deck(p, t, 0.1), u)
    assert p._let_down == 0.0
    # the cut after touchdown starts from the collective last commanded, the let-down's
    for _ in range(10):
        out = p._let_down_step(t, _on_deck(p, t, 0.0), u)
    p.on_touchdown(t)
    obs = Observation.perfect(t, _on_deck(p, t, 0.0), p.deck.state(t), True)
    first = p.command(obs)
    assert first[2] == pytest.approx(p.cfg.cut_drop * out[2], rel=1e-12)


def test_let_down_and_pad_tracking_are_off_where_the_brief_keeps_the_thesis():
    # the thesis's landing (the oracle, the nominal decision) and the switches at 0
    thesis = LandingPilot(HeliParams(), LandingConfig(), SinusoidDeck(), DT)
    thesis.phase, thesis.t_m = "touchdown", 10.0
    u = np.array([0.0, 0.0, 80.0, 1.5])
    assert not thesis.uncertain
    assert thesis._let_down_step(10.2, _on_deck(thesis, 10.2, 0.0), u) is u
    off = _pilot(let_down_rate=0.0, pad_track_s=0.0)
    assert off._let_down_step(10.2, _on_deck(off, 10.2, 0.0), u) is u
    z = np.zeros(3)
    assert off._pad_track(11.0, z, z, z) == (z, z, z)


class _Drifted:
    """The deck a plan was made on, where an older prediction had it: eq. 6.1's deck less a
    steady drift since t_m (the pad runs off that prediction at 0.15 m/s north, 0.1 m/s east)."""

    drift = np.array([0.15, 0.1, 0.0])

    def state(self, t: float):
        ds = SinusoidDeck().state(t)
        return dataclasses.replace(ds, position=ds.position - self.drift * (t - 10.0),
                                   velocity=ds.velocity - self.drift)


class _Plan:
    deck = _Drifted()


def test_pad_tracking_moves_the_late_reference_onto_the_newest_nowcast():
    p = _pilot()
    p.plan = _Plan()
    pos, vel, acc = np.array([1.0, 2.0, -3.0]), np.array([0.1, 0.2, 0.3]), np.zeros(3)
    assert p._pad_track(10.0, pos, vel, acc) == (pos, vel, acc)  # not before t_m
    got = [p._pad_track(10.0 + k * DT, pos, vel, acc) for k in range(1, 1001)]  # 4 s
    # continuous at t_m: the first tick's offset is of the order of dt^2
    assert np.linalg.norm(got[0][0] - pos) < 1e-4
    # the pad drifting at a steady speed is followed without lag: after 8 time constants
    # the offset is the drift (sub-millimetre), its rate the drift's speed
    p_end, v_end, a_end = got[-1]
    np.testing.assert_allclose(p_end[:2] - pos[:2], 4.0 * _Drifted.drift[:2], atol=5e-4)
    np.testing.assert_allclose(v_end[:2] - vel[:2], _Drifted.drift[:2], atol=5e-4)
    assert p_end[2] == pos[2] and v_end[2] == vel[2]  # vertical: the press's and the guard's
    # the acceleration is the plan's: no step in the attitude reference at t_m
    assert all(a is acc for _, _, a in got)
    # the offset's rate rises smoothly from zero, overshooting the drift's speed by at most
    # the critically damped filter's e^-2 = 13.5 % (the position error is v t e^(-t w))
    speed = [float(np.linalg.norm(v[:2] - vel[:2])) for _, v, _ in got]
    assert speed[0] < 0.01 and max(speed) <= 1.14 * float(np.linalg.norm(_Drifted.drift))
    # a go-around (or the settle) ends it; the next attempt starts from zero again
    p.phase = "settle"
    assert p._pad_track(14.1, pos, vel, acc) == (pos, vel, acc) and p._pad is None


@pytest.mark.parametrize("field, bad", [("let_down_rate", -1.0), ("let_down_gap", 0.0),
                                        ("pad_track_s", float("nan"))])
def test_bad_settings_are_one_line_config_errors(field, bad):
    with pytest.raises(ConfigError, match=field) as e:
        DeckPredictionConfig(**{field: bad})
    assert "\n" not in str(e.value)


def _frigate_row_94():
    """Row 94 of the 500-landing frigate campaign (`heli-mj campaign --preset realistic
    --sea-states 3,4,5 --deck-models seastate --ship frigate --seed 7`): sea state 3."""
    from heli_mj.missions.presets import preset
    from heli_mj.world.seastate import SeaStateDeck
    from heli_mj.world.wind import Gust

    cfg = preset("realistic", seed=2063788205,
                 start=(2.9384831755475145, 1.8367966276093424, -7.820449661962222))
    deck = SeaStateDeck.from_dict({
        "beam": 19.06, "damping_ratio": [0.7, 0.7, 0.3, 0.1, 0.3, 0.7], "draft": 6.15,
        "gain": [1.0] * 6, "gamma": 3.3, "heading_deg": 55.91100553905187, "hs": 0.88,
        "length": 142.0, "lever_arm": [-55.0, 0.0, -5.0], "mean_position": [0.0, 0.0, 0.0],
        "n_components": 64, "natural_period": [60.0, 60.0, 6.0, 11.0, 6.0, 30.0],
        "scale": 1.0, "seed": 540748514, "ship_speed": 0.0, "tp": 7.5})
    wind = Gust(kind="step", amplitude=3.7443552091507577, t_d=0.9718708166297669,
                t0=10.2048652793386,
                direction=(-0.42879874764408354, -0.9030963092175378, -0.023424139184328726))
    return cfg, deck, wind


def test_row_94s_graze_is_gone_with_the_filter_keeping_its_altimeter_corrections():
    """Row 94 grazed with the filter that dropped the corrections a late reading's
    re-propagation overwrote: without the let-down, the pad tracking and the reference's
    shift (the old pilot) its right skid's corner touched 0.2 s past t_m under the switches'
    5 N and left the deck three times (3 bounces, unsafe). With those corrections kept
    (`Ekf._fuse_steps`) the old pilot lands it safe without a bounce (measured: v_norm 0.114
    m/s, s_e 2.2 cm, first contact 0.17 s past t_m), and so does today's pilot (the let-down
    on: 0.243 m/s, 3.5 cm; its mechanism: `test_let_down_sinks_the_collective_past_t_m_...`
    above)."""
    from heli_mj.missions.landing import land

    cfg, deck, wind = _frigate_row_94()
    off = dataclasses.replace(cfg, replan_shift=False, prediction=dataclasses.replace(
        cfg.prediction, let_down_rate=0.0, pad_track_s=0.0))
    for c in (off, cfg):
        r = land(c, deck=deck, wind=wind)
        assert r["touched_down"] and r["safe"] and r["bounces"] == 0, r
        assert r["t_first_contact"] > r["t_m"] and r["v_norm"] < 0.3 and r["s_e"] < 0.05, r
