"""Attitude controller of thesis 4.2: pole placement on S = (e, e_dot), tracking law 4.25-4.28.

Pure numpy/scipy; inputs (a, b, T_T), T_M is the scheduling variable (4.2.1).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.signal import cont2discrete, place_poles

from heli_mj.errors import ConfigError
from heli_mj.model.dynamics import psi_inverse
from heli_mj.model.params import HeliParams
from heli_mj.model.state import EUL, RATE
from heli_mj.model.trim import attitude_equilibrium, attitude_model

THESIS_POLES = (-7.5, -6.1, -20.0, -5.0, -5.2, -20.6)  # sec. 4.2.2


def wrap_angle(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@lru_cache(maxsize=8)
def _equilibrium_grid(params: HeliParams) -> tuple[np.ndarray, np.ndarray]:
    """u_att,0(T_M) of eq. 4.9 on 61 points of T_M in [0, 3 m g] (cached per parameter set)."""
    grid = np.linspace(0.0, 3.0 * params.m * params.g, 61)
    return grid, np.array([attitude_equilibrium(params, tm) for tm in grid])


def augment_flap_lag(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """The attitude model (eq. 4.10-4.13) with the tip-path plane lagging the commanded (a, b)
    by 1 / (tau s + 1): states (Theta, omega, a_tpp, b_tpp), inputs (a, b, T_T)."""
    A8 = np.zeros((8, 8))
    A8[:6, :6] = A
    A8[:6, 6:8] = B[:, 0:2]
    A8[6:8, 6:8] = -np.eye(2) / tau
    B8 = np.zeros((8, 3))
    B8[:6, 2] = B[:, 2]
    B8[6, 0] = B8[7, 1] = 1.0 / tau
    return A8, B8


class FlapModel:
    """The controller's copy of the tip-path plane's lag: (a, b) -> 1 / (tau s + 1), exact
    for commands held over each step of dt (scipy's zero-order hold)."""

    def __init__(self, tau: float, dt: float):
        Ad, Bd, _, _, _ = cont2discrete((np.array([[-1.0 / tau]]), np.array([[1.0 / tau]]),
                                         np.eye(1), np.zeros((1, 1))), dt, method="zoh")
        self.ad, self.bd = float(Ad[0, 0]), float(Bd[0, 0])
        self.state: np.ndarray | None = None  # (a_tpp, b_tpp); None: at rest at the first

    def reset(self) -> None:
        self.state = None

    def advance(self, ab: np.ndarray) -> None:
        """The tip-path plane after one step with the command (a, b) held."""
        s = self.state
        assert s is not None, "FlapModel.advance: the state is set (at rest) before a step"
        self.state = self.ad * s + self.bd * np.asarray(ab, dtype=float)


@lru_cache(maxsize=16)
def _design(params: HeliParams, poles: tuple[float, ...], flap_lag: float):
    """The attitude loop's model, gain and hover equilibrium for one parameter set, pole set
    and flapping lag (cached: every landing of a campaign builds a cascade; the arrays are
    read-only and shared): (A_rigid, B_rigid, A, B, L, u_att,0 at T_M = m g)."""
    A_rigid, B_rigid = attitude_model(params)
    A, B = (augment_flap_lag(A_rigid, B_rigid, flap_lag) if flap_lag > 0
            else (A_rigid, B_rigid))
    if len(poles) != A.shape[0]:
        raise ConfigError(f"attitude poles {poles}: need {A.shape[0]} "
                          f"(flap_lag={flap_lag:g} s)")
    L = place_poles(A, B, np.asarray(poles, dtype=float)).gain_matrix  # eq. 4.17
    u0_mg = attitude_equilibrium(params, params.m * params.g)  # eq. 4.9
    out = (A_rigid, B_rigid, A, B, L, u0_mg)
    for a in out:
        a.setflags(write=False)
    return out


class AttitudeController:
    """u_att = u_att,0(T_M) + u_f - L S with S = (Theta - Theta_ref, omega - omega_ref).

    - L from scipy's place_poles on the exact linearization at zero attitude, T_M = m g
      (eq. 4.13, 4.17). MIMO placement is not unique: the eigenvalues are what must hold.
    - `feedforward=True` adds u_f of eq. 4.27 (B_att u_f = omega_dot_ref); the thesis dropped it.
    - `schedule_trim=True` takes u_att,0 at the current T_M (T_M is the scheduling variable of
      4.2.1) instead of only at m g: Q_M(T_M) changes the tail thrust needed to hold yaw.
    - `flap_lag` > 0 (beyond the thesis, for a rotor whose tip-path plane lags the cyclic by
      1 / (tau s + 1)): the same pole placement on the model augmented with the two lag states
      (a_tpp, b_tpp), eight poles; the feedback then also acts on S_f = (a_tpp, b_tpp) -
      (a, b)_0, which `FlapModel` reconstructs from the commands (the lag is known).
    """

    def __init__(
        self,
        params: HeliParams,
        poles=THESIS_POLES,
        feedforward: bool = False,
        schedule_trim: bool = True,
        flap_lag: float = 0.0,
    ):
        self.params = params
        self.poles = np.asarray(poles, dtype=float)
        self.flap_lag = float(flap_lag)
        (self.A_rigid, self.B_rigid, self.A, self.B, self.L,
         self.u0_mg) = _design(params, tuple(self.poles.tolist()), self.flap_lag)
        self.feedforward = feedforward
        self.schedule_trim = schedule_trim
        # equilibrium (a, b, T_T) on a grid of T_M, interpolated each call
        self._tm_grid, self._u0_grid = _equilibrium_grid(params)
        self._Bw = self.B_rigid[3:6]  # rows of omega_dot (eq. 4.27)
        self._Bw_inv = np.linalg.inv(self._Bw)

    def closed_loop_eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A - self.B @ self.L)

    def equilibrium(self, T_M: float) -> np.ndarray:
        if not self.schedule_trim:
            return self.u0_mg
        g = self._tm_grid  # uniform grid: linear interpolation by index (hot loop)
        s = min(max((T_M - g[0]) / (g[1] - g[0]), 0.0), len(g) - 1.0)
        i = min(int(s), len(g) - 2)
        f = s - i
        return self._u0_grid[i] * (1.0 - f) + self._u0_grid[i + 1] * f

    def __call__(
        self,
        x: np.ndarray,
        euler_ref: np.ndarray,
        euler_rate_ref: np.ndarray,
        T_M: float,
        euler_acc_ref: np.ndarray | None = None,
        flap: np.ndarray | None = None,
    ) -> np.ndarray:
        """u_att; `flap` is the tip-path plane's (a, b) of the lag model (flap_lag > 0)."""
        euler = x[EUL]
        Pinv = psi_inverse(euler)
        omega_ref = Pinv @ euler_rate_ref  # 4.3.6: reference rates through Psi^-1
        n = self.A.shape[0]
        S = np.empty(n)
        S[0:3] = wrap_angle(euler - euler_ref)  # eq. 4.20
        S[3:6] = x[RATE] - omega_ref  # eq. 4.22
        u0 = self.equilibrium(T_M)
        if n > 6:
            S[6:8] = np.asarray(flap) - u0[0:2]
        u = u0 - self.L @ S
        if self.feedforward and euler_acc_ref is not None:
            u = u + self._Bw_inv @ (Pinv @ euler_acc_ref)  # eq. 4.27
        return u
