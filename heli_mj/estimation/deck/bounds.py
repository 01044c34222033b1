"""Information bounds on deck prediction: how well ANY predictor could predict the deck from
the ship data link, whatever its algorithm. Pure numpy / scipy.

- `sinusoid_crlb`: the Cramer-Rao lower bound for a sinusoid of known (or unknown) frequency
  seen through the link (eq. 6.1's deck is one sinusoid per degree of freedom).
- `wiener_prediction_error`: the Kolmogorov-Szego / Wiener minimum mean-square error of
  predicting a stationary Gaussian process from its infinite past, optionally seen in white
  noise, on the value alone or on the value and its rate (the sea-state deck, as the random
  process its wave spectrum defines).
- `seastate_spectrum`: the one-sided spectral density of a `SeaStateDeck` degree of freedom
  (or of the pad's heave), the process `wiener_prediction_error` is applied to.

Both bounds are generous to the predictor (they grant it what no predictor has: the
frequency, or the exact spectrum and the infinite past), so an error goal smaller than a bound
cannot be met by any predictor on this link and model; a goal larger than it may or may not
be. What they do not cover: the Cramer-Rao bound holds for unbiased estimators and bounds the
expected error (one noise record scatters about it); the Wiener bound is the least error of
any predictor for a Gaussian process and of any linear one otherwise, for the sea as a random
process: one `SeaStateDeck` record is a finite sum of sinusoids, which a predictor observing
long enough to resolve its lines could predict better.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.world.seastate import SeaStateDeck, jonswap


def _horizons(horizons_s: Sequence[float], name: str = "horizons_s") -> np.ndarray:
    h = np.atleast_1d(np.asarray(horizons_s, dtype=float))
    if h.ndim != 1 or len(h) == 0 or not np.all(np.isfinite(h)) or np.any(h < 0):
        raise ConfigError(f"{name}={horizons_s!r} must be numbers >= 0 (s)")
    return h


def _positive(name: str, v: float, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or (
            v < 0 if allow_zero else v <= 0):
        raise ConfigError(f"{name}={v!r} must be a finite number {'>=' if allow_zero else '>'} 0")
    return float(v)


def sinusoid_crlb(amplitude: float, omega: float, noise_std: float, rate_noise_std: float,
                  rate_hz: float = 25.0, latency_s: float = 0.05, observe_s: float = 20.0,
                  duration_s: float = 10.0, stride_s: float = 1.0,
                  horizons_s: Sequence[float] = (1.0, 2.0, 5.0, 10.0), phase: float = 0.0,
                  t_start: float = 0.0, omega_known: bool = True,
                  phase_known: bool = False, mean_known: bool = False,
                  motion_rms: float | None = None) -> dict:
    """Cramer-Rao lower bound on the RMS error of predicting y(t) = m + A sin(w t + phi) at
    t0 + h from the samples that have arrived by t0.

    Assumptions (those of `heli_mj.sensing.ship_link.ShipLink` with no losses and no jitter,
    and of `heli_mj.estimation.deck.evaluate.evaluate`):

    - the link samples the value y and its rate dy/dt at t_start + k / rate_hz; a sample
      arrives `latency_s` after its time of validity, so at t0 the predictor holds the samples
      with t_k + latency_s <= t0 (and none before t_start);
    - each sample carries independent white Gaussian noise: `noise_std` on the value,
      `rate_noise_std` on the rate (0: that channel is not used);
    - predictions are made at t0 = t_start + observe_s + j stride_s, j = 0..duration_s /
      stride_s, each for every horizon h; the bound is the RMS over these t0 of the
      per-prediction bound sqrt(g' J^-1 g), J the Fisher information of the samples held at
      t0 and g the gradient of y(t0 + h) with respect to the parameters (the parameters'
      covariance is at least J^-1 for any unbiased estimator, so the prediction's variance is
      at least g' J^-1 g);
    - unknown m, A, phi (with w known the model is linear in m, A cos phi, A sin phi, and the
      weighted least-squares fit of those is efficient: it reaches the bound);
      `omega_known=True` takes the frequency w as KNOWN, a generous assumption (a predictor
      must estimate it; one that shares it across degrees of freedom, as eq. 6.1's do,
      learns it almost exactly from the angles): the bound with w unknown as well
      (`omega_known=False`, four parameters, the Fisher information evaluated at the true
      parameters) is higher, and grows with the horizon. `phase_known` / `mean_known` take
      phi / m as known too (e.g. eq. 6.1's degrees of freedom share one phase, which the
      angles measure almost exactly): lower bounds still, for predictors that exploit that;
    - the bound holds for unbiased estimators of the parameters; it is a bound on the
      expected squared error over the noise, which one noise record's errors scatter about.

    Returns a JSON-ready dict: `horizons_s`, `rmse` (m or rad per horizon), `nrmse` (rmse /
    `motion_rms`, default A / sqrt(2), the RMS of the sinusoid about its mean), the number of
    samples held at the first and last t0, and the settings.
    """
    A = _positive("amplitude", amplitude)
    w = _positive("omega", omega)
    sv = _positive("noise_std", noise_std)
    sr = _positive("rate_noise_std", rate_noise_std, allow_zero=True)
    fs = _positive("rate_hz", rate_hz)
    lat = _positive("latency_s", latency_s, allow_zero=True)
    obs = _positive("observe_s", observe_s)
    dur = _positive("duration_s", duration_s, allow_zero=True)
    stride = _positive("stride_s", stride_s)
    h = _horizons(horizons_s)
    rms = A / math.sqrt(2.0) if motion_rms is None else _positive("motion_rms", motion_rms)
    n_pred = int(math.floor(dur / stride + 1e-9)) + 1
    t0s = t_start + obs + stride * np.arange(n_pred)
    # the link's sample times (its clock: t_start + k / rate_hz, as ShipLink computes them)
    period = 1.0 / fs
    k_max = int(math.floor((t0s[-1] - t_start) * fs)) + 2
    tk = t_start + np.arange(k_max) * period
    arrival = tk + lat
    # parameters: (m, A, phi[, w]) of y = m + A sin(w tau + phi'), tau = t - t_ref from a
    # reference time inside the data (the bound does not depend on it or on the
    # parametrisation; it keeps J well conditioned); phi' = phi + w t_ref
    t_ref = t_start + 0.5 * obs
    ang = phase + w * t_ref
    free = [not mean_known, True, not phase_known, not omega_known]

    def rows(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradients of the value and of the rate with respect to the free parameters."""
        tau = t - t_ref
        s, c = np.sin(w * tau + ang), np.cos(w * tau + ang)
        one, zero = np.ones_like(tau), np.zeros_like(tau)
        gv = [one, s, A * c, A * tau * c]
        gr = [zero, w * c, -A * w * s, A * c - A * w * tau * s]
        pick = [i for i in range(4) if free[i]]
        return (np.stack([gv[i] for i in pick], axis=1),
                np.stack([gr[i] for i in pick], axis=1))

    gv_all, gr_all = rows(tk)
    use_rate = sr > 0.0
    var = np.zeros((n_pred, len(h)))
    n_held = []
    for i, t0 in enumerate(t0s.tolist()):
        held = arrival <= t0  # the link's own test
        n_held.append(int(held.sum()))
        gv = gv_all[held]
        J = gv.T @ gv / sv**2
        if use_rate:
            gr = gr_all[held]
            J = J + gr.T @ gr / sr**2
        gp = rows(t0 + h)[0]  # (horizons, p)
        if n_held[-1] < J.shape[0] or np.linalg.cond(J) > 1e12:
            raise ConfigError(f"sinusoid_crlb: too few samples by t0 = {t0:g} s to identify "
                              f"the sinusoid (observe longer)")
        cov = np.linalg.inv(J)
        var[i] = np.einsum("hp,pq,hq->h", gp, cov, gp)
    rmse = np.sqrt(var.mean(axis=0))
    return {
        "horizons_s": h.tolist(),
        "rmse": rmse.tolist(),
        "nrmse": (rmse / rms).tolist(),
        "motion_rms": rms,
        "omega_known": bool(omega_known),
        "n_samples": [n_held[0], n_held[-1]],
        "n_predictions": n_pred,
        "observe_s": obs,
        "duration_s": dur,
    }


def wiener_prediction_error(psd_freqs: Sequence[float], psd: Sequence[float], dt: float,
                            horizons: Sequence[float], noise_var: float = 0.0,
                            rate_noise_var: float | None = None, n_grid: int = 2**17,
                            floor: float = 1e-12) -> dict:
    """Minimum mean-square error of predicting a stationary Gaussian process h seconds ahead
    of its newest sample, from its whole infinite past sampled every `dt` s.

    The process: one-sided spectral density `psd` (units^2 per rad/s, variance = integral of
    psd over rad/s from 0 up) at the angular frequencies `psd_freqs` (rad/s, increasing),
    linearly interpolated and zero outside them; sampling folds the density above the Nyquist
    frequency pi / dt back into the band. It is observed in additive white Gaussian noise of
    variance `noise_var` per sample (0: noise-free), and, if `rate_noise_var` is given, its
    time derivative is observed too, at the same instants, in independent white noise of that
    variance (the link's heave and heave rate); the error is that of predicting the SIGNAL.

    Method, one channel (Kolmogorov-Szego, Wold): on a grid of `n_grid` frequencies, the
    spectral density of the observations S_y = S + noise_var / (2 pi) (per rad of normalised
    frequency) is factorised as S_y = sigma^2 / (2 pi) |G|^2, G = sum psi_j z^-j minimum phase
    with psi_0 = 1, through the cepstrum c of log S_y: sigma^2 = exp(c_0), G = exp(sum_{n>=1}
    c_n z^-n). The k-step (k = round(h / dt) >= 1) prediction error of the observations is
    sigma^2 sum_{j<k} psi_j^2; the signal's is that minus noise_var (the noise at t0 + h is
    independent of the past, so the best predictions of the signal and of the observation
    coincide, and their errors differ by the noise's variance).

    Two channels (value and rate): the same with the 2 x 2 spectral density matrix of the
    observations, S (1, d)^H (1, d) + diag(noise_var, rate_noise_var) / (2 pi), d = i w the
    derivative, factorised as Psi Sigma Psi^H (Psi minimum phase, Psi_0 = I) by Wilson's
    Newton iteration (G. T. Wilson, SIAM J. Appl. Math. 23, 1972); the k-step error of the
    observations is sum_{j<k} Psi_j Sigma Psi_j^H, and the signal's its value entry minus
    noise_var. Both noises must then be > 0.

    Density below `floor` times its maximum is raised to that floor before the logarithm (one
    channel): a density that is zero on a band has log S = -inf there, and a noise-free
    process with such a spectrum is deterministic (perfectly predictable from its infinite
    past); its noise-free bound then depends on the floor and means little. With noise the
    floor is irrelevant.

    Returns a JSON-ready dict: `horizons_s`, `steps`, `mse` (units^2), `normalised_mse`
    (mse / process variance) and `nrmse` (its square root, comparable with deck-predict's
    nRMSE), `variance` (of the process, from the density), `innovation_var` (sigma^2, or the
    determinant of Sigma with two channels), `noise_var`, `rate_noise_var`.
    """
    f = np.asarray(psd_freqs, dtype=float)
    s = np.asarray(psd, dtype=float)
    if f.ndim != 1 or f.shape != s.shape or len(f) < 2:
        raise ConfigError("wiener_prediction_error: psd_freqs and psd must be 1-d arrays of "
                          "the same length >= 2")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(s))) or np.any(f < 0) or np.any(
            np.diff(f) <= 0) or np.any(s < 0):
        raise ConfigError("wiener_prediction_error: psd_freqs must be increasing and >= 0, "
                          "psd finite and >= 0")
    dt = _positive("dt", dt)
    r = _positive("noise_var", noise_var, allow_zero=True)
    two = rate_noise_var is not None
    r2 = _positive("rate_noise_var", rate_noise_var) if rate_noise_var is not None else 0.0
    if two and r == 0:
        raise ConfigError("wiener_prediction_error: with a rate channel, noise_var must be > 0")
    h = _horizons(horizons, "horizons")
    steps = np.rint(h / dt).astype(int)
    if np.any(steps < 1):
        raise ConfigError(f"horizons={horizons!r}: each must be at least one sample step "
                          f"({dt:g} s)")
    if not (isinstance(n_grid, int) and n_grid >= 1024 and n_grid % 2 == 0):
        raise ConfigError(f"n_grid={n_grid!r} must be an even integer >= 1024")
    if int(steps.max()) >= n_grid // 4:
        raise ConfigError(f"horizons={horizons!r} are too long for n_grid={n_grid}")
    _positive("floor", floor)

    # S_d(theta), theta = omega dt: the discrete process's two-sided density, R(n) =
    # int_{-pi}^{pi} S_d(theta) e^{i n theta} d theta, aliases folded in; with the rate
    # channel also its cross density with the sampled derivative and the derivative's
    theta = 2.0 * np.pi * np.arange(n_grid) / n_grid
    th = np.where(theta > np.pi, theta - 2.0 * np.pi, theta)  # (-pi, pi]
    sd = np.zeros(n_grid)
    sdx = np.zeros(n_grid, dtype=complex)  # E[derivative x value*] density
    sdd = np.zeros(n_grid)
    k_fold = int(math.ceil(f[-1] * dt / (2.0 * np.pi))) + 1
    for k in range(-k_fold, k_fold + 1):
        om = (th + 2.0 * np.pi * k) / dt
        dens = 0.5 * np.interp(np.abs(om), f, s, left=0.0, right=0.0) / dt
        sd += dens
        if two:
            sdx += 1j * om * dens
            sdd += om * om * dens
    variance = float(np.mean(sd) * 2.0 * np.pi)
    if not variance > 0:
        raise ConfigError("wiener_prediction_error: the spectral density is zero")
    kmax = int(steps.max())
    if two:
        P = np.empty((n_grid, 2, 2), dtype=complex)  # R(n) = mean_j P_j e^{i n theta_j}
        P[:, 0, 0] = 2.0 * np.pi * sd + r
        P[:, 1, 0] = 2.0 * np.pi * sdx
        P[:, 0, 1] = np.conj(P[:, 1, 0])
        P[:, 1, 1] = 2.0 * np.pi * sdd + r2
        A, fact_err = _wilson(P)
        a0_inv = np.linalg.inv(A[0])
        sig = A[0] @ np.conj(A[0].T)
        psi = A[:kmax] @ a0_inv  # (kmax, 2, 2), Psi_0 = I
        row = psi[:, 0, :]  # the value's row of each Psi_j
        terms = np.einsum("kj,jl,kl->k", row, sig, np.conj(row)).real  # (Psi Sig Psi^H)_00
        cum = np.cumsum(terms)
        innovation = float(np.linalg.det(sig).real)
    else:
        p = 2.0 * np.pi * sd
        p = np.maximum(p, floor * p.max()) + r
        c = np.fft.ifft(np.log(p)).real  # the cepstrum of log S_y (even)
        innovation = float(math.exp(c[0]))
        chat = np.zeros(n_grid)
        half = n_grid // 2
        chat[1:half] = c[1:half]
        chat[half] = 0.5 * c[half]
        psi1 = np.fft.ifft(np.exp(np.fft.fft(chat))).real  # minimum phase, psi_0 = 1
        cum = innovation * np.cumsum(psi1[:kmax] ** 2)
        fact_err = 0.0
    mse = np.maximum(cum[steps - 1] - r, 0.0)
    return {
        "horizons_s": h.tolist(),
        "steps": steps.tolist(),
        "mse": mse.tolist(),
        "normalised_mse": (mse / variance).tolist(),
        "nrmse": np.sqrt(mse / variance).tolist(),
        "variance": variance,
        "innovation_var": innovation,
        "noise_var": r,
        "rate_noise_var": r2 if two else None,
        "factorisation_error": fact_err,
    }


