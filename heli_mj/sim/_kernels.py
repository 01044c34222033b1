"""Compiled per-tick arithmetic of the loop: what `Scene.prescribe_deck`, `Scene.heli_state`
and `Scene.apply_rotor` do (those stay the readable reference; a test pins both against each
other), in one call each and without Python objects per tick.

The operations are those of `frames.deck_to_mj`, `frames.state_from_mj`,
`rotor.rotor_wrench_floats` and `frames.rotor_ctrl_floats`, in the same order, so the results
are the same bits. Compiled with numba (`njit(cache=True)`), or plain Python without it.
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj._jit import HAVE_NUMBA, njit

__all__ = ["HAVE_NUMBA", "TickConstants", "deck_and_state", "may_reach_deck", "rotor_ctrl",
           "sinusoid_deck_and_state"]

# layout of the scene's constants (`TickConstants.of`)
C_DECK_QADR, C_DECK_VADR, C_DECK_BODY, C_HELI_QADR, C_HELI_VADR = range(5)
C_DECK_MASS, C_DECK_I, C_G = 5, 6, 9  # deck mass, principal inertia (3), gravity
C_C_M, C_D_M, C_K_BETA = 10, 11, 12  # rotor: Q_M = C_M |T_M|^1.5 + D_M, hinge stiffness
N_C = 13


class TickConstants:
    """The scene's ids and constants the kernels need, gathered once per simulation."""

    @staticmethod
    def of(scene) -> tuple[np.ndarray, np.ndarray]:
        """(constants, rotor actuator ctrl addresses) of a `Scene`."""
        c = np.zeros(N_C)
        c[C_DECK_QADR], c[C_DECK_VADR], c[C_DECK_BODY] = (scene.deck_qadr, scene.deck_vadr,
                                                          scene.deck_body)
        c[C_HELI_QADR], c[C_HELI_VADR] = scene.heli_qadr, scene.heli_vadr
        c[C_DECK_MASS] = scene.deck_mass
        c[C_DECK_I:C_DECK_I + 3] = scene.deck_inertia
        c[C_G] = float(-scene.model.opt.gravity[2])
        p = scene.params
        c[C_C_M], c[C_D_M], c[C_K_BETA] = p.C_M, p.D_M, p.K_beta
        return c, np.ascontiguousarray(scene.ctrl_adr, dtype=np.int64)


