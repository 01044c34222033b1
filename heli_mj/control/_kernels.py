"""Compiled per-tick arithmetic of the cascade (4.3.6), for `CascadeController.command`.

One call does the whole tick of the cascade: integral of the position error, the
translational law (eq. 4.40), tilt compensation and collective limits, the differentiator
s / (1 + T s)^2 per channel, the attitude law (eq. 4.20-4.22, 4.25) and the equilibrium inputs
u_att,0(T_M) interpolated on their T_M grid (eq. 4.9). The operations are those of the float
form it replaced, in the same order; only the two small matrix-vector products sum in a plain
loop (BLAS may sum in another order: the results agree to a few ulp).

Compiled with numba (`njit(cache=True)`: compiled once per machine, loaded from numba's cache
afterwards). Without numba the same functions run as plain Python (`HAVE_NUMBA` False).
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj._jit import HAVE_NUMBA, njit

__all__ = ["HAVE_NUMBA", "cascade_tick", "cascade_tick_on_table", "pack_constants",
           "table_row"]

# layout of the cascade's constants (`pack_constants`)
P_DT, P_ILIM, P_TILT, P_COS_TRIM, P_TM_LO, P_TM_HI = range(6)
P_U0 = 6  # 4: trim (T_M0, phi0, theta0, psi0)
P_DIFF = 10  # 9: differentiator Ad (2 x 2, row-major), Bd (2), Cd (2), Dd
P_SCHED, P_G0, P_DG = 19, 20, 21  # trim scheduled on T_M?, its grid's start and step
P_U0MG = 22  # 3: u_att,0(m g)
N_CONST = 25
# layout of `out`: rotor inputs (a, b, T_M, T_T), Theta_ref (3), its differentiated rate (3)
OUT_U, OUT_EULER_REF, OUT_RATE_REF, N_OUT = 0, 4, 7, 10


def pack_constants(dt: float, integral_limit: float, tilt: bool, cos_trim: float,
                   tm_limits, u0_tr, Ad, Bd, Cd, Dd: float, schedule: bool, g0: float,
                   dg: float, u0_mg) -> np.ndarray:
    """The cascade's scalars in one array, laid out as the `P_*` indices say."""
    c = np.zeros(N_CONST)
    c[P_DT], c[P_ILIM], c[P_TILT] = dt, integral_limit, tilt
    c[P_COS_TRIM], c[P_TM_LO], c[P_TM_HI] = cos_trim, tm_limits[0], tm_limits[1]
    c[P_U0:P_U0 + 4] = u0_tr
    c[P_DIFF:P_DIFF + 4] = np.asarray(Ad, dtype=float).reshape(4)
    c[P_DIFF + 4:P_DIFF + 6] = Bd
    c[P_DIFF + 6:P_DIFF + 8] = Cd
    c[P_DIFF + 8] = Dd
    c[P_SCHED], c[P_G0], c[P_DG] = schedule, g0, dg
    c[P_U0MG:P_U0MG + 3] = u0_mg
    return c