def _wilson(P: np.ndarray, tol: float = 1e-7, max_iter: int = 100
            ) -> tuple[np.ndarray, float]:
    """Wilson's (1972) factorisation of a 2 x 2 spectral density matrix on the grid theta_j =
    2 pi j / N, P (N, 2, 2) Hermitian positive definite: P = psi psi^H with psi(theta) =
    sum_{k>=0} A_k e^{-i k theta} minimum phase. Returns the coefficients A (N, 2, 2) and the
    largest relative residual |psi psi^H - P| / trace P. Newton steps psi <- psi [g]_+, g =
    psi^-1 P psi^-H + I, [.]_+ keeping the causal lags and the upper half of lag 0."""
    n = P.shape[0]
    half = n // 2
    psi = np.broadcast_to(np.linalg.cholesky(P.mean(axis=0)), P.shape).copy()
    scale = (P[:, 0, 0] + P[:, 1, 1]).real[:, None, None]
    err, best = math.inf, math.inf
    for it in range(max_iter):
        pinv = np.linalg.inv(psi)
        g = pinv @ P @ np.conj(pinv.transpose(0, 2, 1)) + np.eye(2)
        gam = np.fft.ifft(g, axis=0)
        gp = np.zeros_like(gam)
        gp[1:half] = gam[1:half]
        gp[0] = np.triu(gam[0], 1) + np.diag(np.diag(gam[0])) / 2.0
        psi = psi @ np.fft.fft(gp, axis=0)
        err = float(np.max(np.abs(psi @ np.conj(psi.transpose(0, 2, 1)) - P) / scale))
        if err < tol or (it >= 5 and err > 0.9 * best):  # converged, or at the grid's floor
            break
        best = min(best, err)
    if not err < 1e-2:
        raise ConfigError(f"wiener_prediction_error: the spectral factorisation did not "
                          f"converge (residual {err:.1e}); use a finer n_grid")
    return np.fft.ifft(psi, axis=0), err