@njit(cache=True)
def deck_and_state(position, euler, velocity, euler_rate, acceleration, euler_acc,
                   qpos, qvel, xfrc, c, x):
    """Prescribe the deck (its free joint's pose and velocity, and the m a, I alpha +
    w x I w feed-forward as its applied wrench) from a deck state (NED, Euler ZYX and their
    derivatives), then write the helicopter's thesis state (s, v, Theta, omega) into x (12)."""
    qa, va, body = int(c[C_DECK_QADR]), int(c[C_DECK_VADR]), int(c[C_DECK_BODY])
    phi, theta, psi = euler[0], euler[1], euler[2]
    dphi, dth, dpsi = euler_rate[0], euler_rate[1], euler_rate[2]
    ddphi, ddth, ddpsi = euler_acc[0], euler_acc[1], euler_acc[2]
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    # body rates (eq. 2.18) and their time derivatives, FRD
    p = dphi - dpsi * st
    q = dth * cf + dpsi * sf * ct
    r = -dth * sf + dpsi * cf * ct
    dp = ddphi - ddpsi * st - dpsi * dth * ct
    dq = ddth * cf - dth * dphi * sf + ddpsi * sf * ct + dpsi * (dphi * cf * ct - dth * sf * st)
    dr = (-ddth * sf - dth * dphi * cf + ddpsi * cf * ct
          - dpsi * (dphi * sf * ct + dth * cf * st))
    # quaternion of R_mj = Rz(-psi) Ry(-theta) Rx(phi)
    cx, sx = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cy, sy = math.cos(0.5 * theta), -math.sin(0.5 * theta)
    cz, sz = math.cos(0.5 * psi), -math.sin(0.5 * psi)
    qw = cz * cy * cx + sz * sy * sx
    ux = cz * cy * sx - sz * sy * cx
    uy = cz * sy * cx + sz * cy * sx
    uz = sz * cy * cx - cz * sy * sx
    # NED -> MuJoCo z-up: M = diag(1, -1, -1)
    qpos[qa], qpos[qa + 1], qpos[qa + 2] = position[0], -position[1], -position[2]
    qpos[qa + 3], qpos[qa + 4], qpos[qa + 5], qpos[qa + 6] = qw, ux, uy, uz
    wx, wy, wz = p, -q, -r  # free joint: body-frame (FLU) angular velocity
    qvel[va], qvel[va + 1], qvel[va + 2] = velocity[0], -velocity[1], -velocity[2]
    qvel[va + 3], qvel[va + 4], qvel[va + 5] = wx, wy, wz
    a0, a1, a2 = dp, -dq, -dr
    # tau_b = I alpha_b + w_b x I w_b in the body frame, then rotated to the world
    Ix, Iy, Iz = c[C_DECK_I], c[C_DECK_I + 1], c[C_DECK_I + 2]
    tx = Ix * a0 + (Iz - Iy) * wy * wz
    ty = Iy * a1 + (Ix - Iz) * wz * wx
    tz = Iz * a2 + (Iy - Ix) * wx * wy
    # rotate by the unit quaternion (w, u): tau + 2 w (u x tau) + 2 u x (u x tau)
    kx, ky, kz = uy * tz - uz * ty, uz * tx - ux * tz, ux * ty - uy * tx
    tx, ty, tz = (tx + 2.0 * (qw * kx + uy * kz - uz * ky),
                  ty + 2.0 * (qw * ky + uz * kx - ux * kz),
                  tz + 2.0 * (qw * kz + ux * ky - uy * kx))
    m, g = c[C_DECK_MASS], c[C_G]
    xfrc[body, 0] = m * acceleration[0]
    xfrc[body, 1] = m * -acceleration[1]
    xfrc[body, 2] = m * (-acceleration[2] + g)
    xfrc[body, 3], xfrc[body, 4], xfrc[body, 5] = tx, ty, tz
    # the helicopter: free-joint qpos (7), qvel (6) -> thesis state
    ha, hv = int(c[C_HELI_QADR]), int(c[C_HELI_VADR])
    w, qx, qy, qz = qpos[ha + 3], qpos[ha + 4], qpos[ha + 5], qpos[ha + 6]
    r21 = 2.0 * (qy * qz + w * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    r20 = 2.0 * (qx * qz - w * qy)
    r10 = 2.0 * (qx * qy + w * qz)
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    x[0], x[1], x[2] = qpos[ha], -qpos[ha + 1], -qpos[ha + 2]
    x[3], x[4], x[5] = qvel[hv], -qvel[hv + 1], -qvel[hv + 2]
    x[6] = math.atan2(r21, r22)
    x[7] = math.asin(max(-1.0, min(1.0, r20)))
    x[8] = math.atan2(-r10, r00)
    x[9], x[10], x[11] = qvel[hv + 3], -qvel[hv + 4], -qvel[hv + 5]


@njit(cache=True)
def sinusoid_rows(t, p, out):
    """Eq. 6.1 at t into the (6, 3) `out` from `SinusoidDeck._eq61` p = (dt_pf, w, A_s,
    A_Theta, mean): `heli_mj.world.deck._sinusoid_rows`'s operations, in its order (here too,
    so that numba's cache of `sinusoid_deck_and_state` depends on this file alone; a test
    pins both)."""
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


@njit(cache=True)
def sinusoid_deck_and_state(t, p, rows, qpos, qvel, xfrc, c, x):
    """The deck of eq. 6.1 (`SinusoidDeck`, constants p) at t into the (6, 3) `rows`
    (`sinusoid_rows`), then `deck_and_state` on them: a thesis tick's deck state,
    prescription and helicopter state in one call."""
    sinusoid_rows(t, p, rows)
    deck_and_state(rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], qpos, qvel, xfrc,
                   c, x)


@njit(cache=True)
def rotor_ctrl(u, ctrl, adr, c):
    """Rotor inputs (a, b, T_M, T_T) -> the 7 site-motor controls (eq. 4.47; site frame =
    body FLU), written at the rotor actuators' ctrl addresses `adr`."""
    a, b, T_M, T_T = u[0], u[1], u[2], u[3]
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    nx, ny, nz = -sa * cb, sb, -ca * cb
    Q = c[C_C_M] * (T_M * T_M) ** 0.75 + c[C_D_M]  # Q_M = C_M |T_M|^1.5 + D_M
    K = c[C_K_BETA]
    ctrl[adr[0]] = T_M * nx
    ctrl[adr[1]] = -(T_M * ny)
    ctrl[adr[2]] = -(T_M * nz)
    ctrl[adr[3]] = Q * nx + K * b
    ctrl[adr[4]] = -(Q * ny + K * a)
    ctrl[adr[5]] = -(Q * nz)
    ctrl[adr[6]] = T_T


@njit(cache=True)
def may_reach_deck(sd, clear, margin, x, deck_velocity, deck_euler_rate, heli_reach,
                   deck_reach, n, dt):
    """`TouchdownJudge.needs_steps` before the first contact, in one call: whether the
    lowest clearance bound min(sd[clear] - margin) is within twice the distance the closing
    speed bound (translation plus rotation at the reaches) covers in n + 1 steps, plus 1 cm."""
    h = math.inf
    for i in range(clear.shape[0]):
        v = sd[clear[i]] - margin[i]
        if v < h:
            h = v
    speed = (abs(x[3]) + abs(x[4]) + abs(x[5]) + abs(deck_velocity[0])
             + abs(deck_velocity[1]) + abs(deck_velocity[2])
             + heli_reach * (abs(x[9]) + abs(x[10]) + abs(x[11]))
             + deck_reach * (abs(deck_euler_rate[0]) + abs(deck_euler_rate[1])
                             + abs(deck_euler_rate[2])))
    return h <= 2.0 * speed * (n + 1) * dt + 0.01
