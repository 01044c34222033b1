"""The error-state EKF (heli_mj.estimation.ekf) on a synthetic flight: exact models
(Jacobians against differences, noise-free integration), consistency (time-averaged NEES
inside its 95 % chi-square band), latency compensation, outages, gating, determinism."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from heli_mj import ConfigError
from heli_mj.estimation.ekf import (
    NE,
    Ekf,
    EkfConfig,
    _euler,
    _inject,
    _rot,
    _Step,
    estimation_error,
    nees,
    quat_from_euler,
)
from heli_mj.model.dynamics import euler_from_rotation, rotation
from heli_mj.model.state import EUL, NX, POS, RATE, VEL
from heli_mj.sensing.altimeter import AltimeterConfig
from heli_mj.sensing.base import DropoutConfig, Measurement, NoiseConfig
from heli_mj.sensing.gnss import GnssConfig, HeadingConfig, RtkConfig
from heli_mj.sensing.imu import ImuConfig
from heli_mj.sensing.synthetic import SmoothFlight, fly, rms, sample_all, sensor_suite
from heli_mj.sensing.vision import VisionConfig
from heli_mj.world.deck import DeckState, SinusoidDeck

FLIGHT = SmoothFlight()
DECK = SinusoidDeck(scale=0.3)  # a moving, tilting deck under the flight
IMU = ImuConfig()
QUIET_IMU = ImuConfig(**{f"{s}_{k}": 0.0 for s in ("gyro", "accel") for k in (
    "noise_density", "bias_instability", "bias_random_walk", "turn_on_bias_std")})
ALL = ("imu", "gnss", "rtk", "heading", "altimeter", "vision")
NO_OUTAGES = RtkConfig(dropout=DropoutConfig())


def _truth_x(t: float) -> np.ndarray:
    tr = FLIGHT.truth(t)
    return np.concatenate([tr.position, tr.velocity, tr.euler, tr.omega])


def _start(cfg: EkfConfig, seed: int, cls=Ekf) -> Ekf:
    """A filter started at t = 0 from the truth plus an error drawn from its own P0."""
    tr = FLIGHT.truth(0.0)
    e = np.random.default_rng(1000 + seed).multivariate_normal(
        np.zeros(NE), cfg.initial_covariance())
    x0 = np.zeros(NX)
    x0[POS], x0[VEL] = tr.position - e[0:3], tr.velocity - e[3:6]
    x0[EUL] = euler_from_rotation(tr.R @ Rotation.from_rotvec(-e[6:9]).as_matrix())
    return cls(cfg, 0.0, x0, deck=DECK)


def _errors(out) -> np.ndarray:
    return np.array([estimation_error(e, tr.position, tr.velocity, tr.R, b)
                     for e, tr, b in zip(out["est"], out["truth"], out["bias"], strict=True)])


def test_imports_no_mujoco():
    code = "import sys, heli_mj.estimation.ekf; assert 'mujoco' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_noise_free_integration_is_exact():
    """A perfect IMU and no corrections: the trapezoid + delta-velocity integration follows
    the analytic flight (accelerating, rotating) to micrometres over 10 s."""
    ekf = Ekf(EkfConfig(), 0.0, _truth_x(0.0), deck=DECK)
    out = fly(FLIGHT, DECK, sensor_suite(0, imu=QUIET_IMU, kinds=("imu",)), ekf, 10.0)
    e = _errors(out)[-1]
    assert np.abs(e[0:3]).max() < 1e-4 and np.abs(e[3:6]).max() < 1e-4
    assert np.abs(e[6:9]).max() < 1e-6


def test_quaternion_helpers_match_eq_2_10():
    rng = np.random.default_rng(0)
    for _ in range(50):
        eul = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        q = quat_from_euler(eul)
        np.testing.assert_allclose(_rot(q), rotation(eul), atol=1e-12)
        np.testing.assert_allclose(_euler(q), euler_from_rotation(rotation(eul)), atol=1e-9)


def _noise_free_suite():
    q = NoiseConfig()
    return sensor_suite(
        0, gnss=GnssConfig(latency_s=0.0, antenna_body=(0.3, -0.1, -0.2), position_noise=q,
                           velocity_noise=q),
        rtk=RtkConfig(latency_s=0.0, antenna_body=(0.3, -0.1, -0.2), noise=q,
                      dropout=DropoutConfig()),
        heading=HeadingConfig(latency_s=0.0, noise=q),
        altimeter=AltimeterConfig(latency_s=0.0, noise=q),
        vision=VisionConfig(latency_s=0.0, pixel_noise_px=1e-9),
        kinds=("gnss", "rtk", "heading", "altimeter", "vision"))


@pytest.mark.parametrize("t", [1.3, 7.9])
@pytest.mark.parametrize("deck_error_std", [0.0, 0.02])
def test_measurement_models_match_the_sensors_and_their_jacobians(t, deck_error_std):
    """At the true state every noise-free reading is predicted exactly, and each H is the
    derivative of the prediction w.r.t. the error state (central differences), the deck
    reference's pad error included when it is a state."""
    cfg = EkfConfig(gnss=GnssConfig(antenna_body=(0.3, -0.1, -0.2)),
                    rtk=RtkConfig(antenna_body=(0.3, -0.1, -0.2)),
                    deck_error_std=deck_error_std)
    ekf = Ekf(cfg, 0.0, deck=DECK)
    tr = FLIGHT.truth(t)
    ms = sample_all(_noise_free_suite(), tr, DECK.state(t))
    assert sorted(m.kind for m in ms) == ["altimeter", "gnss", "heading", "rtk", "vision"]
    x = np.concatenate([tr.position, tr.velocity, quat_from_euler(tr.euler), np.zeros(9)])
    dt = 0.01
    step = _Step(t, x, np.eye(NE), tr.omega * dt, np.zeros(3), dt)  # omega for the lever arm
    for m in ms:
        y, H, _ = ekf._model(x, step, m)
        np.testing.assert_allclose(y, 0.0, atol=1e-6, err_msg=m.kind)
        Hn = np.empty_like(H)
        for i in range(NE):
            d = np.zeros(NE)
            d[i] = 1e-6
            hi = ekf._model(_inject(x, d), step, m)[0]
            lo = ekf._model(_inject(x, -d), step, m)[0]
            Hn[:, i] = -(hi - lo) / 2e-6  # y = z - h: dy = -H dx
        np.testing.assert_allclose(H, Hn, atol=2e-6, err_msg=m.kind)
        in_deck = deck_error_std > 0 and m.kind in ("rtk", "altimeter", "vision")
        assert (np.abs(H[:, 15:18]).max() > 0.1) == in_deck, m.kind


