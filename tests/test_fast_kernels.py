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
