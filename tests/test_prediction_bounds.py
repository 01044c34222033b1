"""Information bounds on deck prediction (heli_mj.estimation.deck.bounds): the Cramer-Rao bound
for a sinusoid seen through the ship link is reached by the least-squares fit and scales as
1 / sqrt(T); the Wiener bound reproduces the known h-step errors of AR(1) and AR(2) processes,
with and without measurement noise, and its two-channel (value and rate) form agrees with the
exact Gaussian conditioning on a long finite past."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sl

from heli_mj.errors import ConfigError
from heli_mj.estimation.deck.bounds import (
    seastate_spectrum,
    sinusoid_crlb,
    wiener_prediction_error,
)
from heli_mj.world.seastate import sea_state

# -- the sinusoid's Cramer-Rao bound ------------------------------------------------------------


def _ls_monte_carlo(amp, w, phase, sv, sr, rate_hz, latency, observe, duration, horizons,
                    trials, seed=0):
    """RMS error of the weighted least-squares fit of (m, A cos, A sin) with w known, on the
    value and rate samples that have arrived by each prediction time."""
    rng = np.random.default_rng(seed)
    t0s = observe + np.arange(int(duration) + 1)
    tk = np.arange(int(t0s[-1] * rate_hz) + 2) / rate_hz
    y = amp * np.sin(w * tk + phase) + 0.3
    dy = amp * w * np.cos(w * tk + phase)
    ny = y + sv * rng.standard_normal((trials, len(tk)))
    ndy = dy + sr * rng.standard_normal((trials, len(tk)))
    h = np.asarray(horizons)
    sq = np.zeros(len(h))
    for t0 in t0s:
        k = tk + latency <= t0
        X = np.stack([np.ones(k.sum()), np.sin(w * tk[k]), np.cos(w * tk[k])], axis=1) / sv
        Xr = np.stack([np.zeros(k.sum()), w * np.cos(w * tk[k]), -w * np.sin(w * tk[k])],
                      axis=1) / sr
        D = np.vstack([X, Xr])
        b = np.hstack([ny[:, k] / sv, ndy[:, k] / sr])  # (trials, 2n)
        coef = np.linalg.lstsq(D, b.T, rcond=None)[0]  # (3, trials)
        tp = t0 + h
        G = np.stack([np.ones_like(tp), np.sin(w * tp), np.cos(w * tp)], axis=1)
        truth = amp * np.sin(w * tp + phase) + 0.3
        sq += np.mean((G @ coef - truth[:, None]) ** 2, axis=1)
    return np.sqrt(sq / len(t0s))


def test_least_squares_reaches_the_crlb():
    # eq. 6.1's heave through the default link: the fit is efficient for this linear model
    kw = dict(amplitude=0.25, omega=1.0, noise_std=0.05, rate_noise_std=0.1, rate_hz=25.0,
              latency_s=0.05, observe_s=20.0, duration_s=2.0, horizons_s=(1.0, 5.0, 10.0),
              phase=0.4)
    bound = np.array(sinusoid_crlb(**kw)["rmse"])
    mc = _ls_monte_carlo(0.25, 1.0, 0.4, 0.05, 0.1, 25.0, 0.05, 20.0, 2.0, (1.0, 5.0, 10.0),
                         trials=3000)
    assert np.all(np.abs(mc / bound - 1.0) < 0.1), (mc, bound)
    # the bound is the expected error: no unbiased fit does better on average
    assert np.all(mc > 0.9 * bound)


def test_crlb_scales_as_one_over_sqrt_T_and_orders_the_assumptions():
    kw = dict(amplitude=0.25, omega=1.0, noise_std=0.05, rate_noise_std=0.1,
              duration_s=0.0, horizons_s=(1.0,))
    b100 = sinusoid_crlb(observe_s=100.0, **kw)["rmse"][0]
    b400 = sinusoid_crlb(observe_s=400.0, **kw)["rmse"][0]
    assert b100 / b400 == pytest.approx(2.0, rel=0.03)
    # white noise alone: sqrt(3 sigma^2 / N) on average over the phase (m, a, b: 3 unknowns)
    one = sinusoid_crlb(observe_s=400.0, **{**kw, "rate_noise_std": 0.0})
    n = one["n_samples"][0]
    assert one["rmse"][0] == pytest.approx(0.05 * math.sqrt(3.0 / n), rel=0.05)
    # more unknowns, a higher bound; more knowns, a lower one; the rate channel helps
    base = sinusoid_crlb(observe_s=20.0, **kw)["rmse"][0]
    assert sinusoid_crlb(observe_s=20.0, omega_known=False, **kw)["rmse"][0] > base
    assert sinusoid_crlb(observe_s=20.0, phase_known=True, **kw)["rmse"][0] < base
    assert sinusoid_crlb(observe_s=20.0, **{**kw, "rate_noise_std": 0.0})["rmse"][0] > base
    # the nRMSE is the RMSE over the sinusoid's RMS
    r = sinusoid_crlb(observe_s=20.0, **kw)
    assert r["nrmse"][0] == pytest.approx(r["rmse"][0] / (0.25 / math.sqrt(2.0)))


def test_crlb_refuses_bad_input():
    with pytest.raises(ConfigError, match="amplitude"):
        sinusoid_crlb(0.0, 1.0, 0.05, 0.1)
    with pytest.raises(ConfigError, match="horizons_s"):
        sinusoid_crlb(0.25, 1.0, 0.05, 0.1, horizons_s=(-1.0,))
    with pytest.raises(ConfigError, match="too few samples"):
        sinusoid_crlb(0.25, 1.0, 0.05, 0.0, observe_s=0.06, duration_s=0.0)


# -- the Wiener bound ---------------------------------------------------------------------------

DT = 0.04


def _ar_spectrum(a: list[float], dt: float = DT, n: int = 40001):
    """One-sided density per rad/s of the AR process x_n = sum a_i x_{n-i} + e_n (var e = 1)
    sampled every dt, on [0, pi / dt]."""
    th = np.linspace(0.0, np.pi, n)
    den = 1.0 - sum(ai * np.exp(-1j * (i + 1) * th) for i, ai in enumerate(a))
    return th / dt, 2.0 * dt / (2.0 * np.pi) / np.abs(den) ** 2


def _psi(a: list[float], n: int) -> np.ndarray:
    psi = np.zeros(n)
    psi[0] = 1.0
    for j in range(1, n):
        psi[j] = sum(ai * psi[j - 1 - i] for i, ai in enumerate(a) if j - 1 - i >= 0)
    return psi


@pytest.mark.parametrize("a", [[0.95], [1.8, -0.9]])
def test_wiener_reproduces_ar_h_step_errors(a):
    f, s = _ar_spectrum(a)
    steps = [1, 2, 5, 20, 60]
    r = wiener_prediction_error(f, s, DT, [k * DT for k in steps])
    exact = np.cumsum(_psi(a, max(steps)) ** 2)[np.array(steps) - 1]
    assert r["steps"] == steps
    np.testing.assert_allclose(r["mse"], exact, rtol=0.01)
    assert r["innovation_var"] == pytest.approx(1.0, rel=0.01)
    var = float(np.sum(_psi(a, 4000) ** 2))
    assert r["variance"] == pytest.approx(var, rel=0.01)
    np.testing.assert_allclose(r["nrmse"], np.sqrt(exact / var), rtol=0.01)


def test_wiener_with_noise_matches_the_kalman_filter():
    # AR(1) seen in white noise: the steady Kalman filter's h-step prediction error
    a, q, rv = 0.95, 1.0, 0.5
    p = q
    for _ in range(2000):
        p = a * a * p * rv / (p + rv) + q
    pf = p * rv / (p + rv)
    f, s = _ar_spectrum([a])
    steps = np.array([1, 3, 10, 50])
    r = wiener_prediction_error(f, s, DT, steps * DT, noise_var=rv)
    exact = a ** (2 * steps) * pf + np.array([sum(a ** (2 * j) for j in range(k))
                                               for k in steps])
    np.testing.assert_allclose(r["mse"], exact, rtol=0.01)
    # noise can only make prediction worse
    free = wiener_prediction_error(f, s, DT, steps * DT)
    assert np.all(np.array(r["mse"]) > np.array(free["mse"]))


def _window_error(f, s, dt, window_s, horizons_s, r1, r2):
    """Exact Gaussian conditioning on a finite past of value and rate samples (the same
    spectrum, integrated by the trapezoid rule): an independent check of the factorisation."""
    wts = np.gradient(f) * s
    n = int(round(window_s / dt))
    kmax = int(round(max(horizons_s) / dt))
    lags = np.arange(n + kmax + 1) * dt
    C, S = np.cos(np.outer(lags, f)), np.sin(np.outer(lags, f))
    R, Rsd, Rdd = C @ wts, S @ (wts * f), C @ (wts * f * f)  # value, value x rate, rate
    i = np.arange(n)
    D = i[:, None] - i[None, :]
    cov = np.block([[R[np.abs(D)] + r1 * np.eye(n), np.sign(D) * Rsd[np.abs(D)]],
                    [(np.sign(D) * Rsd[np.abs(D)]).T, Rdd[np.abs(D)] + r2 * np.eye(n)]])
    cf = sl.cho_factor(cov, lower=True)
    out = []
    for h in horizons_s:
        tau = (n - 1 - i) + int(round(h / dt))
        c = np.concatenate([R[tau], Rsd[tau]])
        out.append(R[0] - c @ sl.cho_solve(cf, c))
    return np.array(out), R[0]


def test_two_channel_wiener_matches_finite_past_conditioning():
    # a damped oscillator's spectrum (short memory) sampled at 10 Hz, value and rate noisy
    dt, w0, zeta = 0.1, 1.0, 0.2
    f = np.linspace(0.0, np.pi / dt, 20001)
    s = 1.0 / ((w0**2 - f**2) ** 2 + (2 * zeta * w0 * f) ** 2)
    s *= 1.0 / np.trapezoid(s, f)  # unit variance
    r1, r2 = 0.05**2, 0.1**2
    hs = [0.5, 2.0, 5.0]
    two = wiener_prediction_error(f, s, dt, hs, noise_var=r1, rate_noise_var=r2, n_grid=2**16)
    exact, var = _window_error(f, s, dt, 60.0, hs, r1, r2)
    assert var == pytest.approx(two["variance"], rel=0.01)
    np.testing.assert_allclose(two["mse"], exact, rtol=0.01)
    assert two["factorisation_error"] < 1e-4
    # the rate channel adds information; drowned in noise it adds none
    one = wiener_prediction_error(f, s, dt, hs, noise_var=r1, n_grid=2**16)
    assert np.all(np.array(two["mse"]) < np.array(one["mse"]))
    deaf = wiener_prediction_error(f, s, dt, hs, noise_var=r1, rate_noise_var=1e4,
                                   n_grid=2**16)
    np.testing.assert_allclose(deaf["mse"], one["mse"], rtol=1e-3)


def test_wiener_refuses_bad_input():
    f, s = _ar_spectrum([0.5])
    with pytest.raises(ConfigError, match="one sample step"):
        wiener_prediction_error(f, s, DT, [0.01])
    with pytest.raises(ConfigError, match="increasing"):
        wiener_prediction_error(f[::-1], s, DT, [1.0])
    with pytest.raises(ConfigError, match="noise_var must be > 0"):
        wiener_prediction_error(f, s, DT, [1.0], rate_noise_var=0.01)


# -- the sea-state deck's spectrum -------------------------------------------------------------


def test_seastate_spectrum_is_the_ensemble_of_the_synthesis():
    # the density's variance is the mean over wave seeds of the records' variances (each
    # record a sum of 64 sinusoids), for a ship DOF and for the pad's (nonlinear) heave
    f = np.linspace(0.0, 6.0, 30001)
    t = np.arange(0.0, 600.0, 0.1)
    for ship in ("patrol", "frigate"):
        decks = [sea_state(4, ship=ship, seed=k) for k in range(24)]
        s = seastate_spectrum(decks[0], "roll", f)
        roll_var = np.mean([d.ship_rms()[3] ** 2 for d in decks])
        assert np.trapezoid(s, f) == pytest.approx(roll_var, rel=0.08)
        sp = seastate_spectrum(decks[0], "pad_heave", f)
        pad_var = np.mean([np.var(d.pad_motion(t)[0][:, 2]) for d in decks])
        assert np.trapezoid(sp, f) == pytest.approx(pad_var, rel=0.08)
    with pytest.raises(ConfigError, match="dof"):
        seastate_spectrum(decks[0], "bogus", f)
    with pytest.raises(ConfigError, match="ship_speed"):
        seastate_spectrum(sea_state(4, ship_speed=5.0), "roll", f)
