"""The deck predictor interface: measurements in (`update`), predicted deck states out
(`predict`), with a standard deviation per degree of freedom.

A predictor is fed the ship data link's messages as they arrive (`update(msg)`, each stamped with
its time of validity) and answers, for any times, the deck states it expects then
(`predict(times) -> DeckPrediction`). Predictions start from the newest time of validity, so the
link's latency is part of every horizon. `ready` turns true once the warm-up is over; before
that, `predict` raises (a pilot keeps observing). `feed.PredictedDeck` wraps a predictor as a
`DeckMotion`, so code that calls `deck.state(t)` can call the predictor instead.

Degrees of freedom, everywhere in this package: (x, y, z, phi, theta, psi) of the landing pad =
(surge, sway, heave, roll, pitch, yaw), NED metres and Euler ZYX radians.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from heli_mj._jit import njit
from heli_mj.errors import ConfigError, HeliMjError
from heli_mj.sensing.ship_link import ShipLinkConfig, ShipLinkMessage
from heli_mj.world.deck import DeckState, deck_state, rows_state

DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
_F64 = np.dtype(np.float64)


@dataclass(frozen=True)
class DeckPrediction:
    """Predicted deck states at `times`, arrays of shape (n, 3) (position / velocity /
    acceleration NED, euler / euler_rate / euler_acc ZYX) and their standard deviations
    (`*_std`, same shapes; zero for the oracle). `t_valid` is the time of validity of the newest
    measurement the prediction used, so `times - t_valid` are the horizons. Accelerations are
    NaN where a predictor cannot give them."""

    times: np.ndarray
    t_valid: float
    position: np.ndarray
    euler: np.ndarray
    velocity: np.ndarray
    euler_rate: np.ndarray
    acceleration: np.ndarray
    euler_acc: np.ndarray
    position_std: np.ndarray
    euler_std: np.ndarray
    velocity_std: np.ndarray
    euler_rate_std: np.ndarray

    def __len__(self) -> int:
        return len(self.times)

    @property
    def horizons(self) -> np.ndarray:
        return self.times - self.t_valid

    @property
    def pose(self) -> np.ndarray:
        """(n, 6): the six degrees of freedom (x, y, z, phi, theta, psi)."""
        return np.hstack([self.position, self.euler])

    @property
    def pose_std(self) -> np.ndarray:
        return np.hstack([self.position_std, self.euler_std])

    @property
    def rate(self) -> np.ndarray:
        """(n, 6): time derivatives of the six degrees of freedom."""
        return np.hstack([self.velocity, self.euler_rate])

    @property
    def rate_std(self) -> np.ndarray:
        return np.hstack([self.velocity_std, self.euler_rate_std])

    @property
    def omega_body(self) -> np.ndarray:
        """(n, 3): the deck's body angular velocity Psi^-1(Theta) Theta_dot (eq. 2.18)."""
        phi, theta = self.euler[:, 0], self.euler[:, 1]
        dphi, dth, dpsi = self.euler_rate.T
        sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        return np.column_stack([dphi - dpsi * st, dth * cf + dpsi * sf * ct,
                                -dth * sf + dpsi * cf * ct])

    def state(self, i: int) -> DeckState:
        """The i-th prediction as a `DeckState` (what `DeckMotion.state` returns): copies of
        its rows, NaN accelerations as 0 (`np.nan_to_num`), in one compiled call for float64
        arrays (the numpy form for others, which keeps their dtype)."""
        if not _all_f64(self.position, self.euler, self.velocity, self.euler_rate,
                        self.acceleration, self.euler_acc):
            return deck_state(
                t=float(self.times[i]), position=self.position[i].copy(),
                euler=self.euler[i].copy(), velocity=self.velocity[i].copy(),
                euler_rate=self.euler_rate[i].copy(),
                acceleration=_zero_nan(self.acceleration[i]),
                euler_acc=_zero_nan(self.euler_acc[i]))
        r = _state_rows(int(i), self.position, self.euler, self.velocity, self.euler_rate,
                        self.acceleration, self.euler_acc)
        return rows_state(float(self.times[i]), r)  # its rows, as deck_state(...) of them

    def states(self) -> list[DeckState]:
        return [self.state(i) for i in range(len(self))]

    @classmethod
    def from_dofs(cls, times: np.ndarray, t_valid: float, pose: np.ndarray, rate: np.ndarray,
                  acc: np.ndarray, pose_std: np.ndarray, rate_std: np.ndarray
                  ) -> DeckPrediction:
        """Build from (n, 6) arrays in the DOF order (x, y, z, phi, theta, psi). The same
        instance as `cls(...)` gives (its fields in its `__dict__`, as the frozen dataclass's
        `__init__` puts them), without that `__init__`'s per-field cost (a prediction is
        built at every control tick)."""
        out = object.__new__(cls)
        out.__dict__.update(times=times, t_valid=float(t_valid), position=pose[:, 0:3],
                            euler=pose[:, 3:6], velocity=rate[:, 0:3],
                            euler_rate=rate[:, 3:6], acceleration=acc[:, 0:3],
                            euler_acc=acc[:, 3:6], position_std=pose_std[:, 0:3],
                            euler_std=pose_std[:, 3:6], velocity_std=rate_std[:, 0:3],
                            euler_rate_std=rate_std[:, 3:6])
        return out


