"""The continuous plan reference (thesis 6.2.1): FOH / Hermite hold + Butterworth filter."""

from __future__ import annotations

import numpy as np
import pytest
from _planning_helpers import SKID, planner, plans

from heli_mj.planning import PlanReference
from heli_mj.planning.reference import butterworth_propagators, hold_coefficients
from heli_mj.world.deck import SinusoidDeck


@pytest.mark.parametrize("hold", ["foh", "hermite"])
def test_reference_interpolates_plan_and_is_consistent(hold):
    plan = plans()[1.5]
    ref = plan.reference(hold=hold)
    assert isinstance(ref, PlanReference)
    # positions at the plan's samples within a few cm (filtered), velocities close
    assert np.max(np.abs(ref.pos(plan.t) - plan.x[:, :3])) < 0.03
    assert np.max(np.abs(ref.vel(plan.t) - plan.x[:, 3:6])) < (0.15 if hold == "foh" else 0.05)
    # starts at the measured hover (the 35 ms lead lets it anticipate by a fraction of a mm)
    np.testing.assert_allclose(ref.pos(plan.t0), plan.x[0, :3], atol=1e-3)
    np.testing.assert_allclose(ref.vel(plan.t0), 0.0, atol=1e-2)
    np.testing.assert_allclose(ref.pos(plan.t0 - 1.0), plan.x[0, :3], atol=1e-9)
    np.testing.assert_allclose(ref.vel(plan.t0 - 1.0), 0.0, atol=1e-9)
    np.testing.assert_allclose(ref.acc(plan.t0 - 1.0), 0.0, atol=1e-9)
    # velocity is d/dt position, acceleration d/dt velocity (central differences, 1 ms grid)
    g = ref.t
    dpos = np.gradient(ref.position, g, axis=0)[2:-2]
    dvel = np.gradient(ref.velocity, g, axis=0)[2:-2]
    assert np.max(np.abs(dpos - ref.velocity[2:-2])) < 1e-3
    scale = np.max(np.abs(ref.acceleration))
    assert np.max(np.abs(dvel - ref.acceleration[2:-2])) < 0.05 * scale
    # after t_m the CG point keeps sinking with the deck at sink_rate (after="deck")
    deck = SinusoidDeck(dt_pf=1.5)
    ds = deck.state(plan.t_end + 2.0)
    expected = ds.position + (SKID - 0.2) * ds.normal_up
    np.testing.assert_allclose(ref.pos(plan.t_end + 2.0), expected, atol=0.05)


def test_reference_filter_cutoff_and_lag():
    plan = plans()[0.0]
    causal = plan.reference(lead=False)
    lead = plan.reference()
    # the causal filter lags by about sqrt(2)/w_c = 35 ms at w_c = 4/T_s = 40 rad/s
    tau = np.sqrt(2.0) / 40.0
    t = np.linspace(1.0, 5.0, 50)
    np.testing.assert_allclose(causal.pos(t + tau), lead.pos(t), atol=5e-3)
    with pytest.raises(ValueError):
        plan.reference(dt=0.003)


def test_failed_plan_has_no_reference():
    p = planner()
    plan = p.touchdown(p.hover_state((3.0, 3.0, -8.0)), 0.0, 0.3, SinusoidDeck())
    with pytest.raises(ValueError):
        plan.reference()


def test_scalar_and_array_sampling_agree():
    ref = plans()[1.5].reference(hold="hermite")
    t = np.array([-1.0, 0.0123, 2.5, 5.9999, 100.0])
    np.testing.assert_allclose(np.stack([ref.sample(float(s)) for s in t]), ref.sample(t),
                               atol=1e-12)
    pos, vel, acc = ref(t)
    np.testing.assert_array_equal(pos, ref.pos(t))
    np.testing.assert_array_equal(acc, ref.acc(t))


def test_hold_coefficients_interpolate_the_samples():
    rng = np.random.default_rng(3)
    h = 0.1
    p, pd = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    for hold in ("foh", "hermite"):
        c = hold_coefficients(p, pd, h, hold)
        s = h ** np.arange(4)
        np.testing.assert_allclose(c[:, 0], p[:-1], atol=1e-12)  # start of each segment
        np.testing.assert_allclose(np.einsum("j,kjn->kn", s, c), p[1:], atol=1e-12)  # end
    # Hermite also matches the derivatives at both ends of each segment
    ds = np.arange(4) * h ** np.maximum(np.arange(4) - 1, 0)
    np.testing.assert_allclose(np.einsum("j,kjn->kn", ds, c), pd[1:], atol=1e-12)
    np.testing.assert_allclose(c[:, 1], pd[:-1], atol=1e-12)


def test_butterworth_propagator_is_the_filter():
    a1, a2, b0, E = butterworth_propagators(40.0, 1e-3, 100)
    np.testing.assert_allclose([a1, a2, b0], [np.sqrt(2.0) * 40.0, 1600.0, 1600.0], rtol=1e-12)
    # a constant input u = 1 from rest: y(t) -> 1, matching the closed-form step response
    w, z = 40.0, 1 / np.sqrt(2.0)
    t = 0.1
    wd = w * np.sqrt(1 - z**2)
    y = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / np.sqrt(1 - z**2) * np.sin(wd * t))
    state = E[-1] @ np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(state[0], y, atol=1e-12)
    assert not E.flags.writeable


def test_continued_reference_shifted_to_a_replan_start_keeps_its_acceleration():
    """Receding replanning from a noisy estimate: a plan starting 3 cm off the old reference.
    Continued with `continue_shift` the new reference is the old one moved by the offset
    (the filter is linear: same velocity and acceleration); continued unshifted, the filter is
    driven by the whole offset, y'' = w^2 (u - y): 1600 m/s^2 per metre at 40 rad/s."""
    import dataclasses

    old_plan = plans()[1.5]
    old = old_plan.reference(hold="hermite")
    k0 = 12  # the replan at the 12th sample
    d = np.array([0.03, -0.02, 0.01])
    x = old_plan.x[k0:].copy()
    x[:, :3] += d
    new_plan = dataclasses.replace(old_plan, t=old_plan.t[k0:], x=x, u=old_plan.u[k0:],
                                   x0=x[0])
    shifted = new_plan.reference(hold="hermite", continue_from=old, continue_shift=True)
    t = np.linspace(new_plan.t0, new_plan.t_end - 0.1, 200)
    np.testing.assert_allclose(shifted.pos(t), old.pos(t) + d, atol=1e-9)
    np.testing.assert_allclose(shifted.vel(t), old.vel(t), atol=1e-9)
    np.testing.assert_allclose(shifted.acc(t), old.acc(t), atol=1e-7)
    plain = new_plan.reference(hold="hermite", continue_from=old)
    t0 = new_plan.t0 - np.sqrt(2.0) / 40.0  # the filter's start (the lead's 35 ms before t0)
    np.testing.assert_allclose(plain.pos(t0), old.pos(t0), atol=1e-9)  # the old position ...
    jump = plain.acc(t0) - old.acc(t0)
    np.testing.assert_allclose(jump, 1600.0 * d, rtol=1e-6)  # ... and a step in acceleration
