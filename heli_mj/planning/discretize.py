"""The planner's model: the helicopter linearized at the exact hover trim and discretized with
a zero-order hold (eq. 6.2, 6.4-6.5), in deviation variables dx = x - x_trim, du = u - u_trim;
plus the batched rotation R(Theta) and its Jacobian used by the clearance rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import expm

from heli_mj.model import dynamics, trim
from heli_mj.model.params import HeliParams
from heli_mj.model.state import NX


def discretize(
    A: np.ndarray, B: np.ndarray, f0: np.ndarray, Ts: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 6.4-6.5, zero-order hold: A_d = exp(A Ts), [f_d B_d] = int_0^Ts exp(A t) dt [f B].

    Eq. 6.5 writes the integral as A^-1 (A_d - I); A is singular here (all eigenvalues are 0),
    so the integral is taken from the exponential of the augmented matrix [[A, B, f], [0, 0, 0]].
    """
    n, nu = B.shape
    M = np.zeros((n + nu + 1, n + nu + 1))
    M[:n, :n] = A
    M[:n, n : n + nu] = B
    M[:n, n + nu] = f0
    E = expm(M * Ts)
    return E[:n, :n].copy(), E[:n, n : n + nu].copy(), E[:n, n + nu].copy()


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """x_{k+1} = x_trim + A_d (x_k - x_trim) + B_d (u_k - u_trim) + f_d (eq. 6.4), with the
    continuous A, B, f0 of eq. 6.2 it came from. Build with `DiscreteModel.at_hover`."""

    A: np.ndarray  # (12, 12) df/dx at the trim
    B: np.ndarray  # (12, 4) df/du at the trim
    f0: np.ndarray  # (12,) f(x_trim, u_trim), about 1e-15 at the exact trim
    Ad: np.ndarray
    Bd: np.ndarray
    fd: np.ndarray
    x_trim: np.ndarray  # (12,) hover trim state (eq. 4.43)
    u_trim: np.ndarray  # (4,) hover trim inputs
    Ts: float

    @classmethod
    def at_hover(cls, params: HeliParams, Ts: float) -> DiscreteModel:
        """Linearize `params` at the exact hover trim and discretize with sampling period Ts
        (cached per parameter set and period: every landing of a campaign builds a planner;
        the model's arrays are read-only and shared)."""
        A, B, f0, Ad, Bd, fd, x_trim, u_trim = _at_hover(params, float(Ts))
        return cls(A=A, B=B, f0=f0, Ad=Ad, Bd=Bd, fd=fd, x_trim=x_trim, u_trim=u_trim, Ts=Ts)

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x_{k+1} of eq. 6.4 for each row of absolute states x (K, 12) and inputs u (K, 4)."""
        dx = x - self.x_trim
        du = u - self.u_trim
        return self.x_trim + dx @ self.Ad.T + du @ self.Bd.T + self.fd

    def simulate(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Roll eq. 6.4 forward from x0 under absolute inputs u (m, 4): states (m+1, 12)."""
        x = np.empty((len(u) + 1, NX))
        x[0] = x0
        for k in range(len(u)):
            x[k + 1] = (
                self.x_trim + self.Ad @ (x[k] - self.x_trim)
                + self.Bd @ (u[k] - self.u_trim) + self.fd
            )
        return x


@lru_cache(maxsize=16)
def _at_hover(params: HeliParams, Ts: float) -> tuple[np.ndarray, ...]:
    """`DiscreteModel.at_hover`'s arrays (A, B, f0, A_d, B_d, f_d, x_trim, u_trim), read-only."""
    A, B, tr = trim.linearize_at_trim(params)
    x_trim = tr.x0.copy()
    u_trim = tr.u0.copy()
    # affine term of eq. 6.2 (about 1e-15 at the exact trim, kept for generality)
    f0 = dynamics.f(params, x_trim, u_trim)
    Ad, Bd, fd = discretize(A, B, f0, Ts)
    out = (A, B, f0, Ad, Bd, fd, x_trim, u_trim)
    for a in out:
        a.setflags(write=False)
    return out


def rotation_batch(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R(Theta_k) (eq. 2.10) and dR/dTheta_i for a batch of Euler angles E (K, 3), vectorised:
    R (K, 3, 3) and J (K, 3, 3, 3) with J[k, i] = dR/dTheta_i at Theta_k."""
    K = len(E)
    cf, sf = np.cos(E[:, 0]), np.sin(E[:, 0])
    ct, st = np.cos(E[:, 1]), np.sin(E[:, 1])
    cp, sp_ = np.cos(E[:, 2]), np.sin(E[:, 2])
    z, o = np.zeros(K), np.ones(K)

    def mat(*rows: tuple[np.ndarray, ...]) -> np.ndarray:
        # M[:, i, j] = rows[i][j]: the arrays np.stack of np.stack gives, filled in place
        M = np.empty((K, 3, 3))
        for i, r in enumerate(rows):
            for j, v in enumerate(r):
                M[:, i, j] = v
        return M

    Rx = mat((o, z, z), (z, cf, -sf), (z, sf, cf))
    Ry = mat((ct, z, st), (z, o, z), (-st, z, ct))
    Rz = mat((cp, -sp_, z), (sp_, cp, z), (z, z, o))
    dRx = mat((z, z, z), (z, -sf, -cf), (z, cf, -sf))
    dRy = mat((-st, z, ct), (z, z, z), (-ct, z, -st))
    dRz = mat((-sp_, -cp, z), (cp, -sp_, z), (z, z, z))
    RzRy = Rz @ Ry
    R = RzRy @ Rx
    J = np.stack([RzRy @ dRx, Rz @ dRy @ Rx, dRz @ Ry @ Rx], axis=1)
    return R, J
