"""The sensor template: a clock, a latency, an error process and dropouts, all seeded.

A sensor samples the truth on its own clock (period 1 / rate_hz, sample times phase_s + k /
rate_hz, taken at the first call at or after each one), adds its errors, and holds the reading
for `latency_s` before handing it out: `sample(t, truth...)` returns the `Measurement`s that
have *arrived* by time t (`t_arrival <= t`), each stamped with the time it is valid for
(`t_valid`, the time of the truth it was made from). At most one sample is taken per call, so a
caller ticking slower than the sensor's rate samples it at the tick rate.

Errors (`NoiseConfig`, per axis): white noise, a constant bias (a fixed part plus a random
turn-on part drawn at construction), a bias random walk and a bias instability (a first-order
Gauss-Markov process whose Allan deviation peaks at the configured value). Dropouts
(`DropoutConfig`): single lost samples, random outages (Poisson starts, exponential lengths) and
fixed outage windows. The error processes advance on every clock tick, delivered or not.

Seeding: `seed` and the sensor's `kind` name one `np.random.SeedSequence`; its two children
drive the errors and the dropouts, so two kinds of sensor given the same seed draw independent
streams, and turning dropouts on leaves the noise stream unchanged. Two sensors of the same
kind need different seeds.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.signal import lfilter

from heli_mj.errors import ConfigError
from heli_mj.sensing import _kernels

# Allan deviation of a first-order Gauss-Markov process of standard deviation s and
# correlation time T peaks at 0.6174 s, at tau = 1.89 T (its closed form, maximised numerically)
GAUSS_MARKOV_ALLAN_PEAK = 0.6174
_EPS_T = 1e-9  # s: clock comparisons tolerate float round-off of tick times


class DeckPose(Protocol):
    """What a sensor or the estimator needs of the deck: the pad point (NED, m) and the deck's
    attitude R (deck axes -> NED, deck z down). `heli_mj.world.deck.DeckState` is one."""

    position: np.ndarray
    R: np.ndarray


@dataclass(frozen=True, slots=True)
class Measurement:
    """One reading. `value` and `covariance` (the sensor's own claim of its noise, None where
    it has none) are in the units and frames the sensor documents."""

    kind: str
    t_valid: float
    t_arrival: float
    value: np.ndarray
    covariance: np.ndarray | None = None


def _nonneg(where: str, **values) -> None:
    for name, v in values.items():
        if np.any(np.asarray(v, dtype=float) < 0) or not np.all(np.isfinite(v)):
            raise ConfigError(f"{where}.{name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class NoiseConfig:
    """Error model of one vector-valued reading, per axis (a float applies to every axis).

    white_std: standard deviation of each sample's white noise (unit of the reading).
    bias: fixed constant bias. bias_std: standard deviation of a random turn-on bias.
    random_walk: K of the bias random walk (unit/s^0.5: the bias moves by K sqrt(dt) a step).
    instability: the bias instability (unit), modelled as a Gauss-Markov process with
    correlation time instability_tau_s whose Allan-deviation peak equals it.
    """

    white_std: float | tuple[float, ...] = 0.0
    bias: float | tuple[float, ...] = 0.0
    bias_std: float | tuple[float, ...] = 0.0
    random_walk: float | tuple[float, ...] = 0.0
    instability: float | tuple[float, ...] = 0.0
    instability_tau_s: float = 100.0

    def __post_init__(self) -> None:
        _nonneg("NoiseConfig", white_std=self.white_std, bias_std=self.bias_std,
                random_walk=self.random_walk, instability=self.instability)
        if not self.instability_tau_s > 0:
            raise ConfigError(f"NoiseConfig.instability_tau_s must be > 0 s, got "
                              f"{self.instability_tau_s!r}")


@dataclass(frozen=True)
class DropoutConfig:
    """Lost readings. probability: each sample independently lost. outage_rate_hz: outages
    start as a Poisson process of this rate, each lasting an exponential time of mean
    outage_mean_s. windows: fixed (t_start, t_end) spans with no reading valid in them."""

    probability: float = 0.0
    outage_rate_hz: float = 0.0
    outage_mean_s: float = 1.0
    windows: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability < 1.0:
            raise ConfigError(f"DropoutConfig.probability must be in [0, 1), got "
                              f"{self.probability!r}")
        _nonneg("DropoutConfig", outage_rate_hz=self.outage_rate_hz)
        if not self.outage_mean_s > 0:
            raise ConfigError(f"DropoutConfig.outage_mean_s must be > 0 s, got "
                              f"{self.outage_mean_s!r}")
        for w in self.windows:
            if len(w) != 2 or not w[0] <= w[1]:
                raise ConfigError(f"DropoutConfig.windows entries are (t_start, t_end) with "
                                  f"t_start <= t_end, got {w!r}")


def check_timing(where: str, rate_hz: float, latency_s: float) -> None:
    """Validate a sensor config's clock (rate > 0) and latency (>= 0)."""
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise ConfigError(f"{where}.rate_hz must be > 0, got {rate_hz!r}")
    if not (latency_s >= 0 and math.isfinite(latency_s)):
        raise ConfigError(f"{where}.latency_s must be >= 0 s, got {latency_s!r}")


