"""The realistic landing's fast paths against the reference forms they replace, bit for bit:
the planner's one-step QP structure (`constraints.equality_matrix`, `cost_hessian`) against
scipy's stack of the family builders; the ar deck predictor's compiled spline and sigma
interpolation (`ar._spline_and_std`) against scipy's CubicHermiteSpline and numpy's interp; its
prediction cache against the uncached prediction; the oracle's lazily sampled deck feed against
the feed polled at every tick; the touchdown judge's compiled watch against its numpy reference;
the loop's watched tick one `mj_step` call a step against `mujoco.rollout`; the ship
reference's fit against its first form; the deck guard's plane point in floats against
np.cross."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from heli_mj.estimation.deck import ar, make_predictor
from heli_mj.planning import TrajectoryPlanner
from heli_mj.planning import constraints as C
from heli_mj.planning.config import APPROACH_LIMITS, MPCConfig
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig
from heli_mj.world.seastate import sea_state


def _same_csc(a: sp.csc_matrix, b: sp.csc_matrix) -> None:
    assert a.shape == b.shape
    assert a.indices.dtype == b.indices.dtype and a.indptr.dtype == b.indptr.dtype
    np.testing.assert_array_equal(a.indptr, b.indptr)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.data, b.data)  # bit for bit (assert_array_equal: ==)
    assert a.has_canonical_format and b.has_canonical_format


@pytest.mark.parametrize("approach", [False, True], ids=["touchdown", "approach"])
@pytest.mark.parametrize("m", [1, 2, 3, 17, 60, 131])
def test_qp_structure_in_one_step_is_the_family_builders_stacked(approach, m):
    planner = TrajectoryPlanner(config=MPCConfig(q_input=3.0))
    lim = APPROACH_LIMITS if approach else planner.config.limits
    sx, su = C.variable_scales(lim)
    dyn = C.dynamics(planner.model, m, sx, su)
    ref = sp.vstack([C.initial_state(m), dyn.A, C.terminal_state(m)], format="csc")
    ref.eliminate_zeros()
    _same_csc(C.equality_matrix(planner.model, m, sx, su), ref)
    np.testing.assert_array_equal(C.dynamics_rhs(planner.model, m, sx), dyn.b)
    for q_rate in (0.0, 200.0, 0.37):
        ref = C.tracking_hessian(m, planner.config, sx, su)
        if q_rate > 0.0 and m > 1:
            ref = (ref + C.input_rate_hessian(m, q_rate, su)).tocsc()
        _same_csc(C.cost_hessian(m, planner.config, sx, su, q_rate), ref)


def test_planner_structure_uses_the_one_step_builders():
    planner = TrajectoryPlanner()
    lim = APPROACH_LIMITS
    st = planner._structure(40, lim, False, 200.0)
    sx, su = C.variable_scales(lim)
    _same_csc(st.P, (C.tracking_hessian(40, planner.config, sx, su)
                     + C.input_rate_hessian(40, 200.0, su)).tocsc())
    assert st.Aeq.shape == (42 * 12, 41 * 12 + 40 * 4)


def _same_arrays(a, b) -> None:
    assert len(a) == len(b)
    for u, v in zip(a, b, strict=True):
        assert u.shape == v.shape
        np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("seed", range(6))
def test_ar_spline_and_std_kernel_is_scipy_and_numpy_bit_for_bit(seed):
    """Random grids as `ARPredictor.predict` builds them (history then forecasts), times in,
    before, after and exactly on the grid, flat and varying sigmas."""
    rng = np.random.default_rng(seed)
    for _ in range(200):
        dt = float(rng.choice([0.5, 0.25, 0.1, 0.3]))
        ng = int(rng.integers(2, 40))
        n_hist = int(rng.integers(1, min(ng, 12) + 1))
        t_state = float(rng.uniform(-5.0, 50.0))
        grid = np.concatenate([t_state - dt * np.arange(n_hist)[::-1],
                               t_state + dt * np.arange(1, ng - n_hist + 1)])
        vals = rng.normal(size=(ng, 6)) * rng.uniform(0.01, 3.0)
        n_steps = ng - n_hist
        t = rng.uniform(grid[0] - 1.0, grid[-1] + 1.0, int(rng.integers(1, 50)))
        on = rng.random(len(t)) < 0.3
        t[on] = rng.choice(grid, int(on.sum()))
        steps = np.arange(0, n_steps + 1, dtype=float)
        hz = np.clip((t - t_state) / dt, 0.0, float(n_steps))
        sd_pose = np.sqrt(np.abs(rng.normal(size=(n_steps + 1, 6))))
        sd_rate = np.sqrt(np.abs(rng.normal(size=(n_steps + 1, 6)))) / dt
        if rng.random() < 0.2:
            sd_rate[:] = sd_rate[0]
        args = (grid, vals, ar._slopes(vals, dt), t, hz, steps, sd_pose, sd_rate)
        _same_arrays(ar._spline_and_std(*args), ar._spline_and_std_reference(*args))
        # the horizons computed in the compiled call: numpy's clip of (t - t_state) / dt
        _same_arrays(ar._prediction_rows(grid, vals, args[2], t, t_state, dt, n_steps, steps,
                                         sd_pose, sd_rate), ar._spline_and_std(*args))


def test_ar_predict_is_its_scipy_form_bit_for_bit(monkeypatch):
    deck = sea_state(4, seed=3)
    link = ShipLinkConfig()
    p = make_predictor("ar", link=link)
    p.update_many(ShipLink(deck, link).poll(40.0))
    p.update_relative(39.9, 2, 0.01, 1e-4, 0.0)  # a pad height in the bin still filling
    queries = [np.array([39.93]), np.array([p.t_valid]), np.arange(38.0, 52.0, 0.1),
               np.array([12.0, 41.0, 39.0]), np.arange(40.0, 49.0, 0.02)]
    fast = [p.predict(q) for q in queries]

    def rows_reference(grid, vals, slopes, t, t_state, dt, n_steps, steps, sd_pose, sd_rate):
        hz = np.clip((t - t_state) / dt, 0.0, float(n_steps))
        return ar._spline_and_std_reference(grid, vals, slopes, t, hz, steps, sd_pose, sd_rate)

    monkeypatch.setattr(ar, "_prediction_rows", rows_reference)
    p._cache.clear()  # predicted again, not the kept predictions
    for q, f in zip(queries, fast, strict=True):
        r = p.predict(q)
        for name in ("position", "euler", "velocity", "euler_rate", "acceleration",
                     "euler_acc", "position_std", "euler_std", "velocity_std",
                     "euler_rate_std"):
            np.testing.assert_array_equal(getattr(f, name), getattr(r, name), err_msg=name)


def test_imu_reading_message_is_the_per_axis_form():
    from heli_mj.io.mcap.sensing import reading_message
    from heli_mj.sensing.base import Measurement
    from heli_mj.serde import dumps

    rng = np.random.default_rng(0)
    for _ in range(50):
        v = rng.normal(size=6) * 10.0 ** rng.integers(-6, 3)
        m = Measurement("imu", float(rng.uniform(0, 20)), float(rng.uniform(0, 20)), v)
        ref = {"t": float(m.t_valid), "t_arrival": float(m.t_arrival),
               "gyro": {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])},
               "accel": {"x": float(v[3]), "y": float(v[4]), "z": float(v[5])}}
        assert dumps(reading_message(m)) == dumps(ref)


_PRED_FIELDS = ("position", "euler", "velocity", "euler_rate", "acceleration", "euler_acc",
                "position_std", "euler_std", "velocity_std", "euler_rate_std")


def _warm_and_cold_ar(deck, until_s: float):
    """Two `ar` predictors fed the same link messages of `deck` up to 40 s, and the link's
    messages after it up to `until_s`: the one to be asked at every tick and its twin."""
    link = ShipLinkConfig()
    msgs = ShipLink(deck, link).poll(until_s)
    warm, cold = make_predictor("ar", link=link), make_predictor("ar", link=link)
    for p in (warm, cold):
        p.update_many([m for m in msgs if m.t_arrival <= 40.0])
    return warm, cold, [m for m in msgs if m.t_arrival > 40.0]


def test_ar_predict_cache_is_the_uncached_prediction_bit_for_bit():
    """`ARPredictor.predict` keeps its nowcast and forecast grid until the next measurement
    (`update` or `update_relative`). A predictor asked at every tick, between messages and
    relative readings, predicts exactly what one asked only then (its cache cold) predicts,
    and a measurement between two identical queries changes the answer."""
    warm, cold, late = _warm_and_cold_ar(sea_state(4, seed=3), 60.0)
    checked = changed = 0
    for i, m in enumerate(late):
        for p in (warm, cold):
            p.update(m)
            if i % 7 == 3:  # now and then a pad height from the helicopter's own sensors
                p.update_relative(m.t_valid, 2, float(m.position[2]) + 0.01, 1e-4, 0.0)
        t = m.t_arrival
        before = warm.predict(np.array([t + 0.004]))
        for k in range(1, 10):  # the ticks until the next message, and a planner's forecast
            warm.predict(np.array([t + 0.004 * k]))
        warm.predict(np.arange(t, t + 13.0, 0.1))
        if i % 5 == 0:
            q = np.array([t + 0.004, t + 2.0, t + 9.5])
            f = warm.predict(q)
            cold._cache.clear()
            r = cold.predict(q)
            for name in _PRED_FIELDS:
                np.testing.assert_array_equal(getattr(f, name), getattr(r, name), err_msg=name)
            # a one-time prediction asked again (kept) is the cold predictor's
            one = warm.predict(np.array([t + 0.008]))
            assert warm.predict(np.array([t + 0.008])) is one
            cold._cache.clear()
            r = cold.predict(np.array([t + 0.008]))
            for name in _PRED_FIELDS + ("times",):
                np.testing.assert_array_equal(getattr(one, name), getattr(r, name), err_msg=name)
            assert one.t_valid == r.t_valid
            checked += 1
        changed += int(not np.array_equal(before.position, warm.predict(
            np.array([t + 0.004])).position))
    assert checked > 50 and changed == 0  # no measurement between: the same answer
    s0 = warm.predict(np.array([late[-1].t_arrival + 0.004]))
    warm.update_relative(late[-1].t_valid, 2, float(late[-1].position[2]) + 0.05, 1e-6, 0.0)
    s1 = warm.predict(np.array([late[-1].t_arrival + 0.004]))
    assert s1.position[0, 2] != s0.position[0, 2]


# -- the oracle's lazy deck feed against the feed polled at every tick -----------------------

def _feeds(seed: int):
    from heli_mj.estimation.deck import DeckFeed
    from heli_mj.estimation.deck.oracle import OraclePredictor
    from heli_mj.world.deck import SinusoidDeck

    deck = SinusoidDeck(dt_pf=0.3)
    link = ShipLinkConfig(seed=seed, latency_jitter_s=0.03 * (seed % 2), dropout_rate=0.1,
                          dropout_burst=2.0 * (seed % 2))
    lazy = DeckFeed(deck, OraclePredictor(deck), link)
    eager = DeckFeed(deck, OraclePredictor(deck), link)
    eager.lazy = False
    return lazy, eager


def _same_feed(a, b) -> None:
    assert a.n_messages == b.n_messages and a.z_min == b.z_min
    assert a.predictor.t_valid == b.predictor.t_valid
    assert (a.latest is None) == (b.latest is None)
    if a.latest is not None:
        assert a.latest.t_valid == b.latest.t_valid
        np.testing.assert_array_equal(a.latest.position, b.latest.position)
    assert [m.t_valid for m in a.recent] == [m.t_valid for m in b.recent]
    for u, v in zip(a.recent, b.recent, strict=True):
        np.testing.assert_array_equal(np.r_[u.position, u.euler, u.velocity, u.omega],
                                      np.r_[v.position, v.euler, v.velocity, v.omega])


@pytest.mark.parametrize("seed", range(4))
def test_lazy_oracle_feed_is_the_feed_polled_every_tick(seed):
    """Read at random ticks (and its window widened once), the lazy feed holds what the feed
    polled after every tick holds: the same messages, newest, window, highest pad and the
    oracle's time of validity; a tap taken mid-run makes it poll every tick."""
    from types import SimpleNamespace

    lazy, eager = _feeds(seed)
    assert lazy.lazy and not eager.lazy
    rng = np.random.default_rng(seed)
    sim = SimpleNamespace(t=0.0)
    lazy.warm_up(0.0)
    eager.warm_up(0.0)
    for k in range(1, 3000):
        sim.t = 0.004 * k
        lazy.observe_block(sim, None)
        eager.observe_block(sim, None)
        if k == 700:
            lazy.keep_s = eager.keep_s = 5.0
        if k == 2000 and seed % 2:
            taps = lazy.tap(sim.t), eager.tap(sim.t)
            assert not lazy.lazy
        if rng.random() < 0.01:
            _same_feed(lazy, eager)
    _same_feed(lazy, eager)
    if seed % 2:
        got = [[m.t_valid for m in tp.poll(sim.t)] for tp in taps]
        assert got[0] == got[1] and got[0]


