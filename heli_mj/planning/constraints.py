"""The QP's pieces, one small builder per family (thesis 6.2.2), stacked by `planner.py`.

The QP variable is z = (xi_0..xi_m, nu_0..nu_{m-1}): states and inputs in deviation from the
hover trim, scaled to O(1) by their limits, x_k = x_trim + sx xi_k, u_k = u_trim + su nu_k
(`variable_scales`). qpsolvers' form is min 1/2 z'Pz + q'z s.t. G z <= h, A z = b,
lb <= z <= ub; every builder returns its own rows of one of these:

  * cost, eq. 6.6/6.11: `tracking_hessian`, `tracking_gradient`; beyond the thesis, the
    input-rate term `input_rate_hessian`;
  * equalities: `initial_state` (x_0 = the measured state), `dynamics` (eq. 6.4 as rows,
    eq. 6.8-6.9 uncondensed), `terminal_state` (eq. 6.13); `equality_matrix` and
    `cost_hessian` build the stacked rows and the whole Hessian in one step (the planner's
    path; the family builders are their reference);
  * bounds, eq. 6.12/6.14: `box_bounds` (and `rest_inputs`, which pins the last inputs at the
    trim);
  * inequalities, eq. 6.15-6.16: `deck_clearance` (the CG row of the thesis, or one row per
    clearance point linearized in the attitude), with the margin `deck_margin` (eq. 6.16 plus
    the funnel).

`violations` checks an answer against every family on the unscaled linear model.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp

from heli_mj.model.state import EUL, NU, NX, POS, RATE, VEL
from heli_mj.planning.config import MPCConfig, MPCLimits
from heli_mj.planning.discretize import DiscreteModel, rotation_batch
from heli_mj.planning.plan import Plan


class Rows(NamedTuple):
    """Constraint rows A z (= or <=) b of one family."""

    A: sp.csc_matrix
    b: np.ndarray


class ClearancePattern(NamedTuple):
    """Sparsity of the deck-clearance rows: fixed by the horizon and the point set."""

    k: np.ndarray  # sample index of each row
    indices: np.ndarray  # CSC indices of G' (one column per row)
    indptr: np.ndarray
    # G's own CSC arrays (what scipy's `.T.tocsc()` of G' gives: rows ascending in each
    # column) and the order of G's entries in G''s data
    g_order: np.ndarray
    g_indices: np.ndarray
    g_indptr: np.ndarray


# ----------------------------------------------------------------------------------------
# scaling and limits
# ----------------------------------------------------------------------------------------
def variable_scales(lim: MPCLimits) -> tuple[np.ndarray, np.ndarray]:
    """State and input scales sx (12,), su (4,): each variable divided by its limit."""
    sv = 1.0 if lim.speed_m_s is None else lim.speed_m_s
    sx = np.array(
        [1.0] * 3 + [sv] * 3 + [math.radians(lim.euler_deg)] * 3
        + [math.radians(lim.rate_deg_s)] * 3
    )
    su = np.array([lim.flap_rad, lim.flap_rad, lim.thrust_main_N, lim.thrust_tail_N])
    return sx, su


def state_bounds(lim: MPCLimits, x_trim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Absolute state bounds of eq. 6.14 (inf where unbounded)."""
    lo = np.full(NX, -np.inf)
    hi = np.full(NX, np.inf)
    if lim.speed_m_s is not None:
        lo[VEL], hi[VEL] = -lim.speed_m_s, lim.speed_m_s
    e = math.radians(lim.euler_deg)
    w = math.radians(lim.rate_deg_s)
    lo[EUL], hi[EUL] = -e, e
    lo[RATE], hi[RATE] = x_trim[RATE] - w, x_trim[RATE] + w
    return lo, hi


def input_bounds(lim: MPCLimits) -> np.ndarray:
    """Bounds |du| <= ub of eq. 6.14 on (a, b, T_M, T_T)."""
    return np.array([lim.flap_rad, lim.flap_rad, lim.thrust_main_N, lim.thrust_tail_N])


# ----------------------------------------------------------------------------------------
# cost
# ----------------------------------------------------------------------------------------
def state_weights(cfg: MPCConfig) -> np.ndarray:
    """diag(Q_x) = (q_translational I6, q_attitude I6) (sec. 6.2.2)."""
    return np.array([cfg.q_translational] * 6 + [cfg.q_attitude] * 6)


