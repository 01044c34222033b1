"""The EKF's deck reference from the ship data link (heli_mj.estimation.ship_reference): exact
on noise-free quadratic motion, accurate to its stated sigma against the true deck (eq. 6.1
and a sea-state deck) at the times of validity the filter asks for, its sigma growing when
extrapolated, and refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_mj.errors import ConfigError
from heli_mj.estimation.ship_reference import ShipReference
from heli_mj.sensing.ship_link import ShipLink, ShipLinkConfig, ShipLinkMessage
from heli_mj.world.deck import SinusoidDeck
from heli_mj.world.seastate import SeaStateDeck


def _msg(t, pos, eul, vel, omega=(0.0, 0.0, 0.0)):
    return ShipLinkMessage(t_valid=t, t_arrival=t + 0.05, position=np.asarray(pos, float),
                           euler=np.asarray(eul, float), velocity=np.asarray(vel, float),
                           omega=np.asarray(omega, float))


def test_noise_free_quadratic_motion_is_fitted_exactly_and_extrapolated():
    a = np.array([0.3, -0.2, 0.1])  # constant acceleration (m/s^2)
    v0 = np.array([1.0, 0.5, -0.2])
    ref = ShipReference(ShipLinkConfig())
    for k in range(40):
        t = 0.04 * k
        ref.add(_msg(t, v0 * t + 0.5 * a * t * t, np.zeros(3), v0 + a * t))
    for t in (1.0, 1.5, 1.56, 1.62):  # inside the data, at the newest message, 60 ms after
        ds = ref.state(t)
        np.testing.assert_allclose(ds.position, v0 * t + 0.5 * a * t * t, atol=1e-9)
        np.testing.assert_allclose(ds.velocity, v0 + a * t, atol=1e-8)
        np.testing.assert_allclose(ds.acceleration, a, atol=1e-6)
    s = [ref.std(t)[2] for t in (1.3, 1.56, 1.66, 1.86)]
    assert s[0] < s[1] < s[2] < s[3]  # extrapolating costs accuracy, and says so


def test_yaw_is_fitted_across_the_wrap():
    ref = ShipReference(ShipLinkConfig())
    for k in range(20):
        t = 0.04 * k
        psi = math.pi - 0.1 + 0.2 * t  # crosses +pi at t = 0.5 s
        ref.add(_msg(t, np.zeros(3), [0.0, 0.0, (psi + math.pi) % (2 * math.pi) - math.pi],
                     np.zeros(3), [0.0, 0.0, 0.2]))
    ds = ref.state(0.6)
    assert abs(math.remainder(ds.euler[2] - (math.pi - 0.1 + 0.12), 2 * math.pi)) < 1e-9
    np.testing.assert_allclose(ds.euler_rate[2], 0.2, atol=1e-9)


@pytest.mark.parametrize("deck", [SinusoidDeck(), SeaStateDeck(hs=4.0, tp=9.7, seed=2)],
                         ids=["eq_6_1", "sea_state"])
def test_accurate_to_its_stated_sigma_against_the_true_deck(deck):
    """Fed the link's noisy messages as they arrive, asked at the times of validity of the
    filter's readings (20-100 ms before each poll: altimeter, vision, RTK latencies): the
    error in each degree of freedom is 1-2 cm and 0.03 deg rms, and its ratio to the stated
    sigma has an rms within 15 % of one."""
    cfg = ShipLinkConfig(seed=5)
    link = ShipLink(deck, cfg, 0.0)
    ref = ShipReference(cfg)
    err, sd = [], []
    for k in range(3000):
        now = 0.02 * k
        for m in link.poll(now):
            ref.add(m)
        if now < 1.0:
            continue
        for lat in (0.02, 0.06, 0.1):  # (every 20 ms over 60 s)
            t = now - lat
            ds, tr = ref.state(t), deck.state(t)
            err.append(np.concatenate([ds.position - tr.position, ds.euler - tr.euler]))
            sd.append(ref.std(t))
    err, sd = np.array(err), np.array(sd)
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert np.all(rms[:3] < 0.02) and np.all(np.degrees(rms[3:]) < 0.04), rms
    z = np.sqrt(np.mean((err / sd) ** 2, axis=0))
    np.testing.assert_allclose(z, 1.0, atol=0.15)
    # the covariance is the variance of the same fit, per degree of freedom
    np.testing.assert_allclose(np.diag(ref.covariance(t)), ref.std(t) ** 2)


def test_refusals():
    with pytest.raises(ConfigError, match="window_s"):
        ShipReference(window_s=0.0)
    with pytest.raises(ConfigError, match="keep_s"):
        ShipReference(window_s=1.0, keep_s=0.5)
    ref = ShipReference()
    assert not ref.ready
    with pytest.raises(ConfigError, match="messages"):
        ref.state(0.0)
