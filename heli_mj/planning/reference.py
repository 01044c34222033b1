"""The continuous reference of a plan (thesis 6.2.1): a hold of the plan's samples (the
thesis's first-order hold, or a cubic Hermite hold) filtered by a 2nd-order Butterworth
low-pass, propagated exactly, on a fine uniform grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal, Protocol

import numpy as np
from scipy.linalg import expm
from scipy.signal import butter

from heli_mj._jit import njit
from heli_mj.errors import PlanError
from heli_mj.model.state import EUL, POS, VEL
from heli_mj.world.deck import DeckMotion


class PlanSamples(Protocol):
    """What a reference needs of a plan (`heli_mj.planning.plan.Plan` is one): its samples,
    sample time, deck and terminal settings. A protocol, so this module needs no import of the
    plan module (which builds its references here)."""

    @property
    def ok(self) -> bool: ...

    @property
    def reason(self) -> str: ...

    @property
    def x(self) -> np.ndarray: ...

    @property
    def Ts(self) -> float: ...

    @property
    def deck(self) -> DeckMotion | None: ...

    @property
    def geometric(self) -> bool: ...

    @property
    def skid_offset(self) -> float: ...

    @property
    def sink_rate(self) -> float: ...


    @property
    def t0(self) -> float: ...

    @property
    def t_end(self) -> float: ...

    def euler_rates(self) -> np.ndarray: ...

Hold = Literal["foh", "hermite"]
After = Literal["auto", "deck", "hold"]


@dataclass(frozen=True, eq=False)
class PlanReference:
    """Continuous references on a uniform fine grid (NED), linearly interpolated.

    Outside [t[0], t[-1]] the end values are held (velocity and acceleration included)."""

    t: np.ndarray  # (N,) uniform grid
    position: np.ndarray  # (N, 3)
    velocity: np.ndarray  # (N, 3)
    acceleration: np.ndarray  # (N, 3)
    euler: np.ndarray  # (N, 3) the planned attitude, reconstructed the same way
    euler_rate: np.ndarray  # (N, 3)
    # derived in __post_init__: the interpolation table and the grid's start and step
    _table: np.ndarray = field(init=False, repr=False)
    _t0: float = field(init=False, repr=False)
    _dt: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        table = np.hstack(
            [self.position, self.velocity, self.acceleration, self.euler, self.euler_rate]
        )
        object.__setattr__(self, "_table", table)
        object.__setattr__(self, "_dt", float(self.t[1] - self.t[0]))
        object.__setattr__(self, "_t0", float(self.t[0]))

    @classmethod
    def _of_table(cls, t: np.ndarray, table: np.ndarray) -> PlanReference:
        """The reference whose interpolation table is `table` (N, 15), its five (N, 3)
        fields views of the table's columns: the instance `cls(t, *those columns)` is (the
        same values; its fields views of the one table instead of the table a copy of them),
        without the copy `__post_init__` makes."""
        ref = object.__new__(cls)
        for name, value in (("t", t), ("position", table[:, 0:3]),
                            ("velocity", table[:, 3:6]), ("acceleration", table[:, 6:9]),
                            ("euler", table[:, 9:12]), ("euler_rate", table[:, 12:15]),
                            ("_table", table), ("_dt", float(t[1] - t[0])),
                            ("_t0", float(t[0]))):
            object.__setattr__(ref, name, value)
        return ref

    @property
    def grid(self) -> tuple[np.ndarray, float, float]:
        """(table, t0, dt): the (N, 15) rows `sample` interpolates (position, velocity,
        acceleration, euler, euler_rate) on the uniform grid t0 + k dt (read-only use)."""
        return self._table, self._t0, self._dt

    def sample(self, t: float | np.ndarray) -> np.ndarray:
        """(..., 15): position, velocity, acceleration, euler, euler_rate at t."""
        tab = self._table
        if isinstance(t, float):  # scalar fast path (called every control step), compiled
            return _sample_row(tab, self._t0, self._dt, t)
        s = (np.asarray(t, dtype=float) - self.t[0]) / self._dt
        s = np.clip(s, 0.0, len(self.t) - 1.0)
        i = np.minimum(s.astype(int), len(self.t) - 2)
        f = (s - i)[..., None]
        return tab[i] * (1.0 - f) + tab[i + 1] * f

    def pos(self, t: float | np.ndarray) -> np.ndarray:
        """Position reference (NED, m) at t."""
        return self.sample(t)[..., 0:3]

    def vel(self, t: float | np.ndarray) -> np.ndarray:
        """Velocity reference (NED, m/s) at t."""
        return self.sample(t)[..., 3:6]

    def acc(self, t: float | np.ndarray) -> np.ndarray:
        """Acceleration reference (NED, m/s^2) at t."""
        return self.sample(t)[..., 6:9]

    def __call__(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) at t (scalar or array)."""
        v = (_sample_row(self._table, self._t0, self._dt, t) if isinstance(t, float)
             else self.sample(t))
        return v[..., 0:3], v[..., 3:6], v[..., 6:9]


