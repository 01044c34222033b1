"""The compiled per-tick kernels against the readable forms they replace: the cascade's tick
(`control._kernels`) against `CascadeController.command_reference`, the loop's deck
prescription, state conversion and rotor controls (`sim._kernels`) against the `Scene`
methods, eq. 6.1 against its array form, and the loop's compiled path against its reference
path, on random states and inputs."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from heli_mj._jit import HAVE_NUMBA
from heli_mj.control import _kernels as ck
from heli_mj.control.cascade import THESIS_CASCADE, CascadeConfig, CascadeController
from heli_mj.missions.landing import LandingConfig, build_landing
from heli_mj.model import trim
from heli_mj.model.params import HeliParams
from heli_mj.sensing.base import DropoutConfig
from heli_mj.sim import _kernels as sk
from heli_mj.sim.loop import Simulation
from heli_mj.sim.scene import Scene
from heli_mj.world.deck import DeckState, SinusoidDeck

P = HeliParams()
SCALE = np.r_[[2.0] * 3, [1.5] * 3, [0.3] * 3, [1.0] * 3]


def _random_deck_state(rng) -> DeckState:
    v = rng.normal(size=(6, 3))
    v[1] *= 0.4  # Euler angles well inside (-pi/2, pi/2) in theta
    return DeckState(float(rng.uniform(0, 50)), *v)


@pytest.mark.parametrize("cfg", [CascadeConfig(), THESIS_CASCADE,
                                 CascadeConfig(schedule_trim=False)], ids=str)
@pytest.mark.parametrize("dt", [0.001, 0.004])
def test_cascade_tick_is_the_reference_cascade(cfg, dt):
    """Two cascades fed the same random states and references for 400 ticks: the compiled
    `command` and `command_reference` (the controller classes' own calls) agree to 1e-9 in
    inputs, Theta_ref and its rate, integral and differentiator state, with the integral
    frozen for part of the run."""
    rng = np.random.default_rng(7)
    fast, ref = CascadeController(P, dt, cfg), CascadeController(P, dt, cfg)
    x0 = trim.trim(P).x0
    worst = 0.0
    for k in range(400):
        x = x0 + SCALE * rng.normal(size=12)
        pos, vel, acc = rng.normal(size=(3, 3))
        frozen = 150 <= k < 200
        fast.translational.freeze_integral = ref.translational.freeze_integral = frozen
        u_fast = fast.command(x, pos, vel, acc)
        u_ref = ref.command_reference(x, pos, vel, acc)
        for a, b in ((u_fast, u_ref), (fast.last_euler_ref, ref.last_euler_ref),
                     (fast.last_euler_rate_ref, ref.last_euler_rate_ref),
                     (fast.translational.integral, ref.translational.integral),
                     (fast.diff.z, ref.diff.z)):
            err = float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))
            worst = max(worst, err)
        assert fast.last_T_M == pytest.approx(ref.last_T_M, rel=1e-12)
    assert worst < 1e-9, worst


def test_cascade_restart_starts_the_differentiator_at_rest():
    """After `reset` the first tick starts the differentiator at steady state on its first
    Theta_ref, as `Differentiator.reset` does: zero rate reference for a still reference."""
    c = CascadeController(P, 0.004)
    x = trim.trim(P).x0.copy()
    z3 = np.zeros(3)
    for _ in range(3):
        c.command(x + 0.1, z3, z3, z3)
    c.reset()
    c.command(x, z3, z3, z3)
    r = CascadeController(P, 0.004)
    r.command_reference(x, z3, z3, z3)
    np.testing.assert_allclose(c.last_euler_rate_ref, r.last_euler_rate_ref, atol=1e-12)
    np.testing.assert_allclose(c.diff.z, r.diff.z, atol=1e-12)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_compiled_cascade_is_its_python_source_bit_for_bit():
    """numba compiles the kernel without fast-math: the machine code gives the bits of the
    same function run as Python."""
    rng = np.random.default_rng(3)
    c = CascadeController(P, 0.004)
    for _ in range(200):
        x = trim.trim(P).x0 + SCALE * rng.normal(size=12)
        pos, vel, acc = rng.normal(size=(3, 3))
        z = rng.normal(size=(3, 2))
        outs = []
        for fn in (ck.cascade_tick, ck.cascade_tick.py_func):
            integral, zz, out = np.full(3, 0.1), z.copy(), np.empty(ck.N_OUT)
            fn(x, pos, vel, acc, integral, False, zz, c._k_Ktr, c._L_att, c._k_grid, c._kc,
               out)
            outs.append((out, integral, zz))
        for a, b in zip(*outs, strict=True):
            np.testing.assert_array_equal(a, b)


def test_deck_and_state_is_prescribe_deck_then_heli_state_bit_for_bit():
    """Random deck states and helicopter poses: the compiled call writes the very bits of
    `Scene.prescribe_deck` (deck qpos, qvel, applied wrench) and returns `Scene.heli_state`."""
    rng = np.random.default_rng(11)
    a, b = Scene(), Scene()
    c, _ = sk.TickConstants.of(a)
    for _ in range(300):
        ds = _random_deck_state(rng)
        q = rng.normal(size=a.model.nq)
        v = rng.normal(size=a.model.nv)
        for sc in (a, b):
            sc.data.qpos[:] = q
            sc.data.qvel[:] = v
            mujoco.mj_normalizeQuat(sc.model, sc.data.qpos)
            sc.data.xfrc_applied[:] = 0.0
        a.prescribe_deck(ds)
        x_ref = a.heli_state()
        x = np.empty(12)
        d = b.data
        sk.deck_and_state(ds.position, ds.euler, ds.velocity, ds.euler_rate,
                          ds.acceleration, ds.euler_acc, d.qpos, d.qvel, d.xfrc_applied, c, x)
        np.testing.assert_array_equal(x, x_ref)
        np.testing.assert_array_equal(b.data.qpos, a.data.qpos)
        np.testing.assert_array_equal(b.data.qvel, a.data.qvel)
        np.testing.assert_array_equal(b.data.xfrc_applied, a.data.xfrc_applied)


def test_rotor_ctrl_is_apply_rotor_bit_for_bit():
    rng = np.random.default_rng(5)
    a, b = Scene(), Scene()
    c, adr = sk.TickConstants.of(a)
    for _ in range(300):
        u = np.array([*rng.normal(0, 0.2, 2), rng.uniform(-20, 250), rng.normal(0, 10)])
        a.apply_rotor(u)
        sk.rotor_ctrl(u, b.data.ctrl, adr, c)
        np.testing.assert_array_equal(b.data.ctrl, a.data.ctrl)


def test_sinusoid_deck_is_eq_6_1_in_its_array_form_bit_for_bit():
    """SinusoidDeck.state's compiled rows equal the array form of eq. 6.1 and its
    derivatives (mean + A_s sin, A_s (w cos), A_s (-w w sin))."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        deck = SinusoidDeck(dt_pf=float(rng.uniform(0, 7)), omega=float(rng.uniform(0.3, 2)),
                            scale=float(rng.uniform(0, 1.5)),
                            mean_position=tuple(rng.normal(size=3)))
        t = float(rng.uniform(0, 40))
        w = deck.omega
        ph = w * (t - deck.dt_pf)
        s, co = math.sin(ph), math.cos(ph)
        As = deck.scale * np.asarray(deck.amp_position, dtype=float)
        Ae = deck.scale * np.asarray(deck.amp_euler, dtype=float)
        ds = deck.state(t)
        assert isinstance(ds, DeckState) and ds.t == t
        np.testing.assert_array_equal(ds.position, np.asarray(deck.mean_position) + As * s)
        np.testing.assert_array_equal(ds.euler, Ae * s)
        np.testing.assert_array_equal(ds.velocity, As * (w * co))
        np.testing.assert_array_equal(ds.euler_rate, Ae * (w * co))
        np.testing.assert_array_equal(ds.acceleration, As * (-w * w * s))
        np.testing.assert_array_equal(ds.euler_acc, Ae * (-w * w * s))
        # derived properties still work on the filled instance
        np.testing.assert_allclose(ds.normal_up, ds.R @ np.array([0.0, 0.0, -1.0]),
                                   atol=1e-15)