class _DeckWithSigma:
    """A deck reference with a stated covariance of (pad position, Euler angles), its pose
    moved by `delta` (the same six)."""

    correlation_s = 0.0  # no inflation: the folded noise is J C J^T itself

    def __init__(self, C, delta=None):
        self.C, self.delta = C, np.zeros(6) if delta is None else np.asarray(delta, float)

    def state(self, t):
        ds = DECK.state(t)
        return DeckState(t=ds.t, position=ds.position + self.delta[:3],
                         euler=ds.euler + self.delta[3:], velocity=ds.velocity,
                         euler_rate=ds.euler_rate, acceleration=ds.acceleration,
                         euler_acc=ds.euler_acc)

    def covariance(self, t):
        return self.C


@pytest.mark.parametrize("t", [1.3, 7.9])
@pytest.mark.parametrize("pad_state", [False, True])
def test_the_deck_references_sigma_is_folded_into_the_deck_readings_noise(t, pad_state):
    """RTK, altimeter and vision against a deck reference that states its covariance C: the
    noise the filter uses is the reading's own plus J C J^T, J the derivative of the
    predicted reading w.r.t. the reference's pad position and Euler angles (central
    differences); with the pad's error a state of the filter, the attitude's part only.
    GNSS and heading, which need no deck, are left as they are."""
    C = np.diag([0.02, 0.03, 0.015, 0.004, 0.006, 0.003]) ** 2
    cfg = EkfConfig(deck_error_std=0.02 if pad_state else 0.0)
    tr = FLIGHT.truth(t)
    ms = sample_all(_noise_free_suite(), tr, DECK.state(t))
    x = np.concatenate([tr.position, tr.velocity, quat_from_euler(tr.euler), np.zeros(9)])
    step = _Step(t, x, np.eye(NE), tr.omega * 0.01, np.zeros(3), 0.01)
    folded = Ekf(cfg, 0.0, deck=_DeckWithSigma(C))
    for m in ms:
        _, _, Rn = folded._model(x, step, m)
        if m.kind in ("gnss", "heading"):
            np.testing.assert_array_equal(Rn, m.covariance)
            continue
        J = np.empty((len(m.value), 6))
        for i in range(6):
            d = np.zeros(6)
            d[i] = 1e-6
            hi = Ekf(cfg, 0.0, deck=_DeckWithSigma(C, d))._model(x, step, m)[0]
            lo = Ekf(cfg, 0.0, deck=_DeckWithSigma(C, -d))._model(x, step, m)[0]
            J[:, i] = (hi - lo) / 2e-6
        Cf = C.copy()
        if pad_state:
            Cf[0:3, :] = Cf[:, 0:3] = 0.0
        want = m.covariance + J @ Cf @ J.T
        np.testing.assert_allclose(Rn, want, rtol=1e-4, atol=1e-12, err_msg=m.kind)
        added = np.diag(Rn - m.covariance)
        assert np.all(added >= 0) and added.max() > 0, m.kind


