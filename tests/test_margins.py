"""Loop-break margins of the cascade (heli_mj.control.margins): the broken loop is the eq. 5.10
closed loop; frequency-domain and eigenvalue delay margins agree; the thesis gains' figures."""

from __future__ import annotations

import numpy as np
import pytest

from heli_mj.control.analysis import cascade_closed_loop
from heli_mj.control.cascade import CascadeConfig
from heli_mj.control.margins import (
    _series,
    broken_loop,
    channel_margins,
    closed_loop_with,
    critical_delay,
    critical_delay_discrete,
    disk_gain_phase,
    first_order_lag,
    lag_margin,
    margins_report,
    max_real,
    mimo_disk_margin,
    pade,
)
from heli_mj.model.params import HeliParams

P = HeliParams()


@pytest.fixture(scope="module")
def loop():
    return broken_loop(P)


@pytest.fixture(scope="module")
def channels(loop):
    return channel_margins(loop)


def test_broken_loop_closes_into_the_eq_5_10_loop(loop):
    e_ref = np.sort_complex(np.linalg.eigvals(cascade_closed_loop(P, True)))
    e = np.sort_complex(np.linalg.eigvals(loop.closed))
    np.testing.assert_allclose(e, e_ref, atol=1e-9)
    assert e.real.max() < 0
    # the landing cascade (tilt compensation) has the same linear loop
    e_land = np.sort_complex(np.linalg.eigvals(broken_loop(P, CascadeConfig()).closed))
    np.testing.assert_allclose(e_land, e_ref, atol=1e-9)
    # inserting unit blocks changes nothing
    ident = closed_loop_with(loop, {i: pade(0.0) for i in range(4)})
    np.testing.assert_allclose(ident, loop.closed, atol=1e-12)


def test_delay_margin_is_phase_margin_over_crossover(loop, channels):
    for i, ch in enumerate(channels):
        if not ch.crossovers:
            continue
        c = ch.critical_crossover
        assert c.delay_margin == pytest.approx(np.radians(c.phase_margin_deg % 360) / c.omega)
        # the eigenvalue test with the delay (Pade) on that one channel finds the same delay
        assert critical_delay(loop, channels=(i,)) == pytest.approx(ch.delay_margin, rel=0.005)


def test_pade_and_exact_discrete_delay_agree(loop):
    d8 = critical_delay(loop)
    assert critical_delay(loop, order=5) == pytest.approx(d8, rel=1e-3)
    dt = 0.002
    assert abs(critical_delay_discrete(loop, dt) - d8) <= 1.5 * dt


def test_lag_margin_brackets_stability(loop):
    tau = lag_margin(loop)
    def worst(t):
        return max_real(closed_loop_with(loop, {i: first_order_lag(t) for i in (0, 1)}))
    assert worst(0.98 * tau) < 0 < worst(1.02 * tau)
    # a delay as well leaves less room for the lag
    assert lag_margin(loop, delay=0.015) < tau
    g = _series(first_order_lag(0.05), pade(0.01))
    assert g[0].shape == (9, 9)


def test_disk_margins(loop, channels):
    alpha = mimo_disk_margin(loop)
    # all four inputs at once cannot tolerate more than one at a time
    assert 0 < alpha <= min(c.disk_margin for c in channels) + 1e-9
    lo, hi, ph = disk_gain_phase(alpha)
    assert lo < 1 < hi and lo * hi == pytest.approx(1.0)
    assert disk_gain_phase(2.0)[:2] == (0.0, np.inf)


def test_thesis_gains_figures(loop, channels):
    """The figures of the thesis's cascade at hover, pinned so a redesign shows up. The a
    channel crosses over fastest (about 79 rad/s) and sets the delay margin: about 21.5 ms,
    short of the 60 ms the realistic actuators call for; a tip-path-plane lag beyond about
    86 ms destabilises the loop, so the X-Cell flybar's 120 ms does not fly on these gains."""
    by = {c.channel: c for c in channels}
    assert by["a"].critical_crossover.omega == pytest.approx(79.5, rel=0.02)
    assert by["a"].delay_margin == pytest.approx(0.0216, rel=0.02)
    assert by["T_M"].delay_margin > 0.25
    assert critical_delay(loop) == pytest.approx(0.0215, rel=0.02)
    assert lag_margin(loop) == pytest.approx(0.0864, rel=0.02)
    r = margins_report(P, actuator_lag=0.12, actuator_delay=0.015)
    assert r["with_actuators"]["stable"] is False
    assert set(r["channels"]) == {"a", "b", "T_M", "T_T"}


def test_redesigned_cascade_tolerates_the_lagging_rotor():
    """The lag-aware cascade (eight poles with the tip-path plane's 0.12 s lag, slower outer
    loop): with the lag in the plant its common delay margin is >= 60 ms (Pade and the exact
    discretised check agree), where the thesis cascade is unstable with the lag alone."""
    from heli_mj.control.attitude import AttitudeController
    from heli_mj.control.cascade import REALISTIC_CASCADE as C
    from heli_mj.control.margins import with_input_lag

    att = AttitudeController(P, C.attitude_poles, flap_lag=C.flap_lag)
    np.testing.assert_allclose(np.sort(att.closed_loop_eigenvalues().real),
                               np.sort(C.attitude_poles), rtol=1e-6)
    r = margins_report(P, C, actuator_lag=C.flap_lag, actuator_delay=0.016)
    w = r["with_actuators"]
    assert w["stable"]
    assert w["critical_delay_s"] >= 0.060
    assert abs(w["critical_delay_discrete_s"] - w["critical_delay_s"]) <= 0.003
    assert min(c["delay_margin_s"] for c in w["channels"].values()) >= 0.060
    thesis = margins_report(P, actuator_lag=C.flap_lag, actuator_delay=0.016)
    assert not thesis["with_actuators"]["stable"]
    assert thesis["with_actuators"]["critical_delay_s"] == 0.0
    # the lag inserted at the break is the lag inserted by closed_loop_with
    loop = broken_loop(P, C)
    lagged = with_input_lag(loop, C.flap_lag)
    assert max_real(lagged.closed) < 0