# the sea-state model's degrees of freedom, and the pad's heave
SEA_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw", "pad_heave")


def seastate_spectrum(deck: SeaStateDeck, dof: str, freqs: np.ndarray) -> np.ndarray:
    """One-sided spectral density (m^2 or rad^2 per rad/s) of a degree of freedom of `deck`
    at the angular frequencies `freqs`, as a random process over the deck's seed.

    `SeaStateDeck` synthesises the elevation from n equal-energy components whose frequencies
    are drawn, each uniformly in probability within its band of the JONSWAP spectrum cut to
    [0.5, 4] peak frequencies: a component's frequency has the spectrum's shape as its
    density within its band, so the ensemble's (the expectation over seeds') elevation
    spectrum is the JONSWAP shape on [0.5, 4] w_p scaled to the synthesised variance
    (scale hs / 4)^2, and zero outside. A degree of freedom's density is that times |RAO|^2
    (`SeaStateDeck.rao`). This is the spectrum a single record's periodogram approaches when
    smoothed over bands wider than the component spacing (and the one the sea it models
    has); a single record is itself a sum of n sinusoids, a line spectrum with no density.

    `dof`: one of `SEA_DOFS`; "heave" is the ship's reference point, "pad_heave" the pad's
    NED z to first order in the angles, z - x_r theta + y_r phi (lever arm r = (x_r, y_r,
    z_r)), the DOF `deck-predict` scores as heave. Only a ship at zero speed (encounter
    frequency = wave frequency), the default, is supported.
    """
    if dof not in SEA_DOFS:
        raise ConfigError(f"seastate_spectrum: dof {dof!r} is not one of {', '.join(SEA_DOFS)}")
    if deck.ship_speed != 0.0:
        raise ConfigError(f"seastate_spectrum: ship_speed={deck.ship_speed!r}; only a ship at "
                          f"zero speed is supported (allowed 0)")
    w = np.asarray(freqs, dtype=float)
    wp = 2.0 * np.pi / deck.tp
    band = np.linspace(0.5 * wp, 4.0 * wp, 4001)
    sb = jonswap(band, 1.0, deck.tp, deck.gamma)
    area = float(np.sum(0.5 * (sb[1:] + sb[:-1]) * np.diff(band)))
    m0 = (deck.scale * deck.hs / 4.0) ** 2
    inside = (w >= 0.5 * wp) & (w <= 4.0 * wp)
    s_eta = np.where(inside, m0 * jonswap(w, 1.0, deck.tp, deck.gamma) / area, 0.0)
    rao = deck.rao(w)  # (6, n)
    if dof == "pad_heave":
        xr, yr, _ = deck.lever_arm
        h = rao[2] - xr * rao[4] + yr * rao[3]
    else:
        h = rao[SEA_DOFS.index(dof)]
    return s_eta * np.abs(h) ** 2