class _ReferenceScene(Scene):
    """A Scene whose class redefines the tick's methods: the loop takes its reference path."""

    def prescribe_deck(self, ds):
        super().prescribe_deck(ds)

    def heli_state(self):
        return super().heli_state()

    def apply_rotor(self, u):
        super().apply_rotor(u)


def test_loop_compiled_path_is_its_reference_path_bit_for_bit(monkeypatch):
    """A landing's first 6 s (approach, hover and the touchdown's start, 1500 ticks) through
    the compiled tick and through the Scene methods: the same states at every tick."""
    import heli_mj.missions.landing as landing

    runs = []
    for cls in (Scene, _ReferenceScene):
        monkeypatch.setattr(landing, "Scene", cls)
        run = build_landing(LandingConfig(dt_pf=2.0))
        assert run.sim._compiled == (cls is Scene)
        run.pilot.start(run.x0)
        xs = []
        for _ in range(1500):
            run.sim.step()
            xs.append(run.sim.tick_x)
        xs.append(run.scene.heli_state())
        runs.append(np.array(xs))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_loop_takes_other_pilots_inputs_through_the_reference_path():
    """Inputs of another shape than (4,) go to `Scene.apply_rotor` (which refuses them)."""

    class Bad:
        phase = "bad"

        def command(self, obs):
            return np.zeros(3)

        def reference(self):
            return None

        def report(self):
            return None

    sim = Simulation(Scene(), SinusoidDeck(scale=0.0), Bad())
    sim.init_state(np.r_[0.0, 0.0, -5.0, np.zeros(9)])
    with pytest.raises(ValueError):
        sim.step()