def test_a_reference_correlated_over_time_counts_every_deck_reading_in_it():
    """A reference whose error is correlated over correlation_s: each deck reading's share
    of it is n = correlation_s * (the deck readings' rates summed) times its variance."""
    C = np.diag([0.02, 0.02, 0.02, 0.001, 0.001, 0.001]) ** 2
    ref = _DeckWithSigma(C)
    ref.correlation_s = 0.25
    t = 2.0
    tr = FLIGHT.truth(t)
    m = next(m for m in sample_all(_noise_free_suite(), tr, DECK.state(t)) if m.kind == "rtk")
    x = np.concatenate([tr.position, tr.velocity, quat_from_euler(tr.euler), np.zeros(9)])
    step = _Step(t, x, np.eye(NE), tr.omega * 0.01, np.zeros(3), 0.01)
    one = _DeckWithSigma(C)
    base = Ekf(EkfConfig(), 0.0, deck=one)._model(x, step, m)[2] - m.covariance
    for kinds, n in ((("rtk", "altimeter", "vision"), 0.25 * 80.0), (("rtk",), 0.25 * 10.0)):
        Rn = Ekf(EkfConfig(), 0.0, deck=ref, deck_kinds=kinds)._model(x, step, m)[2]
        np.testing.assert_allclose(Rn - m.covariance, n * base, rtol=1e-9)


def _flight(cfg: EkfConfig, seed: int, seconds: float, kinds=ALL, **sensor_cfgs):
    ekf = _start(cfg, seed)
    sensors = sensor_suite(seed, imu=IMU, kinds=kinds, **sensor_cfgs)
    return fly(FLIGHT, DECK, sensors, ekf, seconds), ekf


SEEDS = range(6)
T_FLIGHT = 12.0


@pytest.fixture(scope="module")
def matched_runs():
    """Six seeds of the synthetic flight with every sensor and a filter matched to them."""
    cfg = EkfConfig.matched(IMU)
    return cfg, [_flight(cfg, s, T_FLIGHT) for s in SEEDS]


def test_consistent_nees_inside_the_95_band(matched_runs):
    """Time-averaged NEES of the navigation error (position, velocity, attitude: 9 states)
    and of the whole error state (15, with the biases), sampled every 2 s from t = 2 s over
    six seeds, inside the two-sided 95 % band of chi-square(K n) / K."""
    _, runs = matched_runs
    for n in (9, NE):
        samples = []
        for out, _ in runs:
            e = _errors(out)
            idx = [i for i, t in enumerate(out["t"]) if abs(t / 2.0 - round(t / 2.0)) < 1e-6]
            samples += [nees(out["est"][i], e[i, :n]) for i in idx]
        K = len(samples)
        assert K == 6 * len(SEEDS)
        lo, hi = chi2.ppf(0.025, K * n) / K, chi2.ppf(0.975, K * n) / K
        assert lo < np.mean(samples) < hi, (n, np.mean(samples), lo, hi)


def test_rms_errors_and_every_sensor_used(matched_runs):
    _, runs = matched_runs
    e = np.vstack([_errors(out)[200:] for out, _ in runs])  # after the first 2 s
    assert rms(e[:, 0:3]) < 0.02 and rms(e[:, 3:6]) < 0.05
    assert math.degrees(rms(e[:, 6:9])) < 0.3
    for _, ekf in runs:
        for kind in ("gnss", "rtk", "heading", "altimeter", "vision"):
            st = ekf.stats[kind]
            assert st["fused"] > 0.9 * (st["fused"] + st["rejected"]), (kind, st)