def test_thesis_landing_with_the_lazy_feed_is_the_eager_ones(monkeypatch):
    """The thesis landing (oracle, perfect sensing) gives the same verdict, to the bit, with
    the feed sampled lazily and polled at every tick."""
    from heli_mj.estimation.deck import feed as feed_mod
    from heli_mj.missions.landing import fly_sim
    from heli_mj.missions.presets import preset

    cfg = preset("thesis")
    r_lazy, _, sim_lazy = fly_sim(cfg)
    assert sim_lazy.deck_feed.lazy
    # nothing read the feed during the run: only the warm-up's sample at t = 0 was taken
    assert sim_lazy.deck_feed._link.sent == 1 and sim_lazy.deck_feed._t_owed == r_lazy["t_end"]
    monkeypatch.setattr(feed_mod, "OraclePredictor", type("NotTheOracle", (), {}))
    r_eager, _, sim_eager = fly_sim(cfg)
    assert not sim_eager.deck_feed.lazy
    for r in (r_lazy, r_eager):
        r.pop("wall_s"), r.pop("qp_wall_s")  # timings
    assert r_lazy == r_eager
    _same_feed(sim_lazy.deck_feed, sim_eager.deck_feed)


# -- the judge's compiled watch against its numpy reference ---------------------------------

def _drop(compiled: bool, monkeypatch, control_every: int, h: float, v=(0.0, 0.0, 0.0),
          euler=(0.0, 0.0, 0.0), deck=None, gear: str = "rigid"):
    """A rotors-off drop (the judge's own test scenes) watched for 1.5 s after contact."""
    from heli_mj.sim.loop import BasePilot, Simulation
    from heli_mj.sim.scene import Scene, SceneConfig
    from heli_mj.sim.touchdown import TouchdownConfig, TouchdownJudge
    from heli_mj.world.deck import SinusoidDeck

    class Idle(BasePilot):
        phase = "idle"

        def command(self, obs):
            return None

    from heli_mj.sim.gear_config import GearConfig

    monkeypatch.setattr(TouchdownJudge, "compiled_watch", compiled)
    sc = Scene(config=SceneConfig(gear=GearConfig(mode=gear)))
    judge = TouchdownJudge(sc, TouchdownConfig(settle_time=1.5))
    sim = Simulation(sc, deck or SinusoidDeck(scale=0.0), Idle(), observers=[judge],
                     control_every=control_every)
    x0 = np.zeros(12)
    x0[2] = -(h - sc.skid_bottom_z)
    x0[3:6] = v
    x0[6:9] = euler
    sim.init_state(x0)
    events = []
    for _ in range(int(round(3.0 / sc.model.opt.timestep / control_every))):
        if sim.stop_requested:
            break
        sim.step()
        events += [(sim.tick_t, e) for e in sim.tick_events]
    return judge.result(), events