# -- the sensors' tick: a block of samples at once against one sample at a time ------------

def _noise_configs():
    from heli_mj.sensing.base import NoiseConfig
    from heli_mj.sensing.imu import ImuConfig

    return [ImuConfig().noise(),
            NoiseConfig(white_std=(0.1, 0.2, 0.3), bias=0.5, bias_std=0.2, random_walk=0.3,
                        instability=(0.01, 0.02, 0.03), instability_tau_s=0.5)]


@pytest.mark.parametrize("k", [0, 1])
def test_error_steps_are_n_calls_of_step_bit_for_bit(k):
    """`ErrorProcess.steps(n)` (compiled) gives the errors, the random stream and the bias
    state of n calls of `step`, to the bit, over blocks of 1 to 5 samples."""
    from heli_mj.sensing.base import ErrorProcess

    cfg = _noise_configs()[k]
    dim = 6 if k == 0 else 3
    a = ErrorProcess(cfg, dim, 0.001, np.random.default_rng(3))
    b = ErrorProcess(cfg, dim, 0.001, np.random.default_rng(3))
    for n in [1, 4, 2, 5, 3] * 20:
        block = a.steps(n)
        one = np.array([b.step() for _ in range(n)])
        assert block.tobytes() == one.tobytes()
    assert a.walk.tobytes() == b.walk.tobytes() and a.gm.tobytes() == b.gm.tobytes()
    assert a._rng.random() == b._rng.random()


def _imu_pair(**kw):
    from heli_mj.sensing.imu import Imu, ImuConfig

    cfg = ImuConfig(**kw)
    return Imu(cfg, 5), Imu(cfg, 5)


@pytest.mark.parametrize("kw", [{}, {"rate_hz": 400.0, "latency_s": 0.0025},
                                {"gyro_range": 0.5, "accel_range": 12.0},
                                {"dropout": DropoutConfig(probability=0.3)}],
                         ids=["default", "slower_late", "saturating", "dropouts"])
def test_imu_sample_block_is_sample_per_step_bit_for_bit(kw):
    """`Imu.sample_block` over ticks of MuJoCo sensor rows (FLU columns) gives the readings of
    `sample` called at every physics step with the FRD vectors (`frames.body_to_frd`): the
    same times, values (to the bit), arrivals and counts, with a rate below the physics
    rate, a latency, saturation and dropouts."""
    from heli_mj.sim.frames import body_to_frd

    fast, ref = _imu_pair(**kw)
    rng = np.random.default_rng(11)
    gyro, accel = np.array([4, 5, 6]), np.array([0, 1, 2])
    got, want = [], []
    t0 = 0.0
    for _tick in range(300):
        rows = rng.normal(size=(4, 9)) * np.r_[[10.0] * 3, [1.0] * 3, [0.0] * 3]
        times = [t0 + j * 0.001 for j in range(4)]
        got += fast.sample_block(times, rows, gyro, accel)
        for j, t in enumerate(times):
            if ref.due(t):
                want += ref.sample(t, body_to_frd(rows[j, accel]), body_to_frd(rows[j, gyro]))
            else:
                want += ref.sample(t)
        t0 += 0.004
    assert len(got) == len(want) > 100
    for a, b in zip(got, want, strict=True):
        assert (a.kind, a.t_valid, a.t_arrival) == (b.kind, b.t_valid, b.t_arrival)
        assert a.value.tobytes() == b.value.tobytes()
    assert (fast.n_sampled, fast.n_lost) == (ref.n_sampled, ref.n_lost)


