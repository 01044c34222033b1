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


def test_table_row_is_the_plan_reference_sample_bit_for_bit():
    from heli_mj.control._kernels import table_row
    from heli_mj.planning.reference import PlanReference
    rng = np.random.default_rng(5)
    t = 3.0 + 0.001 * np.arange(400)
    cols = [rng.normal(size=(400, 3)) for _ in range(5)]
    ref = PlanReference(t, *cols)
    tab, t0, dt = ref.grid
    row = np.empty(15)
    for tk in (-1.0, 3.0, 3.0001, 3.2345, 3.399, 3.5, 9.0, *rng.uniform(2.9, 3.5, 50)):
        table_row(tab, t0, dt, float(tk), row)
        np.testing.assert_array_equal(row, ref.sample(float(tk)))


def test_cascade_on_table_is_the_cascade_on_the_sample_bit_for_bit():
    """`command_on_table` against `command` on `PlanReference.__call__`'s sample, tick by
    tick on two copies of one cascade (its first tick, which starts the differentiator, and
    an attitude target's tick are left to the caller's `command`)."""
    import copy

    from heli_mj.control.cascade import CascadeController
    from heli_mj.model.params import HeliParams
    from heli_mj.model.trim import trim
    from heli_mj.planning.reference import PlanReference
    rng = np.random.default_rng(7)
    t = 0.001 * np.arange(3000)
    ref = PlanReference(t, *[0.3 * rng.normal(size=(3000, 3)) for _ in range(5)])
    a = CascadeController(HeliParams(), 0.004)
    b = copy.deepcopy(a)
    x = trim(HeliParams()).x0.copy()
    tab, t0, dt = ref.grid
    for k in range(600):
        tk = 0.004 * k + 0.0003
        x = x + 0.01 * rng.normal(size=12)
        ua = a.command(x, *ref(tk))
        done = b.command_on_table(x, tab, t0, dt, tk)
        if k == 0:  # the differentiator's start: left to the caller
            assert done is None
            ub = b.command(x, *ref(tk))
        else:
            ub, row = done
            np.testing.assert_array_equal(row, ref.sample(tk))
        np.testing.assert_array_equal(ua, ub)
        np.testing.assert_array_equal(a._out, b._out)
        np.testing.assert_array_equal(a.translational.integral, b.translational.integral)
        np.testing.assert_array_equal(a.diff.z, b.diff.z)
    # an attitude target's tick is `command`'s numpy form: left to the caller, untouched
    b.set_attitude_target(np.full(3, 0.05), np.zeros(3), 0.5)
    before = (b._out.copy(), b.translational.integral.copy(), b.diff.z.copy())
    assert b.command_on_table(x, tab, t0, dt, 2.5) is None
    for u, v in zip(before, (b._out, b.translational.integral, b.diff.z), strict=True):
        np.testing.assert_array_equal(u, v)


def test_landing_pilot_tracks_on_the_table_only_where_it_is_the_reference():
    thesis = build_landing(preset("thesis")).pilot
    thesis.start(np.array([3.0, 3.0, -8.0, 0, 0, 0, 0.0477, 0, 0, 0, 0, 0]))
    assert thesis._plain_reference() is thesis.ref_fn
    real = build_landing(preset("realistic")).pilot
    real.ref_fn = thesis.ref_fn
    assert real.uncertain and real._plain_reference() is None


def test_sim_sinusoid_rows_are_the_deck_rows_bit_for_bit():
    from heli_mj.sim._kernels import sinusoid_rows
    from heli_mj.world.deck import _sinusoid_rows
    for deck in (SinusoidDeck(), SinusoidDeck(dt_pf=4.5, scale=0.3, omega=0.8,
                                              mean_position=(1.0, -2.0, 0.5))):
        for t in (0.0, 1e-3, 2.718, 17.004, 123.456):
            a, b = np.empty((6, 3)), np.empty((6, 3))
            sinusoid_rows(t, deck._eq61, a)
            _sinusoid_rows(t, deck._eq61, b)
            np.testing.assert_array_equal(a, b)


def test_loop_deck_tick_in_is_deck_state_then_tick_in_bit_for_bit():
    """The eq. 6.1 deck's one-call tick start against `deck.state` then `_tick_in` on a copy
    of the same MjData: the same deck state, MjData (deck pose, velocity, feed-forward) and
    helicopter state; another deck takes the two calls."""
    import mujoco

    run = build_landing(preset("thesis", dt_pf=1.5))
    sim = run.sim
    assert sim._sinusoid is sim.deck and sim._compiled
    run.pilot.start(run.x0)
    for _ in range(300):
        sim.step()
    d = sim.scene.data
    ref = mujoco.MjData(sim.scene.model)
    mujoco.mj_copyData(ref, sim.scene.model, d)
    t = float(d.time)
    ds, x = sim._deck_tick_in(t)
    data, sim._data = sim._data, ref  # the reference path on the copy
    sim._qpos, sim._qvel, sim._xfrc = ref.qpos, ref.qvel, ref.xfrc_applied
    sim._sinusoid = None
    ds_ref, x_ref = sim._deck_tick_in(t)
    np.testing.assert_array_equal(x, x_ref)
    for f in ("position", "euler", "velocity", "euler_rate", "acceleration", "euler_acc"):
        np.testing.assert_array_equal(getattr(ds, f), getattr(ds_ref, f))
    assert type(ds) is type(ds_ref) and ds.t == ds_ref.t == t
    for f in ("qpos", "qvel", "xfrc_applied"):
        np.testing.assert_array_equal(getattr(data, f), getattr(ref, f))


def test_watched_ticks_keep_their_start_only_while_someone_may_replay():
    """Before the touchdown the judge may replay a watched tick (its start is kept); after
    it, the settle watch's ticks are watched but not kept, and `replay_to` says so. An
    observer without `may_replay` that needs the steps keeps them kept."""
    from heli_mj.errors import SimulationError

    run = build_landing(preset("thesis"))
    sim, judge = run.sim, run.judge
    run.pilot.start(run.x0)
    kept_before = []
    while judge.t_touchdown is None:
        sim.step()
        if sim._block.n:
            kept_before.append(sim._kept)
    assert kept_before and all(kept_before)
    for _ in range(5):
        sim.step()
        assert sim._block.n == 4 and not sim._kept
    with pytest.raises(SimulationError, match="may_replay"):
        sim.replay_to(1)

    class Watcher:  # needs every step, says nothing of replaying
        def observe_block(self, sim, blk):
            pass

    sim._block_obs.append(Watcher())
    sim._needs.append(None)
    sim._replays.append(None)
    sim.step()
    assert sim._kept
    t, x, ds = sim.replay_to(2)
    sim.restore_tick_end()
    assert t == pytest.approx(sim.tick_t + 2 * sim.scene.timestep)
