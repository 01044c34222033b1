"""Error-state extended Kalman filter of the helicopter, with latency compensation.

Nominal state: position p and velocity v (NED), attitude quaternion q (w, x, y, z; body FRD ->
NED, R(q) the R of eq. 2.10), gyro bias b_g and accelerometer bias b_a (body FRD), and the deck
reference's pad-position error d_b (NED; see below). Error state (18): dp, dv, dtheta, db_g,
db_a, dd_b with the attitude error in body axes, R_true = R Exp(dtheta)
(the "local" error of J. Sola, "Quaternion kinematics for the error-state Kalman filter",
2017: sec. 5 for the error-state kinematics, sec. 6 for the correction, injection and reset).

Prediction: IMU samples (kind "imu", value (gyro, accel) in FRD) are integrated between
consecutive samples with their mean (trapezoid), accumulated into a delta angle and a
delta velocity expressed in the body frame at the start of the interval, and applied every
1 / predict_rate_hz (the IMU down-sampling of PX4's EKF2): p += v dt + dv_n dt / 2,
v += dv_n = R dv + g dt, q = q (x) Exp(dtheta), the covariance with the first-order error
transition of the same step.

Corrections: "gnss" (antenna position and velocity), "rtk" (baseline to the ship's antenna),
"heading" (ZYX yaw), "altimeter" (laser range to the deck plane), "vision" (the tag's pose in
the camera); the sensor geometry (lever arms, mounts, tag placement) comes from the sensor
configs held in `EkfConfig`. RTK, altimeter and vision need the deck's pose at the
measurement's time: a `deck` reference with `state(t) -> DeckPose` (e.g. a
`heli_mj.world.deck.DeckMotion`, taken as exact, or the ship data link's
`heli_mj.estimation.ship_reference.ShipReference`). Other kinds are ignored. A reference that
states its uncertainty (`covariance(t)` of its pad position and Euler angles, `correlation_s`,
`ready`) is not taken as exact: with `deck_error_std` > 0 its pad-position error is the state
d_b, a first-order Gauss-Markov process of that sigma and correlation time
`deck_error_tau_s` (true pad = reference pad + d_b: RTK, altimeter and vision share it, so
the filter can tell a jump of the reference from a move of the helicopter, which the IMU
rules out); the rest of its covariance (all of it without that state) is folded into each
reading's noise through the reading's Jacobian in the deck's pose, J C J^T, times the number
of deck-referenced readings within its correlation time (they share that error).

Latency: every filter step is kept for `buffer_s` (state, covariance and its IMU increments).
A measurement is fused at the kept step nearest its time of validity (within half a step; its
prediction carries the step's position by v and its attitude by the body rate over the
difference), and the steps after it are
re-propagated from the stored increments, so a measurement fused late gives the estimate it
would have given on time. Each correction is gated by the chi-square test of its normalised
innovation at `gate_probability`, and uses the Joseph form and the error reset of Sola sec. 6.3.
Vision corrections are iterated (relinearised at the corrected state until the correction
settles, at most `vision_iterations` times): through the camera's range to the tag an
attitude error of a tenth of a radian moves the predicted tag by centimetres more than the
linear model says, against millimetre readings.

Output (`Estimate`, at the time `step` is given, carried from the latest IMU sample with that
sample held): the thesis's 12-state x = (s, v, Theta, omega) (heli_mj.model.state)
with Theta = (phi, theta, psi) ZYX from R (eq. 2.10) and omega the latest gyro sample minus
the estimated bias, and its covariance.

Process-noise defaults are PX4 EKF2's (EKF2_GYR_NOISE 0.015 rad/s, EKF2_ACC_NOISE 0.35 m/s^2,
EKF2_GYR_B_NOISE 0.001 rad/s^2, EKF2_ACC_B_NOISE 0.003 m/s^3; initial bias spreads
EKF2_GBIAS_INIT 0.1 rad/s, EKF2_ABIAS_INIT 0.2 m/s^2). PX4 applies them per prediction step
of its 10 ms filter period (variance (sigma dt)^2 a step), so as spectral densities they are
sigma sqrt(0.01 s); this filter stores densities, so its noise does not depend on its rate.
`EkfConfig.matched(imu)` instead takes them from an IMU model (a filter matched to its
sensors, as a consistency test needs).
"""

from __future__ import annotations

import bisect
import math
from collections import Counter, defaultdict
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from heli_mj._jit import inv_stack
from heli_mj.errors import ConfigError
from heli_mj.estimation import _kernels
from heli_mj.model.dynamics import cross, psi_inverse, psi_matrix
from heli_mj.model.state import EUL, NX, POS, RATE, VEL
from heli_mj.sensing.altimeter import AltimeterConfig
from heli_mj.sensing.base import GAUSS_MARKOV_ALLAN_PEAK, DeckPose, Measurement
from heli_mj.sensing.gnss import GnssConfig, RtkConfig, ship_antenna_position, wrap_angle
from heli_mj.sensing.imu import ImuConfig
from heli_mj.sensing.vision import R_BODY_CAM, VisionConfig, tag_pose_and_point
from heli_mj.world.deck import computed_once