def test_output_layout_and_covariance(matched_runs):
    _, runs = matched_runs
    out, _ = runs[0]
    est, tr = out["est"][-1], out["truth"][-1]
    assert est.t == pytest.approx(out["t"][-1])
    np.testing.assert_allclose(est.x[POS], tr.position, atol=0.05)
    np.testing.assert_allclose(est.x[EUL], tr.euler, atol=0.01)  # ZYX (phi, theta, psi)
    np.testing.assert_allclose(est.x[RATE], tr.omega, atol=0.02)  # bias-corrected gyro
    P = est.P
    assert P.shape == (NX, NX)
    np.testing.assert_allclose(P, P.T, atol=1e-15)
    assert np.linalg.eigvalsh(P).min() > 0
    # the rates (gyro - b_g) carry the gyro-bias variance plus one sample of white noise
    np.testing.assert_allclose(np.diag(P)[RATE], np.diag(est.P_error)[9:12]
                               + est.gyro_sample_var, rtol=1e-12)


class _Unaware(Ekf):
    """A filter that takes every reading as valid when it arrives (no latency handling)."""

    def step(self, t, measurements=()):
        return super().step(t, [m if m.kind == "imu" else Measurement(
            m.kind, m.t_arrival, m.t_arrival, m.value, m.covariance) for m in measurements])


def _gnss_only(latency: float, cls=Ekf):
    cfg = EkfConfig.matched(IMU)
    gnss = GnssConfig(latency_s=latency, position_noise=NoiseConfig(white_std=0.05),
                      velocity_noise=NoiseConfig(white_std=0.02))  # precise: lag shows
    sensors = sensor_suite(1, imu=IMU, kinds=("imu", "gnss"), gnss=gnss)
    # to 3.1 s: both have then received every (5 Hz) reading valid up to 3.0 s, none after
    return fly(FLIGHT, DECK, sensors, _start(cfg, 1, cls), 3.1)


