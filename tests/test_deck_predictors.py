"""Deck predictors (heli_mj.estimation.deck): the interface, exactness on a known sum of
sinusoids, accuracy on eq. 6.1 and on a sea-state record, calibration of the sigmas,
determinism, and the `deck-predict` command."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from heli_mj import ConfigError, HeliMjError
from heli_mj.estimation.deck import (
    DeckPrediction,
    NotReadyError,
    PredictedDeck,
    make_predictor,
)
from heli_mj.estimation.deck.ar import ARConfig, ARPredictor
from heli_mj.estimation.deck.evaluate import evaluate, summary_line
from heli_mj.estimation.deck.harmonic import HarmonicConfig, HarmonicPredictor
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig
from heli_mj.world.deck import DeckState, SinusoidDeck
from heli_mj.world.seastate import sea_state

QUIET = ShipLinkConfig(position_std_m=(1e-4,) * 3, euler_std_rad=(1e-5,) * 3,
                       velocity_std_mps=(1e-4,) * 3, omega_std_radps=(1e-5,) * 3)
REAL = ("ar", "harmonic")


@dataclass(frozen=True)
class TwoTone:
    """Every DOF a mean plus two sinusoids at 0.63 and 1.17 rad/s (a known sum of
    sinusoids)."""

    w: tuple = (0.63, 1.17)
    amp: tuple = ((0.3, 0.5, 0.4, 0.05, 0.08, 0.03), (0.1, 0.2, 0.3, 0.04, 0.02, 0.01))
    phase: tuple = ((0.1, 0.7, 1.3, 2.0, 2.5, 3.0), (0.4, 1.1, 0.2, 1.9, 0.6, 2.2))
    mean: tuple = (1.0, -2.0, 0.5, 0.0, 0.01, 0.2)

    def state(self, t: float) -> DeckState:
        q, dq, ddq = np.array(self.mean, dtype=float), np.zeros(6), np.zeros(6)
        for w, a, p in zip(self.w, self.amp, self.phase, strict=True):
            a, ph = np.asarray(a), w * t + np.asarray(p)
            q, dq, ddq = q + a * np.sin(ph), dq + a * w * np.cos(ph), ddq - a * w * w * np.sin(ph)
        return DeckState(t=float(t), position=q[:3], euler=q[3:], velocity=dq[:3],
                         euler_rate=dq[3:], acceleration=ddq[:3], euler_acc=ddq[3:])


def _fed(name: str, deck, t: float, link: ShipLinkConfig | None = None):
    link = link if link is not None else ShipLinkConfig()
    p = make_predictor(name, deck=deck, link=link)
    p.update_many(ShipLink(deck, link).poll(t))
    return p


def _worst(r: dict, dofs=None, horizons=None) -> float:
    hs = r["horizons_s"]
    idx = range(len(hs)) if horizons is None else [hs.index(h) for h in horizons]
    return max(r["nrmse"][d][i] for d in (dofs or r["dofs"]) for i in idx)


# -- the interface ------------------------------------------------------------------------
def test_oracle_is_the_truth_with_zero_sigma_and_predicted_deck_is_a_deck_motion():
    deck = sea_state(4, seed=1)
    p = _fed("oracle", deck, 3.0)
    assert p.ready and p.t_valid == pytest.approx(2.92)
    times = np.array([3.0, 7.5, 16.0])
    pred = p.predict(times)
    for i, t in enumerate(times):
        s = deck.state(t)
        np.testing.assert_array_equal(pred.position[i], s.position)
        np.testing.assert_array_equal(pred.euler_rate[i], s.euler_rate)
        np.testing.assert_array_equal(pred.euler_acc[i], s.euler_acc)
    assert not np.any(pred.pose_std) and not np.any(pred.rate_std)
    ds = PredictedDeck(p).state(7.5)  # drop-in for deck.state(t)
    np.testing.assert_array_equal(ds.omega_body, deck.state(7.5).omega_body)
    np.testing.assert_allclose(pred.omega_body[1], deck.state(7.5).omega_body, atol=1e-15)
    np.testing.assert_array_equal(pred.horizons, times - p.t_valid)


@pytest.mark.parametrize("name", REAL)
def test_not_ready_before_warmup_then_predicts_from_time_of_validity(name):
    deck = SinusoidDeck()
    link = ShipLink(deck)
    p = make_predictor(name)
    p.update_many(link.poll(5.0))
    assert not p.ready
    with pytest.raises(NotReadyError, match="not ready"):
        p.predict([6.0])
    msgs = link.poll(12.0)
    p.update_many(msgs)
    assert p.ready
    assert p.t_valid == msgs[-1].t_valid == pytest.approx(11.92)  # 50 ms latency
    pred = p.predict(np.linspace(12.0, 25.0, 131))  # what a planner asks for
    assert isinstance(pred, DeckPrediction) and len(pred) == 131
    for a in (pred.position, pred.euler, pred.velocity, pred.euler_rate, pred.acceleration,
              pred.euler_acc, pred.position_std, pred.euler_std, pred.velocity_std,
              pred.euler_rate_std):
        assert a.shape == (131, 3) and np.all(np.isfinite(a))
    assert np.all(pred.pose_std > 0)
    s = pred.state(10)
    assert isinstance(s, DeckState) and s.t == pytest.approx(13.0)
    assert s.normal_up.shape == (3,)
    # PredictedDeck gives the same numbers one time at a time
    one = PredictedDeck(p).state(float(pred.times[10]))
    np.testing.assert_allclose(one.position, s.position, atol=1e-12)
    np.testing.assert_allclose(one.euler_rate, s.euler_rate, atol=1e-12)


# -- exactness on a known sum of sinusoids ---------------------------------------------------
def test_harmonic_is_exact_on_a_known_sum_of_sinusoids():
    p = _fed("harmonic", TwoTone(), 40.0, QUIET)
    np.testing.assert_allclose(p.model.omega[[0, -1]] if len(p.model.omega) == 2 else
                               [p.model.omega.min(), p.model.omega.max()], [0.63, 1.17],
                               atol=2e-3)
    r = evaluate(TwoTone(), make_predictor("harmonic", link=QUIET), QUIET, observe_s=40.0,
                 duration_s=20.0)
    assert _worst(r) < 5e-4  # measured 6e-5


def test_ar_is_exact_on_a_known_sum_of_sinusoids():
    r = evaluate(TwoTone(), make_predictor("ar", link=QUIET), QUIET, observe_s=40.0,
                 duration_s=20.0)
    assert _worst(r) < 2e-3  # measured 2.6e-4


def test_velocity_and_acceleration_follow_the_sinusoids():
    deck = TwoTone()
    p = _fed("harmonic", deck, 40.0, QUIET)
    times = 40.0 + np.arange(1.0, 11.0)
    pred = p.predict(times)
    truth = [deck.state(t) for t in times]
    np.testing.assert_allclose(pred.velocity, [s.velocity for s in truth], atol=1e-3)
    np.testing.assert_allclose(pred.acceleration, [s.acceleration for s in truth], atol=1e-3)
    q = ARPredictor(link=QUIET)
    q.update_many(ShipLink(deck, QUIET).poll(40.0))
    pa = q.predict(times)
    np.testing.assert_allclose(pa.euler_rate, [s.euler_rate for s in truth], atol=2e-3)


# -- eq. 6.1 with the link's noise ---------------------------------------------------------
def test_eq_6_1_deck_after_20_s_of_observation():
    r = evaluate(SinusoidDeck(), make_predictor("harmonic"), observe_s=20.0, duration_s=10.0)
    # the goal nRMSE <= 0.01 at 10 s holds for the four DOFs whose noise is small against the
    # motion (measured <= 0.002); heave (0.25 m amplitude, 5 cm noise) and surge (0.2 m) are
    # noise-limited after 500 samples: measured 0.023 and 0.017
    assert _worst(r, ("sway", "roll", "pitch", "yaw"), [10.0]) <= 0.01
    assert _worst(r, ("surge", "heave"), [10.0]) <= 0.035


def test_eq_6_1_deck_after_60_s_of_observation_meets_the_goal_everywhere():
    r = evaluate(SinusoidDeck(), make_predictor("harmonic"), observe_s=60.0, duration_s=10.0)
    assert _worst(r, horizons=[10.0]) <= 0.012  # measured 0.0097 (heave)


# -- a sea-state record -------------------------------------------------------------------
@pytest.fixture(scope="module")
def ss4():
    """Sea state 4, 120 s observed, 150 s of predictions, both real predictors."""
    deck = sea_state(4)
    return {name: evaluate(deck, make_predictor(name), observe_s=120.0, duration_s=150.0)
            for name in REAL}


def test_sea_state_4_heave_and_roll(ss4):
    r = ss4["ar"]  # the better of the two on a random sea
    h = r["horizons_s"]
    # goals 0.2 at 5 s and 0.4 at 10 s: not reached (measured heave 0.50 / 0.88, roll
    # 0.25 / 0.51); these bounds guard what is reached
    assert r["nrmse"]["heave"][h.index(5.0)] < 0.56
    assert r["nrmse"]["heave"][h.index(10.0)] < 0.95
    assert r["nrmse"]["roll"][h.index(5.0)] < 0.29
    assert r["nrmse"]["roll"][h.index(10.0)] < 0.58
    assert r["nrmse"]["roll"][h.index(1.0)] < 0.08  # measured 0.06
    hm = ss4["harmonic"]
    assert hm["nrmse"]["roll"][h.index(5.0)] < 0.40  # measured 0.34
    assert hm["nrmse"]["heave"][h.index(5.0)] < 0.70  # measured 0.64
    for res in ss4.values():  # errors grow with the horizon and stay bounded
        assert res["nrmse"]["heave"][0] < res["nrmse"]["heave"][4] < 1.3


@pytest.mark.parametrize("name", REAL)
def test_sigma_is_calibrated_on_a_sea_state(ss4, name):
    r = ss4[name]
    i5 = r["horizons_s"].index(5.0)
    for d in ("heave", "roll", "pitch", "sway"):
        assert 0.85 <= r["coverage_2sigma"][d][i5] <= 0.995, (d, r["coverage_2sigma"][d][i5])
        assert 0.7 < r["sigma_over_rmse"][d][i5] < 1.4


# -- determinism and robustness -----------------------------------------------------------
@pytest.mark.parametrize("name", REAL)
def test_same_seed_same_prediction(name):
    deck = sea_state(3, seed=2)
    link = ShipLinkConfig(seed=9, dropout_rate=0.05)
    a = _fed(name, deck, 45.0, link).predict(np.arange(45.0, 55.0, 0.5))
    b = _fed(name, deck, 45.0, link).predict(np.arange(45.0, 55.0, 0.5))
    np.testing.assert_array_equal(a.pose, b.pose)
    np.testing.assert_array_equal(a.pose_std, b.pose_std)
    c = _fed(name, deck, 45.0, ShipLinkConfig(seed=10, dropout_rate=0.05))
    assert not np.array_equal(c.predict(np.arange(45.0, 55.0, 0.5)).pose, a.pose)


@pytest.mark.parametrize("name", REAL)
def test_dropouts_and_a_long_outage(name):
    link = ShipLinkConfig(dropout_rate=0.2, dropout_burst=3.0, seed=4)
    r = evaluate(SinusoidDeck(), make_predictor(name, link=link), link, observe_s=20.0,
                 duration_s=10.0)
    assert _worst(r) < 0.12  # measured harmonic 0.03, ar 0.10
    deck = SinusoidDeck()
    ship = ShipLink(deck)
    p = make_predictor(name)
    p.update_many(ship.poll(30.0))
    ship.poll(34.0)  # four seconds of messages lost
    p.update_many(ship.poll(36.0))
    pred = p.predict([36.0, 40.0])
    assert np.all(np.isfinite(pred.pose)) and np.all(np.isfinite(pred.pose_std))
    err = np.abs(pred.pose - [np.r_[deck.state(t).position, deck.state(t).euler]
                              for t in (36.0, 40.0)])
    assert err.max() < 0.1


def test_still_deck_predicts_still():
    for name in REAL:
        p = _fed(name, SinusoidDeck(scale=0.0), 30.0)
        pred = p.predict([31.0, 40.0])
        assert np.abs(pred.pose).max() < 0.03
        assert np.all(np.isfinite(pred.pose_std))


# -- evaluate, configs and the command ----------------------------------------------------
def test_evaluate_is_json_ready_and_validates():
    r = evaluate(SinusoidDeck(), make_predictor("ar"), observe_s=15.0, duration_s=3.0,
                 horizons_s=(1.0, 5.0))
    json.dumps(r, allow_nan=False)
    assert r["n_predictions"] == 4 and r["horizons_s"] == [1.0, 5.0]
    assert set(r["nrmse"]) == {"surge", "sway", "heave", "roll", "pitch", "yaw"}
    assert summary_line(r).startswith("ar nRMSE")
    with pytest.raises(ConfigError, match="observe_s"):
        evaluate(SinusoidDeck(), make_predictor("ar"), observe_s=-1.0)
    with pytest.raises(ConfigError, match="horizons_s"):
        evaluate(SinusoidDeck(), make_predictor("ar"), horizons_s=(0.0,))
    with pytest.raises(ConfigError, match="not ready"):
        evaluate(SinusoidDeck(), make_predictor("ar"), observe_s=2.0, duration_s=2.0)


def test_make_predictor_and_configs_refuse_bad_values():
    with pytest.raises(ConfigError, match="choose one of oracle, ar, harmonic"):
        make_predictor("lstm")
    with pytest.raises(ConfigError, match="true deck"):
        make_predictor("oracle")
    with pytest.raises(ConfigError, match="order"):
        ARConfig(order=0)
    with pytest.raises(ConfigError, match="too short"):
        ARConfig(order=40, window_s=60.0)
    with pytest.raises(ConfigError, match="band"):
        HarmonicConfig(band=(0.5, 100.0))
    with pytest.raises(ConfigError, match="n_oscillators"):
        HarmonicConfig(n_oscillators=0)
    with pytest.raises(HeliMjError, match="finite"):
        _fed("harmonic", SinusoidDeck(), 12.0).predict([np.nan])
    assert not HarmonicPredictor().ready


def test_deck_predict_command(tmp_path):
    png = tmp_path / "err.png"
    out = subprocess.run(
        [sys.executable, "-m", "heli_mj.cli.main", "deck-predict", "--predictor", "harmonic",
         "--observe", "15", "--duration", "4", "--json", "--plot", str(png)],
        capture_output=True, text=True, check=True)
    r = json.loads(out.stdout)
    assert r["predictor"] == "harmonic" and r["deck"] == "sinusoid" and r["n_predictions"] == 5
    assert png.stat().st_size > 10_000
    human = subprocess.run(
        [sys.executable, "-m", "heli_mj.cli.main", "deck-predict", "--deck", "seastate",
         "--sea-state", "3", "--predictor", "oracle", "--observe", "5", "--duration", "2"],
        capture_output=True, text=True, check=True).stdout
    assert "oracle on the seastate 3 deck" in human and "heave" in human
    bad = subprocess.run(
        [sys.executable, "-m", "heli_mj.cli.main", "deck-predict", "--sea-state", "7"],
        capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--sea-state" in bad.stderr
    # the frigate's deck, scored through the same link; sea-state options on eq. 6.1's deck
    # would be ignored, so they are refused
    frig = json.loads(subprocess.run(
        [sys.executable, "-m", "heli_mj.cli.main", "deck-predict", "--deck", "seastate",
         "--ship", "frigate", "--wave-heading", "90", "--predictor", "oracle", "--observe", "5",
         "--duration", "2", "--json"], capture_output=True, text=True, check=True).stdout)
    assert (frig["ship"], frig["wave_heading_deg"]) == ("frigate", 90.0)
    stray = subprocess.run(
        [sys.executable, "-m", "heli_mj.cli.main", "deck-predict", "--ship", "frigate"],
        capture_output=True, text=True)
    assert stray.returncode == 2 and stray.stderr.strip().splitlines() == [
        "heli-mj: error: --ship applies only to a sea-state deck: add --deck seastate"]