def _skids_reference(sk, t, forces):
    """The weight-on-skids switches' debounce as it was written on arrays (the reference)."""
    from heli_mj.sensing.base import _EPS_T

    raw = np.asarray(forces, dtype=float) > sk.config.threshold_n
    differs = raw != sk.state
    sk._since[~differs] = np.nan
    start = differs & np.isnan(sk._since)
    sk._since[start] = t
    flip = differs & (t - sk._since >= sk.config.debounce_s - _EPS_T)
    sk.state = np.where(flip, raw, sk.state)
    sk._since[flip] = np.nan
    return sk.state.copy(), None


def test_skid_switches_debounce_as_the_array_form():
    """The switches' debounce in floats gives the states of its array form over a chattering
    contact (random forces around the threshold, runs of contact and none)."""
    from heli_mj.sensing.skids import SkidsConfig, WeightOnSkids

    cfg = SkidsConfig(debounce_s=0.006)
    a, b = WeightOnSkids(cfg), WeightOnSkids(cfg)
    rng = np.random.default_rng(2)
    level = np.zeros(2)
    flips, last = 0, None
    for k in range(3000):
        if rng.random() < 0.02:
            level = rng.choice([0.0, 40.0], size=2)
        f = level + rng.normal(0.0, 4.0, size=2)
        t = 0.002 * k
        va, _ = a._measure(t, f)
        vb, _ = _skids_reference(b, t, f)
        assert va.dtype == vb.dtype == bool and np.array_equal(va, vb)
        np.testing.assert_array_equal(a._since, b._since)
        flips += int(k > 0 and not np.array_equal(va, last))
        last = va
    assert flips > 20  # the switches did toggle, debounced


def _observe_block_per_step(ob, block):
    """`Onboard.observe_block` as it was written: every sensor at every physics step (the IMU
    at the step's middle with the previous step's accelerometer turned into the body frame
    there, in FRD with `cross`)."""
    from heli_mj.model.dynamics import cross

    sd = block.sensordata
    h = block.dt
    for j in range(block.n):
        t = block.t0 + j * h
        row = sd[j]
        accel = ob._to_frd(row[ob._accel])
        t_imu = t - 0.5 * h
        if ob.imu.due(t_imu):
            gyro = ob._to_frd(row[ob._gyro])
            prev = getattr(ob, "_ref_accel_prev", None)
            f = prev if prev is not None else accel
            ob._arrived += ob.imu.sample(t_imu, f - cross(0.5 * h * gyro, f), gyro)
        else:
            ob._arrived += ob.imu.sample(t_imu)
        ob._ref_accel_prev = accel
        if ob.altimeter.due(t):
            r = float(row[ob._range])
            ob._arrived += ob.altimeter.sample(t, r if r >= 0.0 else math.inf)
        else:
            ob._arrived += ob.altimeter.sample(t)
        if ob.skids.due(t):
            f = ob._scene.contact_forces(row)
            ob._arrived += ob.skids.sample(t, [f.get(n, 0.0) for n in ob.skids.config.names])
        else:
            ob._arrived += ob.skids.sample(t)