@njit(cache=True)
def cascade_tick(x, pos_ref, vel_ref, acc_ref, integral, freeze, z, K_tr, L_att, u0_grid,
                 c, out):
    """One tick of the cascade. Updates `integral` (3; held if `freeze`) and the
    differentiator state `z` (3 x 2) in place and writes (a, b, T_M, T_T), Theta_ref and
    Theta_dot_ref into `out` (the `OUT_*` layout)."""
    e0 = x[0] - pos_ref[0]  # eq. 4.31
    e1 = x[1] - pos_ref[1]
    e2 = x[2] - pos_ref[2]
    i0, i1, i2 = integral[0], integral[1], integral[2]
    if not freeze:
        dt, lim = c[P_DT], c[P_ILIM]
        i0 = min(max(i0 + e0 * dt, -lim), lim)
        i1 = min(max(i1 + e1 * dt, -lim), lim)
        i2 = min(max(i2 + e2 * dt, -lim), lim)
        integral[0], integral[1], integral[2] = i0, i1, i2
    S = (i0, i1, i2, e0, e1, e2, x[3] - vel_ref[0], x[4] - vel_ref[1], x[5] - vel_ref[2],
         acc_ref[0], acc_ref[1], acc_ref[2])
    # eq. 4.40 on (xi, e, e_dot, s_ddot_ref): u_tr = u_tr,0 + [-L_tr, L_ff] S
    u_tr = [0.0, 0.0, 0.0, 0.0]
    for r in range(4):
        acc = 0.0
        for k in range(12):
            acc += K_tr[r, k] * S[k]
        u_tr[r] = acc + c[P_U0 + r]
    T_M, ph_r, th_r, ps_r = u_tr[0], u_tr[1], u_tr[2], u_tr[3]
    phi, theta = x[6], x[7]
    if c[P_TILT] != 0.0:
        T_M = T_M * c[P_COS_TRIM] / max(math.cos(phi) * math.cos(theta), 0.5)
    T_M = min(max(T_M, c[P_TM_LO]), c[P_TM_HI])
    # differentiator s / (1 + T s)^2 per channel (4.3.6), discretized at the control rate
    a00, a01 = c[P_DIFF], c[P_DIFF + 1]
    a10, a11 = c[P_DIFF + 2], c[P_DIFF + 3]
    b0, b1 = c[P_DIFF + 4], c[P_DIFF + 5]
    c0, c1, dd = c[P_DIFF + 6], c[P_DIFF + 7], c[P_DIFF + 8]
    y = (ph_r, th_r, ps_r)
    for i in range(3):
        z0, z1, yi = z[i, 0], z[i, 1], y[i]
        out[OUT_RATE_REF + i] = c0 * z0 + c1 * z1 + dd * yi
        z[i, 0] = a00 * z0 + a01 * z1 + b0 * yi
        z[i, 1] = a10 * z0 + a11 * z1 + b1 * yi
        out[OUT_EULER_REF + i] = y[i]
    dphi, dth, dpsi = out[OUT_RATE_REF], out[OUT_RATE_REF + 1], out[OUT_RATE_REF + 2]
    # omega_ref = Psi^-1(Theta) Theta_dot_ref (eq. 2.18)
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    w0 = dphi - dpsi * st
    w1 = dth * cf + dpsi * sf * ct
    w2 = -dth * sf + dpsi * cf * ct
    # attitude law on S = (Theta - Theta_ref, omega - omega_ref) (eq. 4.20-4.22)
    tau, pi = 2 * math.pi, math.pi
    Sa = ((phi - ph_r + pi) % tau - pi, (theta - th_r + pi) % tau - pi,
          (x[8] - ps_r + pi) % tau - pi, x[9] - w0, x[10] - w1, x[11] - w2)
    # equilibrium u_att,0(T_M) (eq. 4.9), linear in T_M between grid points
    if c[P_SCHED] != 0.0:
        nrow = u0_grid.shape[0]
        s = min(max((T_M - c[P_G0]) / c[P_DG], 0.0), nrow - 1.0)
        i = min(int(s), nrow - 2)
        f = s - i
        g = 1.0 - f
        eq = (u0_grid[i, 0] * g + u0_grid[i + 1, 0] * f,
              u0_grid[i, 1] * g + u0_grid[i + 1, 1] * f,
              u0_grid[i, 2] * g + u0_grid[i + 1, 2] * f)
    else:
        eq = (c[P_U0MG], c[P_U0MG + 1], c[P_U0MG + 2])
    ua = [0.0, 0.0, 0.0]
    for r in range(3):
        acc = 0.0
        for k in range(6):
            acc += L_att[r, k] * Sa[k]
        ua[r] = acc
    out[OUT_U] = eq[0] - ua[0]
    out[OUT_U + 1] = eq[1] - ua[1]
    out[OUT_U + 2] = T_M
    out[OUT_U + 3] = eq[2] - ua[2]


@njit(cache=True)
def table_row(tab, t0, dt, t, row):
    """Row t of a table sampled on the uniform grid t0 + k dt, into `row`: the neighbouring
    rows linearly interpolated, the end rows held outside the grid (the operations of
    `heli_mj.planning.reference.PlanReference.sample` at one time, in the same order)."""
    n = tab.shape[0]
    s = min(max((t - t0) / dt, 0.0), n - 1.0)
    i = min(int(s), n - 2)
    f = s - i
    g = 1.0 - f
    for j in range(tab.shape[1]):
        row[j] = tab[i, j] * g + tab[i + 1, j] * f


@njit(cache=True)
def cascade_tick_on_table(x, tab, t0, dt, t, row, integral, freeze, z, K_tr, L_att, u0_grid,
                          c, out):
    """`table_row(tab, t0, dt, t, row)`, a reference (position, velocity, acceleration in its
    first nine columns), then `cascade_tick` on it: one call for a control tick that follows
    a plan's continuous reference (thesis 6.2.1)."""
    table_row(tab, t0, dt, t, row)
    cascade_tick(x, row[0:3], row[3:6], row[6:9], integral, freeze, z, K_tr, L_att, u0_grid,
                 c, out)