DROPS = {
    "settle": dict(h=0.02),
    "heaving deck": dict(h=0.05, deck="heave"),
    "compliant gear": dict(h=0.05, gear="compliant"),
    "slide": dict(h=0.01, v=(3.0, 0.0, 0.0)),
    "tip-over": dict(h=0.02, v=(0.0, 3.0, 0.0)),
    "bounce": dict(h=1.5),
    "tail strike": dict(h=0.25, euler=(0.0, 0.6, 0.0)),
}


@pytest.mark.parametrize("control_every", [1, 4, 10])
@pytest.mark.parametrize("case", list(DROPS))
def test_judge_compiled_watch_is_the_reference_watch(case, control_every, monkeypatch):
    """Drops that settle, ride a heaving deck, compress the compliant gear, slide, tip over,
    bounce and strike the tail: the judge's verdict and events, to the bit, with the compiled
    watch and with its numpy reference, at ticks of 1, 4 and 10 steps."""
    from heli_mj.world.deck import SinusoidDeck

    kw = dict(DROPS[case])
    if kw.get("deck") == "heave":
        kw["deck"] = SinusoidDeck(amp_position=(0.0, 0.0, 0.3), amp_euler=(0.05, 0.05, 0.0))
    fast = _drop(True, monkeypatch, control_every, **kw)
    slow = _drop(False, monkeypatch, control_every, **kw)
    assert fast == slow
    assert fast[0]["touched_down"]


def test_thesis_and_realistic_landings_with_the_compiled_watch_are_the_references(
        monkeypatch):
    """The thesis and realistic presets' landings and the thesis's on the compliant gear:
    the same verdicts to the bit with the compiled watch and with its numpy reference."""
    from dataclasses import replace

    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset
    from heli_mj.sim.gear_config import GearConfig
    from heli_mj.sim.touchdown import TouchdownJudge

    cfgs = [preset("thesis"), preset("realistic"), replace(preset("thesis"),
                                                              gear=GearConfig(mode="compliant"))]
    for cfg in cfgs:
        got = []
        for compiled in (True, False):
            monkeypatch.setattr(TouchdownJudge, "compiled_watch", compiled)
            r = land(cfg)
            r.pop("wall_s"), r.pop("qp_wall_s")  # timings
            got.append(r)
        assert got[0] == got[1]
        assert got[0]["touched_down"]


# -- the loop's watched tick one mj_step call a step against mujoco.rollout -----------------

@pytest.mark.parametrize("control_every", [1, 4, 7])
def test_stepwise_tick_is_the_rollout_bit_for_bit(control_every):
    """A drop onto the heaving deck, through the air, the first contact and the bounces and
    sliding after it: every watched tick run one `mj_step` call a step leaves the same
    sensors per step, state and warm start as `mujoco.rollout` from the same start."""
    import mujoco

    from heli_mj.sim.loop import BasePilot, Simulation
    from heli_mj.sim.scene import Scene
    from heli_mj.world.deck import SinusoidDeck

    class Idle(BasePilot):
        phase = "idle"

        def command(self, obs):
            return None

    class EveryStep:  # a block observer without needs_steps: every tick is watched
        def observe_block(self, sim, blk):
            pass

    sc = Scene()
    m, d = sc.model, sc.data
    sim = Simulation(sc, SinusoidDeck(amp_position=(0.0, 0.0, 0.3)), Idle(),
                     observers=[EveryStep()], control_every=control_every)
    x0 = np.zeros(12)
    x0[2] = -(0.3 - sc.skid_bottom_z)
    x0[3:6] = (1.5, 0.5, 0.0)
    sim.init_state(x0)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    size = mujoco.mj_stateSize(m, full)
    contacts = 0
    for _ in range(int(1.5 / sc.timestep / control_every)):
        s0, w0 = np.empty(size), d.qacc_warmstart.copy()
        mujoco.mj_getState(m, d, s0, full)
        ends = []
        for stepwise in (True, False):
            mujoco.mj_setState(m, d, s0, full)
            d.qacc_warmstart[:] = w0
            sim.stepwise = stepwise
            sim.step()
            s1 = np.empty(size)
            mujoco.mj_getState(m, d, s1, full)
            ends.append((s1, d.qacc_warmstart.copy(), sim._block.sensordata.copy()))
        for a, b in zip(ends[0], ends[1], strict=True):
            assert a.tobytes() == b.tobytes()
        contacts += bool(ends[0][2][:, sc.sensors.found_ix].any())
    assert contacts > 10