def tracking_hessian(m: int, cfg: MPCConfig, sx: np.ndarray, su: np.ndarray) -> sp.csc_matrix:
    """P of eq. 6.6/6.11 on the scaled variables: Q_x on x_1..x_m, Q_u = q_input I4 on the
    inputs (factor 2: qpsolvers minimizes 1/2 z'Pz + q'z)."""
    qx = state_weights(cfg)
    pdiag = np.concatenate(
        [np.zeros(NX), np.tile(qx * sx**2, m), np.tile(cfg.q_input * np.ones(NU) * su**2, m)]
    )
    return sp.diags(2.0 * pdiag, format="csc")


def tracking_gradient(m: int, cfg: MPCConfig, sx: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """q of eq. 6.6: the linear term of sum_k (x_k - r)' Q_x (x_k - r), r_k = r the scaled
    target deviation dr (inputs around the trim: no linear term)."""
    qx = state_weights(cfg)
    return np.concatenate([np.zeros(NX), np.tile(-2.0 * qx * sx**2 * dr, m), np.zeros(m * NU)])


def input_rate_hessian(m: int, q_rate: float, su: np.ndarray) -> sp.spmatrix:
    """Beyond eq. 6.6: q_rate sum_k |du_k - du_{k-1}|^2 (inputs scaled by su), a smooth plan
    without acceleration steps; a Hessian term on the whole z (zero on the states)."""
    nxv = (m + 1) * NX
    D = sp.eye(m - 1, m, k=1) - sp.eye(m - 1, m)
    Pu = sp.kron(D.T @ D, sp.diags(q_rate * su**2))
    return sp.block_diag([sp.csc_matrix((nxv, nxv)), 2.0 * Pu])


# ----------------------------------------------------------------------------------------
# equalities
# ----------------------------------------------------------------------------------------
def initial_state(m: int) -> sp.csc_matrix:
    """Rows selecting xi_0; their right-hand side is the scaled measured state."""
    nxv = (m + 1) * NX
    return sp.hstack([sp.eye(NX, nxv), sp.csc_matrix((NX, m * NU))])


def terminal_state(m: int) -> sp.csc_matrix:
    """Rows of eq. 6.13 selecting xi_m; their right-hand side is the scaled target state."""
    return sp.hstack([sp.csc_matrix((NX, m * NX)), sp.eye(NX), sp.csc_matrix((NX, m * NU))])


def dynamics(model: DiscreteModel, m: int, sx: np.ndarray, su: np.ndarray) -> Rows:
    """Eq. 6.4 for k = 0..m-1 as rows xi_{k+1} - Ah xi_k - Bh nu_k = f_d / sx (each row scaled
    by 1/sx): the sparse counterpart of the condensed prediction of eq. 6.8-6.9."""
    Ah = model.Ad * sx[None, :] / sx[:, None]
    Bh = model.Bd * su[None, :] / sx[:, None]
    I_m = sp.eye(m, format="csc")
    shift = sp.eye(m, m + 1, k=1, format="csc")  # selects x_{k+1}
    sel = sp.eye(m, m + 1, k=0, format="csc")  # selects x_k
    dyn_x = sp.kron(shift, sp.eye(NX)) - sp.kron(sel, sp.csc_matrix(Ah))
    dyn_u = -sp.kron(I_m, sp.csc_matrix(Bh))
    return Rows(sp.hstack([dyn_x, dyn_u]), dynamics_rhs(model, m, sx))


def dynamics_rhs(model: DiscreteModel, m: int, sx: np.ndarray) -> np.ndarray:
    """The right-hand side of `dynamics`' rows: f_d / sx, once per step."""
    return np.tile(model.fd / sx, m)


def _csc(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray,
         shape: tuple[int, int]) -> sp.csc_matrix:
    """A canonical CSC matrix (sorted indices, no duplicates, no stored zeros) from entries
    given once each: the same arrays scipy's canonical result of the same matrix has."""
    keep = vals != 0.0
    M = sp.csc_matrix((vals[keep], (rows[keep], cols[keep])), shape=shape)
    M.sum_duplicates()  # sorts the indices (there are no duplicates to sum)
    return M


def equality_matrix(model: DiscreteModel, m: int, sx: np.ndarray,
                    su: np.ndarray) -> sp.csc_matrix:
    """The equality rows [`initial_state`; `dynamics`; `terminal_state`] stacked, built in one
    step from index arithmetic: the same canonical CSC arrays (values, indices, pointers) as
    scipy's vstack of the three builders, at a small fraction of the cost (the receding
    planner needs a new horizon at every replan)."""
    Ah = model.Ad * sx[None, :] / sx[:, None]  # as in `dynamics`
    Bh = model.Bd * su[None, :] / sx[:, None]
    nxv = (m + 1) * NX
    eye = np.arange(NX)
    k = np.arange(m)[:, None]
    # column by column, rows ascending (the canonical CSC order): the state column (k, j),
    # k < m, holds row NX k + j (x_0's row for k = 0, else eq. 6.4's xi_k of step k - 1)
    # = 1 and eq. 6.4's rows NX (k + 1) + i of step k = -Ah[i, j] (i over Ah's nonzeros in
    # column j); (m, j) holds NX m + j = 1 and the eq. 6.13 row NX (m + 1) + j = 1; the input
    # column (k, j) eq. 6.4's rows NX (k + 1) + i = -Bh[i, j]
    ja, ia = np.nonzero(Ah.T)  # by column, then row
    per_x = np.bincount(ja, minlength=NX) + 1
    first = np.concatenate([[0], np.cumsum(per_x)[:-1]])
    t_rows = np.empty(len(ia) + NX, dtype=np.int64)
    t_vals = np.empty(len(ia) + NX)
    rest = np.ones(len(t_rows), dtype=bool)
    rest[first] = False
    t_rows[first] = eye
    t_vals[first] = 1.0
    t_rows[rest] = NX + ia
    t_vals[rest] = -Ah[ia, ja]
    jb, ib = np.nonzero(Bh.T)
    indices = np.concatenate([
        (t_rows + NX * k).ravel(), np.stack([NX * m + eye, NX * (m + 1) + eye], axis=1).ravel(),
        (NX + ib + NX * k).ravel()])
    data = np.concatenate([np.tile(t_vals, m), np.ones(2 * NX), np.tile(-Bh[ib, jb], m)])
    counts = np.concatenate([np.tile(per_x, m), np.full(NX, 2),
                             np.tile(np.bincount(jb, minlength=NU), m)])
    indptr = np.concatenate([[0], np.cumsum(counts)])
    return sp.csc_matrix((data, indices.astype(np.int32), indptr.astype(np.int32)),
                         shape=((m + 2) * NX, nxv + m * NU))


def cost_hessian(m: int, cfg: MPCConfig, sx: np.ndarray, su: np.ndarray,
                 q_rate: float = 0.0) -> sp.csc_matrix:
    """`tracking_hessian`, plus `input_rate_hessian` when q_rate > 0 and m > 1, built in one
    step: the same canonical CSC arrays as scipy's sum of the two."""
    qx = state_weights(cfg)
    pdiag = 2.0 * np.concatenate(
        [np.zeros(NX), np.tile(qx * sx**2, m), np.tile(cfg.q_input * np.ones(NU) * su**2, m)]
    )
    n = (m + 1) * NX + m * NU
    idx = np.arange(n)
    if not (q_rate > 0.0 and m > 1):
        # diagonal: _csc(idx, idx, pdiag, (n, n))'s arrays, one entry per nonzero column
        keep = pdiag != 0.0
        indptr = np.concatenate([[0], np.cumsum(keep)])
        return sp.csc_matrix((pdiag[keep], idx[keep].astype(np.int32),
                              indptr.astype(np.int32)), shape=(n, n))
    # (D'D) kron diag(q_rate su^2), D the first difference: 1, 2, ..., 2, 1 on the diagonal
    # and -1 beside it; every entry doubled (1/2 z'Pz)
    qs = q_rate * su**2
    nxv = (m + 1) * NX
    dtd = np.full(m, 2.0)
    dtd[0] = dtd[-1] = 1.0
    diag = pdiag.copy()
    diag[nxv:] = diag[nxv:] + 2.0 * (np.repeat(dtd, NU) * np.tile(qs, m))
    off = 2.0 * (-1.0 * np.tile(qs, m - 1))
    up = nxv + np.arange((m - 1) * NU)
    rows = np.concatenate([idx, up, up + NU])
    cols = np.concatenate([idx, up + NU, up])
    return _csc(rows, cols, np.concatenate([diag, off, off]), (n, n))


# ----------------------------------------------------------------------------------------
# bounds
# ----------------------------------------------------------------------------------------
def box_bounds(
    m: int, lim: MPCLimits, x_trim: np.ndarray, sx: np.ndarray, su: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """lb <= z <= ub of eq. 6.12/6.14: states on k = 1..m-1, inputs on k = 0..m-1.

    k = 0 and k = m are fixed by equalities (the target is checked against the limits before
    solving), so they are left unbounded."""
    slo, shi = state_bounds(lim, x_trim)
    lo_x = (slo - x_trim) / sx
    hi_x = (shi - x_trim) / sx
    ubu = input_bounds(lim) / su
    lb = np.concatenate(
        [np.full(NX, -np.inf), np.tile(lo_x, m - 1), np.full(NX, -np.inf), np.tile(-ubu, m)]
    )
    ub = np.concatenate(
        [np.full(NX, np.inf), np.tile(hi_x, m - 1), np.full(NX, np.inf), np.tile(ubu, m)]
    )
    return lb, ub


def rest_inputs(
    lb: np.ndarray, ub: np.ndarray, m: int, rest_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Copies of (lb, ub) with the last `rest_steps` inputs fixed at the trim (du = 0), for a
    plan that ends at rest; unchanged (not copied) when rest_steps <= 0."""
    if rest_steps <= 0:
        return lb, ub
    k = min(int(rest_steps), m) * NU
    lb, ub = lb.copy(), ub.copy()
    lb[-k:] = 0.0
    ub[-k:] = 0.0
    return lb, ub


# ----------------------------------------------------------------------------------------
# deck plane and clearance (eq. 6.15-6.16)
# ----------------------------------------------------------------------------------------
def deck_margin(t_k: np.ndarray, t_m: float, cfg: MPCConfig) -> np.ndarray:
    """delta(t_k) of eq. 6.16: `margin` until the last `margin_release_s`, then 0; beyond the
    thesis, at least funnel_rate (t_m - t_k) capped at funnel_max (the funnel)."""
    remaining = t_m - np.asarray(t_k)
    thesis = np.where(remaining > cfg.margin_release_s + 1e-9, cfg.margin, 0.0)
    funnel = np.minimum(cfg.funnel_rate * remaining, cfg.funnel_max)
    return np.maximum(thesis, funnel)


def clearance_pattern(m: int, geometric: bool, cfg: MPCConfig) -> ClearancePattern:
    """Sparsity of the deck rows on k = 1..m-1 (none unless geometric).

    The row at k = m is implied by eq. 6.13 and would make the active set degenerate. The CG
    row of eq. 6.15 has 3 nonzeros (on s_k); with clearance points, one row per point on
    (s_k, Theta_k), 6 nonzeros."""
    npts = 1 if cfg.clearance_points is None else len(cfg.clearance_points)
    ks = np.arange(1, m) if geometric else np.zeros(0, dtype=int)
    rows = np.repeat(ks, npts)
    cols = np.array([0, 1, 2, 6, 7, 8]) if cfg.clearance_points is not None else np.arange(3)
    idx = (rows[:, None] * NX + cols[None, :]).ravel()
    indptr = np.arange(0, len(cols) * len(rows) + 1, len(cols))
    # G = (G')' in CSC: entry e of G' is at row e // len(cols) of G, column idx[e]; ordered by
    # column, then row (stable), as csr_tocsc of G' fills G's columns
    r_of = np.repeat(np.arange(len(rows)), len(cols))
    order = np.lexsort((r_of, idx))
    g_indptr = np.concatenate([[0], np.cumsum(np.bincount(idx, minlength=n_vars(m)))])
    return ClearancePattern(rows, idx.astype(np.int32), indptr.astype(np.int32), order,
                            r_of[order].astype(np.int32), g_indptr.astype(np.int32))


def n_vars(m: int) -> int:
    """Length of the QP variable z for horizon m: (m+1) states and m inputs."""
    return (m + 1) * NX + m * NU


def nominal_attitude(
    tk: np.ndarray, nominal: Plan | None, eul_trim: np.ndarray, eul_deck: np.ndarray
) -> np.ndarray:
    """Attitudes (m+1, 3) about which the clearance rows are linearized at the times tk: a
    previous successful plan's, interpolated and held past its ends; otherwise (first solve)
    the trim attitude turning linearly into the deck's (eul_deck at tk) over the horizon."""
    if nominal is not None and nominal.ok and len(nominal.x):
        return np.stack([np.interp(tk, nominal.t, e) for e in nominal.x[:, EUL].T], axis=1)
    w = np.clip((tk - tk[0]) / max(tk[-1] - tk[0], 1e-9), 0, 1)[:, None]
    return (1 - w) * eul_trim + w * eul_deck


def deck_clearance(
    normals: np.ndarray,
    pads: np.ndarray,
    delta: np.ndarray,
    eul_nom: np.ndarray | None,
    x_trim: np.ndarray,
    sx: np.ndarray,
    cfg: MPCConfig,
    pattern: ClearancePattern,
    n: int,
) -> tuple[Rows, dict[str, Any]]:
    """Deck-plane rows G z <= h on k = 1..m-1 (eq. 6.15-6.16, extended) and their record.

    normals, pads: the deck's unit up-normal N_k and pad position s_pf at the m+1 sample
    times; delta: the margin (`deck_margin`); eul_nom: the nominal attitudes
    (`nominal_attitude`; unused for the CG row). The record (see `Plan.deck_rows`) holds the
    rows on the unscaled states: coef . (s_k, Theta_k) + const >= bound at sample k."""
    m = len(normals) - 1
    ks = np.arange(1, m)
    npad = np.einsum("ki,ki->k", normals, pads)
    if cfg.clearance_points is None:
        # eq. 6.15: N' (s - s_pf - (skid_offset + delta) N) >= 0, N unit
        c = npad + cfg.skid_offset + delta
        rows_n = normals[ks]
        rhs = -(c[ks] - rows_n @ x_trim[POS])
        data = (-rows_n).ravel()
        coef = np.hstack([rows_n, np.zeros((len(ks), 3))])
        const = np.zeros(len(ks))
        bound = c[ks]
    else:
        assert eul_nom is not None, "clearance points need a nominal attitude"
        pts = np.asarray(cfg.clearance_points, dtype=float)
        # vectorised over samples k and points r:
        # n'(s + R r + g'(Theta - Theta_nom) - s_pf) >= delta, g_i = n' dR/dTheta_i r
        E = eul_nom[ks]
        R, J = rotation_batch(E)  # (K, 3, 3), (K, 3 [i], 3, 3)
        nk = normals[ks]  # (K, 3)
        nR = np.einsum("ka,kab->kb", nk, R)  # n' R
        nJ = np.einsum("ka,kiab->kib", nk, J)  # n' dR_i
        g = np.einsum("kib,pb->kpi", nJ, pts)  # (K, P, 3)
        nRr = nR @ pts.T  # (K, P)
        K, P = len(ks), len(pts)
        coef = np.concatenate([np.repeat(nk[:, None, :], P, axis=1), g], axis=2).reshape(
            K * P, 6)
        const = (nRr - np.einsum("kpi,ki->kp", g, E)).reshape(K * P)
        bound = np.repeat(npad[ks] + delta[ks], P)
        # scaled: s = s_trim + xi_s, Theta = Theta_trim + sx_eul xi_e
        lhs0 = coef[:, :3] @ x_trim[POS] + coef[:, 3:] @ x_trim[EUL] + const
        rhs = -(bound - lhs0)
        data = (-np.hstack([coef[:, :3], coef[:, 3:] * sx[EUL]])).ravel()
    # G' (one CSC column per row) transposed to CSC, in one step: the arrays of
    # `sp.csc_matrix((data, pattern.indices, pattern.indptr), shape=(n, rows)).T.tocsc()`
    G = sp.csc_matrix((data[pattern.g_order], pattern.g_indices, pattern.g_indptr),
                      shape=(len(pattern.k), n))
    record = {"k": np.repeat(ks, len(rhs) // max(len(ks), 1)), "coef": coef,
              "const": const, "bound": bound}
    return Rows(G, rhs), record


# ----------------------------------------------------------------------------------------
# the check of an answer
# ----------------------------------------------------------------------------------------
def violations(model: DiscreteModel, plan: Plan) -> dict[str, float]:
    """Constraint violations of a plan on the unscaled linear model (>= 0, physical units:
    m, m/s, rad, rad/s, N), one per family. Keys: initial, dynamics (eq. 6.4), terminal
    (eq. 6.13), state_bounds, input_bounds (eq. 6.14), deck_plane (eq. 6.15-6.16, from the
    plan's `deck_rows`)."""
    x, u = plan.x, plan.u
    du = u - model.u_trim
    pred = model.predict(x[:-1], u)  # eq. 6.4
    slo, shi = state_bounds(plan.limits, model.x_trim)
    ub_u = input_bounds(plan.limits)
    inner = x[1:]  # the target (k = m) was checked against the limits before solving
    out = {
        "initial": float(np.max(np.abs(x[0] - plan.x0))),
        "dynamics": float(np.max(np.abs(x[1:] - pred))),
        "terminal": float(np.max(np.abs(x[-1] - plan.target))),
        "state_bounds": float(
            max(np.max(slo - inner, initial=0.0), np.max(inner - shi, initial=0.0))
        ),
        "input_bounds": float(np.max(np.abs(du) - ub_u, initial=0.0)),
        "deck_plane": 0.0,
    }
    if plan.geometric and plan.deck_rows is not None:
        g = plan.deck_rows
        k = g["k"]
        lhs = (np.einsum("ji,ji->j", g["coef"][:, :3], x[k][:, POS])
               + np.einsum("ji,ji->j", g["coef"][:, 3:], x[k][:, EUL]) + g["const"])
        out["deck_plane"] = float(np.max(g["bound"] - lhs, initial=0.0))
    return out
