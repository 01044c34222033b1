"""Deck motion models (thesis 6.1). Pure numpy, NED.

A deck motion is anything with `state(t) -> DeckState`; the simulation loop only calls that,
so sea-state models plug in without touching the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from heli_mj._jit import njit
from heli_mj.model.dynamics import body_rates, cross, rotation


class computed_once(cached_property):  # noqa: N801 - a decorator, as functools' is
    """`functools.cached_property` without its lock (the one RLock per property, shared by
    every instance, that Python 3.12 dropped): the value computed at the first read and kept
    in the instance's `__dict__`, which later reads find before the descriptor (it has no
    `__set__`), so `__get__` is reached only for the first. The same value, computed the same
    way; a cheaper first read for the states made at every control tick."""

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        val = self.func(instance)
        instance.__dict__[self.attrname] = val
        return val


@dataclass(frozen=True)
class DeckState:
    """Pose and motion of the landing-pad point and the deck plane, NED / Euler ZYX."""

    t: float
    position: np.ndarray  # s_pf (m)
    euler: np.ndarray  # Theta_pf (rad)
    velocity: np.ndarray  # m/s
    euler_rate: np.ndarray  # rad/s
    acceleration: np.ndarray  # m/s^2
    euler_acc: np.ndarray  # rad/s^2

    @computed_once
    def R(self) -> np.ndarray:
        return rotation(self.euler)

    @computed_once
    def normal_up(self) -> np.ndarray:
        """N_pf = R(Theta_pf) (0, 0, -1): the deck normal pointing up (sec. 6.2.2), i.e. minus
        the third column of R, written out."""
        phi, theta, psi = self.euler.tolist()
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        return np.array([-(cp * st * cf + sp * sf), -(sp * st * cf - cp * sf), -ct * cf])

    @computed_once
    def omega_body(self) -> np.ndarray:
        """Psi^-1(Theta) Theta_dot (eq. 2.18)."""
        phi, theta, _ = self.euler.tolist()
        return np.array(body_rates(phi, theta, *self.euler_rate.tolist()))

    @computed_once
    def omega_world(self) -> np.ndarray:
        return self.R @ self.omega_body

    @computed_once
    def alpha_world(self) -> np.ndarray:
        """Angular acceleration in NED: d/dt of sum(rate_i * e_i) for the ZYX axes."""
        phi, theta, psi = self.euler.tolist()
        dphi, dth, dpsi = self.euler_rate.tolist()
        ddphi, ddth, ddpsi = self.euler_acc.tolist()
        cps, sps, cth, sth = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
        e_phi = np.array([cps * cth, sps * cth, -sth])
        e_th = np.array([-sps, cps, 0.0])
        e_psi = np.array([0.0, 0.0, 1.0])
        de_phi = np.array(
            [-sps * cth * dpsi - cps * sth * dth, cps * cth * dpsi - sps * sth * dth, -cth * dth]
        )
        de_th = dpsi * np.array([-cps, -sps, 0.0])
        return ddphi * e_phi + dphi * de_phi + ddth * e_th + dth * de_th + ddpsi * e_psi

    def point_velocity(self, p_ned: np.ndarray) -> np.ndarray:
        """Velocity of the deck-fixed point currently at p_ned."""
        return self.velocity + cross(self.omega_world, np.asarray(p_ned) - self.position)


@njit(cache=True)
def normal_up_rows(euler, idx, out):
    """`DeckState.normal_up` of the Euler angles euler[idx[r]] into out[r, 0:3], for every
    r: the same libm cos and sin and the same IEEE products, sums and negations, in the same
    order, as the property's Python floats."""
    for r in range(len(idx)):
        i = idx[r]
        phi, theta, psi = euler[i, 0], euler[i, 1], euler[i, 2]
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        out[r, 0] = -(cp * st * cf + sp * sf)
        out[r, 1] = -(sp * st * cf - cp * sf)
        out[r, 2] = -ct * cf


@njit(cache=True)
def body_rates_rows(euler, rates, out):
    """`DeckState.omega_body` (`dynamics.body_rates` of its floats) of each row of euler and
    rates (n, 3) into out (n, 3): the same libm sin and cos and IEEE operations, in order."""
    for r in range(euler.shape[0]):
        phi, theta = euler[r, 0], euler[r, 1]
        dphi, dtheta, dpsi = rates[r, 0], rates[r, 1], rates[r, 2]
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        out[r, 0] = dphi - dpsi * st
        out[r, 1] = dtheta * cf + dpsi * sf * ct
        out[r, 2] = -dtheta * sf + dpsi * cf * ct