@njit(cache=True)
def _sample_row(tab, t0, dt, t):
    """`PlanReference.sample` at one time t: the table's rows linearly interpolated on the
    uniform grid t0 + k dt, the end rows held outside it."""
    n = tab.shape[0]
    s = min(max((t - t0) / dt, 0.0), n - 1.0)
    i = min(int(s), n - 2)
    f = s - i
    out = np.empty(tab.shape[1])
    g = 1.0 - f
    for j in range(tab.shape[1]):
        out[j] = tab[i, j] * g + tab[i + 1, j] * f
    return out


@njit(cache=True)
def _reference_table(Xf, X_end, uin, u_end, b0, a2, a1):
    """`plan_reference`'s (N, 15) table (position, velocity, acceleration, Euler angles, Euler
    rates) from the filter states Xf (N - 1, 2, 6) and X_end (2, 6) and the inputs uin
    (N - 1, 6) and u_end (6,): the columns of y and y' copied, and the acceleration
    y'' = b0 u - a2 y - a1 y' with the IEEE operations and order of the array form
    `b0 * uin - a2 * y - a1 * yd` (for the three position channels, the ones it keeps)."""
    n = Xf.shape[0]
    tab = np.empty((n + 1, 15))
    for i in range(n):
        for j in range(3):
            y, yd = Xf[i, 0, j], Xf[i, 1, j]
            tab[i, j] = y
            tab[i, 3 + j] = yd
            tab[i, 6 + j] = b0 * uin[i, j] - a2 * y - a1 * yd
            tab[i, 9 + j] = Xf[i, 0, 3 + j]
            tab[i, 12 + j] = Xf[i, 1, 3 + j]
    for j in range(3):
        y, yd = X_end[0, j], X_end[1, j]
        tab[n, j] = y
        tab[n, 3 + j] = yd
        tab[n, 6 + j] = b0 * u_end[j] - a2 * y - a1 * yd
        tab[n, 9 + j] = X_end[0, 3 + j]
        tab[n, 12 + j] = X_end[1, 3 + j]
    return tab


@lru_cache(maxsize=8)
def butterworth_propagators(
    wc: float, dt: float, steps: int
) -> tuple[float, float, float, np.ndarray]:
    """Butterworth H(s) = b0 / (s^2 + a1 s + a2) and exp(M j dt), j = 0..steps, for the state
    (y, y', u, u', u'', u''') with a cubic input: the exact response to a held segment.

    Returns (a1, a2, b0, E) with E (steps+1, 6, 6) read-only."""
    b, a = butter(2, wc, analog=True)
    a1, a2, b0 = float(a[1]), float(a[2]), float(b[-1])
    M = np.zeros((6, 6))
    M[0, 1] = 1.0
    M[1, 0], M[1, 1], M[1, 2] = -a2, -a1, b0
    M[2, 3] = M[3, 4] = M[4, 5] = 1.0
    E = np.stack([expm(M * (j * dt)) for j in range(steps + 1)])
    E.setflags(write=False)
    return a1, a2, b0, E


def hold_coefficients(p: np.ndarray, pd: np.ndarray, h: float, hold: Hold) -> np.ndarray:
    """Polynomial coefficients c (K, 4, n) of the held input u(t_k + s) = sum_j c_j s^j on each
    of the K segments between the K+1 samples p (K+1, n) with derivatives pd, period h.

    "foh": the thesis's first-order hold (linear segments, c_2 = c_3 = 0; pd unused).
    "hermite": cubic Hermite segments matching p and pd at both ends (velocity continuous)."""
    K = p.shape[0] - 1
    c = np.zeros((K, 4, p.shape[1]))
    c[:, 0] = p[:-1]
    slope = np.diff(p, axis=0) / h
    if hold == "foh":
        c[:, 1] = slope
    else:
        c[:, 1] = pd[:-1]
        c[:, 2] = (3.0 * slope - 2.0 * pd[:-1] - pd[1:]) / h
        c[:, 3] = (pd[:-1] + pd[1:] - 2.0 * slope) / h**2
    return c


