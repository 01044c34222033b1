"""The cascade of 4.3.6: translational LQR -> (T_M, Theta_ref) -> attitude pole placement,
with reference rates from the approximate differentiator s / (1 + 0.01 s)^2."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import cont2discrete

from heli_mj.control.attitude import THESIS_POLES, AttitudeController
from heli_mj.control.translational import THESIS_QU, THESIS_QX, TranslationalController
from heli_mj.params import HeliParams


@dataclass(frozen=True)
class CascadeConfig:
    attitude_poles: tuple = THESIS_POLES
    attitude_feedforward: bool = False  # eq. 4.27 (the thesis dropped it)
    schedule_trim: bool = True
    Qx: tuple = THESIS_QX
    Qu: tuple = THESIS_QU
    diff_time_constant: float = 0.01  # s, D(s) = s / (1 + K_d s)^2 (4.3.6)
    T_M_limits: tuple = (0.0, 250.0)  # N, physical collective range
    integral_limit: float = 5.0  # m s, anti-windup clamp on the integral of e
    rate_reference: bool = True  # False: p_ref = q_ref = r_ref = 0 (the eq. 5.7 loop)
    # Beyond the thesis: divide the collective by cos(phi) cos(theta) (relative to trim) so a
    # tilted rotor keeps its vertical force; the linear model misses this second-order loss
    tilt_compensation: bool = False


class Differentiator:
    """s / (1 + T s)^2 per channel, discretized with scipy (bilinear) at the control rate."""

    def __init__(self, dt: float, T: float, n: int = 3):
        num = [1.0, 0.0]
        den = [T * T, 2 * T, 1.0]
        from scipy.signal import tf2ss

        A, B, C, D = tf2ss(num, den)
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), dt, method="bilinear")
        self.Ad, self.Bd, self.Cd, self.Dd = Ad, Bd[:, 0], Cd[0], float(Dd[0, 0])
        self.A_c, self.B_c, self.C_c = A, B, C  # continuous form (for the eq. 5.10 analysis)
        self.z = np.zeros((n, A.shape[0]))
        self.started = False

    def reset(self, y0: np.ndarray) -> None:
        """Start at steady state for a constant input y0 (zero derivative)."""
        # steady state of x' = A x + B y: x = -A^-1 B y, output C x + D y = 0 for s/(...)
        Ainv_B = np.linalg.solve(np.eye(len(self.Bd)) - self.Ad, self.Bd)
        self.z = np.outer(np.asarray(y0), Ainv_B)
        self.started = True

    def __call__(self, y: np.ndarray) -> np.ndarray:
        if not self.started:
            self.reset(y)
        out = self.z @ self.Cd + self.Dd * y
        self.z = self.z @ self.Ad.T + np.outer(y, self.Bd)
        return out


class CascadeController:
    """Pure-numpy cascade. `command(x, pos, vel, acc)` -> rotor inputs (a, b, T_M, T_T)."""

    def __init__(self, params: HeliParams, dt: float, config: CascadeConfig | None = None):
        self.params = params
        self.config = config or CascadeConfig()
        c = self.config
        self.dt = float(dt)
        self.attitude = AttitudeController(
            params, c.attitude_poles, c.attitude_feedforward, c.schedule_trim
        )
        self.translational = TranslationalController(params, c.Qx, c.Qu, c.integral_limit)
        self.diff = Differentiator(self.dt, c.diff_time_constant)
        self.diff2 = (
            Differentiator(self.dt, c.diff_time_constant) if c.attitude_feedforward else None
        )
        self.last_euler_ref = np.zeros(3)
        self.last_euler_rate_ref = np.zeros(3)
        self.last_T_M = params.m * params.g
        u0 = self.translational.u0
        self._cos_trim = float(np.cos(u0[1]) * np.cos(u0[2]))

    def reset(self) -> None:
        self.translational.reset()
        self.diff.started = False
        if self.diff2 is not None:
            self.diff2.started = False

    def command(
        self,
        x: np.ndarray,
        pos_ref: np.ndarray,
        vel_ref: np.ndarray,
        acc_ref: np.ndarray,
        yaw_ref: float | None = None,
    ) -> np.ndarray:
        u_tr = self.translational(x, pos_ref, vel_ref, acc_ref, self.dt)
        T_M = u_tr[0]
        if self.config.tilt_compensation:
            c = np.cos(x[6]) * np.cos(x[7])
            T_M = T_M * self._cos_trim / max(c, 0.5)
        lo, hi = self.config.T_M_limits
        T_M = min(max(float(T_M), lo), hi)
        euler_ref = u_tr[1:4].copy()
        if yaw_ref is not None:  # beyond the thesis: the plan's yaw (translation cannot set it)
            euler_ref[2] += yaw_ref - self.translational.u0[3]
        euler_rate_ref = self.diff(euler_ref)  # 4.3.6
        if not self.config.rate_reference:
            euler_rate_ref = np.zeros(3)
        euler_acc_ref = self.diff2(euler_rate_ref) if self.diff2 is not None else None
        u_att = self.attitude(x, euler_ref, euler_rate_ref, T_M, euler_acc_ref)
        self.last_euler_ref, self.last_euler_rate_ref, self.last_T_M = (
            euler_ref, euler_rate_ref, T_M
        )
        return np.array([u_att[0], u_att[1], T_M, u_att[2]])
