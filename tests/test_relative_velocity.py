"""The observation's deck velocity pieces on synthetic data: the mean of a predictor's recent
forecasts, and the relative-velocity filter recovering a known drift of the modelled relative
velocity from delayed RTK and altimeter readings on a tilted, moving deck."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from heli_mj.errors import ConfigError
from heli_mj.estimation.relative_velocity import AveragedForecast, RelativeVelocityFilter
from heli_mj.model.dynamics import rotation
from heli_mj.sensing.base import Measurement

SHIP_ANT = np.array([-3.0, 0.0, -3.0])  # deck axes
ALT_BODY = np.array([0.0, 0.0, 0.1])  # body FRD
RTK_STD = np.array([0.02, 0.02, 0.04])
ALT_STD = 0.025
DT = 0.004


def _pad(t: float) -> np.ndarray:
    return np.array([0.2, 1.0, 0.25]) * math.sin(t)


def _pad_rate(t: float) -> np.ndarray:
    return np.array([0.2, 1.0, 0.25]) * math.cos(t)


def _deck_R(t: float) -> np.ndarray:
    return rotation(np.array([0.25, 0.5, 0.2]) * math.sin(t))


R_HELI = rotation(np.array([0.02, -0.03, 0.1]))
R0 = np.array([0.3, 0.1, -2.0])  # helicopter relative to the pad at t = 0 (NED, m)
U_TRUE = np.array([-0.02, 0.01, 0.1])  # its relative velocity (m/s)
B_TRUE = np.array([0.03, -0.02, 0.04])  # what the modelled relative velocity misses


def _fly(seconds: float, seed: int = 0, readings: bool = True):
    """Ticks at 250 Hz: the filter fed u_model = U_TRUE - B_TRUE and, with `readings`, RTK at
    10 Hz (0.1 s late) and the altimeter at 50 Hz (0.02 s late), with their noise."""
    rng = np.random.default_rng(seed)
    f = RelativeVelocityFilter(ship_antenna_deck=SHIP_ANT, altimeter_body=ALT_BODY,
                               altimeter_std=ALT_STD)
    heli = SimpleNamespace(R=R_HELI)
    pending = []  # (arrival, Measurement)
    n = int(round(seconds / DT))
    for k in range(n + 1):
        t = k * DT
        if readings and k % 25 == 0:  # RTK
            p_h = _pad(t) + R0 + U_TRUE * t
            base = p_h - (_pad(t) + _deck_R(t) @ SHIP_ANT)
            pending.append((t + 0.1, Measurement("rtk", t, t + 0.1,
                                                 base + RTK_STD * rng.standard_normal(3),
                                                 np.diag(RTK_STD ** 2))))
        if readings and k % 5 == 0:  # altimeter
            p_h = _pad(t) + R0 + U_TRUE * t
            nrm = _deck_R(t)[:, 2]
            rho = nrm @ (_pad(t) - p_h - R_HELI @ ALT_BODY) / (nrm @ R_HELI[:, 2])
            pending.append((t + 0.02, Measurement(
                "altimeter", t, t + 0.02, np.array([rho + ALT_STD * rng.standard_normal()]),
                np.array([[ALT_STD ** 2]]))))
        arrived = [m for ta, m in pending if ta <= t + 1e-9]
        pending = [(ta, m) for ta, m in pending if ta > t + 1e-9]
        deck = SimpleNamespace(R=_deck_R(t))
        f.step(t, U_TRUE - B_TRUE, R0 + np.array([0.03, -0.02, 0.04]), heli, deck, arrived)
    return f, n * DT


def test_the_filter_recovers_a_known_relative_velocity_from_delayed_readings():
    """The modelled relative velocity misses (3, -2, 4) cm/s; after 12 s of RTK and altimeter
    readings on eq. 6.1's tilting, moving deck the filter's b recovers it to 5 mm/s per axis
    and its relative position is good to 2 cm (its start was 3-4 cm off)."""
    for seed in (0, 1, 2):
        f, t = _fly(12.0, seed)
        np.testing.assert_allclose(f.bias, B_TRUE, atol=0.005)
        np.testing.assert_allclose(f.position, R0 + U_TRUE * t, atol=0.02)
        assert f.rejected == 0
        # the filter's stated spread of b covers its error
        sb = np.sqrt(np.diag(f.P)[3:6])
        assert np.all(np.abs(f.bias - B_TRUE) < 4.0 * sb), (f.bias - B_TRUE, sb)


def test_without_readings_the_filter_integrates_the_model():
    f, t = _fly(2.0, readings=False)
    np.testing.assert_array_equal(f.bias, np.zeros(3))
    np.testing.assert_allclose(f.position, R0 + np.array([0.03, -0.02, 0.04])
                               + (U_TRUE - B_TRUE) * t, atol=1e-9)
    assert np.all(np.diag(f.P)[3:6] > 0.05 ** 2)  # b's spread grows by its random walk


def test_a_wild_reading_is_gated_out():
    f, t = _fly(6.0)
    s, P = f.s.copy(), f.P.copy()
    deck = SimpleNamespace(R=_deck_R(t))
    heli = SimpleNamespace(R=R_HELI)
    nrm = _deck_R(t)[:, 2]
    p_h = _pad(t) + R0 + U_TRUE * t
    rho = nrm @ (_pad(t) - p_h - R_HELI @ ALT_BODY) / (nrm @ R_HELI[:, 2])
    wild = Measurement("altimeter", t, t, np.array([rho + 1.0]), np.array([[ALT_STD ** 2]]))
    f.step(t, U_TRUE - B_TRUE, p_h - _pad(t), heli, deck, [wild])
    assert f.rejected == 1
    np.testing.assert_array_equal(f.s, s)
    np.testing.assert_array_equal(f.P, P)
    # a beam along the deck's plane is not used either
    flat = SimpleNamespace(R=rotation(np.array([math.pi / 2, 0.0, 0.0])))
    f.step(t, U_TRUE - B_TRUE, p_h - _pad(t), flat, SimpleNamespace(R=np.eye(3)),
           [Measurement("altimeter", t, t, np.array([1.0]), np.array([[ALT_STD ** 2]]))])
    np.testing.assert_array_equal(f.s, s)


def _truth_v(t):
    return np.array([math.cos(t), -math.sin(t), 0.3])


def _truth_a(t):
    return np.array([-math.sin(t), -math.cos(t), 0.0])


def test_the_mean_of_forecasts_is_their_average_at_t():
    """Forecasts of a known velocity, one every 0.04 s, each off by its own constant: read at
    every tick, the mean of those made in the last second is the truth plus the mean of their
    errors (to 0.5 mm/s: each forecast is kept on a 20 ms grid, moved by its acceleration),
    and forecasts older than the window are left out."""
    fc = AveragedForecast(window_s=1.0, step_s=0.02)
    rng = np.random.default_rng(3)
    made = []  # (t, error)
    worst = 0.0
    errs_mean, errs_one = [], []
    for k in range(int(3.0 / DT) + 1):
        t = k * DT
        if k % 10 == 0:
            e = 0.03 * rng.standard_normal(3)
            g = t + fc.grid
            v = np.array([_truth_v(x) for x in g]) + e
            a = np.array([_truth_a(x) for x in g])
            a[:, 2] = np.nan  # a predictor that cannot give an acceleration: taken as 0
            fc.add(t, v, a, key=t)
            made.append((t, e))
        want = _truth_v(t) + np.mean([e for tk, e in made if t - 1.0 <= tk <= t], axis=0)
        got = fc.velocity(t)
        worst = max(worst, float(np.max(np.abs(got - want))))
        if t >= 1.0:
            errs_mean.append(got - _truth_v(t))
            errs_one.append(made[-1][1])
    assert worst < 5e-4
    assert fc.key == made[-1][0] and len(made) == 76 and len(fc) == 64  # the newest 64
    # 25 forecasts' mean: its error a fifth of one forecast's
    rms_mean = float(np.sqrt(np.mean(np.square(errs_mean))))
    rms_one = float(np.sqrt(np.mean(np.square(errs_one))))
    assert rms_mean < 0.4 * rms_one, (rms_mean, rms_one)
    assert np.all(np.isnan(AveragedForecast().velocity(0.0)))


def test_bad_settings_are_refused():
    with pytest.raises(ConfigError, match="q_bias"):
        RelativeVelocityFilter(q_bias=-1.0)
    with pytest.raises(ConfigError, match="gate_sigma"):
        RelativeVelocityFilter(gate_sigma=float("nan"))
    with pytest.raises(ConfigError, match="window_s"):
        AveragedForecast(window_s=0.0)
    with pytest.raises(ConfigError, match="capacity"):
        AveragedForecast(capacity=0)


def test_a_reading_without_covariance_takes_the_configured_noise():
    """Readings from the sensors carry their covariance; one without it is weighed with the
    noise the filter was configured with (`rtk_std`, `altimeter_std`), not a copy of a
    sensor's default."""
    helicopter = deck = SimpleNamespace(R=np.eye(3))
    z = np.array([1.0, 2.0, -3.0])

    def gain(**kw):
        f = RelativeVelocityFilter(ship_antenna_deck=(0.0, 0.0, 0.0), **kw)
        f.step(0.0, np.zeros(3), z, helicopter, deck)
        f.step(0.0, np.zeros(3), z, helicopter, deck,
               [Measurement("rtk", 0.0, 0.0, z + np.array([0.01, 0.0, 0.0]), None)])
        return f.position[0] - z[0]

    # the x correction shrinks as the stated noise grows (P0 = 3 cm, the noise x 2 scale)
    small, large = gain(rtk_std=0.01), gain(rtk_std=(0.1, 0.02, 0.04))
    np.testing.assert_allclose(small, 0.01 * 0.03**2 / (0.03**2 + 2 * 0.01**2), rtol=1e-9)
    np.testing.assert_allclose(large, 0.01 * 0.03**2 / (0.03**2 + 2 * 0.1**2), rtol=1e-9)
    with pytest.raises(ConfigError, match="rtk_std"):
        RelativeVelocityFilter(rtk_std=(0.02, -1.0, 0.04))