def test_preset_landings_stepwise_are_the_rollouts(monkeypatch):
    """The thesis and realistic presets' landings: the same verdicts to the bit with the
    watched ticks run one mj_step call a step and through `mujoco.rollout`."""
    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset
    from heli_mj.sim.loop import Simulation

    for name in ("thesis", "realistic"):
        got = []
        for stepwise in (True, False):
            monkeypatch.setattr(Simulation, "stepwise", stepwise)
            r = land(preset(name))
            r.pop("wall_s"), r.pop("qp_wall_s")  # timings
            got.append(r)
        assert got[0] == got[1]
        assert got[0]["touched_down"]


# -- the ship reference's fit against its readable form ---------------------------------------

def _fit_reference(ref, t: float):
    """`ShipReference._fit` as first written (np.vander, a mask over every kept message, the
    rate weights from Psi of the newest message in the window): (DeckState, var)."""
    from heli_mj.estimation.ship_reference import _NP, _wrap
    from heli_mj.model.dynamics import psi_matrix
    W = ref.window_s
    newest = ref._times[-1]
    lo = min(t - 0.5 * W, newest - W)
    hi = max(t + 0.5 * W, lo + W)
    times, rows = np.array(ref._times), np.array(ref._rows)
    idx = np.flatnonzero((times >= lo) & (times <= hi))
    if len(idx) < _NP:
        idx = np.arange(len(times))[-_NP:]
    tau = times[idx] - t
    sel = rows[idx]
    pose = sel[:, 0:6]
    ref_psi = pose[-1, 5]
    pose[:, 5] = ref_psi + _wrap(pose[:, 5] - ref_psi)
    rate = sel[:, 6:12]
    Psi = psi_matrix(rows[idx[-1], 3:6])
    w_rate = 1.0 / np.maximum(np.concatenate(
        [ref._vel_var, (Psi * Psi) @ ref._omega_var]), 1e-18)
    Ap = np.vander(tau, _NP, increasing=True)
    Av = np.zeros_like(Ap)
    for j in range(1, _NP):
        Av[:, j] = j * tau ** (j - 1)
    Gp, Gv = Ap.T @ Ap, Av.T @ Av
    bp, bv = Ap.T @ pose, Av.T @ rate
    N = ref._w_pose[:, None, None] * Gp + w_rate[:, None, None] * Gv
    rhs = ref._w_pose[None, :] * bp + w_rate[None, :] * bv
    cov = np.linalg.inv(N)
    c = np.einsum("dij,jd->di", cov, rhs)
    return (c[0:3, 0], c[3:6, 0], c[0:3, 1], c[3:6, 1], 2.0 * c[0:3, 2], 2.0 * c[3:6, 2]), \
        cov[:, 0, 0]