_F64_MAX = float(np.finfo(np.float64).max)


def _all_f64(*arrays: np.ndarray) -> bool:
    """Every array is a float64 numpy array (what the compiled row copies are for; a loop,
    not all() of a generator, whose per-call cost was most of it)."""
    for a in arrays:
        if type(a) is not np.ndarray or a.dtype != _F64:
            return False
    return True


@njit(cache=True)
def _nan_to_num(v):
    """`np.nan_to_num` of one float: NaN 0, +-inf the largest finite float of its sign."""
    if math.isnan(v):
        return 0.0
    if math.isinf(v):
        return _F64_MAX if v > 0 else -_F64_MAX
    return v


@njit(cache=True)
def _state_rows(i, position, euler, velocity, euler_rate, acc, euler_acc):
    """Row i of the six (n, 3) arrays, copied into one (6, 3) array, the last two through
    `_nan_to_num` (`DeckPrediction.state`)."""
    out = np.empty((6, 3))
    for j in range(3):
        out[0, j] = position[i, j]
        out[1, j] = euler[i, j]
        out[2, j] = velocity[i, j]
        out[3, j] = euler_rate[i, j]
        out[4, j] = _nan_to_num(acc[i, j])
        out[5, j] = _nan_to_num(euler_acc[i, j])
    return out


def _zero_nan(a: np.ndarray) -> np.ndarray:
    """A copy of a with NaN as 0 (`np.nan_to_num`, whose per-call cost dominates a 3-vector,
    only when a has something to convert; the test in floats, for the same reason): the
    numpy form of `_nan_to_num` on a row."""
    return a.copy() if all(map(math.isfinite, a.tolist())) else np.nan_to_num(a)


class NotReadyError(HeliMjError):
    """`predict` was called before the predictor's warm-up was over."""


class DeckPredictor(ABC):
    """Measurements in, predicted deck states out. Subclasses set `name`."""

    name: str = "predictor"

    @abstractmethod
    def update(self, msg: ShipLinkMessage) -> None:
        """Take one ship-link message (messages arrive in order of time of validity)."""

    def update_many(self, msgs: Iterable[ShipLinkMessage]) -> None:
        for m in msgs:
            self.update(m)

    def update_relative(self, t_valid: float, dof: int, value: float, var: float,
                        rate: float) -> bool:
        """Take one measurement of degree of freedom `dof` at `t_valid` from another source
        than the ship link (e.g. the pad's height through the helicopter's own altimeter or
        camera), of variance `var`; `rate` is the DOF's predicted rate then. True if the
        predictor uses it; this base predictor does not (the ship link is its only input)."""
        return False

    @property
    @abstractmethod
    def ready(self) -> bool:
        """True once the predictor has warmed up and `predict` may be called."""

    @property
    @abstractmethod
    def t_valid(self) -> float:
        """Time of validity of the newest measurement taken (-inf before the first)."""

    @abstractmethod
    def predict(self, times) -> DeckPrediction:
        """Predicted deck states at `times` (s, any order, usually after `t_valid`)."""