def test_delayed_gnss_compensated_equals_undelayed():
    """GNSS 100 ms late, fused at its time of validity through the buffer and re-propagation,
    gives the estimate the undelayed GNSS gives; fused as if valid on arrival, it does not."""
    runs = [_gnss_only(0.0), _gnss_only(0.1), _gnss_only(0.1, _Unaware)]
    on_time, late, unaware = (r["est"][-1] for r in runs)
    np.testing.assert_allclose(late.x, on_time.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(late.P_error, on_time.P_error, rtol=0, atol=1e-12)
    pos_rms = [rms(_errors(r)[100:, 0:3]) for r in runs]  # after the first second
    assert pos_rms[2] > 1.25 * pos_rms[0], pos_rms  # measured: 2.0 cm vs 2.8 cm


class _Stopped(Ekf):
    """No reading but the IMU's valid after `T_STOP` (so two filters get the same set)."""

    def step(self, t, measurements=()):
        return super().step(t, [m for m in measurements
                                if m.kind == "imu" or m.t_valid <= T_STOP])


class _InOrder(_Stopped):
    """Every reading but the IMU's handed over 100 ms after its time of validity: they
    arrive in their order of validity (no older reading after a newer one)."""

    def step(self, t, measurements=()):
        held = getattr(self, "_held", [])
        held += [m for m in measurements if m.kind != "imu" and m.t_valid <= T_STOP]
        due = [m for m in held if m.t_valid + 0.1 <= t + 1e-9]
        self._held = [m for m in held if m.t_valid + 0.1 > t + 1e-9]
        return Ekf.step(self, t, [m for m in measurements if m.kind == "imu"] + due)


T_STOP = 2.0


def test_a_late_reading_keeps_the_corrections_fused_after_its_time():
    """GNSS 100 ms late among altimeter readings 20 ms late: the GNSS reading rewinds the
    filter over steps the altimeter has already corrected; re-propagated, those steps are
    corrected again, so the estimate is the one of the same readings arriving in order."""
    cfg = EkfConfig.matched(IMU)
    gnss = GnssConfig(latency_s=0.1)
    runs = []
    for cls in (_Stopped, _InOrder):
        sensors = sensor_suite(2, imu=IMU, kinds=("imu", "gnss", "altimeter"), gnss=gnss)
        ekf = _start(cfg, 2, cls)
        runs.append((fly(FLIGHT, DECK, sensors, ekf, T_STOP + 0.15)["est"][-1], ekf))
    (late, ekf_late), (in_order, ekf_in_order) = runs
    assert ekf_late.stats["altimeter"] == ekf_in_order.stats["altimeter"]
    assert ekf_late.stats["altimeter"]["fused"] > 50
    np.testing.assert_allclose(late.x, in_order.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(late.P_error, in_order.P_error, rtol=0, atol=1e-12)


def test_losing_vision_and_rtk_for_2_s_degrades_but_does_not_diverge():
    cfg = EkfConfig.matched(IMU)
    gap = DropoutConfig(windows=((5.0, 7.0),))
    out, ekf = _flight(cfg, 3, 10.0, vision=VisionConfig(dropout=gap),
                       rtk=RtkConfig(dropout=gap))
    t, e = out["t"], _errors(out)
    pos = np.linalg.norm(e[:, 0:3], axis=1)
    before, during, after = (pos[(t > a) & (t <= b)] for a, b in ((3, 5), (5, 7.1), (8.5, 10)))
    sd = np.array([np.sqrt(np.trace(est.P_error[:3, :3])) for est in out["est"]])
    assert during.max() > 1.5 * np.sqrt(np.mean(before ** 2))  # degrades
    assert sd[(t > 6.9) & (t < 7.05)].max() > 2 * sd[(t > 4) & (t < 5)].mean()  # and knows it
    assert during.max() < 0.3  # GNSS, altimeter, heading and the IMU hold it
    assert np.sqrt(np.mean(after ** 2)) < 2 * np.sqrt(np.mean(before ** 2)) + 0.005  # recovers
    ne = [nees(est, err[:9]) for est, err in zip(out["est"], e, strict=True)]
    assert max(ne) < chi2.ppf(0.9999, 9)


def test_gate_rejects_an_outlier():
    cfg = EkfConfig.matched(IMU)
    ekf = _start(cfg, 0)
    sensors = sensor_suite(0, imu=IMU, kinds=("imu", "gnss"))
    out = fly(FLIGHT, DECK, sensors, ekf, 2.0)
    before = out["est"][-1]
    bad = Measurement("gnss", 1.95, 2.0, np.r_[FLIGHT.truth(1.95).position + 20.0, 0, 0, 0],
                      np.diag([0.25] * 3 + [0.01] * 3))
    after = ekf.step(2.0, [bad])
    assert ekf.stats["gnss"]["rejected"] == 1 and ekf.last_nis["gnss"] > 1e3
    np.testing.assert_array_equal(after.x, before.x)


def test_unknown_kinds_ignored_deck_required():
    ekf = Ekf(EkfConfig(), 0.0, _truth_x(0.0))
    ekf.step(0.001, [Measurement("skids", 0.001, 0.001, np.array([False, False]))])
    assert ekf.stats["skids"]["ignored"] == 1
    with pytest.raises(ConfigError, match="deck reference"):
        ekf.step(0.002, [Measurement("rtk", 0.0, 0.002, np.zeros(3), np.eye(3))])


def test_same_seed_same_estimates():
    cfg = EkfConfig()  # the PX4 defaults
    a, _ = _flight(cfg, 7, 2.0)
    b, _ = _flight(cfg, 7, 2.0)
    c, _ = _flight(cfg, 8, 2.0)
    xa, xb, xc = (np.array([e.x for e in o["est"]]) for o in (a, b, c))
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal([e.P_error for e in a["est"]], [e.P_error for e in b["est"]])
    assert not np.allclose(xa, xc)


def test_bad_config_refused():
    with pytest.raises(ConfigError, match="gate_probability"):
        EkfConfig(gate_probability=1.0)
    with pytest.raises(ConfigError, match="gyro_noise"):
        EkfConfig(gyro_noise=-1.0)


def test_configs_round_trip_through_dicts():
    from heli_mj.serde import config_from_dict, config_to_dict

    for cls in (EkfConfig, ImuConfig, VisionConfig, RtkConfig):
        assert config_from_dict(cls, config_to_dict(cls())) == cls()