@pytest.mark.parametrize("order", ["arrival", "shuffled"])
@pytest.mark.parametrize("seed", range(3))
def test_ship_reference_fit_is_its_readable_form_bit_for_bit(order, seed):
    """The fit's window as one slice of time-ordered messages (a mask when they came out of
    order), the design matrices written out and the rate weights computed once per message:
    the same pose, rates, accelerations and variances as the first form, at the tick times
    between messages, at times far from every message and after the newest."""
    from heli_mj.estimation.ship_reference import ShipReference
    from heli_mj.world.deck import SinusoidDeck
    rng = np.random.default_rng(seed)
    deck = sea_state(5, seed=seed) if seed % 2 else SinusoidDeck(dt_pf=float(seed))
    msgs = ShipLink(deck, ShipLinkConfig()).poll(12.0)
    if order == "shuffled":  # a few pairs swapped: times of validity out of order
        msgs = list(msgs)
        for i in rng.choice(len(msgs) - 1, size=len(msgs) // 6, replace=False):
            msgs[i], msgs[i + 1] = msgs[i + 1], msgs[i]
    ref = ShipReference(window_s=float(rng.choice([0.4, 0.25, 0.7])))
    n = unordered = 0
    for m in msgs:
        ref.add(m)
        if not ref.ready:
            continue
        newest = ref.t_newest
        ts = [newest + 0.05 + 0.004 * j for j in range(3)] + [newest - 0.2, newest - 2.9,
                                                             newest + 1.5, newest - 40.0]
        for t in ts:
            ds, var = ref._fit(t)
            fields, var_ref = _fit_reference(ref, t)
            got = (ds.position, ds.euler, ds.velocity, ds.euler_rate, ds.acceleration,
                   ds.euler_acc)
            for a, b in zip(got, fields, strict=True):
                np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(var, var_ref)
            n += 1
        if order == "arrival":
            assert ref._block[3]  # the slice path
        else:
            unordered += int(not ref._block[3])  # the mask path
    assert n > 1000
    assert order == "arrival" or unordered > 100


# -- the deck guard's plane point in floats ---------------------------------------------------

def test_deck_guard_below_is_the_array_form_bit_for_bit():
    """`DeckGuard._below` in floats against the array form with np.cross it replaced."""
    from heli_mj.missions.landing_pilot import DeckGuard
    from heli_mj.world.deck import DeckState

    def below_reference(ds, pos):
        n = ds.normal_up
        r = np.array([pos[0] - ds.position[0], pos[1] - ds.position[1], 0.0])
        r[2] = -(n[0] * r[0] + n[1] * r[1]) / n[2] if abs(n[2]) > 1e-6 else 0.0
        return (float(ds.position[2] + r[2]),
                float(ds.velocity[2] + np.cross(ds.omega_world, r)[2]))

    rng = np.random.default_rng(5)
    for k in range(3000):
        eul = rng.normal(size=3) * (0.3 if k % 50 else 1.6)  # some nearly vertical decks
        ds = DeckState(t=0.0, position=rng.normal(size=3), euler=eul,
                       velocity=rng.normal(size=3), euler_rate=rng.normal(size=3),
                       acceleration=np.zeros(3), euler_acc=np.zeros(3))
        pos = rng.normal(size=3) * 3.0
        got = DeckGuard._below(ds, pos)
        assert got == below_reference(ds, pos)
        assert all(type(v) is float for v in got)


# -- the ar predictor's slopes, its link nowcast, the planned deck's memo --------------------

def test_ar_slopes_are_np_gradient_then_five_points_bit_for_bit():
    """`ar._slopes` writes np.gradient's edges out: the same values as np.gradient (second-
    order edges, first order for two points) with the five-point interior, at every length."""
    rng = np.random.default_rng(11)
    for n in list(range(2, 30)) * 20:
        v = rng.normal(size=(n, 6)) * rng.uniform(0.01, 5.0)
        dt = float(rng.choice([0.5, 0.25, 0.1, 0.3, 0.04]))
        ref = np.gradient(v, dt, axis=0, edge_order=2 if n > 2 else 1)
        if n >= 5:
            ref[2:-2] = (v[:-4] - 8.0 * v[1:-3] + 8.0 * v[3:-1] - v[4:]) / (12.0 * dt)
        np.testing.assert_array_equal(ar._slopes(v, dt), ref)
    with pytest.raises(ValueError):
        ar._slopes(np.zeros((1, 6)), 0.5)


def test_ar_link_nowcast_kept_through_relative_readings_is_the_fresh_one():
    """The nowcast before the relative readings' update is kept until the next link
    message: after relative readings in the open bin (and in older ones), a predictor that
    kept it predicts what one computing it afresh predicts."""
    warm, cold, late = _warm_and_cold_ar(sea_state(5, seed=1), 50.0)
    reused = 0
    for i, m in enumerate(late):
        for p in (warm, cold):
            p.update(m)
        for j in range(1 + i % 3):  # relative readings, most in the open bin, some older
            tv = m.t_valid - 0.02 * j - (0.6 if j == 2 else 0.0)
            for p in (warm, cold):
                p.update_relative(tv, 2, float(m.position[2]) + 0.01 * j, 1e-4, 0.1)
            memo = warm._link_nowcast
            reused += int(memo is not None and memo[0] == warm._link_version)
            cold._link_nowcast = None
            tq = np.array([m.t_arrival + 0.004 * (1 + j)])
            got, fresh = warm.predict(tq), cold.predict(tq)
            for name in _PRED_FIELDS:
                np.testing.assert_array_equal(getattr(got, name), getattr(fresh, name))
            for a, b in zip(warm._nowcast(), cold._nowcast(), strict=True):
                np.testing.assert_array_equal(a, b)
    assert reused > 200


def test_planned_deck_state_memo_is_the_taylor_step():
    """A forecast's last planned state, asked again at the same time, is the state
    `planned_deck_state` computes afresh (and a new time gives a new state)."""
    from heli_mj.estimation.deck import PredictedDeck
    from heli_mj.estimation.deck.relative import planned_deck_state
    deck = sea_state(4, seed=2)
    link = ShipLinkConfig()
    p = make_predictor("ar", link=link)
    p.update_many(ShipLink(deck, link).poll(45.0))
    fc = PredictedDeck(p).forecast(np.arange(45.0, 52.0, 0.1))
    for t in (45.3, 45.3, 45.304, 47.0, 45.304, 51.99, 60.0):
        a = planned_deck_state(fc, t)
        assert planned_deck_state(fc, t) is a
        fc._taylor = None
        b = planned_deck_state(fc, t)
        for name in ("position", "euler", "velocity", "euler_rate", "acceleration",
                     "euler_acc"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.t == b.t == t


def test_deck_state_without_init_is_the_dataclass_instance():
    """`world.deck.deck_state` builds the instance `DeckState(...)` builds: the same fields
    in its __dict__, equal, frozen, its derived properties the same."""
    import dataclasses

    from heli_mj.world.deck import DeckState, deck_state
    rng = np.random.default_rng(3)
    f = dict(t=1.25, position=rng.normal(size=3), euler=rng.normal(size=3) * 0.3,
             velocity=rng.normal(size=3), euler_rate=rng.normal(size=3),
             acceleration=rng.normal(size=3), euler_acc=rng.normal(size=3))
    a, b = DeckState(**f), deck_state(**f)
    assert type(b) is DeckState and vars(a).keys() == vars(b).keys() and a == b
    assert all(vars(a)[k] is vars(b)[k] for k in f)
    for name in ("R", "normal_up", "omega_body", "omega_world", "alpha_world"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.t = 0.0
    assert dataclasses.replace(b, t=2.0).t == 2.0


# -- the EKF's compiled nominal step against its plain-Python form ---------------------------

def _nominal_step_reference(x, dth, dv, dt, gravity, tau):
    """`Ekf._propagate`'s nominal state in floats as first written: (xn, aux)."""
    import math
    (p0, p1, p2, v0, v1, v2, w, x1, y1, z1, bg0, bg1, bg2, ba0, ba1, ba2,
     db0, db1, db2) = x.tolist()
    a0, a1, a2 = (dth[0] - bg0 * dt, dth[1] - bg1 * dt, dth[2] - bg2 * dt)
    u0, u1, u2 = (dv[0] - ba0 * dt, dv[1] - ba1 * dt, dv[2] - ba2 * dt)
    r00, r01, r02 = 1 - 2 * (y1 * y1 + z1 * z1), 2 * (x1 * y1 - w * z1), 2 * (x1 * z1 + w * y1)
    r10, r11, r12 = 2 * (x1 * y1 + w * z1), 1 - 2 * (x1 * x1 + z1 * z1), 2 * (y1 * z1 - w * x1)
    r20, r21, r22 = 2 * (x1 * z1 - w * y1), 2 * (y1 * z1 + w * x1), 1 - 2 * (x1 * x1 + y1 * y1)
    n0 = r00 * u0 + r01 * u1 + r02 * u2
    n1 = r10 * u0 + r11 * u1 + r12 * u2
    n2 = r20 * u0 + r21 * u1 + r22 * u2 + gravity * dt
    ang = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    c, sn = (math.cos(0.5 * ang), math.sin(0.5 * ang) / ang) if ang > 1e-12 else (1.0, 0.5)
    e1, e2, e3 = sn * a0, sn * a1, sn * a2
    qw = w * c - x1 * e1 - y1 * e2 - z1 * e3
    qx = w * e1 + x1 * c + y1 * e3 - z1 * e2
    qy = w * e2 - x1 * e3 + y1 * c + z1 * e1
    qz = w * e3 + x1 * e2 - y1 * e1 + z1 * c
    qn = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    fb = math.exp(-dt / tau)
    xn = np.array([p0 + (v0 + 0.5 * n0) * dt, p1 + (v1 + 0.5 * n1) * dt,
                   p2 + (v2 + 0.5 * n2) * dt,
                   v0 + n0, v1 + n1, v2 + n2, qw * qn, qx * qn, qy * qn, qz * qn,
                   bg0, bg1, bg2, ba0, ba1, ba2, fb * db0, fb * db1, fb * db2])
    return xn, np.array([r00, r01, r02, r10, r11, r12, r20, r21, r22, u0, u1, u2, a0, a1, a2,
                         fb])


def test_ekf_nominal_step_kernel_is_the_float_form_bit_for_bit():
    """`estimation._kernels.nominal_step` against the floats it replaced, over random states
    (unit quaternions, biases, a deck error), IMU increments from tiny (the small-angle
    branch) to large, and interval lengths: the same bits (signed zeros included)."""
    from heli_mj.estimation import _kernels
    rng = np.random.default_rng(7)
    for k in range(20000):
        x = rng.normal(size=19) * rng.choice([1e-3, 1.0, 30.0])
        q = rng.normal(size=4)
        x[6:10] = q / np.linalg.norm(q)
        scale = float(rng.choice([0.0, 1e-15, 1e-9, 1e-4, 0.05, 2.0]))
        dth, dv = rng.normal(size=3) * scale, rng.normal(size=3) * rng.uniform(0, 0.2)
        if k % 3 == 0:
            x[10:13] = 0.0  # no gyro bias: an exact-zero increment is possible
        dt = float(rng.choice([0.01, 0.009999999999996234, 0.004, 1e-3, 0.0021]))
        tau = float(rng.choice([0.2, 0.5, 3.0]))
        xn, aux = np.empty(19), np.empty(_kernels.N_AUX)
        _kernels.nominal_step(x, float(dth[0]), float(dth[1]), float(dth[2]), float(dv[0]),
                              float(dv[1]), float(dv[2]), dt, 9.81, tau, xn, aux)
        ref_xn, ref_aux = _nominal_step_reference(x, dth, dv, dt, 9.81, tau)
        assert xn.tobytes() == ref_xn.tobytes()
        assert aux.tobytes() == ref_aux.tobytes()


def test_ekf_error_transition_kernel_is_the_array_form_bit_for_bit():
    """`estimation._kernels.error_transition_blocks` against the numpy block assignments it
    replaced: the same F, bit for bit (signed zeros included), from a fresh buffer and from
    one already written."""
    from heli_mj.estimation import _kernels
    from heli_mj.estimation.ekf import DB, DBA, DBG, DP, DTH, DV, NE
    rng = np.random.default_rng(8)
    I3 = np.eye(3)
    F_fast, F_ref = np.eye(NE), np.eye(NE)
    for _ in range(3000):
        r = rng.normal(size=9)
        R = np.array([r[0:3], r[3:6], r[6:9]])
        u, a = rng.normal(size=3) * 0.1, rng.normal(size=3) * rng.choice([0.0, 1e-6, 0.05])
        RdvX = R @ np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        dt = float(rng.choice([0.01, 0.009999999999996234, 0.004]))
        h, fb = 0.5 * dt, float(np.exp(-dt / 0.2))
        _kernels.error_transition_blocks(F_fast, R, RdvX, K, K @ K, dt, h, fb)
        F_ref[DP, DV] = I3 * dt
        F_ref[DP, DTH] = -h * RdvX
        F_ref[DP, DBA] = -h * dt * R
        F_ref[DV, DTH] = -RdvX
        F_ref[DV, DBA] = -R * dt
        F_ref[DTH, DTH] = I3 - K + 0.5 * (K @ K)
        F_ref[DTH, DBG] = -I3 * dt
        F_ref[DB, DB] = I3 * fb
        assert F_fast.tobytes() == F_ref.tobytes()


def test_ekf_transition_inputs_and_process_noise_kernels_are_the_array_forms_bit_for_bit():
    """`_kernels.nominal_step_mats`'s R, [u]x and [a]x against the numpy arrays
    `Ekf._propagate` first built from the nominal step's aux, and `add_process_noise`
    against `P.flat[::19] += q dt` then `P[d_b, d_b] += I c`: the same bits (signed zeros
    included)."""
    from heli_mj.estimation import _kernels
    from heli_mj.estimation.ekf import DB, NE
    rng = np.random.default_rng(9)
    I3 = np.eye(3)
    R, U, K = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for k in range(5000):
        x = rng.normal(size=19)
        q = rng.normal(size=4)
        x[6:10] = q / np.linalg.norm(q)
        if k % 4 == 0:
            x[10:16] = 0.0  # no biases: zero increments give signed zeros in the skews
        dth = rng.normal(size=3) * float(rng.choice([0.0, 1e-9, 0.05]))
        dv = rng.normal(size=3) * float(rng.choice([0.0, 0.1]))
        dt = float(rng.choice([0.01, 0.009999999999996234, 0.004]))
        xn, aux = np.empty(19), np.empty(_kernels.N_AUX)
        xn2, aux2 = np.empty(19), np.empty(_kernels.N_AUX)
        args = (x, *map(float, dth), *map(float, dv), dt, 9.81, 0.2)
        _kernels.nominal_step(*args, xn, aux)
        _kernels.nominal_step_mats(*args, xn2, aux2, R, U, K)
        assert xn.tobytes() == xn2.tobytes() and aux.tobytes() == aux2.tobytes()
        r00, r01, r02, r10, r11, r12, r20, r21, r22, u0, u1, u2, a0, a1, a2, fb = aux.tolist()
        R_ref = np.array([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]])
        U_ref = np.array([[0.0, -u2, u1], [u2, 0.0, -u0], [-u1, u0, 0.0]])
        K_ref = np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])
        assert R.tobytes() == R_ref.tobytes()
        assert U.tobytes() == U_ref.tobytes() and K.tobytes() == K_ref.tobytes()
        P = rng.normal(size=(NE, NE)) * rng.choice([0.0, 1e-3, 1.0])
        if k % 3 == 0:
            P[DB, DB] = -0.0  # a signed zero numpy's += of I c turns positive
        q_diag = np.repeat([0.0, 0.3, 1e-4, 1e-7, 2e-6, 0.0], 3)
        b_var = float(rng.choice([0.0, 4e-4]))
        P_ref = P.copy()
        P_ref.flat[::NE + 1] += q_diag * dt
        if b_var:
            P_ref[DB, DB] += I3 * (b_var * (1.0 - fb * fb))
        _kernels.add_process_noise(P, q_diag, dt, bool(b_var),
                                   b_var * (1.0 - fb * fb) if b_var else 0.0)
        assert P.tobytes() == P_ref.tobytes()