class BinnedPredictor(DeckPredictor):
    """A predictor on binned ship-link data (`self.bins`, a `BinnedSeries`): `update` adds the
    message and hands the bins it closed to `_on_bins_closed(n)`."""

    bins: BinnedSeries

    @property
    def t_valid(self) -> float:
        return self.bins.t_valid

    def update(self, msg: ShipLinkMessage) -> None:
        closed = self.bins.add(msg)
        if closed:
            self._on_bins_closed(closed)

    @abstractmethod
    def _on_bins_closed(self, closed: int) -> None:
        """The newest `closed` bins were closed by the last message."""


def as_times(times) -> np.ndarray:
    """Query times as a finite 1-D float array."""
    if type(times) is np.ndarray and times.dtype == _F64 and times.ndim == 1:
        t = times  # what asarray and atleast_1d return for it (a tick's one time, usually)
        if len(t) == 1 and math.isfinite(t[0]):
            return t
    else:
        t = np.atleast_1d(np.asarray(times, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise HeliMjError(f"prediction times must be finite numbers, got {times!r}")
    return t


def message_dofs(msg: ShipLinkMessage) -> tuple[np.ndarray, np.ndarray]:
    """The message's six DOFs (x, y, z, phi, theta, psi) and their rates (velocity NED, Euler
    rates from the body rates, eq. 2.19)."""
    return (np.concatenate([msg.position, msg.euler]),
            np.concatenate([msg.velocity, msg.euler_rate]))


def noise_std(link: ShipLinkConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-DOF measurement noise (6,) of the pose and of its rate, as the link's datasheet
    gives them; the Euler-rate noise is taken as the body-rate noise (small angles)."""
    s = link.noise_std
    return np.concatenate([s[0], s[1]]), np.concatenate([s[2], s[3]])


class BinnedSeries:
    """Ship-link messages averaged into bins of `dt` seconds on the grid k * dt.

    A bin closes when a message beyond it arrives; each closed bin gives its message count, the
    six DOFs at the bin's centre from the samples and their rates (exact to second order in the
    bin width), and the mean of the measured rates with the mean time of the samples
    (`t_mean`), where that mean applies. Bins that received no message
    are kept with count 0 (values NaN). Only the newest `capacity` bins are kept.
    """

    def __init__(self, dt: float, capacity: int):
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"bin width {dt!r} must be > 0")
        self.dt = float(dt)
        self.capacity = int(capacity)
        self.k = np.zeros(0, dtype=np.int64)  # bin index: centre (k + 1/2) dt
        self.count = np.zeros(0, dtype=np.int64)
        self.t_mean = np.zeros(0)  # mean time of validity of the bin's messages (NaN if none)
        self.y = np.zeros((0, 6))
        self.dy = np.zeros((0, 6))
        self._open: int | None = None
        self._acc_t: list[float] = []
        self._acc_y: list[np.ndarray] = []
        self._acc_dy: list[np.ndarray] = []
        self.t_valid = -math.inf
        self.n_messages = 0

    def __len__(self) -> int:
        return len(self.k)

    @property
    def t(self) -> np.ndarray:
        """Bin centres (s)."""
        return (self.k + 0.5) * self.dt

    def add(self, msg: ShipLinkMessage) -> int:
        """Add a message; returns how many bins this closed (0 or more, empty ones included)."""
        t = float(msg.t_valid)
        if t <= self.t_valid:  # a repeat or out of order: the link guarantees order, skip
            return 0
        self.t_valid = t
        self.n_messages += 1
        kb = int(math.floor(t / self.dt))
        closed = 0
        if self._open is None:
            self._open = kb
        elif kb > self._open:
            closed = self._close(kb)
        y, dy = message_dofs(msg)
        self._acc_t.append(t)
        self._acc_y.append(y)
        self._acc_dy.append(dy)
        return closed

    def _summary(self) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(centre, mean time, centred DOFs, mean rates) of the open bin's messages."""
        assert self._open is not None
        tc = (self._open + 0.5) * self.dt
        # the samples' mean overshoots the centre value by x'' var/2 and the samples moved to
        # the centre with their rates undershoot it by as much: their average is second-order
        # exact (the bin mean alone would shrink a 1 rad/s sinusoid by 1 % in 0.5 s bins)
        if len(self._acc_t) > _PW_BLOCKSIZE:  # beyond one block of numpy's pairwise sum
            return self._summary_reference()
        y, dy, t_mean = _bin_summary(tc, np.array(self._acc_t), np.array(self._acc_y),
                                     np.array(self._acc_dy))
        return tc, t_mean, y, dy

    def _summary_reference(self) -> tuple[float, float, np.ndarray, np.ndarray]:
        """What `_summary` computes, in numpy (its first form)."""
        assert self._open is not None
        tc = (self._open + 0.5) * self.dt
        lead = tc - np.asarray(self._acc_t)[:, None]  # (m, 1)
        dys = np.asarray(self._acc_dy)
        dy = dys.mean(axis=0)
        y = np.mean(self._acc_y, axis=0) + 0.5 * np.mean(dys * lead, axis=0) \
            + 0.5 * dy * float(np.mean(lead))
        return tc, float(np.mean(self._acc_t)), y, dy

    def open_bin(self) -> tuple[float, int, np.ndarray, np.ndarray] | None:
        """The bin still filling, as (centre, message count, centred DOFs, mean rates), or None.
        Its values are what the bin will give when it closes, from the messages so far."""
        if self._open is None or not self._acc_t:
            return None
        tc, _, y, dy = self._summary()
        return tc, len(self._acc_t), y, dy

    def _close(self, next_k: int) -> int:
        assert self._open is not None
        _, t_mean, y, dy = self._summary()
        gap = min(next_k - self._open - 1, self.capacity)  # empty bins kept (a long outage:
        ks = [self._open] + list(range(next_k - gap, next_k))  # only the newest of them)
        counts = [len(self._acc_t)] + [0] * gap
        t_means = [t_mean] + [math.nan] * gap
        ys = [y] + [np.full(6, np.nan)] * gap
        dys = [dy] + [np.full(6, np.nan)] * gap
        self.k = np.concatenate([self.k, ks])[-self.capacity:]
        self.count = np.concatenate([self.count, counts])[-self.capacity:]
        self.t_mean = np.concatenate([self.t_mean, t_means])[-self.capacity:]
        self.y = np.vstack([self.y, ys])[-self.capacity:]
        self.dy = np.vstack([self.dy, dys])[-self.capacity:]
        self._open = next_k
        self._acc_t, self._acc_y, self._acc_dy = [], [], []
        return 1 + gap


_PW_BLOCKSIZE = 128  # numpy's pairwise summation's block


@njit(cache=True)
def _pairwise_sum(a, n):
    """numpy's sum of the n <= `_PW_BLOCKSIZE` floats a[:n] (its `pairwise_sum` within one
    block: in order below 8, else eight accumulators, then the rest in order). The same
    kernel as `heli_mj.sim.touchdown._pairwise_sum`, kept in this file on purpose: numba's
    cache of `_bin_summary` is invalidated by changes to this file only, not to a kernel it
    calls from another (a test pins both copies to numpy's sum)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - (n % 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def _bin_summary(tc, ts, ys, dys):
    """`BinnedSeries._summary_reference`'s floats for the bin centred at tc with samples at
    ts (m,), values ys and rates dys (m, 6): y = (mean(ys) + 0.5 mean(dys lead)) + (0.5
    mean(dys)) mean(lead), lead = tc - ts, the mean rate and the mean time, each mean as
    numpy's (a column's sum row by row from 0, a 1-D sum pairwise, then / m); m <=
    `_PW_BLOCKSIZE`."""
    m, nd = ys.shape
    fm = float(m)
    lead = np.empty(m)
    for k in range(m):
        lead[k] = tc - ts[k]
    lead_mean = (0.0 + _pairwise_sum(lead, m)) / fm
    t_mean = (0.0 + _pairwise_sum(ts, m)) / fm
    y = np.empty(nd)
    dy = np.empty(nd)
    for j in range(nd):
        sy = 0.0
        sd = 0.0
        sp = 0.0
        for k in range(m):
            sy = sy + ys[k, j]
            sd = sd + dys[k, j]
            sp = sp + dys[k, j] * lead[k]
        dy[j] = sd / fm
        y[j] = (sy / fm + 0.5 * (sp / fm)) + 0.5 * dy[j] * lead_mean
    return y, dy, t_mean
