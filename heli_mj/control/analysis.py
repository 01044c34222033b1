"""Cascade stability analysis of thesis 5.2 (eq. 5.3-5.11). Pure numpy/scipy.

Rather than transcribing the H^-1 algebra of eq. 5.7/5.10 (garbled in the extracted text), the
same linear closed loop is assembled directly from its parts: the exact linearization at trim,
the translational LQR with its integrator, the pole-placed attitude law and, for eq. 5.10, the
differentiator states. Both are the eigenvalues of that closed loop.
"""

from __future__ import annotations

import numpy as np

from heli_mj.control.cascade import THESIS_CASCADE, CascadeConfig, CascadeController
from heli_mj.model.dynamics import psi_inverse
from heli_mj.model.params import HeliParams
from heli_mj.model.trim import linearize_at_trim


def cascade_closed_loop(
    params: HeliParams,
    with_differentiator: bool = True,
    config: CascadeConfig | None = None,
) -> np.ndarray:
    """Closed-loop matrix on z = (integral of e (3), dx (12)[, differentiator states (6)][,
    the second differentiator's (6), with the eq. 4.27 feedforward][, the controller's
    tip-path-plane lag model (2), when the config has a flap_lag]).

    The plant's inputs are the controller's outputs (ideal actuators): a lag-aware cascade's
    model then runs beside a plant without the lag; `heli_mj.control.margins` inserts the
    plant's lag and delay at the loop break."""
    A, B, tr = linearize_at_trim(params)
    cas = CascadeController(params, 0.001, config or THESIS_CASCADE)
    L_tr = cas.translational.L  # 4 x 9 on (xi, e, e_dot)
    L_att = cas.attitude.L  # 3 x 6 on (Theta - Theta_ref, omega - omega_ref)
    # d u_att,0 / d T_M of the scheduled equilibrium
    h = 1e-3
    T0 = tr.u0[2]
    dU0 = (cas.attitude.equilibrium(T0 + h) - cas.attitude.equilibrium(T0 - h)) / (2 * h)
    nd = 6 if with_differentiator else 0
    # eq. 4.27's feedforward (the thesis dropped it) differentiates the rate references once
    # more: inside the loop, since Theta_ref is the outer loop's output
    nd2 = 6 if with_differentiator and cas.config.attitude_feedforward else 0
    tau = cas.config.flap_lag
    nf = 2 if tau > 0 else 0
    n = 15 + nd + nd2 + nf
    f0 = 15 + nd + nd2
    # maps from z to the controller's signals
    E_tr = np.zeros((9, n))  # (xi, ds, dv)
    E_tr[0:3, 0:3] = np.eye(3)
    E_tr[3:9, 3:9] = np.eye(6)
    U_tr = -L_tr @ E_tr  # (dT_M, dTheta_ref)
    dT_M = U_tr[0]
    dTheta_ref = U_tr[1:4]
    S_ang = np.zeros((3, n))
    S_ang[:, 9:12] = np.eye(3)
    S_ang -= dTheta_ref
    S_rate = np.zeros((3, n))
    S_rate[:, 12:15] = np.eye(3)
    Ad = Bd = Cd = None
    if with_differentiator:
        d = cas.diff
        Ac, Bc, Cc = d.A_c, d.B_c[:, 0], d.C_c[0]
        Ad = np.kron(np.eye(3), Ac)
        Bd = np.kron(np.eye(3), Bc[:, None])
        Cd = np.kron(np.eye(3), Cc[None, :])
        omega_ref = psi_inverse(tr.euler0) @ Cd  # eq. 5.9: Psi^-1(Theta_trim) C_diff x_diff
        S_rate[:, 15:21] -= omega_ref
    rows = [S_ang, S_rate]
    if nf:  # S_f = lag model - equilibrium (a, b) at the current T_M
        S_f = np.zeros((2, n))
        S_f[:, f0:] = np.eye(2)
        S_f -= np.outer(dU0[0:2], dT_M)
        rows.append(S_f)
    U_att = np.outer(dU0, dT_M) - L_att @ np.vstack(rows)
    if nd2:  # u_f = B_omega^-1 Psi^-1 Theta_ddot_ref (eq. 4.27)
        d2 = slice(15 + nd, f0)
        U_att[:, d2] += cas.attitude._Bw_inv @ psi_inverse(tr.euler0) @ Cd
    dU = np.vstack([U_att[0], U_att[1], dT_M, U_att[2]])  # (a, b, T_M, T_T)
    Acl = np.zeros((n, n))
    Acl[0:3, 3:6] = np.eye(3)  # xi_dot = e
    Acl[3:15, 3:15] = A
    Acl[3:15] += B @ dU
    if with_differentiator:
        Acl[15:21, 15:21] = Ad
        Acl[15:21] += Bd @ dTheta_ref
    if nd2:  # the second differentiator, driven by the first's output
        assert Ad is not None and Bd is not None and Cd is not None  # nd2 needs the first
        Acl[d2, d2] = Ad
        Acl[d2, 15:21] += Bd @ Cd
    if nf:  # the model follows the commanded (a, b) through 1 / (tau s + 1)
        f = slice(f0, n)
        Acl[f] += dU[0:2] / tau
        Acl[f, f] -= np.eye(2) / tau
    return Acl


def cascade_report(params: HeliParams, config: CascadeConfig | None = None) -> dict:
    e57 = np.linalg.eigvals(cascade_closed_loop(params, False, config))
    e510 = np.linalg.eigvals(cascade_closed_loop(params, True, config))

    def fmt(e):
        e = sorted(e, key=lambda z: (z.real, z.imag))
        return [[float(z.real), float(z.imag)] for z in e]

    return {
        "cascade_eigenvalues": {"eq_5_7": fmt(e57), "eq_5_10": fmt(e510)},
        "cascade_max_real": {"eq_5_7": float(e57.real.max()), "eq_5_10": float(e510.real.max())},
        "cascade_stable": bool(e510.real.max() < 0),
        "cascade_stable_without_rate_reference": bool(e57.real.max() < 0),
    }