def _imu_accumulate_reference(acc, samples, period):
    """`Ekf._add_imu` as first written, sample by sample in Python floats: the accumulation
    dict `acc` advanced; the indices after which a filter step was due, with its (dth, dv,
    dt), the accumulation then restarted."""
    steps = []
    for i, (t, u) in enumerate(samples):
        u = list(u)
        if acc["u_prev"] is None:
            acc["u_prev"] = u
        dt = t - acc["t_prev"]
        if dt <= 0.0:
            continue
        up, th, dv = acc["u_prev"], acc["th"], acc["dv"]
        w0, w1, w2 = 0.5 * (up[0] + u[0]), 0.5 * (up[1] + u[1]), 0.5 * (up[2] + u[2])
        f0, f1, f2 = 0.5 * (up[3] + u[3]), 0.5 * (up[4] + u[4]), 0.5 * (up[5] + u[5])
        h = 0.5 * dt
        m0, m1, m2 = th[0] + h * w0, th[1] + h * w1, th[2] + h * w2
        dv[0] += (f0 + m1 * f2 - m2 * f1) * dt
        dv[1] += (f1 + m2 * f0 - m0 * f2) * dt
        dv[2] += (f2 + m0 * f1 - m1 * f0) * dt
        th[0] += w0 * dt
        th[1] += w1 * dt
        th[2] += w2 * dt
        acc["acc_dt"] += dt
        acc["u_prev"], acc["t_prev"], acc["imu_dt"] = u, t, dt
        acc["gyro_last"] = u[:3]
        if acc["acc_dt"] >= period:
            steps.append((i + 1, list(th), list(dv), acc["acc_dt"]))
            acc["th"], acc["dv"], acc["acc_dt"] = [0.0] * 3, [0.0] * 3, 0.0
    return steps