_new = object.__new__
PX4_FILTER_PERIOD_S = 0.01  # EKF2's prediction period, the step its noise figures refer to
_PX4 = math.sqrt(PX4_FILTER_PERIOD_S)
NE = 18  # error-state size
DP, DV, DTH, DBG, DBA = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15))
DB = slice(15, 18)  # the deck reference's pad-position error
_I3 = np.eye(3)
_E3 = np.array([0.0, 0.0, 1.0])
KINDS = ("gnss", "rtk", "heading", "altimeter", "vision")  # the corrections it understands
DECK_KINDS = ("rtk", "altimeter", "vision")  # those that need the deck's pose
# the altimeter reading is used only when its beam meets the deck plane at more than 11.5 deg
# (the cosine between the beam and the deck normal above this)
ALTIMETER_MIN_COS = 0.2


def _skew(v) -> np.ndarray:
    """[v]x, the cross-product matrix of a 3-vector (built from floats)."""
    a, b, c = np.asarray(v, dtype=float).tolist()
    return np.array([[0.0, -c, b], [c, 0.0, -a], [-b, a, 0.0]])


_UNCOUNTED: Counter = Counter()  # a replayed update's counts, never read


def _inv(S: np.ndarray) -> np.ndarray:
    """np.linalg.inv(S); a 1 x 1 S with a finite nonzero entry s as the array 1 / s, the
    bits LAPACK's solve of s x = 1 gives (without its per-call cost)."""
    if S.shape == (1, 1):
        s = float(S[0, 0])
        if s != 0.0 and math.isfinite(s):
            return np.array([[1.0 / s]])
    if type(S) is np.ndarray and S.dtype == np.float64 and S.ndim == 2 \
            and S.shape[0] == S.shape[1]:
        return inv_stack(S)  # np.linalg.inv's ufunc as it calls it, without its wrapper
    return np.linalg.inv(S)


def _rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z) (in floats: numpy's per-element
    cost would dominate)."""
    w, x, y, z = np.asarray(q, dtype=float).tolist()
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _euler(q: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, psi) of R(q) = R_psi R_theta R_phi (eq. 2.10), as `euler_from_rotation`,
    in floats."""
    w, x, y, z = q.tolist()
    r20 = 2.0 * (x * z - w * y)
    return (math.atan2(2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
            -math.asin(max(-1.0, min(1.0, r20))),
            math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)))


def _quat_mul_exp(q: np.ndarray, th: np.ndarray) -> np.ndarray:
    """q (x) Exp(th), normalised (th a rotation vector in the body frame; in floats)."""
    t0, t1, t2 = th.tolist()
    a = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if a < 1e-12:
        dw, dx, dy, dz = 1.0, 0.5 * t0, 0.5 * t1, 0.5 * t2
    else:
        s = math.sin(0.5 * a) / a
        dw, dx, dy, dz = math.cos(0.5 * a), s * t0, s * t1, s * t2
    w, x, y, z = q.tolist()
    r = np.array([w * dw - x * dx - y * dy - z * dz, w * dx + x * dw + y * dz - z * dy,
                  w * dy - x * dz + y * dw + z * dx, w * dz + x * dy - y * dx + z * dw])
    return r / math.sqrt(r @ r)


