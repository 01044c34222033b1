"""Autoregressive deck predictor: one AR(p) model per degree of freedom, fitted online by least
squares on a sliding window, run as a Kalman filter, iterated to any horizon.

The link's messages are averaged into bins of `dt_s` (`BinnedSeries`); on that grid each DOF
is an AR(p) process seen through the link's noise,

    y_k = mu + z_k + n_k,   z_k = a_1 z_{k-1} + ... + a_p z_{k-p} + e_k,
    e_k ~ N(0, s^2),   n_k ~ N(0, r_k)   (r_k: the link's noise averaged over the bin).

Fit (every `refit_s`, on the newest `window_s`): least squares of y_k on [1, y_{k-1}..y_{k-p}]
with a small ridge; s^2 is the residual variance corrected for the p + 1 fitted parameters (it
includes what the noise adds to the one-step error, which keeps the sigmas honest).

Filter and forecast: the AR(p) in companion form, x_k = (z_k, ..., z_{k-p+1}), is a Kalman
filter on the bins (dropped bins only propagate). Forecasts iterate the model from the filtered
state; their covariance is propagated through it, P_{h+1} = F P_h F' + s^2 e_1 e_1', so the
variance h steps ahead is the psi-weight sum s^2 sum_{j<h} psi_j^2 (Box & Jenkins, "Time Series
Analysis", 5.2) plus what the filter does not know about the present. Between grid points a
cubic Hermite spline through the filtered recent values and the forecasts, with slopes from the
fourth-order central difference, gives the values and their first and second time derivatives
(velocities, accelerations); it is local, so a time's prediction does not depend on the other
times asked for. Forecasts start at the newest
complete bin, updated with the bin still filling (what has arrived of it), so they are at most
half a bin plus the link's latency old.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from heli_mj._jit import njit
from heli_mj.errors import ConfigError
from heli_mj.estimation.deck.base import (
    BinnedPredictor,
    BinnedSeries,
    DeckPrediction,
    NotReadyError,
    as_times,
    noise_std,
)
from heli_mj.sensing.ship_link import ShipLinkConfig

try:  # np.einsum without its wrapper (np.einsum with optimize=False calls it as it is)
    from numpy._core._multiarray_umath import c_einsum as _einsum
except ImportError:  # pragma: no cover - another numpy layout
    _einsum = np.einsum


@dataclass(frozen=True)
class ARConfig:
    """AR(p) per DOF on a grid of `dt_s`, least squares on the newest `window_s`."""

    dt_s: float = 0.5  # grid step (bin width)
    order: int = 32  # p, grid steps (16 s of memory at 0.5 s)
    window_s: float = 300.0  # sliding fit window
    refit_s: float = 5.0  # refit cadence
    warmup_s: float = 10.0  # no prediction before this much data
    ridge: float = 1e-6  # Tikhonov weight, relative to the regressors' mean energy

    def __post_init__(self) -> None:
        for name in ("dt_s", "window_s", "refit_s", "warmup_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ConfigError(f"ARConfig.{name}={v!r} must be a number > 0")
        if not (math.isfinite(self.ridge) and self.ridge >= 0):
            raise ConfigError(f"ARConfig.ridge={self.ridge!r} must be a number >= 0")
        if isinstance(self.order, bool) or not isinstance(self.order, int) or self.order < 1:
            raise ConfigError(f"ARConfig.order={self.order!r} must be an integer >= 1")
        if self.window_s < 4 * self.order * self.dt_s:
            raise ConfigError(f"ARConfig.window_s={self.window_s} is too short for order "
                              f"{self.order}: allowed >= {4 * self.order * self.dt_s:g} s")


class ARPredictor(BinnedPredictor):
    """AR(p) per DOF (see the module docstring). `link` is the measurements' datasheet (its
    noise is the filter's measurement noise)."""

    name = "ar"

    def __init__(self, config: ARConfig | None = None, link: ShipLinkConfig | None = None):
        self.config = cfg = config if config is not None else ARConfig()
        self.link = link if link is not None else ShipLinkConfig()
        self.bins = BinnedSeries(cfg.dt_s, capacity=int(round(cfg.window_s / cfg.dt_s)))
        self._std_y = noise_std(self.link)[0]
        self._per_bin = max(cfg.dt_s * self.link.rate_hz, 1.0)
        self._fit_t = -math.inf
        self.a: np.ndarray | None = None  # (6, p) AR coefficients
        self.mu: np.ndarray | None = None  # (6,) means
        self.s2: np.ndarray | None = None  # (6,) innovation variances
        self._x: np.ndarray | None = None  # (6, p) filtered state, newest first
        self._P: np.ndarray | None = None  # (6, p, p)
        self._t = -math.inf  # grid time of the filtered state
        # measurements from other sources (`update_relative`), by bin index k: (2, 6) sums of
        # w y and of w (w = 1 / variance), fused in the filter with the bin's link messages
        self._rel: dict[int, np.ndarray] = {}
        # what `predict` builds from the filter alone (the nowcast, its forecasts step by step
        # (`_ForecastTape`), the forecast grid, the spline's knots), kept until the next
        # measurement: a loop asks for the deck at every control tick (250 Hz), the link
        # brings a message 25 times a second; and the predictions at one time, by its bytes
        # (the filter's nowcast and the pilot's deck guard ask for the same tick's deck)
        self._version = 0
        self._cache: dict = {}
        # the nowcast before the relative readings' update (`_nowcast`), kept until the next
        # link message: a relative reading changes only that last update
        self._link_version = 0
        self._link_nowcast: tuple | None = None

    # -- DeckPredictor -----------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self.a is not None

    def update(self, msg) -> None:
        self._version += 1
        self._link_version += 1
        super().update(msg)

    def _on_bins_closed(self, closed: int) -> None:
        if self.bins.t_valid - self._fit_t >= self.config.refit_s and self._fit():
            return  # the refit filtered the whole window
        if self.a is not None:
            for i in range(len(self.bins) - closed, len(self.bins)):
                self._filter_bin(i)

    def update_relative(self, t_valid: float, dof: int, value: float, var: float,
                        rate: float) -> bool:
        """A measurement of one DOF from another source (`DeckPredictor.update_relative`):
        moved to its bin's centre along `rate` (as the link's samples are) and fused, weighted
        by 1 / var, with the bin's link messages when the bin enters the filter (and in the
        nowcast while it fills). The fit uses the link alone."""
        if not (math.isfinite(value) and math.isfinite(var) and var > 0 and
                math.isfinite(rate) and math.isfinite(t_valid)):
            return False
        dt = self.config.dt_s
        k = int(math.floor(t_valid / dt))
        if math.isfinite(self._t) and k <= round(self._t / dt - 0.5):
            return False  # its bin is already in the filter
        acc = self._rel.get(k)
        if acc is None:
            acc = self._rel[k] = np.zeros((2, 6))
            old = [kk for kk in self._rel if kk < k - self.bins.capacity]
            for kk in old:
                del self._rel[kk]
        w = 1.0 / var
        acc[0, dof] += w * (value + rate * ((k + 0.5) * dt - t_valid))
        acc[1, dof] += w
        self._version += 1
        return True

    def _rel_update(self, x: np.ndarray, P: np.ndarray, k: int
                    ) -> tuple[np.ndarray, np.ndarray]:
        """The filter updated with bin k's measurements from other sources, if any."""
        acc = self._rel.get(int(k))
        if acc is None or self.mu is None:
            return x, P
        # per DOF with a weight: z = sum(w y) / sum(w), r = 1 / sum(w); else no update
        # (r = inf, z the prediction mu + x_0)
        return _rel_kf_update(x, P, acc, self.mu)

    def predict(self, times) -> DeckPrediction:
        if self.a is None or self._x is None or self._P is None:
            raise NotReadyError(f"ar predictor not ready: it needs {self.config.warmup_s:g} s "
                                f"of measurements")
        t = as_times(times)
        dt = self.config.dt_s
        cache = self._cache
        if cache.get("version") != self._version:
            cache.clear()
            cache["version"] = self._version
            cache["nowcast"] = self._nowcast()
        one = t.tobytes() if len(t) == 1 else None
        if one is not None:
            hit = cache.get(one)
            if hit is not None:
                return hit
        x0, P0, t_state = cache["nowcast"]
        t_max = float(t[0]) if one is not None else float(t.max())
        n_steps = int(math.ceil(max(t_max - t_state, 0.0) / dt)) + 2
        base = cache.get(n_steps)
        if base is None:
            tape = cache.get("tape")
            if tape is None:
                tape = cache["tape"] = _ForecastTape(self.a, self.s2, x0, P0, n_steps)
            base = cache[n_steps] = self._forecast_base(x0, P0, t_state, n_steps, tape)
        grid, vals, slopes, steps, sd_pose, sd_rate = base
        # the spline and the sigmas at the horizons np.clip((t - t_state) / dt, 0, n_steps)
        pose, rate, acc, pose_std, rate_std = _prediction_rows(
            grid, vals, slopes, t, t_state, dt, n_steps, steps, sd_pose, sd_rate)
        if (t[0] < grid[0]) if one is not None else np.any(t < grid[0]):
            # before the spline's data: the window's bins, linearly
            early = t < grid[0]
            tb, yb, ok = self.bins.t, self.bins.y, self.bins.count > 0
            for j in range(6):
                pose[early, j] = np.interp(t[early], tb[ok], yb[ok, j])
        out = DeckPrediction.from_dofs(t, self.t_valid, pose, rate, acc, pose_std, rate_std)
        if one is not None and len(cache) < 256:  # bounded through a long link outage
            cache[one] = out
        return out

    def _forecast_base(self, x0: np.ndarray, P0: np.ndarray, t_state: float, n_steps: int,
                       tape: _ForecastTape | None = None):
        """The forecast `n_steps` grid steps on from the nowcast (x0, P0 at t_state): the
        spline's knots (the filtered past and the forecasts), their slopes, and the standard
        deviations of the pose and of the rate against the horizon in steps. `tape`: the
        forecasts from (x0, P0) computed so far (a new one if None), extended as needed."""
        assert self.mu is not None
        if tape is None:
            tape = _ForecastTape(self.a, self.s2, x0, P0, n_steps)
        tape.run(n_steps)
        n_hist = min(self.a.shape[1], 12)
        # values and derivatives: a local spline through the filtered past and the forecasts;
        # standard deviations, interpolated linearly in the horizon (by `predict`)
        return _forecast_knots(x0, P0, self.mu, tape.mean, tape.var, tape.dvar, n_steps,
                               n_hist, float(t_state), float(self.config.dt_s))

    def _forecast_base_reference(self, x0: np.ndarray, P0: np.ndarray, t_state: float,
                                 n_steps: int):
        """What `_forecast_base` computes, as first written: `_propagate` step by step, the
        knots and sigmas in numpy."""
        assert self.mu is not None
        dt = self.config.dt_s
        p = self.a.shape[1]
        x, P = x0, P0
        mean = np.empty((n_steps, 6))
        var = np.empty((n_steps, 6))
        dvar = np.empty((n_steps, 6))  # variance of (z_{k+1} - z_k)
        for i in range(n_steps):
            x, P = self._propagate(x, P)
            mean[i] = x[:, 0]
            var[i] = P[:, 0, 0]
            dvar[i] = P[:, 0, 0] + P[:, 1, 1] - 2.0 * P[:, 0, 1] if p > 1 else P[:, 0, 0]
        n_hist = min(p, 12)
        t_hist = t_state - dt * np.arange(n_hist)[::-1]
        grid = np.concatenate([t_hist, t_state + dt * np.arange(1, n_steps + 1)])
        vals = np.vstack([x0[:, :n_hist][:, ::-1].T, mean]) + self.mu
        steps = np.arange(0, n_steps + 1, dtype=float)
        v0 = P0[:, 0, 0]
        d0 = (P0[:, 0, 0] + P0[:, 1, 1] - 2.0 * P0[:, 0, 1]) if p > 1 else v0
        sd_pose = np.sqrt(np.vstack([v0, var]))
        sd_rate = np.sqrt(np.vstack([d0, dvar])) / dt
        return grid, vals, _slopes(vals, dt), steps, sd_pose, sd_rate

    # -- the filter ----------------------------------------------------------------
    def _propagate(self, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One grid step of the companion form, all DOFs: x <- F x, P <- F P F' + Q."""
        assert self.a is not None and self.s2 is not None
        a = self.a
        new = np.einsum("dp,dp->d", a, x)
        x = np.concatenate([new[:, None], x[:, :-1]], axis=1)
        # F P F': rows shift down by one, the first row is a' P
        aP = np.einsum("dp,dpq->dq", a, P)  # (6, p)
        top = np.einsum("dq,dq->d", aP, a) + self.s2
        Pn = np.empty_like(P)
        Pn[:, 1:, 1:] = P[:, :-1, :-1]
        Pn[:, 0, 1:] = aP[:, :-1]
        Pn[:, 1:, 0] = aP[:, :-1]
        Pn[:, 0, 0] = top
        return x, Pn

    def _nowcast(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The filtered state moved to the bin still filling and updated with it (a copy; the
        bin enters the filter for good when it closes), and its grid time."""
        assert self._x is not None and self._P is not None
        memo = self._link_nowcast
        if memo is None or memo[0] != self._link_version:
            x, P, t_state, k = self._x, self._P, self._t, None
            ob = self.bins.open_bin()
            if ob is not None and ob[0] > self._t + 0.5 * self.config.dt_s:
                tc, count, y, _ = ob
                while t_state < tc - 0.5 * self.config.dt_s:  # bins lost in between
                    x, P = self._propagate(x, P)
                    t_state += self.config.dt_s
                x, P = self._kf_update(x, P, y, self._bin_noise(count))
                k = int(round(tc / self.config.dt_s - 0.5))
            memo = self._link_nowcast = (self._link_version, x, P, t_state, k)
        _, x, P, t_state, k = memo
        if k is not None:  # the open bin's relative readings (`update_relative`)
            x, P = self._rel_update(x, P, k)
        return x, P, t_state

    def _bin_noise(self, count: int) -> np.ndarray:
        return self._std_y**2 / max(count, 1)

    def _kf_update(self, x, P, z, r):
        """Measurement z = mu + x_0 + noise(r), all DOFs."""
        assert self.mu is not None
        return _kf_update(x, P, np.asarray(z, dtype=float), np.asarray(r, dtype=float),
                          self.mu)

    def _filter_bin(self, i: int) -> None:
        assert self._x is not None and self._P is not None
        tc = float(self.bins.t[i])
        if tc <= self._t:
            return
        self._x, self._P = self._propagate(self._x, self._P)
        count = int(self.bins.count[i])
        if count:
            self._x, self._P = self._kf_update(self._x, self._P, self.bins.y[i],
                                               self._bin_noise(count))
        self._x, self._P = self._rel_update(self._x, self._P, int(self.bins.k[i]))
        self._t = tc

    # -- the fit -------------------------------------------------------------------
    def _series(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bin centres, values (NaN where lost) and counts, from the first filled bin."""
        first = int(np.argmax(self.bins.count > 0))
        return self.bins.t[first:], self.bins.y[first:], self.bins.count[first:]

    def _fit(self) -> bool:
        cfg = self.config
        if not np.any(self.bins.count > 0):
            return False
        tb, y, count = self._series()
        n = len(tb)
        if n * cfg.dt_s < cfg.warmup_s:
            return False
        p = min(cfg.order, (n - 1) // 3)
        if p < 1:
            return False
        # regression rows whose target and lags were all measured (lost bins are not invented)
        ok = np.concatenate([[0], np.cumsum(count > 0)])
        rows = np.flatnonzero(ok[p + 1:] - ok[:n - p] == p + 1)  # target index p + row
        if len(rows) <= 2 * p:
            return False
        m = len(rows)
        lags = np.stack([y[rows + p - i - 1] for i in range(p)], axis=-1)  # (m, 6, p)
        X = np.concatenate([np.ones((m, 6, 1)), lags], axis=-1).transpose(1, 0, 2)
        target = y[rows + p].T  # (6, m)
        G = X.transpose(0, 2, 1) @ X  # (6, p + 1, p + 1)
        Xty = np.einsum("dmp,dm->dp", X, target)
        scale = np.trace(G[:, 1:, 1:], axis1=1, axis2=2) / p
        ridge = cfg.ridge * scale[:, None, None] * np.eye(p + 1)
        ridge[:, 0, 0] = 0.0
        coef = np.linalg.solve(G + ridge, Xty[..., None])[..., 0]
        a = coef[:, 1:]
        res = target - np.einsum("dmp,dp->dm", X, coef)
        s2 = np.sum(res**2, axis=1) / max(m - p - 1, 1) + 1e-18
        one = 1.0 - a.sum(axis=1)
        mu = np.where(np.abs(one) > 1e-6, coef[:, 0] / np.where(one == 0, 1.0, one),
                      y[count > 0].mean(axis=0))
        same_order = self.a is not None and self.a.shape[1] == p and self._x is not None
        if same_order:  # the state is the last p values: it carries over, less the new mean
            assert self._x is not None and self.mu is not None
            self._x = self._x + (self.mu - mu)[:, None]
        self.a, self.mu, self.s2 = a, mu, s2
        self._fit_t = self.bins.t_valid
        if same_order:
            return False  # the new bins still have to be filtered
        self._filter_window(tb, y, count, p)
        return True

    def _filter_window(self, tb, y, count, p) -> None:
        """Run the filter of the new model from the window's start to its newest bin."""
        assert self.mu is not None and self.s2 is not None and self.a is not None
        var = np.maximum(y.var(axis=0), self.s2)
        x = np.zeros((6, p))
        P = var[:, None, None] * np.eye(p)[None]
        ks = self.bins.k[len(self.bins) - len(tb):]
        for i in range(len(tb)):
            if i:
                x, P = self._propagate(x, P)
            if count[i]:
                x, P = self._kf_update(x, P, y[i], self._bin_noise(int(count[i])))
            if self._rel:
                x, P = self._rel_update(x, P, int(ks[i]))
        self._x, self._P, self._t = x, P, float(tb[-1])


def _slopes(v: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative at the points of a uniform grid: the five-point central difference
    (error (w dt)^4 / 30 of a component at w), lower order at the two points at each end:
    there, `np.gradient(v, dt, axis=0, edge_order=2)` (1 for two points), its operations
    written out (its per-call cost dominated the forecast of a tick's time)."""
    n = len(v)
    if n < 2:
        return np.gradient(v, dt, axis=0)  # (raises: too few points)
    d = np.empty_like(v)
    if n > 2:
        d[1] = (v[2] - v[0]) / (2.0 * dt)  # np.gradient's interior
        d[-2] = (v[-1] - v[-3]) / (2.0 * dt)
        # (its other interior points are replaced by the five-point difference below)
        a, b, c = -1.5 / dt, 2.0 / dt, -0.5 / dt  # its second-order edges
        d[0] = a * v[0] + b * v[1] + c * v[2]
        a, b, c = 0.5 / dt, -2.0 / dt, 1.5 / dt
        d[-1] = a * v[-3] + b * v[-2] + c * v[-1]
    else:
        d[0] = (v[1] - v[0]) / dt
        d[-1] = (v[-1] - v[-2]) / dt
    if n >= 5:
        d[2:-2] = (v[:-4] - 8.0 * v[1:-3] + 8.0 * v[3:-1] - v[4:]) / (12.0 * dt)
    return d


class _ForecastTape:
    """The forecasts from one nowcast (x0, P0), computed step by step and kept: `run(n)`
    extends them to n steps (the first n rows of `mean`, `var`, `dvar`: x_0, P_00 and the
    variance of (z_{k+1} - z_k) after each step), so a tick that asks for a longer horizon
    than the last one propagates only the steps it adds. The state after h steps is a
    window of two buffers: the companion form's step shifts the state and its covariance by
    one (x <- (a'x, x_0..x_{p-2}), P <- [[a'Pa + s^2, (Pa)'_{:-1}], [(Pa)_{:-1},
    P_{:-1,:-1}]]), so the window moves one row and column up and left and only the new row
    and column are written, with `ARPredictor._propagate`'s einsums on the window, the same
    values as its step on the copied arrays."""

    def __init__(self, a: np.ndarray, s2: np.ndarray, x0: np.ndarray, P0: np.ndarray,
                 capacity: int):
        self.a, self.s2 = a, s2
        self.p = a.shape[1]
        self.h = 0  # steps done
        self._start(x0, P0, max(int(capacity), 1))
        self.mean = np.empty((self.cap, 6))
        self.var = np.empty((self.cap, 6))
        self.dvar = np.empty((self.cap, 6))

    def _start(self, x: np.ndarray, P: np.ndarray, cap: int) -> None:
        """Buffers for `cap` more steps from (x, P), the state after `h` steps."""
        p = self.p
        self.cap = self.h + cap
        self._X = np.empty((6, p + cap))
        self._PB = np.empty((6, p + cap, p + cap))
        self._X[:, cap:] = x
        self._PB[:, cap:, cap:] = P
        self._o = cap  # the window's offset: the state is X[:, o:o+p], PB[:, o:o+p, o:o+p]

    def run(self, n: int) -> None:
        if n <= self.h:
            return
        if n > self.cap:  # more steps than the buffers hold: new ones from the state now
            o, p = self._o, self.p
            x, P = self._X[:, o:o + p].copy(), self._PB[:, o:o + p, o:o + p].copy()
            grow = max(n, 2 * self.cap) - self.h
            self._start(x, P, grow)
            for name in ("mean", "var", "dvar"):
                old = getattr(self, name)
                new = np.empty((self.cap, 6))
                new[:self.h] = old[:self.h]
                setattr(self, name, new)
        a, s2, p = self.a, self.s2, self.p
        X, PB = self._X, self._PB
        o = self._o
        for h in range(self.h, n):
            new = _einsum("dp,dp->d", a, X[:, o:o + p])
            aP = _einsum("dp,dpq->dq", a, PB[:, o:o + p, o:o + p])  # (6, p): a' P
            aPa = _einsum("dq,dq->d", aP, a)
            o -= 1
            _tape_step(X, PB, o, new, aP, aPa, s2, self.mean, self.var, self.dvar, h)
        self._o, self.h = o, n


@njit(cache=True)
def _tape_step(X, PB, o, new, aP, aPa, s2, mean, var, dvar, h):
    """`_ForecastTape.run`'s writes of step h, in place: the new state's first element
    X[:, o] = new, its covariance's first row and column PB[:, o, o+1:o+p] = PB[:,
    o+1:o+p, o] = aP[:, :-1] and corner top = aPa + s2, and the step's rows: mean = new, var
    = top, dvar = (P_00 + P_11) - 2 P_01 (top when p = 1)."""
    nd, p = aP.shape
    for d in range(nd):
        top = aPa[d] + s2[d]
        X[d, o] = new[d]
        for j in range(p - 1):
            PB[d, o, o + 1 + j] = aP[d, j]
            PB[d, o + 1 + j, o] = aP[d, j]
        PB[d, o, o] = top
        mean[h, d] = new[d]
        var[h, d] = top
        if p > 1:
            dvar[h, d] = PB[d, o, o] + PB[d, o + 1, o + 1] - 2.0 * PB[d, o, o + 1]
        else:
            dvar[h, d] = top


@njit(cache=True)
def _slopes_compiled(v, dt):
    """`_slopes` compiled, its operations in the same order (for the two or more points of a
    forecast's knots)."""
    n, nd = v.shape
    d = np.empty_like(v)
    for j in range(nd):
        if n > 2:
            d[1, j] = (v[2, j] - v[0, j]) / (2.0 * dt)
            d[n - 2, j] = (v[n - 1, j] - v[n - 3, j]) / (2.0 * dt)
            a, b, c = -1.5 / dt, 2.0 / dt, -0.5 / dt
            d[0, j] = a * v[0, j] + b * v[1, j] + c * v[2, j]
            a, b, c = 0.5 / dt, -2.0 / dt, 1.5 / dt
            d[n - 1, j] = a * v[n - 3, j] + b * v[n - 2, j] + c * v[n - 1, j]
        else:
            d[0, j] = (v[1, j] - v[0, j]) / dt
            d[n - 1, j] = (v[n - 1, j] - v[n - 2, j]) / dt
        if n >= 5:
            for i in range(2, n - 2):
                d[i, j] = (v[i - 2, j] - 8.0 * v[i - 1, j] + 8.0 * v[i + 1, j]
                           - v[i + 2, j]) / (12.0 * dt)
    return d


@njit(cache=True)
def _forecast_knots(x0, P0, mu, mean, var, dvar, n_steps, n_hist, t_state, dt):
    """The tail of `ARPredictor._forecast_base_reference` in one compiled call, its floats in
    the same order: the knots' times (the newest n_hist filtered bins and the n_steps
    forecasts), their values (+ mu) and slopes, the horizons in steps and the standard
    deviations of the pose and of the rate per horizon (mean, var, dvar: the forecasts'
    rows, `_ForecastTape`)."""
    nd, p = x0.shape
    ng = n_hist + n_steps
    grid = np.empty(ng)
    vals = np.empty((ng, nd))
    for k in range(n_hist):
        grid[k] = t_state - dt * float(n_hist - 1 - k)
        for j in range(nd):
            vals[k, j] = x0[j, n_hist - 1 - k] + mu[j]
    for i in range(n_steps):
        grid[n_hist + i] = t_state + dt * float(i + 1)
        for j in range(nd):
            vals[n_hist + i, j] = mean[i, j] + mu[j]
    steps = np.empty(n_steps + 1)
    sd_pose = np.empty((n_steps + 1, nd))
    sd_rate = np.empty((n_steps + 1, nd))
    for k in range(n_steps + 1):
        steps[k] = float(k)
    for j in range(nd):
        v0 = P0[j, 0, 0]
        d0 = (P0[j, 0, 0] + P0[j, 1, 1] - 2.0 * P0[j, 0, 1]) if p > 1 else v0
        sd_pose[0, j] = np.sqrt(v0)
        sd_rate[0, j] = np.sqrt(d0) / dt
        for i in range(n_steps):
            sd_pose[i + 1, j] = np.sqrt(var[i, j])
            sd_rate[i + 1, j] = np.sqrt(dvar[i, j]) / dt
    return grid, vals, _slopes_compiled(vals, dt), steps, sd_pose, sd_rate


@njit(cache=True)
def _rel_kf_update(x, P, acc, mu):
    """`_kf_update` with bin measurements from other sources, acc (2, 6): sums of w y and of
    w per DOF; z = np.where(has, acc_0 / acc_1, mu + x_0), r = np.where(has, 1 / acc_1, inf),
    has = acc_1 > 0, elementwise."""
    nd = x.shape[0]
    z = np.empty(nd)
    r = np.empty(nd)
    for d in range(nd):
        if acc[1, d] > 0:
            z[d] = acc[0, d] / acc[1, d]
            r[d] = 1.0 / acc[1, d]
        else:
            z[d] = mu[d] + x[d, 0]
            r[d] = np.inf
    return _kf_update(x, P, z, r, mu)


def _kf_update_reference(x, P, z, r, mu):
    """What `_kf_update` computes, in numpy (its first form): the measurement z = mu + x_0 +
    noise(r) per DOF, the covariance symmetrised."""
    nu = z - mu - x[:, 0]
    S = P[:, 0, 0] + r
    Kg = P[:, :, 0] / S[:, None]
    x = x + Kg * nu[:, None]
    P = P - Kg[:, :, None] * P[:, None, 0, :]
    return x, 0.5 * (P + P.transpose(0, 2, 1))


@njit(cache=True)
def _kf_update(x, P, z, r, mu):
    """`_kf_update_reference` compiled, elementwise in the same order: per DOF the
    innovation nu = (z - mu) - x_0, S = P_00 + r, the gain K = P_:0 / S, x + K nu and
    0.5 ((P - K P_0:) + (P - K P_0:)')."""
    nd, p = x.shape
    xn = np.empty((nd, p))
    Pn = np.empty((nd, p, p))
    k = np.empty(p)
    for d in range(nd):
        nu = z[d] - mu[d] - x[d, 0]
        S = P[d, 0, 0] + r[d]
        for i in range(p):
            k[i] = P[d, i, 0] / S
            xn[d, i] = x[d, i] + k[i] * nu
        for i in range(p):
            for j in range(i, p):
                u = P[d, i, j] - k[i] * P[d, 0, j]
                w = P[d, j, i] - k[j] * P[d, 0, i]
                Pn[d, i, j] = 0.5 * (u + w)
                Pn[d, j, i] = 0.5 * (w + u)
    return xn, Pn


def _spline_and_std_reference(grid, vals, slopes, t, hz, steps, sd_pose, sd_rate):
    """What `_spline_and_std` computes, in scipy and numpy: the cubic Hermite spline through
    (grid, vals) with `slopes` (extrapolated), its value and first two derivatives at t, and
    the standard deviations sd_pose at `steps` and sd_rate at `steps - 0.5`, interpolated
    linearly at the horizons hz (ends held)."""
    spline = CubicHermiteSpline(grid, vals, slopes, axis=0, extrapolate=True)
    pose_std = np.column_stack([np.interp(hz, steps, sd_pose[:, j]) for j in range(6)])
    rate_std = np.column_stack([np.interp(hz, steps - 0.5, sd_rate[:, j]) for j in range(6)])
    return spline(t), spline(t, 1), spline(t, 2), pose_std, rate_std


@njit(cache=True)
def _last_at_or_before(xp, x, hi):
    """The largest i <= hi with xp[i] <= x (0 if there is none), by bisection."""
    lo = 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(cache=True)
def _interp_at(x, xp, fp, j):
    """np.interp(x, xp, fp[:, j]) for one x, bit for bit (numpy's search, its formula and its
    branches: ends held, a grid point's value exact, the other side tried on a NaN)."""
    n = xp.shape[0]
    if x > xp[n - 1]:
        return fp[n - 1, j]
    if x < xp[0]:
        return fp[0, j]
    lo = _last_at_or_before(xp, x, n - 1)
    if lo == n - 1 or xp[lo] == x:
        return fp[lo, j]
    slope = (fp[lo + 1, j] - fp[lo, j]) / (xp[lo + 1] - xp[lo])
    r = slope * (x - xp[lo]) + fp[lo, j]
    if math.isnan(r):
        r = slope * (x - xp[lo + 1]) + fp[lo + 1, j]
        if math.isnan(r) and fp[lo, j] == fp[lo + 1, j]:
            r = fp[lo, j]
    return r


@njit(cache=True)
def _spline_and_std(grid, vals, slopes, t, hz, steps, sd_pose, sd_rate):
    """`_spline_and_std_reference` compiled, bit for bit: scipy's CubicHermiteSpline
    coefficients (c0 s^3 + c1 s^2 + c2 s + c3 on each interval) evaluated as its PPoly does
    (interval by the last breakpoint at or before t, clamped to the ends; the sum taken from
    the constant term up, powers of s accumulated), and numpy's interp per column."""
    nt, nd, ng = t.shape[0], vals.shape[1], grid.shape[0]
    pose = np.empty((nt, nd))
    rate = np.empty((nt, nd))
    acc = np.empty((nt, nd))
    pose_std = np.empty((nt, nd))
    rate_std = np.empty((nt, nd))
    half = steps - 0.5
    for a in range(nt):
        x = t[a]
        i = _last_at_or_before(grid, x, ng - 2)  # its interval (0 before the first)
        h = grid[i + 1] - grid[i]
        s = x - grid[i]
        s2 = s * s
        for j in range(nd):
            slope = (vals[i + 1, j] - vals[i, j]) / h
            tt = (slopes[i, j] + slopes[i + 1, j] - 2.0 * slope) / h
            c0 = tt / h
            c1 = (slope - slopes[i, j]) / h - tt
            c2 = slopes[i, j]
            c3 = vals[i, j]
            pose[a, j] = ((0.0 + c3 * 1.0 * 1.0) + c2 * s * 1.0) + c1 * s2 * 1.0 + c0 * (
                s2 * s) * 1.0
            rate[a, j] = ((0.0 + c2 * 1.0 * 1.0) + c1 * s * 2.0) + c0 * s2 * 3.0
            acc[a, j] = (0.0 + c1 * 1.0 * 2.0) + c0 * s * 6.0
            pose_std[a, j] = _interp_at(hz[a], steps, sd_pose, j)
            rate_std[a, j] = _interp_at(hz[a], half, sd_rate, j)
    return pose, rate, acc, pose_std, rate_std


@njit(cache=True)
def _prediction_rows(grid, vals, slopes, t, t_state, dt, n_steps, steps, sd_pose, sd_rate):
    """`_spline_and_std` at the horizons hz = np.clip((t - t_state) / dt, 0, n_steps) in
    grid steps, the horizons computed here as numpy computes them (the difference, the
    quotient, then the clip's max and min: t is finite): `ARPredictor.predict`'s one
    compiled call."""
    nt = t.shape[0]
    hz = np.empty(nt)
    hi = float(n_steps)
    for a in range(nt):
        h = (t[a] - t_state) / dt
        h = h if h > 0.0 else 0.0
        hz[a] = h if h < hi else hi
    return _spline_and_std(grid, vals, slopes, t, hz, steps, sd_pose, sd_rate)
