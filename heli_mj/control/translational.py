"""Translational controller of thesis 4.3: LQR with integral action (eq. 4.36-4.39) and the
minimum-norm feedforward (eq. 4.33-4.35), on the exact linearization at trim (4.4.1)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import pinv, solve_continuous_are

from heli_mj.model.params import HeliParams
from heli_mj.model.state import POS, VEL
from heli_mj.model.trim import translational_model, trim

THESIS_QX = (1, 1, 1000, 1, 1, 1000, 1, 1, 1)  # eq. 4.39
THESIS_QU = (1, 1, 1, 1)


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray):
    """Theorem 3.7.1 through scipy's Riccati solver: L = R^-1 B^T S."""
    S = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ S), S


@lru_cache(maxsize=16)
def _design(params: HeliParams, Qx: tuple[float, ...], Qu: tuple[float, ...]):
    """The translational loop's model and gains for one parameter set and weighting (cached:
    every landing of a campaign builds a cascade; the arrays are read-only and shared):
    (u_tr,0, A_tr, B_tr, A_I, B_I, Q_x, Q_u, L, S, L_ff)."""
    t = trim(params)
    u0 = np.array([t.u0[2], *t.euler0])  # (T_M0, phi0, theta0, psi0)
    A_tr, B_tr = translational_model(params)  # eq. 4.30 (exact, 4.4.1)
    Z3, I3 = np.zeros((3, 3)), np.eye(3)
    A_I = np.block([[Z3, I3, Z3], [np.zeros((6, 3)), A_tr]])  # eq. 4.36
    B_I = np.vstack([np.zeros((3, 4)), B_tr])
    Qx_m = np.diag(np.asarray(Qx, dtype=float))
    Qu_m = np.diag(np.asarray(Qu, dtype=float))
    L, S = lqr(A_I, B_I, Qx_m, Qu_m)  # eq. 4.37-4.38
    L_ff = pinv(B_tr[3:6])  # eq. 4.33-4.35 with P_tr,ff = I: minimum norm
    out = (u0, A_tr, B_tr, A_I, B_I, Qx_m, Qu_m, L, S, L_ff)
    for a in out:
        a.setflags(write=False)
    return out


class TranslationalController:
    """u_tr = u_tr,0 + L_ff s_ddot_ref - L_tr S_tr,I (eq. 4.40), u_tr = (T_M, phi, theta, psi)."""

    def __init__(self, params: HeliParams, Qx=THESIS_QX, Qu=THESIS_QU, integral_limit=5.0):
        self.params = params
        (self.u0, self.A_tr, self.B_tr, self.A_I, self.B_I, self.Qx, self.Qu, self.L, self.S,
         self.L_ff) = _design(params, tuple(np.asarray(Qx, dtype=float).tolist()),
                              tuple(np.asarray(Qu, dtype=float).tolist()))
        self.integral = np.zeros(3)
        self.integral_limit = float(integral_limit)
        self.freeze_integral = False

    def riccati_residual(self) -> float:
        A, B, S = self.A_I, self.B_I, self.S
        R = A.T @ S + S @ A + self.Qx - S @ B @ np.linalg.solve(self.Qu, B.T @ S)  # eq. 3.23
        return float(np.max(np.abs(R)))

    def closed_loop_eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A_I - self.B_I @ self.L)

    def reset(self) -> None:
        self.integral[:] = 0.0

    def __call__(self, x, pos_ref, vel_ref, acc_ref, dt: float) -> np.ndarray:
        e = x[POS] - pos_ref  # eq. 4.31
        if not self.freeze_integral:
            i = self.integral + e * dt
            lim = self.integral_limit
            if abs(i[0]) > lim or abs(i[1]) > lim or abs(i[2]) > lim:
                i = np.clip(i, -lim, lim)
            self.integral = i
        S = np.concatenate([self.integral, e, x[VEL] - vel_ref])
        return self.u0 + self.L_ff @ acc_ref - self.L @ S  # eq. 4.40