def _axes(where: str, v, dim: int) -> np.ndarray:
    try:
        return np.broadcast_to(np.asarray(v, dtype=float), (dim,)).copy()
    except ValueError:
        raise ConfigError(f"{where}: {v!r} does not fit {dim} axes") from None


class ErrorProcess:
    """The errors of one `dim`-vector reading sampled every `dt` seconds (`NoiseConfig`).

    Each step draws a (3, dim) block of standard normals (white, walk, instability), so
    `batch(n)` (one (n, 3, dim) draw) continues the same random stream as n calls of `step()`.
    """

    def __init__(self, cfg: NoiseConfig, dim: int, dt: float, rng: np.random.Generator):
        self.dim, self.dt, self._rng = dim, dt, rng
        self.white = _axes("white_std", cfg.white_std, dim)
        self.turn_on = (_axes("bias", cfg.bias, dim)
                        + _axes("bias_std", cfg.bias_std, dim) * rng.standard_normal(dim))
        self._k = _axes("random_walk", cfg.random_walk, dim) * math.sqrt(dt)
        sigma_gm = _axes("instability", cfg.instability, dim) / GAUSS_MARKOV_ALLAN_PEAK
        self._a = math.exp(-dt / cfg.instability_tau_s)
        self._s = sigma_gm * math.sqrt(1.0 - self._a * self._a)
        self.walk = np.zeros(dim)
        self.gm = sigma_gm * rng.standard_normal(dim)  # started in its stationary law

    @property
    def bias(self) -> np.ndarray:
        """The bias now: turn-on + random walk + instability."""
        return self.turn_on + self.walk + self.gm

    def step(self) -> np.ndarray:
        """Advance one sample; the error (bias + white noise) to add to it."""
        z = self._rng.standard_normal((3, self.dim))
        self.walk = self.walk + self._k * z[1]
        self.gm = self._a * self.gm + self._s * z[2]
        return self.turn_on + self.walk + self.gm + self.white * z[0]

    def steps(self, n: int) -> np.ndarray:
        """The errors of the next n samples, (n, dim): n calls of `step` bit for bit (the same
        draws, the same operations in the same order, compiled), for a sensor sampled several
        times in one control tick."""
        z = self._rng.standard_normal((n, 3, self.dim))
        out = np.empty((n, self.dim))
        walk, gm = self.walk.copy(), self.gm.copy()
        _kernels.error_steps(z, self._k, self._a, self._s, self.turn_on, self.white, walk, gm,
                             out)
        self.walk, self.gm = walk, gm
        return out

    def batch(self, n: int) -> np.ndarray:
        """The errors of the next n samples at once, (n, dim): the same process as `step`."""
        z = self._rng.standard_normal((n, 3, self.dim))
        walk = self.walk + np.cumsum(self._k * z[:, 1], axis=0)
        gm = np.empty((n, self.dim))
        for i in range(self.dim):  # gm_k = a gm_{k-1} + s z_k, continued from the current gm
            gm[:, i], _ = lfilter([self._s[i]], [1.0, -self._a], z[:, 2, i],
                                  zi=[self._a * self.gm[i]])
        self.walk, self.gm = walk[-1].copy(), gm[-1].copy()
        return self.turn_on + walk + gm + self.white * z[:, 0]


