"""The thesis preset's landing-loop fast paths against the per-sample or plain forms they
replace, bit for bit: the quiescent timing's scores over its window (`quiet_scores`) against
`LandingPilot._quiet_score` sample by sample."""

from __future__ import annotations

import numpy as np
import pytest

from heli_mj.missions.landing import build_landing
from heli_mj.missions.landing_pilot import quiet_scores
from heli_mj.missions.presets import preset
from heli_mj.world.deck import SinusoidDeck
from heli_mj.world.seastate import sea_state


@pytest.fixture(scope="module")
def thesis_pilot():
    return build_landing(preset("thesis")).pilot


@pytest.mark.parametrize("deck", [SinusoidDeck(), SinusoidDeck(dt_pf=3.5),
                                  SinusoidDeck(dt_pf=6.5, scale=0.4), sea_state(5, seed=2)],
                         ids=["eq61", "dt3.5", "scaled", "sea5"])
def test_quiet_scores_are_the_per_sample_scores_bit_for_bit(thesis_pilot, deck):
    for t0 in (12.0, 17.3, 40.01):
        ts = np.arange(t0, t0 + 7.0, 0.01)
        ref = np.array([thesis_pilot._quiet_score(tk, deck)[1] for tk in ts])
        np.testing.assert_array_equal(quiet_scores(ts, deck), ref)


def test_quiescent_timing_picks_the_per_sample_argmin(thesis_pilot):
    cfg = thesis_pilot.cfg
    assert cfg.timing == "quiescent" and cfg.prediction_s - thesis_pilot._horizon() \
        >= cfg.window_s - 1e-9  # the window branch is the thesis preset's
    t = 6.0
    t_lo = t + thesis_pilot._horizon()
    ts = np.arange(t_lo, t_lo + cfg.window_s, 0.01)
    deck = thesis_pilot.deck.forecast(ts)
    ref = float(ts[int(np.argmin([thesis_pilot._quiet_score(tk, deck)[1] for tk in ts]))])
    assert thesis_pilot.choose_touchdown_time(t) == ref
