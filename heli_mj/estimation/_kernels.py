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

__all__ = ["HAVE_NUMBA", "IMU_STATE", "N_AUX", "add_process_noise",
           "error_transition_blocks", "imu_accumulate", "imu_step_rows", "nominal_step",
           "nominal_step_mats", "nowcast_position"]

N_AUX = 16  # `nominal_step`'s aux: R (9, row by row), u = dv - b_a dt (3), a = dth - b_g dt (3), fb
# `imu_accumulate`'s state: t_prev, acc_dt, imu_dt, the accumulated delta angle (3) and delta
# velocity (3), the previous sample u_prev (6), whether there is one, the latest gyro sample (3)
S_T, S_ACC_DT, S_IMU_DT, S_DTH, S_DV, S_U, S_HAVE_U, S_GYRO = 0, 1, 2, 3, 6, 9, 15, 16
IMU_STATE = 19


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


@njit(cache=True)
def nominal_step_mats(x, d0, d1, d2, v0, v1, v2, dt, gravity, tau, xn, aux, R, U, K):
    """`nominal_step`, and the 3 x 3 matrices the error transition is built from, into R,
    U and K: R(q) of eq. 2.10 (aux's first nine, row by row), U = [u]x and K = [a]x (the
    skew matrices of aux's u = dv - b_a dt and a = dth - b_g dt, with positive zeros on the
    diagonal, as the numpy arrays written out element by element)."""
    nominal_step(x, d0, d1, d2, v0, v1, v2, dt, gravity, tau, xn, aux)
    for i in range(3):
        for j in range(3):
            R[i, j] = aux[3 * i + j]
    u0, u1, u2, a0, a1, a2 = aux[9], aux[10], aux[11], aux[12], aux[13], aux[14]
    U[0, 0], U[0, 1], U[0, 2] = 0.0, -u2, u1
    U[1, 0], U[1, 1], U[1, 2] = u2, 0.0, -u0
    U[2, 0], U[2, 1], U[2, 2] = -u1, u0, 0.0
    K[0, 0], K[0, 1], K[0, 2] = 0.0, -a2, a1
    K[1, 0], K[1, 1], K[1, 2] = a2, 0.0, -a0
    K[2, 0], K[2, 1], K[2, 2] = -a1, a0, 0.0


@njit(cache=True)
def add_process_noise(P, q, dt, deck, c):
    """The process noise of one step added to the propagated covariance P (18 x 18) in
    place: P[k, k] += q[k] dt (q the noise per second on each error state), then, with
    `deck`, the deck error's drive c on its block, P[d_b, d_b] += I c (the identity's zeros
    added too, as numpy's `+=` of I * c does)."""
    n = P.shape[0]
    for k in range(n):
        P[k, k] = P[k, k] + q[k] * dt
    if deck:
        for i in range(3):
            for j in range(3):
                e = 1.0 if i == j else 0.0
                P[15 + i, 15 + j] = P[15 + i, 15 + j] + e * c