def test_onboard_observe_block_is_every_sensor_at_every_step():
    """The onboard sensors fed a tick's MuJoCo sensor rows at once give, kind by kind, the
    readings (times, values to the bit) of every sensor sampled at every step, over ticks
    with the skids loaded and unloaded and the altimeter hitting and missing."""
    from heli_mj.estimation.onboard import Onboard, SensingConfig
    from heli_mj.sim.loop import TickBlock
    from heli_mj.sim.scene import SceneConfig

    sc = Scene(config=SceneConfig(flight_sensors=True))
    x0 = trim.trim(P).x0
    deck = SinusoidDeck()
    fast, ref = (Onboard(SensingConfig(mode="realistic"), sc, deck, x0) for _ in range(2))
    js = sc.sensors
    skid_cols = [int(c) for g, c in zip(js.geom_names, js.found.tolist(), strict=True)
                 if g.startswith("skid")]
    rng = np.random.default_rng(4)
    nsd = sc.model.nsensordata
    for k in range(400):
        rows = rng.normal(size=(4, nsd)) * 20.0
        rows[:, js.found] = 0.0
        if (k // 25) % 2:  # loaded for a while: contact counts and normal forces
            rows[:, skid_cols] = 1.0
            rows[:, js.normal.ravel()] = np.abs(rows[:, js.normal.ravel()])
        if k % 7 == 0:
            rows[:, fast._range] = -1.0  # nothing hit
        blk = TickBlock(0.004 * k, 0.001, 4, rows)
        fast.observe_block(None, blk)
        _observe_block_per_step(ref, blk)
    kinds = {m.kind for m in ref._arrived}
    assert kinds == {"imu", "altimeter", "skids"}
    for kind in kinds:
        a = [m for m in fast._arrived if m.kind == kind]
        b = [m for m in ref._arrived if m.kind == kind]
        assert len(a) == len(b) > 0
        for u, v in zip(a, b, strict=True):
            assert (u.t_valid, u.t_arrival) == (v.t_valid, v.t_arrival)
            assert u.value.tobytes() == v.value.tobytes()
    assert any(m.value.any() for m in ref._arrived if m.kind == "skids")


def test_onboard_observe_block_calls_a_sensor_subclass_sample():
    """An altimeter whose class samples its own way (`sample` overridden) is sampled through
    that method at every due step, not through the base's due-step fast path: the same
    readings as the per-step form, and its `sample` called."""
    from heli_mj.estimation.onboard import Onboard, SensingConfig
    from heli_mj.sensing.altimeter import LaserAltimeter
    from heli_mj.sim.loop import TickBlock
    from heli_mj.sim.scene import SceneConfig

    class Counting(LaserAltimeter):
        calls = 0

        def sample(self, t, *truth):
            Counting.calls += 1
            return super().sample(t, *truth)

    sc = Scene(config=SceneConfig(flight_sensors=True))
    x0 = trim.trim(P).x0
    fast, ref = (Onboard(SensingConfig(mode="realistic"), sc, SinusoidDeck(), x0)
                 for _ in range(2))
    fast.altimeter = Counting(fast.cfg.altimeter, 0)
    ref.altimeter = LaserAltimeter(ref.cfg.altimeter, 0)
    rng = np.random.default_rng(5)
    nsd = sc.model.nsensordata
    for k in range(100):
        rows = np.abs(rng.normal(size=(4, nsd))) * 3.0
        rows[:, sc.sensors.found] = 0.0
        blk = TickBlock(0.004 * k, 0.001, 4, rows)
        fast.observe_block(None, blk)
        _observe_block_per_step(ref, blk)
    a = [m for m in fast._arrived if m.kind == "altimeter"]
    b = [m for m in ref._arrived if m.kind == "altimeter"]
    assert Counting.calls >= len(a) == len(b) > 10
    for u, v in zip(a, b, strict=True):
        assert (u.t_valid, u.t_arrival, u.value.tobytes()) == (v.t_valid, v.t_arrival,
                                                               v.value.tobytes())


def test_plan_reference_scalar_sample_is_the_array_form_bit_for_bit():
    """The compiled scalar `PlanReference.sample` gives the array form's rows to the bit,
    inside the grid, at its nodes and beyond both ends (end rows held)."""
    from heli_mj.planning.reference import PlanReference

    rng = np.random.default_rng(8)
    n = 500
    t = 3.0 + 0.001 * np.arange(n)
    ref = PlanReference(t, *rng.normal(size=(5, n, 3)))
    ts = np.concatenate([rng.uniform(2.0, 4.0, 300), t[::37], [t[-1], t[0], 9.0]])
    many = ref.sample(ts)
    for k, tk in enumerate(ts.tolist()):
        assert ref.sample(tk).tobytes() == many[k].tobytes()


def test_judge_reach_bound_is_its_python_form():
    """The compiled clearance-against-closing-speed bound of `TouchdownJudge.needs_steps`
    gives its Python form's answer on random states, decks and clearances near the bound."""
    from types import SimpleNamespace

    from heli_mj.sim.touchdown import TouchdownJudge

    sc = Scene()
    judge = TouchdownJudge(sc)
    rng = np.random.default_rng(9)
    answers = set()
    for _ in range(3000):
        sc.data.sensordata[:] = rng.uniform(-0.05, 0.3, size=sc.model.nsensordata)
        sim = SimpleNamespace(tick_x=rng.normal(size=12) * 0.5,
                              _tick_ds=_random_deck_state(rng))
        n = int(rng.integers(1, 6))
        a, b = judge.needs_steps(sim, n), judge.needs_steps_reference(sim, n)
        assert a == b
        answers.add(a)
    assert answers == {True, False}