def _inject(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Nominal state x corrected by the error dx (Sola sec. 6.2)."""
    xn = x.copy()
    xn[0:6] += dx[0:6]
    xn[6:10] = _quat_mul_exp(x[6:10], dx[DTH])
    xn[10:19] += dx[9:18]
    return xn


def quat_from_euler(euler: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of R = R_psi R_theta R_phi (eq. 2.10), i.e. intrinsic ZYX."""
    phi, theta, psi = euler
    x, y, z, w = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()
    return np.array([w, x, y, z])


@dataclass(frozen=True)
class EkfConfig:
    """Noise as spectral densities (white: unit/sqrt(Hz); bias random walk: unit/s^0.5),
    initial standard deviations per axis, the filter's rate, buffer and gate, and the sensor
    configs whose geometry the measurement models use."""

    gyro_noise: float = 0.015 * _PX4  # rad/s/sqrt(Hz), EKF2_GYR_NOISE
    accel_noise: float = 0.35 * _PX4  # m/s^2/sqrt(Hz), EKF2_ACC_NOISE
    gyro_bias_noise: float = 0.001 * _PX4  # rad/s/sqrt(s), EKF2_GYR_B_NOISE
    accel_bias_noise: float = 0.003 * _PX4  # m/s^2/sqrt(s), EKF2_ACC_B_NOISE
    init_position_std: float = 0.5  # m
    init_velocity_std: float = 0.5  # m/s
    init_attitude_std: float = 0.1  # rad
    init_gyro_bias_std: float = 0.1  # rad/s, EKF2_GBIAS_INIT
    init_accel_bias_std: float = 0.2  # m/s^2, EKF2_ABIAS_INIT
    gravity: float = 9.81  # m/s^2 (Table 2.1)
    predict_rate_hz: float = 1.0 / PX4_FILTER_PERIOD_S  # 100 Hz, as EKF2
    buffer_s: float = 0.5
    gate_probability: float = 0.9999
    vision_iterations: int = 3  # iterated update: vision's lever (the camera range) bends it
    # the deck reference's pad-position error as a state: a first-order Gauss-Markov process
    # of this standard deviation per NED axis (m; 0: the reference is taken as exact) and
    # correlation time (s)
    deck_error_std: float = 0.0
    deck_error_tau_s: float = 0.2
    gnss: GnssConfig = field(default_factory=GnssConfig)
    rtk: RtkConfig = field(default_factory=RtkConfig)
    altimeter: AltimeterConfig = field(default_factory=AltimeterConfig)
    vision: VisionConfig = field(default_factory=VisionConfig)

    def __post_init__(self) -> None:
        for name in ("gyro_noise", "accel_noise", "gyro_bias_noise", "accel_bias_noise",
                     "init_position_std", "init_velocity_std", "init_attitude_std",
                     "init_gyro_bias_std", "init_accel_bias_std", "deck_error_std"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"EkfConfig.{name} must be finite and >= 0, got {v!r}")
        if not self.predict_rate_hz > 0 or not self.buffer_s > 0:
            raise ConfigError(f"EkfConfig: predict_rate_hz and buffer_s must be > 0, got "
                              f"{self.predict_rate_hz!r}, {self.buffer_s!r}")
        if not (self.deck_error_tau_s > 0 and math.isfinite(self.deck_error_tau_s)):
            raise ConfigError(f"EkfConfig.deck_error_tau_s must be finite and > 0 s, got "
                              f"{self.deck_error_tau_s!r}")
        if not 0.0 < self.gate_probability < 1.0:
            raise ConfigError(f"EkfConfig.gate_probability must be in (0, 1), got "
                              f"{self.gate_probability!r}")

    @classmethod
    def matched(cls, imu: ImuConfig, **overrides) -> EkfConfig:
        """A filter whose IMU noise model is `imu`'s: white densities as they are; the bias
        random walk plus the instability's Gauss-Markov drive (2 sigma^2 / T, a random walk
        over times short against T); initial bias spreads turn-on plus instability."""
        peak = GAUSS_MARKOV_ALLAN_PEAK
        T = imu.instability_tau_s
        sg, sa = imu.gyro_bias_instability / peak, imu.accel_bias_instability / peak
        kw = dict(
            gyro_noise=imu.gyro_noise_density, accel_noise=imu.accel_noise_density,
            gyro_bias_noise=math.sqrt(imu.gyro_bias_random_walk ** 2 + 2 * sg ** 2 / T),
            accel_bias_noise=math.sqrt(imu.accel_bias_random_walk ** 2 + 2 * sa ** 2 / T),
            init_gyro_bias_std=math.hypot(imu.gyro_turn_on_bias_std, sg),
            init_accel_bias_std=math.hypot(imu.accel_turn_on_bias_std, sa))
        kw.update(overrides)
        return cls(**kw)

    def initial_covariance(self) -> np.ndarray:
        return np.diag(np.repeat(np.array([
            self.init_position_std, self.init_velocity_std, self.init_attitude_std,
            self.init_gyro_bias_std, self.init_accel_bias_std, self.deck_error_std]) ** 2, 3))


@dataclass(frozen=True)
class Estimate:
    """What the filter believes at time t: x, the thesis's 12-state (s, v, Theta, omega); the
    nominal quaternion (w, x, y, z, body FRD -> NED); the bias estimates (FRD); P_error, the
    18 x 18 error-state covariance (dp, dv, dtheta, db_g, db_a, and the deck reference's pad
    error d_b) of the latest filter step (shared with the filter: do not modify); `P`, the
    12-state's covariance; and `deck_error`, the estimated pad error of the deck reference
    (true pad = reference pad + deck_error; zero unless `EkfConfig.deck_error_std` > 0)."""

    t: float
    x: np.ndarray
    quaternion: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    P_error: np.ndarray
    gyro_sample_var: float = 0.0  # white-noise variance of one gyro sample (rad/s)^2
    deck_error: np.ndarray | None = None  # the deck reference's estimated pad error (NED, m)

    @computed_once  # functools.cached_property's, without its lock
    def R(self) -> np.ndarray:
        """Body FRD -> NED."""
        return _rot(self.quaternion)

    @computed_once  # functools.cached_property's, without its lock
    def P(self) -> np.ndarray:
        """Covariance of x: Theta = Theta_est + Psi(Theta) dtheta (eq. 2.19, dtheta a body
        rotation) and omega = gyro - b_g, so it adds one gyro sample's white noise."""
        J = np.zeros((NX, NE))
        J[POS, DP] = _I3
        J[VEL, DV] = _I3
        J[EUL, DTH] = psi_matrix(self.x[EUL])
        J[RATE, DBG] = -_I3
        P = J @ self.P_error @ J.T
        P[RATE, RATE] += _I3 * self.gyro_sample_var
        return P


def estimation_error(est: Estimate, position: np.ndarray, velocity: np.ndarray,
                     R: np.ndarray, bias: np.ndarray | None = None) -> np.ndarray:
    """Truth minus estimate in the error-state's terms: (dp, dv, dtheta) with R = R_est
    Exp(dtheta), and (db_g, db_a) when the true biases (gyro, accel) are given."""
    dth = Rotation.from_matrix(est.R.T @ R, assume_valid=True).as_rotvec()
    e = [position - est.x[POS], velocity - est.x[VEL], dth]
    if bias is not None:
        e += [bias[:3] - est.gyro_bias, bias[3:] - est.accel_bias]
    return np.concatenate(e)


def nees(est: Estimate, error: np.ndarray) -> float:
    """Normalised estimation error squared e^T P^-1 e over the first len(error) error
    states."""
    n = len(error)
    return float(error @ np.linalg.solve(est.P_error[:n, :n], error))


class _MovedDeck:
    """A deck pose (`DeckPose`): the reference's attitude R with its pad moved."""

    __slots__ = ("position", "R")

    def __init__(self, position, R):
        self.position, self.R = position, R


class _Step:
    """One kept filter step: the state at t, the IMU increments that led to it and the
    measurements processed at it (`ms`, in order of time of validity: a re-propagation of the
    step processes them again)."""

    __slots__ = ("t", "x", "P", "dth", "dv", "dt", "ms")

    def __init__(self, t, x, P, dth, dv, dt):
        self.t, self.x, self.P, self.dth, self.dv, self.dt = t, x, P, dth, dv, dt
        self.ms: list[Measurement] = []


class Ekf:
    """The filter. `step(t, measurements)` at each control tick: it takes every measurement
    that arrived since the last call (IMU and the rest, in any order) and returns the
    `Estimate` at t (carried from the latest IMU sample with that sample held).

    x0: the initial 12-state (thesis layout); the biases (and the deck error) start at zero
    with the config's initial covariance. deck: the deck reference RTK, altimeter and vision
    need (see the module docstring); deck_kinds: the kinds of reading that use it (their
    rates count the readings sharing its error). `stats`
    counts, per kind, the readings fused, rejected (gate, or no usable model), too old for the
    buffer, or ignored (kinds it does not use); `last_nis` keeps each kind's latest
    normalised innovation squared.
    """

    def __init__(self, config: EkfConfig | None = None, t0: float = 0.0,
                 x0: np.ndarray | None = None, deck=None,
                 deck_kinds: tuple[str, ...] = DECK_KINDS):
        self.config = cfg = config or EkfConfig()
        self.deck = deck
        x0 = np.zeros(NX) if x0 is None else np.asarray(x0, dtype=float)
        x = np.concatenate([x0[POS], x0[VEL], quat_from_euler(x0[EUL]), np.zeros(9)])
        self._steps: list[_Step] = [_Step(float(t0), x, cfg.initial_covariance(),
                                          np.zeros(3), np.zeros(3), 0.0)]
        self._times: list[float] = [float(t0)]
        self._dt = 1.0 / cfg.predict_rate_hz
        self._iterations = {"vision": max(1, int(cfg.vision_iterations))}
        self._gates = {m: float(chi2.ppf(cfg.gate_probability, m)) for m in range(1, 7)}
        rates = {"rtk": cfg.rtk.rate_hz, "altimeter": cfg.altimeter.rate_hz,
                 "vision": cfg.vision.rate_hz}
        self._deck_rate = sum(rates[k] for k in deck_kinds)  # deck-referenced readings a s
        # process noise per second on (dp, dv, dtheta, db_g, db_a)
        self._q_diag = np.repeat([0.0, cfg.accel_noise ** 2, cfg.gyro_noise ** 2,
                                  cfg.gyro_bias_noise ** 2, cfg.accel_bias_noise ** 2, 0.0], 3)
        self._b_var = cfg.deck_error_std ** 2
        self._F = np.eye(NE)  # the error transition's buffer (see _propagate)
        # _propagate's other buffers: the kernel's aux, R, [u]x, [a]x, R [u]x, [a]x^2, F P
        self._aux = np.empty(_kernels.N_AUX)
        self._R, self._U, self._K, self._RdvX, self._KK = (np.empty((3, 3)) for _ in range(5))
        self._FP = np.empty((NE, NE))
        self._gravity, self._tau = float(cfg.gravity), float(cfg.deck_error_tau_s)

        # IMU accumulation since the last kept step (`_kernels.imu_accumulate`'s layout):
        # the latest sample's time, no previous sample, a 1 ms sample interval until one
        self._imu = np.zeros(_kernels.IMU_STATE)
        self._imu[_kernels.S_T] = float(t0)
        self._imu[_kernels.S_IMU_DT] = 0.001
        self._pending: list[Measurement] = []
        self._deck_memo: dict[float, tuple] | None = None  # `_deck`'s, during a fusion
        self._vision_rm: tuple | None = None  # (reading, its rotation matrix) of one update
        # the sensor geometry the measurement models use, as arrays once (the configs are
        # frozen): lever arms and their skew matrices
        self._levers = {k: np.asarray(v, dtype=float) for k, v in (
            ("gnss", cfg.gnss.antenna_body), ("rtk", cfg.rtk.antenna_body),
            ("altimeter", cfg.altimeter.position_body))}
        self._lever_skews = {k: _skew(v) for k, v in self._levers.items()}
        self._skew_e3 = _skew(_E3)
        self._ship_antenna = np.asarray(cfg.rtk.ship_antenna_deck, dtype=float)
        # per kind: fused, rejected (gate or model), too_old (beyond the buffer), ignored
        self.stats: defaultdict[str, Counter] = defaultdict(Counter)
        self.last_nis: dict[str, float] = {}

    # ---- prediction -------------------------------------------------------------------
    def _propagate(self, x: np.ndarray, P: np.ndarray, dth: np.ndarray, dv: np.ndarray,
                   dt: float, cov: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        # the nominal state in one compiled call (`_kernels.nominal_step`: the floats of
        # eq. 2.10, dv_n = R dv + g dt and q (x) Exp(dtheta)); aux: R, u, a and fb for F
        xn = np.empty(19)
        aux = self._aux
        d0, d1, d2 = dth.tolist() if type(dth) is np.ndarray else dth
        v0, v1, v2 = dv.tolist() if type(dv) is np.ndarray else dv
        if not cov:
            _kernels.nominal_step(x, float(d0), float(d1), float(d2), float(v0), float(v1),
                                  float(v2), float(dt), self._gravity, self._tau, xn, aux)
            return xn, None
        # first-order error transition over the step (Sola sec. 5.4, local attitude error);
        # the constant blocks of the buffer F stay as set in __init__. The kernel also
        # writes R(q), U = [u]x and K = [a]x (u = dv - b_a dt, a = dth - b_g dt) into
        # their buffers.
        R, U, K, RdvX, KK = self._R, self._U, self._K, self._RdvX, self._KK
        _kernels.nominal_step_mats(x, float(d0), float(d1), float(d2), float(v0), float(v1),
                                   float(v2), float(dt), self._gravity, self._tau, xn, aux,
                                   R, U, K)
        fb = float(aux[15])
        np.matmul(R, U, out=RdvX)
        np.matmul(K, K, out=KK)
        # F[dp, dv] = I dt, F[dp, dtheta] = -h RdvX, F[dp, db_a] = -h dt R, F[dv, dtheta] =
        # -RdvX, F[dv, db_a] = -R dt, F[dtheta, dtheta] = I - K + K K / 2 (Exp(-dtheta), to
        # second order), F[dtheta, db_g] = -I dt, F[d_b, d_b] = I fb: one compiled call
        F = self._F
        dt = float(dt)
        _kernels.error_transition_blocks(F, R, RdvX, K, KK, dt, 0.5 * dt, fb)
        Pn = np.matmul(np.matmul(F, P, out=self._FP), F.T)  # F P F^T
        # Q dt on the diagonal; the deck error's drive keeps its variance: sigma^2 (1 -
        # exp(-2 dt / tau))
        b_var = self._b_var
        _kernels.add_process_noise(Pn, self._q_diag, dt, bool(b_var),
                                   b_var * (1.0 - fb * fb) if b_var else 0.0)
        return xn, Pn

    def _add_imu(self, imu: list[Measurement]) -> None:
        """The IMU samples `imu` (in time order) integrated into the accumulation since the
        last kept step (`_kernels.imu_accumulate`: the trapezoid of consecutive samples, the
        delta velocity in the body frame at the accumulation's start), a filter step kept
        each time the accumulation reaches the filter's period."""
        u = np.array([m.value for m in imu], dtype=float)
        t = np.array([m.t_valid for m in imu], dtype=float)
        st = self._imu
        period = self._dt - 1e-9
        i = 0
        while True:
            i = _kernels.imu_accumulate(u, t, i, st, period)
            if i < 0:
                return
            t_step, dt = imu[i - 1].t_valid, float(st[_kernels.S_ACC_DT])
            dth_a = st[_kernels.S_DTH:_kernels.S_DTH + 3].copy()
            dv_a = st[_kernels.S_DV:_kernels.S_DV + 3].copy()
            last = self._steps[-1]
            x, P = self._propagate(last.x, last.P, dth_a, dv_a, dt)
            self._steps.append(_Step(t_step, x, P, dth_a, dv_a, dt))
            self._times.append(t_step)
            st[_kernels.S_ACC_DT] = 0.0
            st[_kernels.S_DTH:_kernels.S_DV + 3] = 0.0
            if self._times[0] < t_step - self.config.buffer_s - 50 * self._dt:
                k = bisect.bisect_left(self._times, t_step - self.config.buffer_s)
                del self._steps[:k], self._times[:k]

    # ---- corrections ------------------------------------------------------------------
    def _deck(self, kind: str, t: float, b: np.ndarray) -> tuple[DeckPose | None,
                                                                 np.ndarray | None]:
        """The deck's pose at t: the reference's, its pad moved by the estimated deck error b
        when that is a state (None while a reference with `ready` is not), and, when the
        reference states one (`covariance(t)`), the covariance of the (pad position,
        rotation vector in NED) errors not in the state (all six, or the rotation's only)."""
        if self.deck is None:
            raise ConfigError(f"Ekf got a {kind!r} measurement but has no deck reference; "
                              f"pass deck= (anything with state(t) -> .position, .R)")
        if not getattr(self.deck, "ready", True):
            return None, None  # a reference with nothing to go on yet
        # the reference's pose and covariance at t, once per fusion (`_fuse`: the reference
        # does not change during it; a vision reading's iterations ask again at its t), and
        # afresh outside one
        memo = self._deck_memo
        hit = None if memo is None else memo.get(t)
        if hit is None:
            hit = self._deck_reference(t)
            if memo is not None:
                memo[t] = hit
        ds, out = hit
        if self._b_var:  # its pad moved by b (the attitude, and so R, the reference's)
            ds = _MovedDeck(ds.position + b, ds.R)
        return ds, out

    def _deck_reference(self, t: float) -> tuple[DeckPose, np.ndarray | None]:
        """The reference's pose at t and the covariance `_deck` describes (None when the
        reference states none)."""
        ds = self.deck.state(t)
        cov = getattr(self.deck, "covariance", None)
        if cov is None:
            return ds, None
        # the reference's error is shared by every deck-referenced reading within its
        # correlation time (RTK, altimeter and vision alike): n = correlation_s * (the sum of
        # their rates) readings per independent reference error, so each carries n times its
        # variance (together the information of one reading, not of n)
        C = cov(t) * max(1.0, self._deck_rate * float(getattr(self.deck, "correlation_s", 0.0)))
        # Euler errors into a rotation vector in NED: R_d Psi^-1 dTheta (eq. 2.18)
        E = ds.R @ psi_inverse(ds.euler)
        out = np.zeros((6, 6))
        out[3:6, 3:6] = E @ C[3:6, 3:6] @ E.T
        if not self._b_var:  # the pad's error is not a state: all of it is noise
            out[0:3, 0:3] = C[0:3, 0:3]
            out[0:3, 3:6] = C[0:3, 3:6] @ E.T
            out[3:6, 0:3] = out[0:3, 3:6].T
        return ds, out

    def _model(self, x: np.ndarray, s: _Step, m: Measurement):
        """(innovation, H, R_noise) of measurement m for nominal state x at kept step s, or
        None to skip it."""
        cfg = self.config
        p, v, bg = x[0:3], x[3:6], x[10:13]
        shift = m.t_valid - s.t
        omega = (s.dth / s.dt if s.dt > 0 else np.zeros(3)) - bg  # the step's body rate
        # the state carried from the kept step to the measurement's time of validity (up to
        # half a step): ds = v dt and R Exp(omega dt) (through a camera's range to the tag, a
        # body rate of 0.1 rad/s over 5 ms moves the tag by about the pixel noise)
        R = _rot(_quat_mul_exp(x[6:10], omega * shift)) if shift else _rot(x[6:10])
        ps = p + v * shift
        H = np.zeros((len(m.value), NE))
        kind = m.kind
        Cd = Jd = None  # the deck reference's covariance and the measurement's Jacobian in it
        if kind == "gnss":
            lever, lever_x = self._levers[kind], self._lever_skews[kind]
            wl = cross(omega, lever)
            h = np.concatenate([ps + R @ lever, v + R @ wl])
            H[0:3, DP], H[0:3, DV], H[0:3, DTH] = _I3, shift * _I3, -R @ lever_x
            H[3:6, DV], H[3:6, DTH], H[3:6, DBG] = _I3, -R @ _skew(wl), R @ lever_x
            y = m.value - h
        elif kind == "rtk":
            lever = self._levers[kind]
            deck, Cd = self._deck(kind, m.t_valid, x[16:19])
            if deck is None:
                return None
            ship = ship_antenna_position(deck, self._ship_antenna)
            y = m.value - (ps + R @ lever - ship)
            H[:, DP], H[:, DV], H[:, DTH] = _I3, shift * _I3, -R @ self._lever_skews[kind]
            # the ship antenna through the deck's pose
            Jd = np.hstack([-_I3, _skew(ship - deck.position)])
        elif kind == "heading":
            r00, r10 = R[0, 0], R[1, 0]
            den = r00 * r00 + r10 * r10
            y = np.array([wrap_angle(float(m.value[0]) - math.atan2(r10, r00))])
            # d psi / d dtheta from dR[:, 0] = R (0, dth_z, -dth_y)
            H[0, 7] = (-r00 * R[1, 2] + r10 * R[0, 2]) / den
            H[0, 8] = (r00 * R[1, 1] - r10 * R[0, 1]) / den
        elif kind == "altimeter":
            deck, Cd = self._deck(kind, m.t_valid, x[16:19])
            if deck is None:
                return None
            lever = self._levers[kind]
            n = deck.R[:, 2]
            d = R[:, 2]
            D = float(n @ d)
            if D < ALTIMETER_MIN_COS:  # beam nearly parallel to the deck: too nonlinear
                return None
            r = deck.position - ps - R @ lever  # from the sensor to the pad
            N = float(n @ r)
            y = m.value - N / D
            nR = n @ R
            H[0, DP] = -n / D
            H[0, DV] = -shift * n / D
            H[0, DTH] = (nR @ self._lever_skews[kind]) / D + N * (nR @ self._skew_e3) / D ** 2
            # the plane through the deck's pose (n' = n + dth x n)
            Jd = np.concatenate([n / D, cross(n, r) / D - N * cross(n, d) / D ** 2])[None]
        elif kind == "vision":
            deck, Cd = self._deck(kind, m.t_valid, x[16:19])
            if deck is None:
                return None
            vc = cfg.vision
            R_ct, t_ct, p_tag = tag_pose_and_point(ps, R, deck, vc.camera, vc.tag)
            rm = self._vision_rm  # the reading's rotation, once per update (its iterations)
            if rm is None or rm[0] is not m:
                rm = self._vision_rm = (m, Rotation.from_rotvec(m.value[3:]).as_matrix())
            R_meas = rm[1]
            y = np.concatenate([m.value[:3] - t_ct,
                                Rotation.from_matrix(R_ct.T @ R_meas,
                                                     assume_valid=True).as_rotvec()])
            Rbc_T_RT = R_BODY_CAM.T @ R.T
            H[0:3, DP] = -Rbc_T_RT
            H[0:3, DV] = -shift * Rbc_T_RT
            H[0:3, DTH] = R_BODY_CAM.T @ _skew(R.T @ (p_tag - ps))
            H[3:6, DTH] = -R_ct.T @ R_BODY_CAM.T
            # the tag's pose in the camera through the deck's pose
            Jd = np.zeros((6, 6))
            Jd[0:3, 0:3] = Rbc_T_RT
            Jd[0:3, 3:6] = -Rbc_T_RT @ _skew(p_tag - deck.position)
            Jd[3:6, 3:6] = R_ct.T @ Rbc_T_RT
        else:
            return None
        if Jd is not None and self._b_var:  # the pad's error, a state
            H[:, DB] = Jd[:, 0:3]
        if Cd is None:
            return y, H, m.covariance
        # the reference's uncertainty folded into the measurement noise: J_deck C J_deck^T
        return y, H, m.covariance + Jd @ Cd @ Jd.T

    def _update(self, s: _Step, m: Measurement, first: bool = True) -> None:
        """Correct step s with measurement m; `first`: its first processing (counted in
        `stats` and `last_nis`; a replay after a re-propagation is not counted again)."""
        st = self.stats[m.kind] if first else _UNCOUNTED  # a replay: counted once
        self._vision_rm = None
        model = self._model(s.x, s, m)
        if model is None:
            st["rejected"] += 1
            return
        y, H, Rn = model
        P = s.P
        PHt = P @ H.T
        Sinv = _inv(H @ PHt + Rn)
        Sy = Sinv @ y
        d2 = float(y @ Sy)  # normalised innovation squared
        if first:
            self.last_nis[m.kind] = d2
        if d2 > self._gates[len(y)]:
            st["rejected"] += 1
            return
        st["fused"] += 1
        K = PHt @ Sinv
        dx = K @ y
        # iterated update (Gauss-Newton on the prior and the measurement): relinearise at the
        # corrected state, for measurements whose model bends over the prior's spread
        for _ in range(self._iterations.get(m.kind, 1) - 1):
            model = self._model(_inject(s.x, dx), s, m)
            if model is None:
                break
            y_i, H, _ = model
            PHt = P @ H.T
            K = PHt @ _inv(H @ PHt + Rn)
            dx, dx_prev = K @ (y_i + H @ dx), dx
            if np.max(np.abs(dx - dx_prev)) < 1e-4:  # converged (m, m/s, rad)
                break
        # Joseph form (I - K H) P (I - K H)^T + K R K^T, with A = (I - K H) P
        A = P - K @ PHt.T
        P = A - (A @ H.T) @ K.T + K @ (Rn @ K.T)
        # error reset (Sola sec. 6.3): G = I except I - [dtheta / 2]x on the attitude block
        Gt = _I3 - 0.5 * _skew(dx[DTH])
        P[DTH, :] = Gt @ P[DTH, :]
        P[:, DTH] = P[:, DTH] @ Gt.T
        s.x, s.P = _inject(s.x, dx), 0.5 * (P + P.T)  # round-off would make it drift apart

    def _fuse(self, ready: list[Measurement]) -> None:
        # the deck reference's poses asked for during this fusion, kept for it only (the
        # reference may change between fusions)
        self._deck_memo = {}
        try:
            self._fuse_steps(ready)
        finally:
            self._deck_memo = None

    def _fuse_steps(self, ready: list[Measurement]) -> None:
        times = self._times
        by_step: dict[int, list[Measurement]] = {}
        for m in ready:
            j = bisect.bisect_left(times, m.t_valid)
            if j == len(times) or (j > 0 and m.t_valid - times[j - 1] <= times[j] - m.t_valid):
                j -= 1
            by_step.setdefault(j, []).append(m)
        j0 = min(by_step)
        steps = self._steps
        # a measurement older than the newest step (its latency) corrects the step at its time
        # of validity; every later step is propagated again from it, and the measurements
        # processed at those steps before are processed again, in their order of time of
        # validity with the new ones: the result is that of the measurements arriving in order
        # (without the replay, a re-propagation dropped them: in the default realistic
        # landing, 509 of its 707 altimeter corrections, overwritten by the RTK, GNSS and
        # heading readings' 100 ms latency)
        for j in range(j0, len(steps)):
            s = steps[j]
            new = by_step.get(j, ())
            if j > j0:  # re-propagate from the corrected step before
                prev = steps[j - 1]
                s.x, s.P = self._propagate(prev.x, prev.P, s.dth, s.dv, s.dt)
                if s.ms:
                    todo = sorted([(m, False) for m in s.ms] + [(m, True) for m in new],
                                  key=lambda e: e[0].t_valid)
                    for m, first in todo:
                        self._update(s, m, first)
                    if new:
                        s.ms = [m for m, _ in todo]
                    continue
            for m in new:
                self._update(s, m)
            if new:
                s.ms = sorted(s.ms + list(new), key=lambda m: m.t_valid) if s.ms else list(new)

    # ---- the interface ----------------------------------------------------------------
    def step(self, t: float, measurements: list[Measurement] = ()) -> Estimate:
        """Take the measurements that arrived by time t and return the estimate."""
        imu = []
        for m in measurements:
            if m.kind == "imu":
                imu.append(m)
            elif m.kind in KINDS:
                self._pending.append(m)
            else:
                self.stats[m.kind]["ignored"] += 1
        if imu:
            if len(imu) > 1:
                imu.sort(key=lambda m: m.t_valid)
            self._add_imu(imu)
        if self._pending:
            t_last, t_first = self._times[-1], self._times[0]
            ready, keep = [], []
            for m in self._pending:
                if m.t_valid < t_first - 0.5 * self._dt:
                    self.stats[m.kind]["too_old"] += 1
                elif m.t_valid <= t_last + 0.5 * self._dt:
                    ready.append(m)
                else:
                    keep.append(m)
            self._pending = keep
            if ready:
                self._fuse(sorted(ready, key=lambda m: m.t_valid))
        return self.estimate(t)

    def estimate(self, t: float | None = None) -> Estimate:
        """The estimate at time t (default: the latest IMU sample): the last kept step carried
        forward by the IMU increments accumulated since, and from the latest sample to t (if
        later) with that sample held (nominal state only; covariance of the kept step). The
        samples of a control tick's physics steps end one step before the tick: carried to it,
        the estimate is of the state the pilot acts on."""
        s = self._steps[-1]
        x = s.x
        st = self._imu.tolist()
        K = _kernels
        acc_dt = st[K.S_ACC_DT]
        if acc_dt > 0.0:
            x, _ = self._propagate(x, s.P, st[K.S_DTH:K.S_DTH + 3], st[K.S_DV:K.S_DV + 3],
                                   acc_dt, cov=False)
        have_u = st[K.S_HAVE_U] != 0.0
        t_est = st[K.S_T] if have_u else s.t
        if t is not None and have_u and t > t_est + 1e-12:
            h = t - t_est
            u = st[K.S_U:K.S_U + 6]
            x, _ = self._propagate(x, s.P, (u[0] * h, u[1] * h, u[2] * h),
                                   (u[3] * h, u[4] * h, u[5] * h), h, cov=False)
            t_est = t
        out = np.empty(NX)
        out[0:6] = x[0:6]
        out[EUL] = _euler(x[6:10])
        out[RATE] = np.array(st[K.S_GYRO:K.S_GYRO + 3]) - x[10:13]
        # `Estimate(...)`'s instance (its fields in its __dict__, as the frozen dataclass's
        # __init__ puts them) without that __init__'s per-field cost, at every tick
        est = _new(Estimate)
        est.__dict__.update(
            t=t_est, x=out, quaternion=x[6:10].copy(), gyro_bias=x[10:13].copy(),
            accel_bias=x[13:16].copy(), P_error=s.P,
            gyro_sample_var=self.config.gyro_noise ** 2 / st[K.S_IMU_DT],
            deck_error=x[16:19].copy())
        return est
