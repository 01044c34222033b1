"""The deck's velocity as the pilot knows it, and its helicopter-relative drift.

The observation's deck took its velocity from the deck predictor's nowcast at the tick, and
the helicopter's velocity relative to the pad is the filter's velocity minus the deck's. Two
pieces make that relative velocity better, each fed only what the pilot has at the tick:

`AveragedForecast`: the pad's velocity at t as the mean of the predictor's forecasts of it
made over the last second, one per new link message. The `ar` nowcast's velocity jumps when
a message opens a new half-second bin (the bin's first messages move its newest value; on
eq. 6.1's deck the largest axis by 1.5-1.8 cm/s in the median, up to 8, against 0.4-0.6 at
the bin's other messages), so its error is resampled every half second; forecasts made at
different fillings of the bin err partly independently.

`RelativeVelocityFilter`: what is left drifts over seconds (the heave rate off by 2-3 cm/s for
seconds at a time on eq. 6.1's deck, the filter's horizontal velocity by 1-2 cm/s), and the
pilot's relative readings measure where the helicopter is relative to the pad: the RTK
baseline to the ship's antenna (10 Hz, 2 / 2 / 4 cm) and the laser altimeter's range to the
deck plane (50 Hz, 2.5 cm). A six-state linear Kalman filter on r, the helicopter's CG
relative to the pad (NED), and b, the error of the modelled relative velocity u_model = v_est
- v_deck (the true relative velocity is u_model + b):

    r' = u_model + b,   b' = w,   w ~ N(0, q_b)   (b a random walk),

propagated at every tick with the tick's u_model and corrected by each reading at its time of
validity tv (latency compensated: r(tv) = r(t) - integral_tv^t u_model - (t - tv) b, the
integral kept over the last `history_s`):

- RTK: the baseline b_rtk = p_antenna - p_ship_antenna, so r = b_rtk + R_deck c_ship -
  R c_antenna (c_ship the ship's antenna in deck axes, c_antenna the helicopter's in body
  axes, the deck's and the helicopter's attitudes at tv as the pilot knows them); its noise
  the reading's covariance times `rtk_noise_scale`;
- altimeter: the beam from c_alt (body) along body +z meets the deck plane (normal n, the
  deck's third axis) at the range rho, so n . r = -rho (n . R e_z) - n . R c_alt; its noise
  the range's times (n . R e_z)^2; not used when the beam meets the plane at less than
  11.5 deg (n . R e_z < 0.2, as the EKF).

A reading whose normalised innovation exceeds `gate_sigma` sigmas per dimension is not used
(early in a flight the beam can miss the deck). The observation's deck velocity is then
v_deck - b.

Measured (`Onboard`, the 14 landings of Table 7.1, `--preset realistic`, the helicopter's
velocity relative to the pad over the last 2 s before touchdown): rms 0.021-0.045 m/s where
the nowcast gave 0.029-0.059 (9 of 14 rows within 0.05); the mean of the forecasts alone
0.019-0.047, the filter alone on the nowcast 0.028-0.049. Per axis on the nowcast's five worst
rows (dt_pf 0, 0.5, 1.0, 6.0, 6.5) 1.9-3.6 / 1.6-2.0 / 1.0-1.8 cm/s (x / y / z) where it gave
3.3-4.5 / 2.2-2.9 / 3.1-3.6: the heave rate gains most, from the altimeter; what is left is the
nowcast's error in x, which 10 Hz of 2 cm RTK cannot follow within the second it lasts. With
the sensors' seeds 1 and 2 the worst rows went from 0.047 and 0.067 to 0.035 and 0.046 m/s.
Tried on those rows and worse: a faster b (q_b 1e-4), a Gauss-Markov error of the nowcast's
velocity fed by the link's velocity messages (0.050-0.053 on the nowcast's five worst rows),
the forecasts' mean over 1.5 s (no better; a sea-state deck moves faster). Each landing is
the same bit for bit: the landing pilot flies on its predictor and its estimate, not on the
observation's deck. No truth enters.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from heli_mj._jit import njit
from heli_mj.errors import ConfigError
from heli_mj.estimation.ekf import ALTIMETER_MIN_COS


class AveragedForecast:
    """The deck's velocity at t as the mean of the deck predictor's forecasts of it made over
    the last `window_s` (one per new link message, `add`). Each forecast is kept on a grid of
    `step_s` over `window_s` ahead and read at t from the nearest grid point before it, moved
    by its acceleration (see the module docstring for why)."""

    def __init__(self, window_s: float = 1.0, step_s: float = 0.02, capacity: int = 64):
        for name, v in (("window_s", window_s), ("step_s", step_s)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ConfigError(f"AveragedForecast {name}={v!r} must be a number > 0")
        self.window_s = float(window_s)
        self.step_s = float(step_s)
        n = int(math.ceil(self.window_s / self.step_s)) + 2
        self.grid = self.step_s * np.arange(n)  # the horizons a forecast is kept at (s)
        self.key = None  # what the newest forecast was made from (e.g. the link's newest t)
        # the newest `capacity` forecasts, in a ring: when each was made (NaN: empty), its
        # velocities and accelerations on the grid (NaN accelerations: 0)
        c = int(capacity)
        if c < 1:
            raise ConfigError(f"AveragedForecast capacity={capacity!r} must be >= 1")
        self._t = np.full(c, np.nan)
        self._v = np.zeros((c, n, 3))
        self._a = np.zeros((c, n, 3))
        self._next = 0

    def __len__(self) -> int:
        return int(np.count_nonzero(np.isfinite(self._t)))

    def add(self, t: float, velocity: np.ndarray, acceleration: np.ndarray, key=None) -> None:
        """Keep the forecast made at t: `velocity`, `acceleration` (n, 3) at t + `grid` (over
        the oldest kept one when `capacity` are kept)."""
        k = self._next
        self._t[k] = float(t)
        self._v[k] = velocity
        a = self._a[k]
        a[:] = acceleration
        if not np.isfinite(a).all():
            np.nan_to_num(a, copy=False)
        self._next = (k + 1) % len(self._t)
        self.key = key

    def velocity(self, t: float) -> np.ndarray:
        """The mean at t of the forecasts made within `window_s` before t (NaN if none)."""
        out = np.empty(3)
        _mean_forecast(float(t), self.window_s, self.step_s, self._t, self._v, self._a,
                       self.grid, out)
        return out


class RelativeVelocityFilter:
    """r (helicopter CG relative to the pad, NED, m) and b (the error of the modelled relative
    velocity, m/s), see the module docstring. `ship_antenna_deck` and `antenna_body`: the RTK
    baseline's two antennas (deck axes from the pad point, body FRD from the CG, m);
    `altimeter_body`: the beam's origin (body FRD, m); `altimeter_std`, `rtk_std`: the range's
    and the baseline's noise (one number, or per NED axis) when a reading has no covariance
    (m); `q_bias`: b's random-walk intensity (m^2/s^3);
    `rtk_noise_scale`: the factor on the RTK reading's covariance; `gate_sigma`: the
    innovation gate; `init_position_std`, `init_bias_std`: the spreads of the start (m,
    m/s); `history_s`: how far back a reading's time of validity may lie (s)."""

    def __init__(self, ship_antenna_deck=(-3.0, 0.0, -3.0), antenna_body=(0.0, 0.0, 0.0),
                 altimeter_body=(0.0, 0.0, 0.1), altimeter_std: float = 0.025,
                 rtk_std=(0.02, 0.02, 0.04), q_bias: float = 1e-5,
                 rtk_noise_scale: float = 2.0, gate_sigma: float = 4.0,
                 init_position_std: float = 0.03, init_bias_std: float = 0.05,
                 history_s: float = 0.5):
        for name, v in (("altimeter_std", altimeter_std), ("q_bias", q_bias),
                        ("rtk_noise_scale", rtk_noise_scale), ("gate_sigma", gate_sigma),
                        ("init_position_std", init_position_std),
                        ("init_bias_std", init_bias_std), ("history_s", history_s)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ConfigError(f"RelativeVelocityFilter {name}={v!r} must be a number > 0")
        self.ship_antenna_deck = np.asarray(ship_antenna_deck, dtype=float)
        self.antenna_body = np.asarray(antenna_body, dtype=float)
        self.altimeter_body = np.asarray(altimeter_body, dtype=float)
        self.altimeter_var = float(altimeter_std) ** 2
        rtk = np.broadcast_to(np.asarray(rtk_std, dtype=float), (3,))
        if not (np.all(np.isfinite(rtk)) and np.all(rtk > 0)):
            raise ConfigError(f"RelativeVelocityFilter rtk_std={rtk_std!r} must be numbers > 0")
        self.rtk_cov = np.diag(rtk ** 2)
        self.q_bias = float(q_bias)
        self.rtk_noise_scale = float(rtk_noise_scale)
        self.gate2 = float(gate_sigma) ** 2
        self.P0 = np.diag([init_position_std ** 2] * 3 + [init_bias_std ** 2] * 3)
        self.history_s = float(history_s)
        self.s: np.ndarray | None = None  # (r, b)
        self.P: np.ndarray | None = None
        self.t: float | None = None
        self._u = np.zeros(3)  # the last tick's u_model
        self._S = np.zeros(3)  # integral of u_model since the start
        # (t, integral of u_model to t, R (helicopter), R_deck) of the recent ticks
        self._hist: deque = deque()
        self.rejected = 0  # readings the gate refused

    @property
    def ready(self) -> bool:
        return self.s is not None

    @property
    def position(self) -> np.ndarray:
        """r: the helicopter's CG relative to the pad (NED, m)."""
        return self.s[0:3].copy()

    @property
    def bias(self) -> np.ndarray:
        """b: the true relative velocity minus the modelled one (NED, m/s)."""
        return self.s[3:6].copy()

    def step(self, t: float, u_model: np.ndarray, r_model: np.ndarray, helicopter, deck,
             readings=()) -> np.ndarray:
        """Carry the filter to t on the last tick's u_model, then correct it with `readings`
        (`heli_mj.sensing.base.Measurement`s; those of kind "rtk" and "altimeter" are used).
        u_model: the modelled relative velocity at t (v_est - v_deck, NED m/s); r_model: the
        modelled relative position (p_est - p_deck), which starts the filter; `helicopter`
        and `deck`: the helicopter's and the deck's poses at t as the pilot knows them
        (anything with `R`, body -> NED: an `Estimate`, a `DeckState`), kept for the readings
        valid at t and read only when one needs them. Returns b."""
        t = float(t)
        if self.s is None:
            self.s = np.concatenate([np.asarray(r_model, dtype=float), np.zeros(3)])
            self.P = self.P0.copy()
        else:
            dt = t - self.t
            if dt > 0.0:
                # F = [[I, dt I], [0, I]], Q = diag(0, q_b dt I)
                _propagate(self.s, self.P, self._u, dt, self.q_bias)
                self._S = self._S + dt * self._u
        self.t = t
        self._u = np.asarray(u_model, dtype=float)
        h = self._hist
        h.append((t, self._S, helicopter, deck))
        while len(h) > 1 and h[1][0] <= t - self.history_s:
            h.popleft()
        for m in readings:
            if m.kind == "rtk" or m.kind == "altimeter":
                self._correct(m)
        return self.s[3:6].copy()

    def _at(self, tv: float):
        """The newest kept tick at or before tv (the oldest kept if none)."""
        for rec in reversed(self._hist):
            if rec[0] <= tv + 1e-9:
                return rec
        return self._hist[0]

    def _correct(self, m) -> None:
        t = self.t
        tv = float(m.t_valid)
        if tv < t - self.history_s:
            return
        _, S_tv, heli, deck = self._at(tv)
        R, Rd = heli.R, deck.R
        dl = max(t - tv, 0.0)
        s, P = self.s, self.P
        # r(tv) from the state at t: H = [I, -dl I]
        r_tv = s[0:3] - (self._S - S_tv) - dl * s[3:6]
        H = np.zeros((3, 6))
        for j in range(3):
            H[j, j], H[j, 3 + j] = 1.0, -dl
        if m.kind == "rtk":
            z = (np.asarray(m.value, dtype=float) + Rd @ self.ship_antenna_deck
                 - R @ self.antenna_body)
            y = z - r_tv
            Rm = (np.asarray(m.covariance, dtype=float) if m.covariance is not None
                  else self.rtk_cov) * self.rtk_noise_scale
        else:
            rho = float(m.value[0])
            n = Rd[:, 2]
            D = float(n @ R[:, 2])
            if not math.isfinite(rho) or D < ALTIMETER_MIN_COS:
                return
            var = (float(m.covariance[0, 0]) if m.covariance is not None
                   else self.altimeter_var)
            z = -rho * D - float(n @ (R @ self.altimeter_body))
            y = np.array([z - float(n @ r_tv)])
            H = (n @ H)[None, :]
            Rm = np.array([[var * D * D]])
        if not _update(s, P, H, y, Rm, self.gate2):
            self.rejected += 1


@njit(cache=True)
def _mean_forecast(t, window, step, ts, V, A, grid, out):
    """`AveragedForecast.velocity`: the mean over the forecasts k made in [t - window, t] of
    V[k, i] + A[k, i] (h - grid[i]), h = t - ts[k], i = min(floor(h / step), last); NaN if
    there is none."""
    ng = grid.shape[0]
    out[:] = 0.0
    n = 0
    for k in range(ts.shape[0]):
        tk = ts[k]
        if not (t - window <= tk <= t):  # NaN: an empty slot
            continue
        h = t - tk
        i = min(int(h / step), ng - 1)
        d = h - grid[i]
        for j in range(3):
            out[j] += V[k, i, j] + A[k, i, j] * d
        n += 1
    if n == 0:
        out[:] = np.nan
    else:
        for j in range(3):
            out[j] /= n


@njit(cache=True)
def _propagate(s, P, u, dt, q):
    """In place: s <- F s + dt (u, 0), P <- F P F^T + Q for F = [[I, dt I], [0, I]] and
    Q = diag(0, q dt I) (s = (r, b), r' = u + b, b a random walk)."""
    for j in range(3):
        s[j] += dt * (u[j] + s[3 + j])
    # P F^T, then F (P F^T): columns, then rows j += dt * row j + 3
    for i in range(6):
        for j in range(3):
            P[i, j] += dt * P[i, 3 + j]
    for j in range(3):
        for c in range(6):
            P[j, c] += dt * P[3 + j, c]
    for j in range(3):
        P[3 + j, 3 + j] += q * dt


@njit(cache=True)
def _update(s, P, H, y, R, gate2):
    """In place, the Kalman correction of (s, P) by y = z - H s (H (m, 6), R (m, m)) unless
    the normalised innovation y' S^-1 y exceeds gate2 m (then False): K = P H' S^-1, s += K y,
    P -= K H P, symmetrised."""
    PHt = P @ H.T.copy()
    Si = np.linalg.inv(H @ PHt + R)
    if y @ (Si @ y) > gate2 * y.shape[0]:
        return False
    K = PHt @ Si
    s += K @ y
    P -= K @ PHt.T.copy()
    for i in range(6):
        for j in range(i + 1, 6):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a
    return True
