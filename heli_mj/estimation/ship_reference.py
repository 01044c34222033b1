"""The deck as the helicopter knows it now: a smoothed fit of the ship data link's messages.

The EKF's RTK baseline (the ship's antenna), laser altimeter (the deck plane) and tag camera
(the tag's pose) each need the deck's pose at the measurement's time of validity. The helicopter
never sees the true deck: what it has are the ship's motion reference unit's messages
(`heli_mj.sensing.ship_link`: pad position, Euler angles, velocity and body rates, 25 Hz, 50 ms
late, 5 cm / 0.1 deg / 0.1 m/s noise). `ShipReference` is fed every message as it arrives
(`add`) and answers `state(t)` for any t near the newest message: per degree of freedom
(x, y, z, phi, theta, psi) a local weighted least-squares fit of a quadratic in (t_k - t) to
the values and the rates of the messages in a `window_s` window about t (the newest
`window_s` when t is within half a window of the newest message, so a time newer than the
newest message is extrapolated with the fitted rate and acceleration), each row weighted by
the link's stated noise (the Euler rates' from the body rates through Psi of eq. 2.19). The
fit's covariance (A^T W A)^-1 gives the standard deviation of the fitted pose at t (`std(t)`,
`covariance(t)`), which grows with the extrapolation; `Ekf` takes it into its RTK,
altimeter and vision corrections.

Its pad-position error is correlated over about half a window (fits a window apart share no
message): `Onboard` makes it a state of the filter (`EkfConfig.deck_error_std` from
`nominal_std`, `deck_error_tau_s` = `correlation_s`), and the filter counts every deck reading
within `correlation_s` as sharing the rest.

Why this rather than the deck predictor's estimate at t (measured, `heli-mj land`, dt_pf 0.5
and 6.5, the realistic preset): the predictor is also fed the pilot's relative readings
(`heli_mj.estimation.deck.relative`), residuals against this filter's own estimate, so a filter
referenced to it closes a loop through its own output; flown so, both landings were unsafe
(s_e 12-14 cm, v_norm 0.38-0.50). Against the true deck over 60-80 s of link (eq. 6.1's deck and
a sea-state deck), this fit is good to 1.6-1.8 cm and 0.03 deg and consistent with its sigma,
on either deck; the `ar` predictor fed the link alone, at the same times, to 0.7-1.0 cm on
eq. 6.1's sinusoids but 1.7-2.4 cm on the sea-state deck, at 1.2 ms a call.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np

from heli_mj._jit import inv_stack, njit
from heli_mj.errors import ConfigError
from heli_mj.model.dynamics import psi_matrix
from heli_mj.sensing.ship_link import ShipLinkConfig, ShipLinkMessage
from heli_mj.world.deck import DeckState, rows_state

try:  # np.einsum without its wrapper (np.einsum with optimize=False calls it as it is)
    from numpy._core._multiarray_umath import c_einsum as _einsum
except ImportError:  # pragma: no cover - another numpy layout
    _einsum = np.einsum
DEGREE = 2  # the local polynomial: pose, rate and acceleration at t (`_fit` is written for 2)
_NP = DEGREE + 1


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


class ShipReference:
    """The deck's pose from the ship data link (see the module docstring). `link`: the
    link's config (its noise figures weight the fit); `window_s`: the span of messages a fit
    uses (s); `keep_s`: how long messages are kept (s)."""

    def __init__(self, link: ShipLinkConfig | None = None, window_s: float = 0.4,
                 keep_s: float = 3.0):
        if not (isinstance(window_s, int | float) and math.isfinite(window_s)
                and window_s > 0):
            raise ConfigError(f"ShipReference window_s={window_s!r} must be a number > 0 (s)")
        if not (isinstance(keep_s, int | float) and math.isfinite(keep_s)
                and keep_s >= window_s):
            raise ConfigError(f"ShipReference keep_s={keep_s!r} must be >= window_s "
                              f"({window_s} s)")
        self.link = link if link is not None else ShipLinkConfig()
        self.window_s = float(window_s)
        # the integral time scale of the fit's error: fits a window apart share no message
        # (their errors are independent) and the correlation falls about linearly in between
        # (measured on eq. 6.1's deck with a 0.5 s window: 0.36-0.43 at 0.25 s, 0 at 0.5 s)
        self.correlation_s = 0.5 * self.window_s
        self.keep_s = float(keep_s)
        self._w_pose = 1.0 / np.maximum(np.concatenate(
            [self.link.position_std_m, self.link.euler_std_rad]), 1e-9) ** 2
        self._omega_var = np.asarray(self.link.omega_std_radps, dtype=float) ** 2
        self._vel_var = np.asarray(self.link.velocity_std_mps, dtype=float) ** 2
        self._msgs: deque[ShipLinkMessage] = deque()
        self._times: deque[float] = deque()
        # per message its (pose, rates) row (x, y, z, phi, theta, psi, their rates), and the
        # kept messages as arrays, built once per message (a fit is asked at every tick)
        self._rows: deque[np.ndarray] = deque()
        # per message the weights of its rate rows (they depend on its attitude alone)
        self._w_rates: deque[np.ndarray] = deque()
        # the kept messages' times (array and list), rows and whether they are in time order
        self._block: tuple[np.ndarray, list[float], np.ndarray, bool] | None = None
        self._cache: dict[float, tuple[DeckState, np.ndarray]] = {}
        self.n_messages = 0

    @property
    def ready(self) -> bool:
        """Enough messages for a fit (at least the polynomial's coefficients' worth)."""
        return len(self._msgs) >= _NP

    @property
    def t_newest(self) -> float:
        return self._times[-1] if self._times else -math.inf

    def add(self, msg: ShipLinkMessage) -> None:
        """One message as it arrives (in order of arrival, as the link delivers them)."""
        self._msgs.append(msg)
        self._times.append(float(msg.t_valid))
        row = np.concatenate([msg.position, msg.euler, msg.velocity, msg.euler_rate])
        self._rows.append(row)
        # the Euler rates' noise: Psi (eq. 2.19) of the message's attitude times the body
        # rates'
        Psi = psi_matrix(row[3:6])
        self._w_rates.append(1.0 / np.maximum(np.concatenate(
            [self._vel_var, (Psi * Psi) @ self._omega_var]), 1e-18))
        self.n_messages += 1
        while self._times and self._times[0] < self._times[-1] - self.keep_s:
            self._times.popleft()
            self._msgs.popleft()
            self._rows.popleft()
            self._w_rates.popleft()
        self._cache.clear()
        self._block = None

    def state(self, t: float) -> DeckState:
        """The fitted deck state at t (pose, rates and accelerations: the quadratic's)."""
        return self._fit(float(t))[0]

    def std(self, t: float) -> np.ndarray:
        """(6,) standard deviation of the fitted pose at t: (x, y, z) m, (phi, theta, psi)
        rad."""
        return np.sqrt(self._fit(float(t))[1])

    def covariance(self, t: float) -> np.ndarray:
        """6 x 6 covariance of the fitted (pad position, Euler angles) at t (diagonal: the
        degrees of freedom are fitted apart)."""
        return np.diag(self._fit(float(t))[1])

    def nominal_std(self, lag_s: float = 0.0) -> np.ndarray:
        """(6,) standard deviation of a fit over a full window of the link's messages, at
        `lag_s` after the newest (the link's noise alone: what the fit gives in steady
        state)."""
        ref = ShipReference(self.link, self.window_s, self.keep_s)
        rate = self.link.rate_hz
        n = int(math.floor(self.window_s * rate + 1e-9)) + 1
        z = np.zeros(3)
        for k in range(n):
            ref.add(ShipLinkMessage(t_valid=k / rate, t_arrival=k / rate, position=z,
                                    euler=z, velocity=z, omega=z))
        return ref.std((n - 1) / rate + lag_s)

    def _fit(self, t: float) -> tuple[DeckState, np.ndarray]:
        key = round(t, 9)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if not self.ready:
            raise ConfigError(f"ShipReference has {len(self._msgs)} ship data-link messages, "
                              f"needs {_NP} before the deck can be referenced (t = {t:.3f} s)")
        W = self.window_s
        newest = self._times[-1]
        lo = min(t - 0.5 * W, newest - W)
        hi = max(t + 0.5 * W, lo + W)
        if self._block is None:
            tl = list(self._times)
            self._block = (np.array(tl), tl, np.array(self._rows),
                           all(a <= b for a, b in zip(tl, tl[1:], strict=False)))
        times, tl, rows, ordered = self._block
        if ordered:  # the messages in [lo, hi]: one slice
            i0, i1 = bisect.bisect_left(tl, lo), bisect.bisect_right(tl, hi)
            if i1 - i0 < _NP:  # far from every message: the newest ones
                i0, i1 = len(tl) - _NP, len(tl)
            t_sel, r_sel = times[i0:i1], rows[i0:i1]
            w_rate = self._w_rates[i1 - 1]
        else:
            idx = np.flatnonzero((times >= lo) & (times <= hi))
            if len(idx) < _NP:
                idx = np.arange(len(times))[-_NP:]
            t_sel, r_sel = times[idx], rows[idx]
            w_rate = self._w_rates[int(idx[-1])]
        # the selected rows, yaw continuous about the newest, and the design matrices of the
        # quadratic c0 + c1 tau + c2 tau^2 (1, tau, tau^2, as np.vander) and of its
        # derivative (0, 1, 2 tau), tau = t_k - t
        sel, Ap, Av = _fit_rows(t_sel, r_sel, t)
        pose = sel[:, 0:6]
        rate = sel[:, 6:12]
        # w_rate: the newest message's rate weights (`add`)
        Gp, Gv = Ap.T @ Ap, Av.T @ Av
        bp, bv = Ap.T @ pose, Av.T @ rate  # (3, 6)
        # the weighted normal equations per degree of freedom: N (6, 3, 3), rhs (3, 6)
        N, rhs = _normal_equations(self._w_pose, w_rate, Gp, Gv, bp, bv)
        cov = inv_stack(N)  # the fit's covariance per degree of freedom (np.linalg.inv)
        c = _einsum("dij,jd->di", cov, rhs)  # (6, 3) coefficients
        # the state's rows (position, Euler angles, their rates and accelerations) and the
        # pose's variance
        rows_out, var = _fit_state(c, cov)
        out = (rows_state(t, rows_out), var)
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[key] = out
        return out


@njit(cache=True)
def _fit_rows(t_sel, r_sel, t):
    """The fit's rows (a copy of r_sel, its yaw (column 5) continuous about the newest row's:
    psi_ref + _wrap(psi - psi_ref)) and its design matrices at tau = t_sel - t: Ap = (1, tau,
    tau^2), Av = (0, 1, 2 tau); the floats of `ShipReference._fit`'s first form, in the same
    order."""
    n, m = r_sel.shape
    sel = np.empty((n, m))
    Ap = np.empty((n, _NP))
    Av = np.empty((n, _NP))
    ref_psi = r_sel[n - 1, 5]
    two_pi = 2.0 * math.pi
    for k in range(n):
        for j in range(m):
            sel[k, j] = r_sel[k, j]
        sel[k, 5] = ref_psi + (((r_sel[k, 5] - ref_psi) + math.pi) % two_pi - math.pi)
        tau = t_sel[k] - t
        Ap[k, 0] = 1.0
        Ap[k, 1] = tau
        Ap[k, 2] = tau * tau
        Av[k, 0] = 0.0
        Av[k, 1] = 1.0
        Av[k, 2] = 2.0 * tau
    return sel, Ap, Av


@njit(cache=True)
def _normal_equations(w_pose, w_rate, Gp, Gv, bp, bv):
    """N[d] = w_pose[d] Gp + w_rate[d] Gv (6, 3, 3) and rhs[:, d] = w_pose[d] bp[:, d] +
    w_rate[d] bv[:, d] (3, 6), elementwise as numpy's broadcasts compute them."""
    nd = w_pose.shape[0]
    N = np.empty((nd, _NP, _NP))
    rhs = np.empty((_NP, nd))
    for d in range(nd):
        for i in range(_NP):
            for j in range(_NP):
                N[d, i, j] = w_pose[d] * Gp[i, j] + w_rate[d] * Gv[i, j]
            rhs[i, d] = w_pose[d] * bp[i, d] + w_rate[d] * bv[i, d]
    return N, rhs


@njit(cache=True)
def _fit_state(c, cov):
    """The fitted state from the coefficients c (6, 3), as the rows of a (6, 3) array:
    position, Euler angles, their rates (c0, c1 of the first and last three degrees of
    freedom), their accelerations (2 c2); and the pose's variance cov[:, 0, 0]."""
    out = np.empty((6, 3))
    for j in range(3):
        out[0, j] = c[j, 0]
        out[1, j] = c[3 + j, 0]
        out[2, j] = c[j, 1]
        out[3, j] = c[3 + j, 1]
        out[4, j] = 2.0 * c[j, 2]
        out[5, j] = 2.0 * c[3 + j, 2]
    var = np.empty(c.shape[0])
    for d in range(c.shape[0]):
        var[d] = cov[d, 0, 0]
    return out, var