def test_ekf_imu_accumulation_kernel_is_the_per_sample_floats_bit_for_bit():
    """`_kernels.imu_accumulate` (the EKF's IMU integration between filter steps) against
    the per-sample Python floats it replaced, over random ticks of samples: 1 kHz with
    jitter, repeated and earlier stamps (skipped), a first sample at the start time, large
    and zero readings; the same filter steps (where, dth, dv, dt) and the same state after
    every tick (previous sample, its time and interval, the latest gyro), bit for bit."""
    from heli_mj.estimation import _kernels as K
    rng = np.random.default_rng(10)
    period = 0.01 - 1e-9
    for run in range(60):
        t0 = float(rng.choice([0.0, 3.25]))
        st = np.zeros(K.IMU_STATE)
        st[K.S_T], st[K.S_IMU_DT] = t0, 0.001
        acc = dict(u_prev=None, t_prev=t0, th=[0.0] * 3, dv=[0.0] * 3, acc_dt=0.0,
                   imu_dt=0.001, gyro_last=[0.0] * 3)
        t = t0 if run % 2 else t0 + 0.0005
        for _tick in range(60):
            n = int(rng.integers(1, 9))
            samples = []
            for _ in range(n):
                u = rng.normal(size=6) * rng.choice([0.0, 1e-3, 1.0, 50.0])
                samples.append((t, u))
                r = rng.random()
                t = t if r < 0.05 else (t - 0.0004 if r < 0.08 else t + 0.001 + 1e-6 * r)
            ref = _imu_accumulate_reference(acc, samples, period)
            u_arr = np.array([s[1] for s in samples])
            t_arr = np.array([s[0] for s in samples])
            got, i = [], 0
            while True:
                i = K.imu_accumulate(u_arr, t_arr, i, st, period)
                if i < 0:
                    break
                got.append((i, st[K.S_DTH:K.S_DTH + 3].tolist(), st[K.S_DV:K.S_DV + 3].tolist(),
                            float(st[K.S_ACC_DT])))
                st[K.S_ACC_DT] = 0.0
                st[K.S_DTH:K.S_DV + 3] = 0.0
            for a, b in zip(got, ref, strict=True):
                assert a[0] == b[0]
                assert (np.array([*a[1], *a[2], a[3]]).tobytes()
                        == np.array([*b[1], *b[2], b[3]]).tobytes())
            assert (st[K.S_HAVE_U] != 0.0) == (acc["u_prev"] is not None)
            if acc["u_prev"] is not None:
                assert st[K.S_U:K.S_U + 6].tobytes() == np.array(acc["u_prev"]).tobytes()
            assert st[K.S_T] == acc["t_prev"] and st[K.S_IMU_DT] == acc["imu_dt"]
            assert st[K.S_ACC_DT] == acc["acc_dt"]
            assert (st[K.S_DTH:K.S_DV + 3].tobytes()
                    == np.array(acc["th"] + acc["dv"]).tobytes())
            assert st[K.S_GYRO:K.S_GYRO + 3].tobytes() == np.array(acc["gyro_last"]).tobytes()


def test_onboard_nowcast_position_kernel_is_the_array_form_bit_for_bit():
    """`_kernels.nowcast_position` (the pad position `Onboard._with_nowcast` fuses from the
    filter's deck and the predictor's nowcast) against the numpy block expressions it
    replaced: the same bits, over random covariances (with and without the deck error's
    state), nowcast spreads and positions."""
    from heli_mj.estimation import _kernels
    from heli_mj.estimation.ekf import DB, DP, NE
    rng = np.random.default_rng(11)
    for k in range(3000):
        A = rng.normal(size=(NE, NE)) * rng.choice([1e-3, 0.1])
        Pe = A @ A.T
        if k % 4 == 0:
            Pe[DB, :] = Pe[:, DB] = 0.0  # the deck error not a state
        std = np.abs(rng.normal(size=(2, 6)))[:, 0:3] * rng.choice([0.0, 0.01, 0.3])
        p_pred, p_deck = rng.normal(size=(2, 3)) * 10.0, rng.normal(size=3) * 10.0
        v_filter = np.diag(Pe[DP, DP] + Pe[DB, DB] - Pe[DP, DB] - Pe[DB, DP])
        v_pred = np.diag(Pe[DP, DP]) + std[0] ** 2
        w = v_filter / (v_filter + v_pred)
        ref = p_deck + w * (p_pred[0] - p_deck)
        got = np.empty(3)
        _kernels.nowcast_position(Pe, DB.start, std[0], p_pred[0], p_deck, got)
        assert got.tobytes() == ref.tobytes()


def test_ekf_one_by_one_inverse_is_lapacks_bit_for_bit():
    """`ekf._inv` of a 1 x 1 innovation covariance (the altimeter's and the heading's) is
    np.linalg.inv's result to the bit, over values across the float range and both signs;
    zero and non-finite entries go to np.linalg.inv itself (its error or its NaN)."""
    from heli_mj.estimation.ekf import _inv
    rng = np.random.default_rng(12)
    vals = np.concatenate([rng.lognormal(0.0, 12.0, 20000), -rng.lognormal(0.0, 4.0, 5000),
                           rng.uniform(1e-6, 1e-2, 5000), [5e-324, 1.7e308, -2.2e-308]])
    for v in vals.tolist():
        S = np.array([[v]])
        assert _inv(S).tobytes() == np.linalg.inv(S).tobytes()
    with pytest.raises(np.linalg.LinAlgError):
        _inv(np.array([[0.0]]))
    assert np.isnan(_inv(np.array([[np.nan]]))).all()
    S = rng.normal(size=(3, 3)) + 3.0 * np.eye(3)
    assert _inv(S).tobytes() == np.linalg.inv(S).tobytes()