def rotation_rows(euler: np.ndarray) -> np.ndarray:
    """`dynamics.rotation` of each row of the float64 euler (n, 3): (n, 3, 3), numpy's cos and
    sin of the whole array (the bits they give each 3-vector) and the same products, sums and
    differences, elementwise, in the same order."""
    c, s = np.cos(euler), np.sin(euler)
    cf, ct, cp = c[:, 0], c[:, 1], c[:, 2]
    sf, st, sp = s[:, 0], s[:, 1], s[:, 2]
    R = np.empty((len(euler), 3, 3))
    R[:, 0, 0] = cp * ct
    R[:, 0, 1] = cp * st * sf - sp * cf
    R[:, 0, 2] = cp * st * cf + sp * sf
    R[:, 1, 0] = sp * ct
    R[:, 1, 1] = sp * st * sf + cp * cf
    R[:, 1, 2] = sp * st * cf - cp * sf
    R[:, 2, 0] = -st
    R[:, 2, 1] = ct * sf
    R[:, 2, 2] = ct * cf
    return R


def deck_state(t: float, position: np.ndarray, euler: np.ndarray, velocity: np.ndarray,
               euler_rate: np.ndarray, acceleration: np.ndarray, euler_acc: np.ndarray
               ) -> DeckState:
    """`DeckState(t, position, ...)`, the same instance (its fields in its `__dict__`, as the
    frozen dataclass's `__init__` puts them), built without that `__init__`'s per-field cost:
    for the states made at every control tick."""
    ds = _new(DeckState)
    ds.__dict__.update(t=t, position=position, euler=euler, velocity=velocity,
                       euler_rate=euler_rate, acceleration=acceleration, euler_acc=euler_acc)
    return ds


class DeckMotion(Protocol):
    def state(self, t: float) -> DeckState: ...


@dataclass(frozen=True)
class SinusoidDeck:
    """Eq. 6.1: s_pf = A_s sin(w (t - dt_pf)), Theta_pf = A_Theta sin(w (t - dt_pf)).

    Defaults are the equation as printed: A_s = (1/5, 1, 1/4) m, A_Theta = (1/4, 1/2, 1/5) rad,
    w = 1 rad/s, relative to the ship's steady cruise (Galilean invariance, sec. 6.1).
    `scale` multiplies every amplitude (0 gives a still deck).
    """

    dt_pf: float = 0.0
    amp_position: tuple[float, float, float] = (0.2, 1.0, 0.25)
    amp_euler: tuple[float, float, float] = (0.25, 0.5, 0.2)
    omega: float = 1.0
    scale: float = 1.0
    mean_position: tuple[float, float, float] = (0.0, 0.0, 0.0)

    # eq. 6.1's constants in one array, computed once per deck (not a dataclass field, so
    # asdict and the config round trip see only the configuration): dt_pf, w, A_s (3),
    # A_Theta (3), mean (3)
    @cached_property
    def _eq61(self) -> np.ndarray:
        return np.concatenate([[float(self.dt_pf), float(self.omega)],
                               self.scale * np.asarray(self.amp_position, dtype=float),
                               self.scale * np.asarray(self.amp_euler, dtype=float),
                               np.asarray(self.mean_position, dtype=float)])

    def state(self, t: float) -> DeckState:
        # eq. 6.1 and its derivatives in one compiled call; the rows of its (6, 3) result
        # are the state's arrays
        t = float(t)
        P = _empty((6, 3))
        _sinusoid_rows(t, self._eq61, P)
        return rows_state(t, P)

    def amplitude_bound(self) -> np.ndarray:
        return self.scale * np.asarray(self.amp_position)


_new = object.__new__
_empty = np.empty


def rows_state(t: float, P: np.ndarray) -> DeckState:
    """The `DeckState` at t whose arrays are the rows of the (6, 3) `P` (position, Euler
    angles, velocity, Euler rates, acceleration, Euler accelerations; views, not copies),
    built as `deck_state` builds it."""
    ds = _new(DeckState)  # a frozen dataclass, filled without its per-field __init__
    ds.__dict__.update(t=t, position=P[0], euler=P[1], velocity=P[2],
                       euler_rate=P[3], acceleration=P[4], euler_acc=P[5])
    return ds


@njit(cache=True)
def _sinusoid_rows(t, p, out):
    """Eq. 6.1 at t from `SinusoidDeck._eq61` p = (dt_pf, w, A_s, A_Theta, mean), into the
    (6, 3) `out`: rows position, Euler angles, their first and second derivatives, with the
    operations of the array form mean + A_s sin, A_s (w cos), A_s (-w w sin)."""
    w = p[1]
    ph = w * (t - p[0])
    s, c = math.sin(ph), math.cos(ph)
    wc = w * c
    aa = -w * w * s
    for i in range(3):
        As, Ae = p[2 + i], p[5 + i]
        out[0, i] = p[8 + i] + As * s
        out[1, i] = Ae * s
        out[2, i] = As * wc
        out[3, i] = Ae * wc
        out[4, i] = As * aa
        out[5, i] = Ae * aa
