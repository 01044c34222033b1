"""Delay and lag margins of the cascade, by breaking its linear loop at the rotor inputs.
Pure numpy/scipy.

The loop: the exact linearization at hover (4.4.1, eq. 4.44-4.46) and the cascade's linear
control law (translational LQR with its integrator, pole-placed attitude law, the
differentiated rate references of 4.3.6), assembled as in `heli_mj.control.analysis`
(the eq. 5.10 closed loop). Broken at the plant input u = (a, b, T_M, T_T), it is a 4 x 4
transfer T(s) from the inputs the plant receives to the inputs the controller sends; the
closed loop is u = T(s) u, and L(s) = -T(s) is the loop transfer in the negative-feedback
convention (closed loop stable iff det(I + L) has no right-half-plane zeros, given the
open-loop poles).

- Loop at a time: channel i open, the other three closed; L_i's gain crossovers, the phase
  margin PM = 180 deg + arg L_i(j w_c) at each, and the delay margin min over crossovers of
  PM / w_c (PM taken in [0, 360) deg): the smallest delay on that one channel that makes the
  loop unstable.
- Disk margin (balanced, Seiler, Packard & Gahinet, "An introduction to disk margins", IEEE
  Control Systems 2020): alpha = 1 / max_w ||S - I/2||, S = (I + L)^-1, per channel and for
  all four inputs perturbed at once (the MIMO figure uses a diagonally scaled maximum singular
  value, an upper bound of mu, so the MIMO alpha is a guaranteed lower bound). A disk margin
  alpha tolerates gains in [(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)] and phase
  changes up to 2 atan(alpha/2), on every channel at once for the MIMO figure.
- Critical delay: the smallest transport delay, the same on the chosen channels, that makes the
  closed loop unstable: by closed-loop eigenvalues with the delay as a Pade approximant, and,
  exactly, by the eigenvalues of the loop discretised at a step h with the delay as a shift
  register of whole steps.
- Lag margin: the largest first-order lag 1 / (tau s + 1) on the chosen channels (by default
  the tip-path plane's, a and b) that keeps the loop stable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, matrix_balance
from scipy.optimize import brentq
from scipy.signal import tf2ss

from heli_mj.control.analysis import cascade_closed_loop
from heli_mj.control.cascade import CascadeConfig
from heli_mj.model.params import HeliParams
from heli_mj.model.trim import linearize_at_trim

CHANNELS = ("a", "b", "T_M", "T_T")
PLANT = slice(3, 15)  # plant states in analysis.cascade_closed_loop's z = (xi, dx, x_diff)


@dataclass(frozen=True)
class BrokenLoop:
    """The cascade broken at the plant input: x' = A x + B u_in, u_out = C x (no feedthrough),
    x = (plant dx (12), controller states: integral of e (3), differentiator (6))."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @property
    def closed(self) -> np.ndarray:
        return self.A + self.B @ self.C

    def transfer(self, omega: np.ndarray) -> np.ndarray:
        """T(j w) for each w: array (len(omega), 4, 4)."""
        n = self.A.shape[0]
        w = np.asarray(omega, dtype=float)
        M = 1j * w[:, None, None] * np.eye(n) - self.A
        X = np.linalg.solve(M, np.broadcast_to(self.B, (len(w), *self.B.shape)))
        return self.C @ X


def broken_loop(params: HeliParams, config: CascadeConfig | None = None) -> BrokenLoop:
    """Break the eq. 5.10 closed loop of `analysis.cascade_closed_loop` at the plant input.

    The closed loop's plant rows are A dx + B dU z; dU (the linear control law on z) is
    recovered from them by least squares on the full-rank B (exact up to rounding)."""
    A, B, _ = linearize_at_trim(params)
    Acl = cascade_closed_loop(params, True, config)
    n = Acl.shape[0]
    R = Acl[PLANT].copy()
    R[:, PLANT] -= A
    dU, *_ = np.linalg.lstsq(B, R, rcond=None)
    ctrl = np.r_[0:3, 15:n]
    plant = np.r_[3:15]
    order = np.r_[plant, ctrl]
    nx = len(order)
    A_ol = np.zeros((nx, nx))
    A_ol[:12, :12] = A
    A_ol[12:, :] = Acl[np.ix_(ctrl, order)]  # the controller's states follow dx and their own
    B_ol = np.zeros((nx, 4))
    B_ol[:12] = B
    C_ol = dU[:, order]
    return BrokenLoop(A_ol, B_ol, C_ol)