@njit(cache=True)
def imu_accumulate(u, t, i0, st, period):
    """The IMU samples u[i] (gyro (3), accel (3), FRD) valid at t[i], from i0 on, integrated
    into the accumulation state st (`IMU_STATE`, the layout of the `S_*` offsets) between
    consecutive samples with their mean (trapezoid): the delta angle dth += w dt and the delta
    velocity dv += (f + (dth + w dt / 2) x f) dt (the interval's specific force in the body
    frame at the start of the accumulation); a sample not later than the previous one is
    skipped (the first one only becomes the previous sample). Stops after the sample that
    brings the accumulated time to `period` (a filter step is due) and returns the index
    after it; -1 when the samples are used up without one."""
    n = u.shape[0]
    for i in range(i0, n):
        ti = t[i]
        if st[S_HAVE_U] == 0.0:
            for k in range(6):
                st[S_U + k] = u[i, k]
            st[S_HAVE_U] = 1.0
        dt = ti - st[S_T]
        if dt <= 0.0:
            continue
        w0 = 0.5 * (st[S_U] + u[i, 0])
        w1 = 0.5 * (st[S_U + 1] + u[i, 1])
        w2 = 0.5 * (st[S_U + 2] + u[i, 2])
        f0 = 0.5 * (st[S_U + 3] + u[i, 3])
        f1 = 0.5 * (st[S_U + 4] + u[i, 4])
        f2 = 0.5 * (st[S_U + 5] + u[i, 5])
        h = 0.5 * dt
        m0 = st[S_DTH] + h * w0
        m1 = st[S_DTH + 1] + h * w1
        m2 = st[S_DTH + 2] + h * w2
        st[S_DV] = st[S_DV] + (f0 + m1 * f2 - m2 * f1) * dt
        st[S_DV + 1] = st[S_DV + 1] + (f1 + m2 * f0 - m0 * f2) * dt
        st[S_DV + 2] = st[S_DV + 2] + (f2 + m0 * f1 - m1 * f0) * dt
        st[S_DTH] = st[S_DTH] + w0 * dt
        st[S_DTH + 1] = st[S_DTH + 1] + w1 * dt
        st[S_DTH + 2] = st[S_DTH + 2] + w2 * dt
        st[S_ACC_DT] = st[S_ACC_DT] + dt
        for k in range(6):
            st[S_U + k] = u[i, k]
        st[S_T] = ti
        st[S_IMU_DT] = dt
        for k in range(3):
            st[S_GYRO + k] = u[i, k]
        if st[S_ACC_DT] >= period:
            return i + 1
    return -1


@njit(cache=True)
def imu_step_rows(sd, gc, ac, prev, have_prev, h, rows):
    """The IMU's inputs of one tick's physics steps (`Onboard.observe_block`), FLU, into rows
    (n, 6): for step j, the gyro of sensordata row j (columns gc, gc + 1, gc + 2) and the
    previous step's accelerometer f (columns ac...; row j - 1, or `prev` for row 0 when
    `have_prev`, else row 0's own) turned into the body frame at the step's middle,
    f - (omega h / 2) x f. `prev` then holds the last row's accelerometer."""
    n = sd.shape[0]
    c = 0.5 * h
    for j in range(n):
        if j > 0:
            p0, p1, p2 = sd[j - 1, ac], sd[j - 1, ac + 1], sd[j - 1, ac + 2]
        elif have_prev:
            p0, p1, p2 = prev[0], prev[1], prev[2]
        else:
            p0, p1, p2 = sd[0, ac], sd[0, ac + 1], sd[0, ac + 2]
        g0, g1, g2 = sd[j, gc], sd[j, gc + 1], sd[j, gc + 2]
        w0, w1, w2 = c * g0, c * g1, c * g2
        rows[j, 0], rows[j, 1], rows[j, 2] = g0, g1, g2
        rows[j, 3] = p0 - (w1 * p2 - w2 * p1)
        rows[j, 4] = p1 - (w2 * p0 - w0 * p2)
        rows[j, 5] = p2 - (w0 * p1 - w1 * p0)
    prev[0], prev[1], prev[2] = sd[n - 1, ac], sd[n - 1, ac + 1], sd[n - 1, ac + 2]


@njit(cache=True)
def nowcast_position(Pe, db, std, p_pred, p_deck, out):
    """`Onboard._with_nowcast`'s pad position into out (3): per axis i, the inverse-variance
    mean p_deck + w (p_pred - p_deck) with the predictor's weight w = v_f / (v_f + v_p), v_f
    = var(dp - dd_b) = P[i, i] + P[j, j] - P[i, j] - P[j, i] (j = db + i, the deck error's
    row in the error-state covariance Pe) and v_p = P[i, i] + std_i^2."""
    for i in range(3):
        j = db + i
        a = Pe[i, i]
        vf = a + Pe[j, j] - Pe[i, j] - Pe[j, i]
        vp = a + std[i] * std[i]
        w = vf / (vf + vp)
        out[i] = p_deck[i] + w * (p_pred[i] - p_deck[i])