def _deck_tail(
    deck: DeckMotion, t_tail: np.ndarray, t_end: float, skid_offset: float, sink_rate: float,
    press_depth: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Samples (position, Euler) and their derivatives after t_m for after="deck": the CG
    point sinking along the deck normal at sink_rate until press_depth, riding with the deck."""
    n_tail = len(t_tail)
    p_tail = np.empty((n_tail, 6))
    pd_tail = np.empty((n_tail, 6))
    if n_tail == 0:
        return p_tail, pd_tail
    # the states' arrays (a forecast's rows in one pass, else the states one by one); the
    # arithmetic on all samples at once, elementwise: each sample's floats from the same IEEE
    # operations in the same order as the per-sample form pos + (skid_offset - depth) n_up,
    # vel + (skid_offset - depth) cross(omega_world, n_up) - (sink_rate if sinking else 0) n_up
    motion_rows = getattr(deck, "motion_rows", None)
    rows = None if motion_rows is None else motion_rows(t_tail.tolist())
    if rows is not None:
        pos, euler, vel, euler_rate, n_up, om = rows
    else:
        states = [deck.state(float(tk)) for tk in t_tail]
        n_up = np.array([ds.normal_up for ds in states])
        om = np.array([ds.omega_world for ds in states])
        pos = np.array([ds.position for ds in states])
        vel = np.array([ds.velocity for ds in states])
        euler = [ds.euler for ds in states]
        euler_rate = [ds.euler_rate for ds in states]
    sunk = sink_rate * (t_tail - t_end)
    sinking = sunk < press_depth
    lever = (skid_offset - np.minimum(sunk, press_depth))[:, None]
    cr = np.empty((n_tail, 3))
    cr[:, 0] = om[:, 1] * n_up[:, 2] - om[:, 2] * n_up[:, 1]
    cr[:, 1] = om[:, 2] * n_up[:, 0] - om[:, 0] * n_up[:, 2]
    cr[:, 2] = om[:, 0] * n_up[:, 1] - om[:, 1] * n_up[:, 0]
    p_tail[:, :3] = pos + lever * n_up
    pd_tail[:, :3] = vel + lever * cr - np.where(sinking, sink_rate, 0.0)[:, None] * n_up
    p_tail[:, 3:] = euler
    pd_tail[:, 3:] = euler_rate
    return p_tail, pd_tail


def plan_reference(
    plan: PlanSamples,
    *,
    cutoff_rad_s: float | None = None,
    hold: Hold = "foh",
    dt: float = 1e-3,
    after: After = "auto",
    tail_s: float = 5.0,
    press_depth: float = 0.3,
    lead: bool = True,
    continue_from: PlanReference | None = None,
    continue_shift: bool = False,
) -> PlanReference:
    """Continuous references: hold of the plan's samples + 2nd-order Butterworth (6.2.1).

    hold: "foh" is the thesis's first-order hold of the position samples. Its velocity
      steps at every sample, so the filtered acceleration carries a 10 Hz ripple (several
      m/s^2 where the plan turns hard; the thesis discusses this trade-off). "hermite"
      also uses the planned velocities (cubic Hermite segments, velocity continuous), which
      removes most of the ripple; not in the thesis.
    cutoff_rad_s: the thesis's "4/T_s" read as an angular frequency, 4/T_s = 40 rad/s
      (6.4 Hz, just above the plan's 5 Hz Nyquist frequency); read in Hz, 40 Hz would hardly
      smooth the hold's corners.
    lead: advance the filter output by its low-frequency group delay a1/a2 = sqrt(2)/w_c
      (35 ms at 40 rad/s). The plan is known ahead, so this removes the phase lag the thesis
      warns about without changing the smoothing. False: the thesis's causal filter.
    after: what the reference does after t_m. "deck": the point the CG reached at t_m,
      carried with the deck, keeps sinking along the deck normal at `sink_rate` until
      `press_depth` below the touchdown point (so contact happens and is kept), then rides
      with the deck. "hold": the final position is held. "auto": "deck" for a touchdown plan
      (geometric, with a deck), else "hold".
    tail_s: how long after t_m the grid extends; beyond it the end values are held, and
      before the plan's start its first values are held.

    Position, velocity and acceleration come from the filter's state (y, y') and its
    equation y'' = w^2 (u - y) - sqrt(2) w y', not from differencing; the filter is
    propagated exactly (the held input is a polynomial on each segment). It starts in the
    steady state of a ramp with the plan's initial velocity (zero acceleration at t0).
    The attitude channels (Euler angles) are reconstructed the same way.
    continue_from: a previous reference whose filter state at this plan's start is taken
      as the initial state (receding-horizon replanning: the reference stays smooth across
      replans instead of restarting in the new plan's steady state).
    continue_shift: with `continue_from`, the continued position state is moved by the step
      of the filter's input at t0 (the new plan's start minus the old reference's held input
      there), so the filter keeps its lag u - y and its velocity: the reference's position
      steps with the plan's start, its acceleration stays continuous. Unshifted, a plan that
      starts off the old reference (replanned from a noisy estimate) drives the filter with
      the whole offset: y'' = w^2 (u - y) is 1600 m/s^2 per metre at 40 rad/s, a 3 cm
      estimate error a 48 m/s^2 acceleration spike fed forward at every replan.

    Raises PlanError for a failed plan, a dt that does not divide T_s, an unknown hold, or
    after="deck" without a deck.
    """
    if not plan.ok:
        raise PlanError(f"cannot build a reference from a failed plan ({plan.reason})")
    wc = 4.0 / plan.Ts if cutoff_rad_s is None else float(cutoff_rad_s)
    steps = int(round(plan.Ts / dt))
    if steps < 1 or abs(steps * dt - plan.Ts) > 1e-9:
        raise PlanError(f"dt={dt} must divide T_s={plan.Ts}")
    if hold not in ("foh", "hermite"):
        raise PlanError(f"hold must be 'foh' or 'hermite', got {hold!r}")
    if after == "auto":
        after = "deck" if (plan.deck is not None and plan.geometric) else "hold"
    if after == "deck" and plan.deck is None:
        raise PlanError("after='deck' needs a plan with a deck")
    a1, a2, b0, E = butterworth_propagators(wc, dt, steps)
    tau = a1 / a2 if lead else 0.0
    h = plan.Ts

    # input samples (position, Euler) and their time derivatives: plan, then the tail
    n_tail = int(math.ceil((tail_s + tau) / h)) + 1
    t_tail = plan.t_end + h * np.arange(1, n_tail + 1)
    p = np.hstack([plan.x[:, POS], plan.x[:, EUL]])
    pd = np.hstack([plan.x[:, VEL], plan.euler_rates()])
    if after == "hold" or plan.deck is None:  # (after="deck" has a deck, checked above)
        p_tail = np.repeat(p[-1:], n_tail, axis=0)
        pd_tail = np.zeros((n_tail, 6))
        pd[-1] = 0.0
    else:
        p_tail, pd_tail = _deck_tail(plan.deck, t_tail, plan.t_end, plan.skid_offset,
                                     plan.sink_rate, press_depth)
    p = np.vstack([p, p_tail])  # (K+1, 6)
    pd = np.vstack([pd, pd_tail])
    K = p.shape[0] - 1
    c = hold_coefficients(p, pd, h, hold)
    w = c * np.array([1.0, 1.0, 2.0, 6.0])[None, :, None]  # input derivatives at t_k

    Phi, Gam = E[:, :2, :2], E[:, :2, 2:]  # (steps+1, 2, 2), (steps+1, 2, 4)
    X = np.empty((K + 1, 2, 6))
    X[0, 0] = p[0] - pd[0] * (a1 / a2)  # ramp steady state: y = u - u' a1/a2, y' = u'
    X[0, 1] = pd[0]
    if continue_from is not None:
        # filter state at filter time t0 = the old reference's output at t0 - tau
        old = continue_from.sample(float(plan.t0 - tau))
        X[0, 0] = np.concatenate([old[0:3], old[9:12]])
        X[0, 1] = np.concatenate([old[3:6], old[12:15]])
        if continue_shift:
            # the old filter's input at t0 from its equation: u = (y'' + a2 y + a1 y') / b0
            u_old = (old[6:9] + a2 * old[0:3] + a1 * old[3:6]) / b0
            X[0, 0, :3] = old[0:3] + (p[0, :3] - u_old)
    Phi_h, Gam_h = Phi[-1], Gam[-1]  # one segment's propagators (views, made once)
    for k in range(K):
        X[k + 1] = Phi_h @ X[k] + Gam_h @ w[k]
    Xf = (np.matmul(Phi[None, :-1], X[:-1, None]) + np.matmul(Gam[None, :-1], w[:, None]))
    Xf = Xf.reshape(K * steps, 2, 6)
    s_pow = (dt * np.arange(steps))[:, None] ** np.arange(4)[None, :]  # (steps, 4)
    uin = np.matmul(s_pow[None], c).reshape(K * steps, 6)
    # the grid's last row is X[-1] (input p[-1]); the table in one pass: y, y' and the
    # filter's equation y'' = b0 u - a2 y - a1 y' (what concatenating [Xf, X[-1]] and
    # [uin, p[-1]] and evaluating it on the arrays gives)
    table = _reference_table(Xf, X[-1], uin, p[-1], b0, a2, a1)
    # with lead the grid begins at t0 - tau, on the ramp history y = p0 + v0 (t - t0)
    tf = plan.t0 + dt * np.arange(K * steps + 1) - tau
    return PlanReference._of_table(tf, table)