class _Dropouts:
    def __init__(self, cfg: DropoutConfig, rng: np.random.Generator):
        self.cfg, self._rng = cfg, rng
        self._never = cfg == DropoutConfig()
        self._outage_until = -math.inf
        self._last_t: float | None = None

    def lost(self, t: float) -> bool:
        cfg = self.cfg
        if self._never:
            return False
        u = self._rng.random(2)  # always two draws a sample: the stream never depends on t
        lost = bool(u[0] < cfg.probability)
        if cfg.outage_rate_hz > 0.0:
            dt = 0.0 if self._last_t is None else t - self._last_t
            if t >= self._outage_until and u[1] < -math.expm1(-cfg.outage_rate_hz * dt):
                self._outage_until = t + self._rng.exponential(cfg.outage_mean_s)
            lost = lost or t < self._outage_until
        self._last_t = t
        return lost or any(a <= t < b for a, b in cfg.windows)


class Sensor:
    """Base of every sensor: clock, latency queue and dropouts. Subclasses implement
    `_measure(t, *truth) -> (value, covariance) | None` (None: nothing detected) and call
    `Sensor.__init__` with their kind, rate, latency, dropouts and seed."""

    kind = "sensor"

    def __init__(self, rate_hz: float, latency_s: float, dropout: DropoutConfig,
                 seed: int = 0, phase_s: float = 0.0):
        check_timing(type(self).__name__, rate_hz, latency_s)
        self.rate_hz, self.latency_s, self.phase_s = float(rate_hz), float(latency_s), phase_s
        self.period = 1.0 / self.rate_hz
        ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(self.kind.encode()),))
        noise_ss, drop_ss = ss.spawn(2)
        self.rng = np.random.default_rng(noise_ss)
        self._dropouts = _Dropouts(dropout, np.random.default_rng(drop_ss))
        self._next_k = 0
        self._queue: deque[Measurement] = deque()
        self.n_sampled = 0  # clock ticks taken
        self.n_lost = 0  # of which dropped (dropout or no detection)

    def _noise(self, noise: NoiseConfig, n: int) -> ErrorProcess:
        """The error process of an n-vector reading on this sensor's clock and stream; its white
        variances become the readings' (read-only) covariance `_cov`."""
        err = ErrorProcess(noise, n, self.period, self.rng)
        self._cov = np.diag(err.white ** 2)
        self._cov.setflags(write=False)
        return err

    def _measure(self, t: float, *truth) -> tuple[np.ndarray, np.ndarray | None] | None:
        raise NotImplementedError

    def due(self, t: float) -> bool:
        """Whether a sample is due at time t (the clock has reached its next tick)."""
        return t + _EPS_T >= self.phase_s + self._next_k * self.period

    def due_indices(self, times: list[float]) -> list[int]:
        """The indices of `times` (ascending) at which successive `sample` calls would take a
        sample; the clock is advanced past them (the caller then samples those times, e.g.
        `Imu.sample_block`, and collects what arrived with `arrived`)."""
        out = []
        nxt = self.phase_s + self._next_k * self.period
        for j, t in enumerate(times):
            if t + _EPS_T >= nxt:
                self._next_k = math.floor((t + _EPS_T - self.phase_s) / self.period) + 1
                nxt = self.phase_s + self._next_k * self.period
                out.append(j)
        return out

    def arrived(self, t: float) -> list[Measurement]:
        """Every queued reading that has arrived by t (oldest first), taken off the queue."""
        out: list[Measurement] = []
        q = self._queue
        while q and q[0].t_arrival <= t + _EPS_T:
            out.append(q.popleft())
        return out

    def sample(self, t: float, *truth) -> list[Measurement]:
        """Take a sample of `truth` if one is due at time t, and return every reading that has
        arrived by t (oldest first; usually none or one). When no sample is due (`due(t)` is
        False) the truth is not used and may be left out."""
        if self.due(t):
            self._next_k = math.floor((t + _EPS_T - self.phase_s) / self.period) + 1
            self.take(t, *truth)
        return self.arrived(t)

    def take(self, t: float, *truth) -> None:
        """Take the sample of `truth` at time t that `sample` takes when one is due, its
        clock already advanced past t (by `due_indices`): the reading is queued until it
        arrives (`arrived`)."""
        self.n_sampled += 1
        lost = self._dropouts.lost(t)
        m = self._measure(t, *truth)  # the error processes advance on every tick
        if lost or m is None:
            self.n_lost += 1
        else:
            value, cov = m
            self._queue.append(Measurement(self.kind, t, t + self.latency_s, value, cov))
