"""The 12-state analytic model x = (s, v, Theta, omega) of eq. 2.19 and 4.47. Pure numpy.

s: position NED (m), v: velocity NED (m/s), Theta = (phi, theta, psi) Euler ZYX (rad),
omega = (p, q, r) body FRD angular velocity (rad/s). Inputs u = (a, b, T_M, T_T).
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj.model.params import HeliParams
from heli_mj.model.rotor import rotor_wrench
from heli_mj.model.state import EUL, RATE, VEL

_cos, _sin, _array, _ndarray = np.cos, np.sin, np.array, np.ndarray
_F64 = np.dtype(np.float64)


def rotation(euler: np.ndarray) -> np.ndarray:
    """R = R_psi R_theta R_phi, body FRD -> NED (eq. 2.7-2.10), multiplied out. For a float64
    3-vector the cosines and sines in two calls (numpy's float64 cos and sin give an array the
    bits they give each element) and the products in Python floats (the same IEEE double
    operations, in the same order, as on numpy's float64 scalars)."""
    if type(euler) is _ndarray and euler.dtype is _F64 and euler.shape == (3,):
        cf, ct, cp = _cos(euler).tolist()
        sf, st, sp = _sin(euler).tolist()
        return _array([
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ])
    phi, theta, psi = euler
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def cross(a, b) -> np.ndarray:
    """3-vector cross product (np.cross is slow for single vectors; complex-safe)."""
    return np.array([
        a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    ])


def euler_from_rotation(R: np.ndarray) -> np.ndarray:
    """Inverse of `rotation` (ZYX), theta in (-pi/2, pi/2)."""
    theta = -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
    phi = np.arctan2(R[2, 1], R[2, 2])
    psi = np.arctan2(R[1, 0], R[0, 0])
    return np.array([phi, theta, psi])


def psi_matrix(euler: np.ndarray) -> np.ndarray:
    """Psi of eq. 2.19: Theta_dot = Psi omega."""
    phi, theta, _ = euler
    sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    return np.array([[1, sp * tt, cp * tt], [0, cp, -sp], [0, sp / ct, cp / ct]])


def body_rates(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float
               ) -> tuple[float, float, float]:
    """(p, q, r) = Psi^-1(Theta) Theta_dot (eq. 2.18) with floats, for the hot loops."""
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return (dphi - dpsi * st, dtheta * cf + dpsi * sf * ct, -dtheta * sf + dpsi * cf * ct)


def psi_inverse(euler: np.ndarray) -> np.ndarray:
    """Psi^-1 of eq. 2.18: omega = Psi^-1 Theta_dot (a float64 3-vector as in `rotation`)."""
    if type(euler) is _ndarray and euler.dtype is _F64 and euler.shape == (3,):
        cf, ct, _ = _cos(euler).tolist()
        sf, st, _ = _sin(euler).tolist()
        return _array([[1, 0, -st], [0, cf, sf * ct], [0, -sf, cf * ct]])
    phi, theta, _ = euler
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    return np.array([[1, 0, -st], [0, cp, sp * ct], [0, -sp, cp * ct]])


def body_wrench(params: HeliParams, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total rotor force and moment about the centre of gravity, body FRD (eq. 4.47)."""
    w = rotor_wrench(params, u)
    force = w.main_force + w.tail_force
    moment = cross(params.p_main, w.main_force) + cross(params.p_tail, w.tail_force) + w.main_moment
    return force, moment


def f(
    params: HeliParams,
    x: np.ndarray,
    u: np.ndarray,
    f_ext_ned: np.ndarray | None = None,
) -> np.ndarray:
    """x_dot = f(x, u) of eq. 4.47 (with the consistent tail-rotor sign).

    f_ext_ned is an optional extra force at the centre of gravity (e.g. gust drag, eq. 2.24).
    """
    v = x[VEL]
    euler = x[EUL]
    omega = x[RATE]
    R = rotation(euler)
    force_b, moment_b = body_wrench(params, u)
    acc = R @ force_b / params.m + np.array([0.0, 0.0, params.g])
    if f_ext_ned is not None:
        acc = acc + np.asarray(f_ext_ned) / params.m
    I = params.inertia
    omega_dot = np.linalg.solve(I, moment_b - cross(omega, I @ omega))  # eq. 2.4
    return np.concatenate([v, acc, psi_matrix(euler) @ omega, omega_dot])


def drag_force(params: HeliParams, v_ned: np.ndarray, wind_ned: np.ndarray) -> np.ndarray:
    """Eq. 2.24: D = 1/2 C_D rho A |v_rel|^2 along the air's velocity relative to the body."""
    v_rel = np.asarray(wind_ned) - np.asarray(v_ned)
    return 0.5 * params.C_D * params.rho * params.drag_area * np.linalg.norm(v_rel) * v_rel