def with_input_lag(loop: BrokenLoop, tau: float, channels: Sequence[int] = (0, 1)
                   ) -> BrokenLoop:
    """The same loop with a first-order lag 1 / (tau s + 1) in front of the plant on
    `channels` (the tip-path plane's): the break stays at the lag's input, so the margins
    are those of the loop with the lagging rotor."""
    if tau <= 0:
        return loop
    ch = list(channels)
    n, m = loop.A.shape[0], len(ch)
    A = np.zeros((n + m, n + m))
    A[:n, :n] = loop.A
    B = np.zeros((n + m, 4))
    free = [i for i in range(4) if i not in ch]
    B[:n, free] = loop.B[:, free]
    A[:n, n:] = loop.B[:, ch]  # the plant receives the lag's output
    A[n:, n:] = -np.eye(m) / tau
    B[n + np.arange(m), ch] = 1.0 / tau
    C = np.hstack([loop.C, np.zeros((4, m))])
    return BrokenLoop(A, B, C)


def _other_channels_closed(loop: BrokenLoop, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    others = [j for j in range(4) if j != i]
    A = loop.A + loop.B[:, others] @ loop.C[others]
    return A, loop.B[:, [i]], loop.C[[i]]


def siso_loop(loop: BrokenLoop, i: int, omega: np.ndarray) -> np.ndarray:
    """L_i(j w) = -T_ii(j w) with the other three channels closed."""
    A, B, C = _other_channels_closed(loop, i)
    n = A.shape[0]
    w = np.asarray(omega, dtype=float)
    M = 1j * w[:, None, None] * np.eye(n) - A
    X = np.linalg.solve(M, np.broadcast_to(B, (len(w), *B.shape)))
    return -(C @ X)[:, 0, 0]


@dataclass(frozen=True)
class Crossover:
    omega: float  # rad/s, |L| = 1
    phase_margin_deg: float  # 180 + arg L, in (-180, 180]
    delay_margin: float  # s, (PM mod 360 deg) / omega


@dataclass(frozen=True)
class ChannelMargins:
    channel: str
    crossovers: tuple[Crossover, ...]
    delay_margin: float  # s, the smallest over the crossovers (inf: no crossover)
    disk_margin: float  # alpha

    @property
    def critical_crossover(self) -> Crossover | None:
        return min(self.crossovers, key=lambda c: c.delay_margin, default=None)


OMEGA = np.logspace(-3, 3, 6001)  # rad/s


def _crossovers(f, omega: np.ndarray) -> list[Crossover]:
    """Gain crossovers of the SISO frequency response f(w), refined by brentq on log|L|."""
    mag = np.log(np.abs(f(omega)))
    out = []
    for k in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
        lo, hi = math.log(omega[k]), math.log(omega[k + 1])
        lw = brentq(lambda x: math.log(abs(f(np.array([math.exp(x)]))[0])), lo, hi,
                    xtol=1e-12)
        wc = math.exp(lw)
        ph = float(np.angle(f(np.array([wc]))[0]))
        pm = (ph + math.pi + math.pi) % (2 * math.pi) - math.pi  # 180 deg + arg L, wrapped
        out.append(Crossover(wc, math.degrees(pm), (pm % (2 * math.pi)) / wc))
    return out


def _disk(S_minus_half: np.ndarray) -> float:
    """1 / max over frequency of |S - 1/2| (SISO)."""
    return float(1.0 / np.max(np.abs(S_minus_half)))


def channel_margins(loop: BrokenLoop, omega: np.ndarray = OMEGA) -> list[ChannelMargins]:
    """Loop-at-a-time margins of the four rotor inputs."""
    out = []
    for i, name in enumerate(CHANNELS):
        def f(w, i=i):
            return siso_loop(loop, i, w)
        L = f(omega)
        cross = tuple(_crossovers(f, omega))
        dm = min((c.delay_margin for c in cross), default=math.inf)
        out.append(ChannelMargins(name, cross, dm, _disk(1.0 / (1.0 + L) - 0.5)))
    return out


def mimo_disk_margin(loop: BrokenLoop, omega: np.ndarray = OMEGA) -> float:
    """Balanced disk margin for simultaneous perturbations of all four inputs: 1 / max_w of
    min_D sigma_max(D (S - I/2) D^-1), D diagonal from Osborne balancing of |S - I/2| (a
    guaranteed lower bound of the true multi-loop disk margin)."""
    T = loop.transfer(omega)
    I = np.eye(4)
    worst = 0.0
    for Tk in T:
        M = np.linalg.inv(I - Tk) - 0.5 * I  # S - I/2 with L = -T
        _, (s, _) = matrix_balance(np.abs(M), permute=False, separate=True)
        d = s.astype(float)
        Ms = M * d[None, :] / d[:, None]  # D^-1 M D, D = diag(d)
        worst = max(worst, float(np.linalg.svd(Ms, compute_uv=False)[0]))
    return 1.0 / worst


def disk_gain_phase(alpha: float) -> tuple[float, float, float]:
    """(lowest gain, highest gain, phase in deg) a balanced disk margin alpha tolerates."""
    phase = math.degrees(2 * math.atan(alpha / 2))
    if alpha >= 2:
        return 0.0, math.inf, phase
    return (1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2), phase


# -- inserting linear blocks between the controller and the plant ------------------------------
def pade(delay: float, order: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space (A, B, C, D) of the [order/order] Pade approximant of exp(-delay s)."""
    if delay == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    n = order
    f = math.factorial
    c = [f(2 * n - k) * f(n) / (f(2 * n) * f(k) * f(n - k)) for k in range(n + 1)]
    num = [(-1) ** k * c[k] * delay**k for k in range(n + 1)][::-1]
    den = [c[k] * delay**k for k in range(n + 1)][::-1]
    return tf2ss(num, den)


def first_order_lag(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of 1 / (tau s + 1)."""
    if tau == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    return (np.array([[-1.0 / tau]]), np.array([[1.0 / tau]]), np.array([[1.0]]),
            np.zeros((1, 1)))


def _series(g1, g2):
    """g2 after g1 (SISO state spaces)."""
    A1, B1, C1, D1 = g1
    A2, B2, C2, D2 = g2
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = B2 @ C1
    A[n1:, n1:] = A2
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def closed_loop_with(loop: BrokenLoop, blocks: dict[int, tuple]) -> np.ndarray:
    """Closed-loop matrix with SISO blocks (A, B, C, D) between the controller's output and
    the plant's input on the given channels: u_in,i = G_i(s) u_out,i."""
    A0, B0, C0 = loop.A, loop.B, loop.C
    n0 = A0.shape[0]
    sizes = {i: blocks[i][0].shape[0] for i in blocks}
    n = n0 + sum(sizes.values())
    Acl = np.zeros((n, n))
    Acl[:n0, :n0] = A0
    k = n0
    for i in range(4):
        if i not in blocks:
            Acl[:n0, :n0] += np.outer(B0[:, i], C0[i])
            continue
        Ab, Bb, Cb, Db = blocks[i]
        m = sizes[i]
        # u_in = Cb xb + Db u_out, xb' = Ab xb + Bb u_out, u_out = C0 x
        Acl[:n0, :n0] += float(Db[0, 0]) * np.outer(B0[:, i], C0[i])
        Acl[:n0, k:k + m] = np.outer(B0[:, i], Cb[0])
        Acl[k:k + m, :n0] = np.outer(Bb[:, 0], C0[i])
        Acl[k:k + m, k:k + m] = Ab
        k += m
    return Acl


def max_real(Acl: np.ndarray) -> float:
    return float(np.linalg.eigvals(Acl).real.max())


def _first_unstable(stable, lo: float, hi: float, step: float, tol: float) -> float:
    """Smallest x in (lo, hi] where stable(x) is False (scan, then bisection); inf if none."""
    x = lo
    while x < hi:
        nxt = min(x + step, hi)
        if not stable(nxt):
            a, b = x, nxt
            while b - a > tol:
                m = 0.5 * (a + b)
                a, b = (m, b) if stable(m) else (a, m)
            return 0.5 * (a + b)
        x = nxt
    return math.inf


def critical_delay(
    loop: BrokenLoop, channels: Sequence[int] = (0, 1, 2, 3), *, lag: float = 0.0,
    lag_channels: Sequence[int] = (0, 1), order: int = 8, max_delay: float = 1.0,
) -> float:
    """The smallest transport delay (s) on `channels` that destabilises the loop (Pade
    approximant of `order`), with an optional first-order lag on `lag_channels`; 0 if the
    loop is unstable without delay, inf if no delay up to `max_delay` destabilises it."""
    def stable(d: float) -> bool:
        blocks = {}
        for i in set(channels) | set(lag_channels if lag > 0 else ()):
            g = pade(d, order) if i in channels else pade(0.0)
            if lag > 0 and i in lag_channels:
                g = _series(first_order_lag(lag), g)
            blocks[i] = g
        return max_real(closed_loop_with(loop, blocks)) < 0

    if not stable(0.0):
        return 0.0
    return _first_unstable(stable, 0.0, max_delay, 0.002, 1e-6)


def critical_delay_discrete(loop: BrokenLoop, dt: float = 0.002, max_steps: int = 400,
                            channels: Sequence[int] = (0, 1, 2, 3)) -> float:
    """The smallest delay N dt on `channels` for which the loop, discretised at dt (plant
    and controller by zero-order hold on the delayed input), has an eigenvalue outside the
    unit circle: an exact eigenvalue test of the delayed loop, to within the step (inf if
    none up to `max_steps`)."""
    n = loop.A.shape[0]
    M = np.zeros((n + 4, n + 4))
    M[:n, :n] = loop.A
    M[:n, n:] = loop.B
    E = expm(M * dt)
    Phi, Gam = E[:n, :n], E[:n, n:]
    ch = list(channels)
    free = [i for i in range(4) if i not in ch]
    Phi0 = Phi + Gam[:, free] @ loop.C[free]  # undelayed channels act at once

    def stable(N: int) -> bool:
        m = len(ch)
        size = n + N * m
        F = np.zeros((size, size))
        F[:n, :n] = Phi0
        if N == 0:
            F[:n, :n] += Gam[:, ch] @ loop.C[ch]
        else:
            F[:n, n + (N - 1) * m:] = Gam[:, ch]  # the oldest command acts now
            F[n:n + m, :n] = loop.C[ch]  # newest command enters the register
            for k in range(1, N):
                F[n + k * m:n + (k + 1) * m, n + (k - 1) * m:n + k * m] = np.eye(m)
        return float(np.abs(np.linalg.eigvals(F)).max()) < 1.0

    if not stable(0):
        return 0.0
    lo, hi = 0, 1
    while stable(hi):
        if hi >= max_steps:
            return math.inf
        lo, hi = hi, min(2 * hi, max_steps)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return hi * dt


def lag_margin(loop: BrokenLoop, channels: Sequence[int] = (0, 1), delay: float = 0.0,
               max_lag: float = 2.0) -> float:
    """The largest first-order lag tau (s) on `channels` (with an optional common delay on
    all four inputs) for which the loop stays stable; the first tau at which it goes
    unstable, scanning up from 0."""
    def stable(tau: float) -> bool:
        blocks = {}
        for i in range(4):
            g = pade(delay) if delay > 0 else pade(0.0)
            if i in channels:
                g = _series(first_order_lag(tau), g)
            blocks[i] = g
        return max_real(closed_loop_with(loop, blocks)) < 0

    if not stable(0.0):
        return 0.0
    return _first_unstable(stable, 0.0, max_lag, 0.005, 1e-6)


def margins_report(params: HeliParams, config: CascadeConfig | None = None,
                   actuator_lag: float | None = None, actuator_delay: float | None = None
                   ) -> dict:
    """The figures of this module for the cascade (`config`, default the thesis's), and with
    a given tip-path-plane lag and transport delay (the realistic actuators') if given."""
    loop = broken_loop(params, config)
    chans = channel_margins(loop)
    out: dict = {
        "channels": {
            c.channel: {
                "crossover_rad_s": [x.omega for x in c.crossovers],
                "phase_margin_deg": [x.phase_margin_deg for x in c.crossovers],
                "delay_margin_s": c.delay_margin,
                "disk_margin": c.disk_margin,
            } for c in chans
        },
        "mimo_disk_margin": mimo_disk_margin(loop),
        "critical_delay_s": critical_delay(loop),
        "critical_delay_discrete_s": critical_delay_discrete(loop),
        "lag_margin_tpp_s": lag_margin(loop),
    }
    if actuator_lag is not None or actuator_delay is not None:
        lag = actuator_lag or 0.0
        delay = actuator_delay or 0.0
        with_act = closed_loop_with(loop, {
            i: _series(first_order_lag(lag if i < 2 else 0.0), pade(delay)) for i in range(4)})
        lagged = with_input_lag(loop, lag)
        stable = max_real(lagged.closed) < 0
        out["with_actuators"] = {
            "lag_s": lag, "delay_s": delay,
            "max_real_eigenvalue": max_real(with_act),
            "stable": max_real(with_act) < 0,
            "critical_delay_s": critical_delay(loop, lag=lag),
            "critical_delay_discrete_s": (critical_delay_discrete(lagged) if stable
                                          else 0.0),
            "channels": ({c.channel: {"delay_margin_s": c.delay_margin,
                                      "disk_margin": c.disk_margin}
                          for c in channel_margins(lagged)} if stable else None),
        }
    return out
