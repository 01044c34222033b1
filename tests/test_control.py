"""Cascaded controller (thesis ch. 4-5): design checks and flights in MuJoCo."""


import numpy as np
import pytest

from heli_mj.control.analysis import cascade_closed_loop, cascade_report
from heli_mj.control.attitude import THESIS_POLES, AttitudeController
from heli_mj.control.cascade import CascadeConfig, CascadeController, Differentiator
from heli_mj.control.translational import TranslationalController
from heli_mj.missions import free_flight as S
from heli_mj.model.params import HeliParams

P = HeliParams()


def test_attitude_poles_are_the_designed_ones():
    att = AttitudeController(P)
    np.testing.assert_allclose(np.sort(att.closed_loop_eigenvalues().real),
                               np.sort(THESIS_POLES), atol=1e-6)
    assert np.abs(att.closed_loop_eigenvalues().imag).max() < 1e-6


def test_lqr_satisfies_riccati_and_is_stable():
    tr = TranslationalController(P)
    assert tr.riccati_residual() < 1e-8
    assert tr.closed_loop_eigenvalues().real.max() < 0
    # minimum-norm feedforward reproduces any commanded acceleration (eq. 4.33)
    acc = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(tr.B_tr[3:6] @ (tr.L_ff @ acc), acc, atol=1e-12)


def test_differentiator_is_a_derivative_at_low_frequency():
    dt = 0.001
    d = Differentiator(dt, 0.01, n=1)
    t = np.arange(0, 10, dt)
    y = np.array([d(np.array([np.sin(2 * ti)]))[0] for ti in t])
    # at 2 rad/s, s/(1+0.01 s)^2 has gain 0.9996 and a 2 atan(0.02) = 0.04 rad lag
    expected = 2 * 0.9996 * np.cos(2 * t[5000:] - 2 * np.arctan(0.02))
    np.testing.assert_allclose(y[5000:], expected, atol=2e-3)


@pytest.mark.parametrize("scale", [0.8, 1.0, 1.2])
def test_attitude_tracking_in_mujoco(scale):
    r = S.attitude_tracking(scale)
    assert max(r["max_error_deg"].values()) < 2.5


def test_figure_eight_at_0_7_is_stable():
    r = S.figure_eight(0.7, duration=30.0)
    assert r["stable"]
    assert r["max_position_error"] < 0.5


@pytest.mark.parametrize("kind", ["step", "impulse"])
def test_gust_rejected_within_1cm_by_10s(kind):
    r = S.gust_response(kind, amplitude=5.0, t0=1.0, duration=10.0)
    assert r["max_deviation"] > 0.005  # the gust did push the helicopter
    assert r["final_offset"] < 0.01


def test_cascade_eigenvalues_and_mujoco_agree():
    r = cascade_report(P)
    assert r["cascade_stable"]  # eq. 5.10: with the differentiated rate references
    assert not r["cascade_stable_without_rate_reference"]  # eq. 5.7: p_ref = q_ref = r_ref = 0
    lam = np.linalg.eigvals(cascade_closed_loop(P, with_differentiator=False)).real.max()
    # MuJoCo with zero rate references diverges at the predicted rate
    cas = CascadeController(
        P, 0.001, CascadeConfig(rate_reference=False, tilt_compensation=False))
    o = S.FREE_FLIGHT_ORIGIN
    pilot = S.TrajectoryPilot(cas, lambda t: (o, np.zeros(3), np.zeros(3)))
    x0 = S._hover_x0(P, o)
    x0[0] += 0.01
    sim = S._make_sim(S.make_scene(P), pilot, x0)
    dev = np.empty(20000)
    for k in range(len(dev)):
        sim.step()
        dev[k] = np.linalg.norm(sim.tick_x[0:3] - o)
    rate = np.log(dev[15000:].max() / dev[10000:15000].max()) / 5.0
    assert rate == pytest.approx(lam, rel=0.2)


def test_fast_cascade_equals_the_composed_controllers():
    rng = np.random.default_rng(5)
    cfg = CascadeConfig(tilt_compensation=True)
    fast, ref = CascadeController(P, 0.001, cfg), CascadeController(P, 0.001, cfg)
    for _ in range(300):
        x = rng.normal(scale=[1, 1, 1, 1, 1, 1, 0.3, 0.3, 0.5, 0.5, 0.5, 0.5])
        pos, vel, acc = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(fast.command(x, pos, vel, acc),
                                   ref.command_reference(x, pos, vel, acc),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast.last_euler_rate_ref, ref.last_euler_rate_ref,
                                   rtol=1e-12, atol=1e-12)


