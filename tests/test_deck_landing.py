"""The deck predictor in the landing loop (no deck oracle): the feed on the loop's clock, the
frozen forecasts a planner sees, the landing moment under uncertainty, go-arounds on a wrong
prediction, determinism, the MCAP topic and the plot panel."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from heli_mj.errors import ConfigError
from heli_mj.estimation.deck import DeckFeed, DeckForecast, DeckPredictor, make_predictor
from heli_mj.estimation.deck.oracle import OraclePredictor
from heli_mj.missions.landing import fly_sim
from heli_mj.missions.landing_config import DeckPredictionConfig, LandingConfig
from heli_mj.missions.presets import preset
from heli_mj.sensing.ship_link import ShipLinkConfig
from heli_mj.world.deck import DeckState, SinusoidDeck

# the thesis's landing (exact state, eq. 6.1 deck), the deck planned on a measured predictor
AR = dataclasses.replace(LandingConfig(), prediction=DeckPredictionConfig(predictor="ar"))


@dataclasses.dataclass(frozen=True)
class ThreeTone:
    """Each DOF a mean plus three sinusoids (0.5, 0.8, 1.3 rad/s): a known sum of sinusoids."""

    w: tuple = (0.5, 0.8, 1.3)
    amp: tuple = ((0.2, 0.3, 0.3, 0.04, 0.03, 0.01), (0.1, 0.2, 0.2, 0.02, 0.02, 0.01),
                  (0.05, 0.1, 0.1, 0.01, 0.01, 0.005))
    phase: tuple = ((0.3, 1.0, 2.0, 0.5, 1.5, 2.5), (1.2, 0.1, 0.8, 2.2, 0.4, 1.7),
                    (2.0, 1.4, 0.3, 1.0, 2.8, 0.2))

    def state(self, t: float) -> DeckState:
        q, dq, ddq = np.zeros(6), np.zeros(6), np.zeros(6)
        for w, a, p in zip(self.w, self.amp, self.phase, strict=True):
            a, ph = np.asarray(a), w * t + np.asarray(p)
            q, dq, ddq = q + a * np.sin(ph), dq + a * w * np.cos(ph), ddq - a * w * w * np.sin(ph)
        return DeckState(t=float(t), position=q[:3], euler=q[3:], velocity=dq[:3],
                         euler_rate=dq[3:], acceleration=ddq[:3], euler_acc=ddq[3:])


class _Clock:
    """Stands in for the loop: what DeckFeed.observe_block reads."""

    def __init__(self, t: float):
        self.t = t


def test_feed_predicts_a_sum_of_sinusoids_from_the_link():
    deck = ThreeTone()
    link = ShipLinkConfig()
    feed = DeckFeed(deck, make_predictor("ar", link=link), link, observe_s=120.0)
    feed.warm_up(0.0)
    assert feed.predictor.ready and feed.n_messages >= 120 * 25 - 5
    for t in np.arange(0.004, 2.0, 0.004):  # the loop's ticks
        feed.observe_block(_Clock(float(t)), None)
    pd = feed.deck()
    assert feed.latest is not None and feed.latest.t_valid > 1.9
    for h in (1.0, 5.0):
        t = 2.0 + h
        got, true = pd.state(t), deck.state(t)
        sig = pd.sigma(t)
        assert np.all(sig > 0) and np.all(np.isfinite(sig))
        assert abs(got.position[2] - true.position[2]) < 0.05  # heave amplitude 0.6 m
        assert abs(got.euler[0] - true.euler[0]) < 0.005  # roll amplitude 0.07 rad
        # the error within 4 sigma (calibration itself: test_deck_predictors)
        assert abs(got.position[2] - true.position[2]) < 4 * sig[2] + 0.01


def test_forecast_is_frozen_and_the_oracle_is_the_truth():
    deck = ThreeTone()
    link = ShipLinkConfig()
    feed = DeckFeed(deck, make_predictor("ar", link=link), link, observe_s=60.0)
    feed.warm_up(0.0)
    grid = 3.0 + 0.1 * np.arange(20)
    fc = feed.deck().forecast(grid)
    assert isinstance(fc, DeckForecast)
    before = fc.state(grid[5]).position.copy()
    for t in np.arange(0.004, 2.0, 0.004):
        feed.observe_block(_Clock(float(t)), None)
    assert np.array_equal(fc.state(grid[5]).position, before)  # frozen
    assert not np.array_equal(feed.deck().state(grid[5]).position, before)  # live moved on
    truth = SinusoidDeck(dt_pf=1.0)
    ofeed = DeckFeed(truth, OraclePredictor(truth), link)
    assert ofeed.deck().forecast(grid) is truth
    s = ofeed.deck().state(4.2)
    assert np.array_equal(s.position, truth.state(4.2).position)
    assert np.all(ofeed.deck().sigma(4.2) == 0)


def test_prediction_config_refuses_bad_values():
    with pytest.raises(ConfigError, match="predictor='kalman'"):
        DeckPredictionConfig(predictor="kalman")
    with pytest.raises(ConfigError, match="commit_s"):
        DeckPredictionConfig(commit_s=4.0, monitor_s=3.0)
    with pytest.raises(ConfigError, match="observe_s"):
        DeckPredictionConfig(observe_s=-1.0)
    assert DeckPredictionConfig().uncertain is False
    assert DeckPredictionConfig(predictor="ar").uncertain is True
    assert preset("realistic").prediction.predictor == "ar"
    assert preset("thesis").prediction.predictor == "oracle"
    assert preset("realistic", predictor="harmonic").prediction.predictor == "harmonic"


class ShiftedPredictor(DeckPredictor):
    """A deliberately wrong, confident predictor: the eq. 6.1 deck `shift_s` out of phase with
    the real one, with small sigmas, for predictions made before `until` (then the truth)."""

    name = "shifted"

    def __init__(self, deck: SinusoidDeck, shift_s: float, until: float = math.inf):
        self.right = OraclePredictor(deck)
        self.wrong = OraclePredictor(dataclasses.replace(deck, dt_pf=deck.dt_pf + shift_s))
        self.until = until

    def update(self, msg) -> None:
        self.right.update(msg)
        self.wrong.update(msg)

    @property
    def ready(self) -> bool:
        return True

    @property
    def t_valid(self) -> float:
        return self.right.t_valid

    def predict(self, times):
        src = self.wrong if self.t_valid < self.until else self.right
        p = src.predict(times)
        n = len(p)
        small = np.full((n, 3), 0.005)
        return dataclasses.replace(p, position_std=small, euler_std=small * 0.2,
                                   velocity_std=small, euler_rate_std=small * 0.2)


def _uncertain(**kw) -> LandingConfig:
    return dataclasses.replace(AR, prediction=DeckPredictionConfig(
        predictor="ar", decision="uncertain", **kw), max_time=80.0)


def test_wrong_prediction_goes_around_instead_of_touching_down():
    deck = SinusoidDeck()
    cfg = _uncertain(attempts=2)
    r, pilot, _ = fly_sim(cfg, deck=deck, predictor=ShiftedPredictor(deck, 1.2))
    assert r["touched_down"] is False and r["t_first_contact"] is None
    assert r["waved_off"] is True and r["hover_held"] is True
    assert len(r["attempts"]) == 2
    for a in r["attempts"]:
        assert "departs from the prediction" in a["reason"], a
        assert a["t"] > 0
    assert "2 touchdown attempts aborted" in r["wave_off_reason"]
    assert r["safe"] is False  # a wave-off is not a landing


def test_go_around_then_a_safe_landing():
    deck = SinusoidDeck()
    cfg = _uncertain(attempts=3)
    # wrong until 12 s: the first attempt is chosen on the wrong prediction, the next on the
    # right one
    r, pilot, _ = fly_sim(cfg, deck=deck, predictor=ShiftedPredictor(deck, 1.2, until=12.0))
    assert len(r["attempts"]) == 1, r["attempts"]
    assert "departs from the prediction" in r["attempts"][0]["reason"]
    assert r["safe"] is True and r["waved_off"] is False
    assert r["t_touchdown"] > r["attempts"][0]["t"] + 5.0
    assert len(pilot.committed) == 2


def test_measured_predictor_landing_is_deterministic_and_safe():
    r1, p1, s1 = fly_sim(AR)
    r2, _, _ = fly_sim(AR)
    for r in (r1, r2):
        r.pop("wall_s")
        r.pop("qp_wall_s")
    assert json.dumps(r1, sort_keys=True) == json.dumps(r2, sort_keys=True)
    assert r1["predictor"] == "ar" and r1["safe"] is True
    assert s1.deck_feed.n_messages > AR.prediction.observe_s * 25 * 0.99
    assert p1.deck.predictor.name == "ar"


def test_mcap_and_plot_show_the_prediction(tmp_path):
    from mcap.reader import make_reader

    from heli_mj.io import McapSink, TraceSink
    from heli_mj.io.deck_plot_panel import DeckPredictionRecorder
    from heli_mj.io.plots import plot_run

    trace = TraceSink()
    rec = DeckPredictionRecorder(trace)
    path = tmp_path / "run.mcap"
    r, pilot, _ = fly_sim(AR, sinks=[McapSink(path), trace, rec])
    msgs, lines = [], 0
    with open(path, "rb") as f:
        for schema, ch, m in make_reader(f).iter_messages():
            if ch.topic == "/deck_prediction":
                assert schema.name == "heli_mj.DeckPrediction"
                msgs.append(json.loads(m.data))
            if ch.topic == "/scene":
                ents = json.loads(m.data)["entities"]
                lines += sum(e["id"] == "deck_prediction" for e in ents)
    assert len(msgs) >= 2 * r["t_end"] - 2 and lines == len(msgs)
    last = msgs[-1]
    assert last["predictor"] == "ar" and len(last["sigma"]["d"]) == len(last["horizons_s"])
    assert all(s > 0 for s in last["sigma"]["d"])
    assert "error" in last and abs(last["error"]["d"]) < 0.2
    assert len(rec) > 10 and len(rec.committed) == 1
    png = plot_run(trace, tmp_path / "landing.png")
    from matplotlib.image import imread

    h, w = imread(png).shape[:2]
    assert h > 1.2 * 1250  # the panel row was added under the 12.5 in figure