def test_ekf_estimate_without_init_is_the_dataclass_instance():
    """`Ekf.estimate` builds the instance `Estimate(...)` builds from the same values: the
    same fields in its __dict__ (every field set, in the fields' order), frozen, its derived
    R and P the same."""
    import dataclasses

    from heli_mj.estimation.ekf import Ekf, EkfConfig, Estimate
    from heli_mj.sensing.base import Measurement
    f = Ekf(EkfConfig(deck_error_std=0.01))
    rng = np.random.default_rng(13)
    for k in range(40):
        u = np.concatenate([rng.normal(size=3) * 0.1, [0.0, 0.0, -9.81] + rng.normal(size=3)])
        f.step(0.001 * (k + 1), [Measurement("imu", 0.001 * k + 0.0005, 0.0, u)])
    a = f.estimate(0.0402)
    kw = {fl.name: getattr(a, fl.name) for fl in dataclasses.fields(Estimate)}
    b = Estimate(**kw)
    assert type(a) is Estimate and list(vars(a)) == list(vars(b)) and vars(a).keys() == kw.keys()
    assert all(vars(a)[k] is vars(b)[k] for k in kw)
    for name in ("R", "P"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.t = 0.0
    assert dataclasses.replace(a, t=2.0).t == 2.0


def test_ekf_deck_reference_is_asked_once_per_fusion_and_afresh_outside_one():
    """`Ekf._deck` keeps the reference's pose and covariance at a time for one fusion only
    (a vision reading's iterations ask again at its time): outside a fusion a changed
    reference is read afresh, and the moved pad is the reference's plus the error b, its R
    the reference's."""
    from heli_mj.estimation.ekf import Ekf, EkfConfig
    from heli_mj.world.deck import deck_state

    class Ref:
        ready, correlation_s = True, 0.1
        calls = 0
        x = 0.0

        def state(self, t):
            Ref.calls += 1
            z = np.zeros(3)
            return deck_state(t, np.array([self.x, 0.0, 0.0]), np.array([0.1, -0.2, 0.3]),
                              z, z, z, z)

        def covariance(self, t):
            return np.eye(6) * 1e-4

    ref = Ref()
    f = Ekf(EkfConfig(deck_error_std=0.01), deck=ref)
    b = np.array([0.01, 0.02, 0.03])
    d1, C1 = f._deck("rtk", 1.0, b)
    ref.x = 1.0
    d2, C2 = f._deck("rtk", 1.0, b)
    assert d1.position.tolist() == [0.01, 0.02, 0.03]
    assert d2.position.tolist() == [1.0 + 0.01, 0.02, 0.03] and Ref.calls == 2
    np.testing.assert_array_equal(d2.R, ref.state(1.0).R)
    assert C1.tobytes() == C2.tobytes()
    f._deck_memo = {}  # as during a fusion: one read per time
    n = Ref.calls
    for _ in range(3):
        f._deck("vision", 2.0, b)
    assert Ref.calls == n + 1


# -- rotation's float path, computed_once, inv_stack ------------------------------------------

def _rotation_numpy_scalars(euler):
    """`rotation` as first written: numpy's scalar cos and sin, numpy float64 products."""
    phi, theta, psi = euler
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp_ = np.cos(psi), np.sin(psi)
    return np.array([
        [cp * ct, cp * st * sf - sp_ * cf, cp * st * cf + sp_ * sf],
        [sp_ * ct, sp_ * st * sf + cp * cf, sp_ * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def test_rotation_and_psi_inverse_float_paths_are_the_numpy_scalar_forms():
    """`rotation` and `psi_inverse` of a float64 3-vector (cos and sin in one array call each,
    products in Python floats) give the bits of their numpy-scalar forms; other inputs (a
    tuple, a float32 array, a view) take the numpy form."""
    from heli_mj.model.dynamics import psi_inverse, rotation
    rng = np.random.default_rng(11)
    E = rng.uniform(-3.5, 3.5, (4000, 3))
    E[:10] *= 1e-9
    for e in E:
        assert rotation(e).tobytes() == _rotation_numpy_scalars(e).tobytes()
        phi, theta, _ = e
        sp_, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        ref = np.array([[1, 0, -st], [0, cp, sp_ * ct], [0, -sp_, cp * ct]])
        assert psi_inverse(e).tobytes() == ref.tobytes()
    x = rng.normal(size=12)
    assert rotation(x[6:9]).tobytes() == _rotation_numpy_scalars(x[6:9]).tobytes()
    e32 = E[5].astype(np.float32)
    r32 = rotation(e32)
    assert r32.dtype == np.float32
    assert r32.tobytes() == _rotation_numpy_scalars(e32).tobytes()
    assert rotation(tuple(E[3])).tobytes() == _rotation_numpy_scalars(tuple(E[3])).tobytes()


def test_computed_once_is_a_cached_property():
    """`computed_once` computes once, keeps the value in the instance's __dict__ (a frozen
    dataclass's too) and is a `functools.cached_property` to anything that asks."""
    import dataclasses
    from functools import cached_property

    from heli_mj.world.deck import DeckState, computed_once
    calls = []

    @dataclasses.dataclass(frozen=True)
    class A:
        x: float

        @computed_once
        def y(self):
            calls.append(1)
            return 2.0 * self.x

    a = A(1.5)
    assert a.y == 3.0 and a.y == 3.0 and calls == [1] and vars(a)["y"] == 3.0
    assert isinstance(A.__dict__["y"], cached_property) and A.y is A.__dict__["y"]
    assert isinstance(DeckState.__dict__["omega_world"], computed_once)


def test_inv_stack_is_np_linalg_inv():
    """`inv_stack` gives np.linalg.inv's bits for float64 stacks and single matrices and
    raises its LinAlgError for a singular one; the EKF's `_inv` uses it."""
    from heli_mj._jit import inv_stack
    from heli_mj.estimation.ekf import _inv
    rng = np.random.default_rng(5)
    for shape in ((6, 3, 3), (3, 3), (6, 6)):
        for _ in range(200):
            A = rng.normal(size=shape)
            S = A @ np.swapaxes(A, -1, -2) + 1e-3 * np.eye(shape[-1])
            assert inv_stack(S).tobytes() == np.linalg.inv(S).tobytes()
            if S.ndim == 2:
                assert _inv(S).tobytes() == np.linalg.inv(S).tobytes()
    with pytest.raises(np.linalg.LinAlgError):
        inv_stack(np.zeros((2, 3, 3)))
    with pytest.raises(np.linalg.LinAlgError):
        _inv(np.zeros((3, 3)))