def test_terminal_weight_ramps_smoothly_to_one_before_t_m():
    from heli_mj.control.cascade import terminal_weight

    t_m, T, hold = 10.0, 0.5, 0.15
    assert terminal_weight(9.0, t_m, T, hold) == 0.0
    assert terminal_weight(t_m - T, t_m, T, hold) == 0.0
    assert terminal_weight(t_m - 0.375, t_m, T, hold) == pytest.approx(0.5)
    assert terminal_weight(t_m - 0.25, t_m, T, hold) == 1.0
    assert terminal_weight(t_m + hold, t_m, T, hold) == 1.0  # held past t_m
    assert terminal_weight(t_m + hold + 0.125, t_m, T, hold) == pytest.approx(0.5)
    assert terminal_weight(t_m + hold + 0.25, t_m, T, hold) == 0.0  # released
    assert terminal_weight(t_m + 5.0, t_m, T, hold) == 0.0
    assert terminal_weight(t_m, t_m, 0.0, hold) == 0.0  # off
    up = [terminal_weight(t, t_m, T, hold) for t in np.linspace(t_m - T, t_m - 0.25, 51)]
    down = [terminal_weight(t, t_m, T, hold) for t in np.linspace(t_m + hold, t_m + 0.4, 51)]
    assert np.all(np.diff(up) >= 0.0) and np.all(np.diff(down) <= 0.0)
    # no step: cubic ramps over 50 samples
    assert max(np.max(np.abs(np.diff(up))), np.max(np.abs(np.diff(down)))) < 0.04


def test_attitude_target_blends_the_attitude_reference_for_one_step():
    from heli_mj.control.cascade import REALISTIC_AIR_CASCADE

    rng = np.random.default_rng(3)
    free = CascadeController(P, 0.004, REALISTIC_AIR_CASCADE)
    held = CascadeController(P, 0.004, REALISTIC_AIR_CASCADE)
    target, rate = np.radians([3.0, -4.0, 1.0]), np.radians([14.0, 28.0, -5.0])
    for k in range(40):
        x = rng.normal(scale=[0.1] * 6 + [0.05] * 6)
        pos, vel, acc = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        u_free = free.command(x, pos, vel, acc)
        if k == 20:  # full weight: the attitude loop's reference is the target
            held.set_attitude_target(target, rate, 1.0)
        elif k == 30:  # half weight: halfway between
            held.set_attitude_target(target, rate, 0.5)
        u_held = held.command(x, pos, vel, acc)
        if k == 20:
            np.testing.assert_allclose(held.last_euler_ref, target, atol=1e-12)
            np.testing.assert_allclose(held.last_euler_rate_ref, rate, atol=1e-12)
            assert np.abs(u_held[[0, 1, 3]] - u_free[[0, 1, 3]]).max() > 1e-3
        elif k == 30:
            np.testing.assert_allclose(held.last_euler_ref,
                                       0.5 * (free.last_euler_ref + target), atol=1e-12)
        elif k < 20:  # before any target: the same controller
            np.testing.assert_array_equal(u_held, u_free)
        # the translational loop (the collective) is not steered by the target
        assert u_held[2] == u_free[2]
    # a target holds for one step: afterwards the reference is the translational loop's again
    np.testing.assert_array_equal(held.last_euler_ref, free.last_euler_ref)


@pytest.mark.parametrize("field,value", [("terminal_attitude_s", -0.1), ("terminal_lead_s", 2.0),
                                         ("terminal_hold_s", float("nan"))])
def test_terminal_attitude_settings_are_checked(field, value):
    from heli_mj.errors import ConfigError

    with pytest.raises(ConfigError, match=f"CascadeConfig.{field}="):
        CascadeConfig(**{field: value})


def test_cascade_designs_are_cached_read_only_and_equal_a_fresh_design():
    """Every landing builds a cascade: its pole placement, LQR, trim and differentiator are
    computed once per inputs and shared read-only; a cached design is the fresh one."""
    from scipy.signal import place_poles

    from heli_mj.control.translational import lqr
    from heli_mj.model.trim import attitude_model

    p = HeliParams()
    c1, c2 = CascadeController(p, 0.004), CascadeController(p, 0.004)
    assert c1.attitude.L is c2.attitude.L and c1.translational.L is c2.translational.L
    with pytest.raises(ValueError):
        c1.attitude.L[0, 0] = 0.0
    A, B = attitude_model(p)
    np.testing.assert_array_equal(
        AttitudeController(p).L, place_poles(A, B, np.array(THESIS_POLES)).gain_matrix)
    tr = TranslationalController(p)
    L, _ = lqr(tr.A_I, tr.B_I, tr.Qx, tr.Qu)
    np.testing.assert_array_equal(tr.L, L)
    assert c1.diff.Ad is c2.diff.Ad and not c1.diff.Ad.flags.writeable
    assert c1.diff.z is not c2.diff.z  # the differentiator's state is each cascade's own
