"""Compiled per-step arithmetic of the EKF: the nominal state's propagation over one IMU
interval (`Ekf._propagate`'s floats: eq. 2.10's R(q) from the quaternion, dv_n = R dv + g dt,
q (x) Exp(dtheta), the deck error's decay), in one call.

The operations are those of the plain-Python form it replaced, in the same order, so the
results are the same bits (a test pins the two against each other). Compiled with numba
(`njit(cache=True)`), or plain Python without it.
"""

from __future__ import annotations

import math

from heli_mj._jit import HAVE_NUMBA, njit

__all__ = ["HAVE_NUMBA", "N_AUX", "nominal_step"]

N_AUX = 16  # `nominal_step`'s aux: R (9, row by row), u = dv - b_a dt (3), a = dth - b_g dt (3), fb


@njit(cache=True)
def nominal_step(x, d0, d1, d2, v0, v1, v2, dt, gravity, tau, xn, aux):
    """The 19-state x = (p, v, q (w, x, y, z), b_g, b_a, d_b) carried over an interval dt
    with the IMU's increments dtheta = (d0, d1, d2) and dv = (v0, v1, v2) (body FRD), into
    xn; aux gets what the error transition needs (`N_AUX`)."""
    p0, p1, p2, q0, q1, q2 = x[0], x[1], x[2], x[3], x[4], x[5]
    w, x1, y1, z1 = x[6], x[7], x[8], x[9]
    bg0, bg1, bg2, ba0, ba1, ba2 = x[10], x[11], x[12], x[13], x[14], x[15]
    db0, db1, db2 = x[16], x[17], x[18]
    a0, a1, a2 = d0 - bg0 * dt, d1 - bg1 * dt, d2 - bg2 * dt
    u0, u1, u2 = v0 - ba0 * dt, v1 - ba1 * dt, v2 - ba2 * dt
    # R(q), eq. 2.10
    r00, r01, r02 = 1 - 2 * (y1 * y1 + z1 * z1), 2 * (x1 * y1 - w * z1), 2 * (x1 * z1 + w * y1)
    r10, r11, r12 = 2 * (x1 * y1 + w * z1), 1 - 2 * (x1 * x1 + z1 * z1), 2 * (y1 * z1 - w * x1)
    r20, r21, r22 = 2 * (x1 * z1 - w * y1), 2 * (y1 * z1 + w * x1), 1 - 2 * (x1 * x1 + y1 * y1)
    n0 = r00 * u0 + r01 * u1 + r02 * u2  # dv_n = R dv + g dt
    n1 = r10 * u0 + r11 * u1 + r12 * u2
    n2 = r20 * u0 + r21 * u1 + r22 * u2 + gravity * dt
    ang = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)  # q (x) Exp(dtheta)
    if ang > 1e-12:
        c, sn = math.cos(0.5 * ang), math.sin(0.5 * ang) / ang
    else:
        c, sn = 1.0, 0.5
    e1, e2, e3 = sn * a0, sn * a1, sn * a2
    qw = w * c - x1 * e1 - y1 * e2 - z1 * e3
    qx = w * e1 + x1 * c + y1 * e3 - z1 * e2
    qy = w * e2 - x1 * e3 + y1 * c + z1 * e1
    qz = w * e3 + x1 * e2 - y1 * e1 + z1 * c
    qn = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    fb = math.exp(-dt / tau)  # the deck error's decay
    xn[0] = p0 + (q0 + 0.5 * n0) * dt
    xn[1] = p1 + (q1 + 0.5 * n1) * dt
    xn[2] = p2 + (q2 + 0.5 * n2) * dt
    xn[3], xn[4], xn[5] = q0 + n0, q1 + n1, q2 + n2
    xn[6], xn[7], xn[8], xn[9] = qw * qn, qx * qn, qy * qn, qz * qn
    xn[10], xn[11], xn[12] = bg0, bg1, bg2
    xn[13], xn[14], xn[15] = ba0, ba1, ba2
    xn[16], xn[17], xn[18] = fb * db0, fb * db1, fb * db2
    aux[0], aux[1], aux[2] = r00, r01, r02
    aux[3], aux[4], aux[5] = r10, r11, r12
    aux[6], aux[7], aux[8] = r20, r21, r22
    aux[9], aux[10], aux[11] = u0, u1, u2
    aux[12], aux[13], aux[14] = a0, a1, a2
    aux[15] = fb


@njit(cache=True)
def error_transition_blocks(F, R, RdvX, K, KK, dt, h, fb):
    """The error transition's blocks that change with the step (Sola sec. 5.4), written into
    the 18 x 18 F (error state dp, dv, dtheta, db_g, db_a, d_b): with I the 3 x 3 identity,
    F[dp, dv] = I dt, F[dp, dtheta] = -h [R dv]x, F[dp, db_a] = -h dt R, F[dv, dtheta] =
    -[R dv]x, F[dv, db_a] = -R dt, F[dtheta, dtheta] = I - K + KK / 2 (Exp(-dtheta) to
    second order, K = [dtheta]x, KK = K K), F[dtheta, db_g] = -I dt, F[d_b, d_b] = I fb;
    RdvX = R [dv]x. Each element as numpy's array expressions compute it (signed zeros
    included)."""
    mhd = -h * dt
    for i in range(3):
        for j in range(3):
            e = 1.0 if i == j else 0.0
            F[i, 3 + j] = e * dt
            F[i, 6 + j] = -h * RdvX[i, j]
            F[i, 12 + j] = mhd * R[i, j]
            F[3 + i, 6 + j] = -RdvX[i, j]
            F[3 + i, 12 + j] = -R[i, j] * dt
            F[6 + i, 6 + j] = (e - K[i, j]) + 0.5 * KK[i, j]
            F[6 + i, 9 + j] = -e * dt
            F[15 + i, 15 + j] = e * fb
