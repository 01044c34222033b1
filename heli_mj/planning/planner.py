"""Linear MPC trajectory planner of thesis sec. 6.2 (approach and touchdown). No mujoco.

The plan is computed on the model linearized at the exact hover trim, discretized with
T_s = 0.1 s (eq. 6.4-6.5, `discretize.DiscreteModel`), in deviation variables
dx = x - x_trim, du = u - u_trim.

Formulation. The thesis condenses the QP (eq. 6.10, 6.17); on this model that Hessian has
cond ~ 2e10 at m = 60 (the linearization is a chain of pure integrators) and OSQP then violates
constraints at any practical tolerance. Here the QP is kept sparse: all states x_0..x_m and
inputs u_0..u_{m-1} are variables, scaled to O(1) by their limits, and the dynamics
(eq. 6.8-6.9) are equality rows. `TrajectoryPlanner.solve` stacks the constraint families of
`constraints.py` into one `qpsolvers.Problem` and solves it (PIQP by default, OSQP with
polishing as a setting); every answer is re-checked against the constraints on the unscaled
linear model, and a plan that fails the check is reported as infeasible (`Plan.ok = False`),
never raised.

Solvers (measured on 2 cores, horizon 60, the 14 deck phases of Table 7.1, with `qp_report`
of tools/bench.py): OSQP (ADMM) needs 40 to 6600 iterations depending on the deck
phase, 6 ms to 0.3 s a solve, and its primal-only warm start through qpsolvers barely helps;
PIQP (interior point) takes 8-12 iterations and about 5 ms for every phase. Both meet every
constraint to < 1e-10 after the check.

Constraints:
  * linear region, eq. 6.12/6.14: |phi|,|theta|,|psi| <= 35 deg (absolute angles),
    |dp|,|dq|,|dr| <= 40 deg/s, |dT_M| <= 50 N, |dT_T| <= 10 N, and |da|,|db| <= 0.35 rad
    (not given in the thesis, see `MPCLimits`), on samples k = 1..m (k = 0 is the measured
    state, which may lie outside);
  * deck plane, eq. 6.15 with margin delta of eq. 6.16, on k = 1..m-1, for the centre of gravity
    raised by `skid_offset` along the deck normal so the skids, not the CG, stay above the plane
    (or, by default, one row per clearance point: skid corners and tail);
  * terminal equality, eq. 6.13, at t_m (see `TrajectoryPlanner.touchdown_target`).

Cost (eq. 6.6/6.11): sum_{k=1..m} (x_k - r)^T Q_x (x_k - r) + sum_k du_k^T Q_u du_k, with the
reference r the terminal target state (eq. 6.6 with r_k = r_m; the x_m term is constant
because of eq. 6.13, so Q_xf = Q_x changes nothing).
"""

from __future__ import annotations

import time
import warnings
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from heli_mj.errors import PlanError
from heli_mj.model.params import HeliParams
from heli_mj.model.state import EUL, NU, NX, POS, RATE, VEL
from heli_mj.planning import constraints as C
from heli_mj.planning.config import (
    APPROACH_LIMITS,
    OSQP_FALLBACK_SETTINGS,
    OSQP_SETTINGS,
    MPCConfig,
    MPCLimits,
)
from heli_mj.planning.discretize import DiscreteModel
from heli_mj.planning.plan import Plan
from heli_mj.world.deck import DeckMotion

StructureKey = tuple[Any, ...]


@dataclass
class _Structure:
    """Sparse QP matrices that depend only on the horizon, the weights and the limits."""

    m: int
    P: sp.csc_matrix
    Aeq: sp.csc_matrix
    beq_dyn: np.ndarray  # dynamics part of b (scaled f_d, repeated)
    lb: np.ndarray
    ub: np.ndarray
    n: int
    deck_pattern: C.ClearancePattern  # sparsity of the deck-plane rows
    build_time_s: float


# The structures of every planner of one parameter set and config, shared: a campaign builds
# a planner per landing, and a structure depends only on the model (the parameters and T_s),
# the config and its key, so equal (params, config) build equal structures (the arrays are
# only read). At most _SHARED_MAX pairs are kept, the least recently used dropped.
_SHARED: OrderedDict[tuple[Any, Any], OrderedDict[StructureKey, _Structure]] = OrderedDict()
_SHARED_MAX = 4


def _shared_cache(params: HeliParams, config: MPCConfig) -> OrderedDict[StructureKey, _Structure]:
    """The structure cache of planners with these parameters and this config (a new one for an
    unhashable pair)."""
    key = (params, config)
    try:
        cache = _SHARED.get(key)
    except TypeError:
        return OrderedDict()
    if cache is None:
        cache = _SHARED[key] = OrderedDict()
        if len(_SHARED) > _SHARED_MAX:
            _SHARED.popitem(last=False)
    else:
        _SHARED.move_to_end(key)
    return cache


class TrajectoryPlanner:
    """Linear MPC of sec. 6.2 at the hover trim; build once, call `touchdown` / `approach`.

    Not thread-safe (the structure cache is a plain dict, shared by the planners of equal
    parameters and config in a process)."""

    def __init__(self, params: HeliParams | None = None, config: MPCConfig | None = None):
        self.params = params if params is not None else HeliParams()
        self.config = config if config is not None else MPCConfig()
        self.model = DiscreteModel.at_hover(self.params, self.config.Ts)
        # the linear model's arrays (eq. 6.2, 6.4), as attributes
        md = self.model
        self.A, self.B, self.f0 = md.A, md.B, md.f0
        self.Ad, self.Bd, self.fd = md.Ad, md.Bd, md.fd
        self.x_trim, self.u_trim = md.x_trim, md.u_trim
        self._cache = _shared_cache(self.params, self.config)
        self._deck_cache: dict[Any, Any] = {}

    # -- the QP structure ---------------------------------------------------------------
    def _structure(self, m: int, lim: MPCLimits, geometric: bool,
                   q_rate: float = 0.0) -> _Structure:
        """The cached solve-independent part of the QP: cost Hessian, equality matrix
        (x_0, dynamics, x_m), bounds and the deck rows' sparsity (least recently used kept)."""
        key = (m, lim, geometric) if q_rate == 0.0 else (m, lim, geometric, q_rate)
        st = self._cache.get(key)
        if st is not None:
            self._cache.move_to_end(key)
            return st
        t_start = time.perf_counter()
        cfg = self.config
        sx, su = C.variable_scales(lim)
        n = (m + 1) * NX + m * NU
        # eq. 6.6 (+ the input-rate term); x_0 = x0, dynamics eq. 6.4 (rows scaled by 1/sx),
        # x_m = target eq. 6.13: built in one step each (the family builders' exact arrays)
        P = C.cost_hessian(m, cfg, sx, su, q_rate)
        Aeq = C.equality_matrix(self.model, m, sx, su)
        lb, ub = C.box_bounds(m, lim, self.x_trim, sx, su)
        st = _Structure(
            m=m,
            P=P,
            Aeq=Aeq,
            beq_dyn=C.dynamics_rhs(self.model, m, sx),
            lb=lb,
            ub=ub,
            n=n,
            deck_pattern=C.clearance_pattern(m, geometric, cfg),
            build_time_s=time.perf_counter() - t_start,
        )
        self._cache[key] = st
        if len(self._cache) > cfg.cache_size:
            self._cache.popitem(last=False)
        return st

    def structure_build_time_s(self, m: int, limits: MPCLimits | None = None,
                               geometric: bool = True) -> float:
        """Seconds it took to build the QP structure for horizon m (built now if not cached)."""
        lim = self.config.limits if limits is None else limits
        return self._structure(int(m), lim, geometric).build_time_s

    def forget_deck_samples(self) -> None:
        """Drop the cached deck samples (the next solve samples the deck afresh)."""
        self._deck_cache.clear()

    # -- targets ------------------------------------------------------------------------
    def touchdown_target(self, deck: DeckMotion, t_m: float) -> np.ndarray:
        """Terminal state of eq. 6.13 for a landing at t_m.

        CG at the pad raised by skid_offset along the deck normal; velocity that of the
        deck-fixed point there minus sink_rate along the normal (so the skids settle into the
        deck instead of merely meeting it); attitude = deck Euler angles; (p, q, r) = the deck's
        body angular velocity."""
        cfg = self.config
        ds = deck.state(float(t_m))
        n_up = ds.normal_up
        s = ds.position + cfg.skid_offset * n_up
        x = np.empty(NX)
        x[POS] = s
        x[VEL] = ds.point_velocity(s) - cfg.sink_rate * n_up
        x[EUL] = ds.euler
        x[RATE] = ds.omega_body
        return x

    def hover_state(self, position: Any, psi: float = 0.0) -> np.ndarray:
        """The trim hover (eq. 4.43) at `position` (NED) with yaw psi: an approach target."""
        x = self.x_trim.copy()
        x[POS] = np.asarray(position, dtype=float)
        x[EUL][2] = psi
        return x

    def margin(self, t_k: np.ndarray, t_m: float) -> np.ndarray:
        """delta(t_k) of eq. 6.16: `margin` until the last `margin_release_s`, then 0; at
        least the funnel, funnel_rate (t_m - t_k) capped at funnel_max."""
        return C.deck_margin(t_k, t_m, self.config)

    # -- solving ------------------------------------------------------------------------
    def touchdown(
        self,
        x0: np.ndarray,
        t0: float,
        horizon_s: float,
        deck: DeckMotion,
        *,
        limits: MPCLimits | None = None,
        warm: Plan | np.ndarray | None = None,
    ) -> Plan:
        """Touchdown phase (6.2.3): geometric constraints, terminal state from the deck."""
        m = self.steps(horizon_s)
        t_m = t0 + m * self.config.Ts
        return self.solve(
            x0, t0, m, self.touchdown_target(deck, t_m), deck=deck, geometric=True,
            limits=limits, warm=warm,
        )

    def approach(
        self,
        x0: np.ndarray,
        t0: float,
        horizon_s: float,
        target: np.ndarray,
        *,
        limits: MPCLimits | None = None,
        warm: Plan | np.ndarray | None = None,
        rest_steps: int = 2,
        q_rate: float | None = None,
    ) -> Plan:
        """Approach phase (6.2.3): no geometric constraints, relaxed limits, any 12-state
        target (typically `hover_state(...)`). The last `rest_steps` inputs are the trim's, so
        the plan arrives at rest (no acceleration step when the hover that follows begins)."""
        return self.solve(
            x0, t0, self.steps(horizon_s), target, geometric=False,
            limits=APPROACH_LIMITS if limits is None else limits, warm=warm,
            rest_steps=rest_steps,
            q_rate=self.config.approach_input_rate if q_rate is None else q_rate,
        )

    def steps(self, horizon_s: float) -> int:
        """Horizon length in samples, round(horizon_s / T_s), at least 1."""
        m = int(round(horizon_s / self.config.Ts))
        return max(m, 1)

    def solve(
        self,
        x0: np.ndarray,
        t0: float,
        m: int,
        target: np.ndarray,
        *,
        deck: DeckMotion | None = None,
        geometric: bool | None = None,
        limits: MPCLimits | None = None,
        warm: Plan | np.ndarray | None = None,
        rest_steps: int = 0,
        q_rate: float = 0.0,
    ) -> Plan:
        """Plan m steps from x0 at t0 to `target` at t0 + m T_s (eq. 6.13).

        rest_steps: the last inputs are fixed at the trim (du = 0), for a plan that ends at rest.
        q_rate: weight on input changes between samples (0: the thesis's cost, eq. 6.6).

        geometric (default: deck is not None) imposes eq. 6.15 against `deck`. warm is a
        previous Plan (shifted by the elapsed samples) or a raw scaled solution vector.
        Never raises on infeasibility: returns a Plan with ok=False and a reason (PlanError
        only for a request that cannot be posed: geometric without a deck, m < 1)."""
        wall0 = time.perf_counter()
        cfg = self.config
        lim = cfg.limits if limits is None else limits
        geometric = (deck is not None) if geometric is None else bool(geometric)
        if geometric and deck is None:
            raise PlanError("geometric=True needs a deck")
        m = int(m)
        if m < 1:
            raise PlanError(f"horizon must be at least one step, got m={m}")
        x0 = np.asarray(x0, dtype=float).reshape(NX)
        target = np.asarray(target, dtype=float).reshape(NX)
        tk = t0 + cfg.Ts * np.arange(m + 1)
        base: dict[str, Any] = dict(
            t=tk, target=target, x0=x0, limits=lim, Ts=cfg.Ts, deck=deck, geometric=geometric,
            skid_offset=cfg.skid_offset, sink_rate=cfg.sink_rate,
        )

        def fail(reason: str, **kw: Any) -> Plan:
            return Plan(
                ok=False, reason=reason, x=np.zeros((0, NX)), u=np.zeros((0, NU)),
                solve_time_s=time.perf_counter() - wall0, **base, **kw,
            )

        # the target must lie in the linear region itself (k = m of eq. 6.12)
        slo, shi = C.state_bounds(lim, self.x_trim)
        if np.any(target < slo - cfg.feas_tol) or np.any(target > shi + cfg.feas_tol):
            return fail("target state outside the linear-region limits (eq. 6.14)")

        st = self._structure(m, lim, geometric, float(q_rate))
        sx, su = C.variable_scales(lim)
        # cost reference r_k = target (eq. 6.6), inputs around trim
        dr = (target - self.x_trim) / sx
        qx = C.state_weights(cfg)
        q = C.tracking_gradient(m, cfg, sx, dr)
        beq = np.concatenate([(x0 - self.x_trim) / sx, st.beq_dyn, dr])

        G = h = None
        deck_rows = None
        if geometric:
            assert deck is not None
            G, h, deck_rows = self._deck_rows(st, tk, deck, sx, warm)
        base.update(deck_rows=deck_rows)

        initvals = self._initvals(warm, st, x0, target, t0, sx, su)
        settings = dict(OSQP_SETTINGS) if cfg.solver == "osqp" else {}
        if cfg.solver_settings is not None:
            settings.update(cfg.solver_settings)
        lb, ub = C.rest_inputs(st.lb, st.ub, m, rest_steps)
        problem = qpsolvers.Problem(st.P, q, G, h, st.Aeq, beq, lb, ub)
        plan = self._attempt(problem, settings, initvals, base, sx, su, qx)
        if geometric and cfg.clearance_points is not None and not isinstance(warm, Plan):
            assert deck is not None
            # re-linearize the clearance rows about the solution's attitudes
            for _ in range(cfg.relinearize):
                if not plan.ok:
                    break
                G, h, deck_rows = self._deck_rows(st, tk, deck, sx, plan)
                base.update(deck_rows=deck_rows)
                problem = qpsolvers.Problem(st.P, q, G, h, st.Aeq, beq, lb, ub)
                plan = self._attempt(problem, settings, plan.z, base, sx, su, qx)
        if (
            not plan.ok
            and cfg.solver == "osqp"
            and plan.z is not None
            and cfg.solver_settings is None
        ):
            # solved but not accurate enough (or out of iterations): once more, tighter,
            # warm-started from the first answer; infeasibility is not retried
            second = self._attempt(problem, OSQP_FALLBACK_SETTINGS, plan.z, base, sx, su, qx)
            plan = replace(second, iterations=plan.iterations + second.iterations)
        return replace(plan, solve_time_s=time.perf_counter() - wall0)

    def _deck_samples(
        self, deck: DeckMotion, tk: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Deck normal, pad position and attitude at the sample times. Cached per deck and
        time: receding replans reuse the grid t_m - k T_s (the deck motion is deterministic)."""
        cache = self._deck_cache
        if cache.get("deck") is not deck:
            cache.clear()
            cache["deck"] = deck
        plane_rows = getattr(deck, "plane_rows", None)  # a forecast's rows, in one pass
        rows = None if plane_rows is None else plane_rows(tk.tolist())
        if rows is not None:
            return rows[:, 0:3], rows[:, 3:6], rows[:, 6:9]
        out = np.empty((len(tk), 9))
        for k, t in enumerate(tk.tolist()):
            key = round(t, 9)
            row = cache.get(key)
            if row is None:
                ds = deck.state(t)
                row = np.concatenate([ds.normal_up, ds.position, ds.euler])
                if len(cache) < 4096:
                    cache[key] = row
            out[k] = row
        return out[:, 0:3], out[:, 3:6], out[:, 6:9]

    def _deck_rows(
        self, st: _Structure, tk: np.ndarray, deck: DeckMotion, sx: np.ndarray,
        nominal: Plan | np.ndarray | None,
    ) -> tuple[sp.csc_matrix, np.ndarray, dict[str, Any]]:
        """Deck-plane rows G z <= h (eq. 6.15-6.16, extended) and their record (see Plan);
        clearance rows are linearized about `nominal` when it is a successful Plan."""
        normals, pads, eul_deck = self._deck_samples(deck, tk)
        delta = self.margin(tk, tk[-1])
        eul_nom = None
        if self.config.clearance_points is not None:
            eul_nom = C.nominal_attitude(tk, nominal if isinstance(nominal, Plan) else None,
                                         self.x_trim[EUL], eul_deck)
        rows, record = C.deck_clearance(normals, pads, delta, eul_nom, self.x_trim, sx,
                                        self.config, st.deck_pattern, st.n)
        return rows.A, rows.b, record

    def _attempt(
        self, problem: qpsolvers.Problem, settings: dict[str, Any],
        initvals: np.ndarray | None, base: dict[str, Any], sx: np.ndarray, su: np.ndarray,
        qx: np.ndarray,
    ) -> Plan:
        """One qpsolvers call, unpacked into a Plan and checked against the constraints."""
        cfg = self.config
        m = len(base["t"]) - 1

        def fail(reason: str, **kw: Any) -> Plan:
            return Plan(ok=False, reason=reason, x=np.zeros((0, NX)), u=np.zeros((0, NU)),
                        **base, **kw)

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sol = qpsolvers.solve_problem(
                    problem, solver=cfg.solver, initvals=initvals, **settings
                )
        except Exception as e:  # a solver error is an infeasible plan, not a crash
            return fail(f"solver error: {type(e).__name__}: {e}")
        info = sol.extras.get("info") if isinstance(sol.extras, dict) else None
        status = str(getattr(info, "status", "found" if sol.found else "not found"))
        iters = int(getattr(info, "iter", 0) or 0)
        solver_time = float(
            (getattr(sol, "build_time", 0.0) or 0.0) + (getattr(sol, "solve_time", 0.0) or 0.0)
        )
        z = None if sol.x is None else np.asarray(sol.x, dtype=float)
        if z is None or z.shape != (problem.q.shape[0],) or not np.all(np.isfinite(z)):
            return fail(f"QP not solved: {status}", status=status, iterations=iters,
                        solver_time_s=solver_time)
        xi = z[: (m + 1) * NX].reshape(m + 1, NX)
        nu = z[(m + 1) * NX :].reshape(m, NU)
        x = self.x_trim + xi * sx
        u = self.u_trim + nu * su
        plan = Plan(
            ok=True, reason="", x=x, u=u, status=status, iterations=iters, z=z,
            solver_time_s=solver_time, **base,
        )
        viol = self.violations(plan)
        worst = max(viol.values())
        dev = x - base["target"]
        # the cost of eq. 6.6 on the unscaled plan
        cost = float(np.sum(dev[1:] ** 2 * qx) + cfg.q_input * np.sum((u - self.u_trim) ** 2))
        plan = replace(plan, max_violation=worst, cost=cost)
        if not sol.found:
            # e.g. OSQP "primal infeasible", "maximum iterations reached": keep z for a retry
            # only when the solver stopped short, not when it proved infeasibility
            keep = "infeasible" not in status
            return replace(plan, ok=False, reason=f"QP not solved: {status}",
                           z=z if keep else None)
        if not worst <= cfg.feas_tol:
            name = max(viol, key=lambda k: viol[k])
            return replace(plan, ok=False,
                           reason=f"inaccurate solution: {name} violated by {worst:.2e}")
        return plan

    def _initvals(
        self, warm: Plan | np.ndarray | None, st: _Structure, x0: np.ndarray,
        target: np.ndarray, t0: float, sx: np.ndarray, su: np.ndarray,
    ) -> np.ndarray | None:
        """Scaled initial guess from a previous plan shifted to t0 (its tail padded with the
        target and zero input deviations), a raw vector of the right size, or None."""
        if warm is None:
            return None
        m = st.m
        if isinstance(warm, np.ndarray):
            return warm if warm.shape == (st.n,) else None
        if not warm.ok or warm.z is None:
            return None
        s = int(round((t0 - warm.t0) / self.config.Ts))
        xi_w = (warm.x - self.x_trim) / sx
        nu_w = (warm.u - self.u_trim) / su
        xi_w, nu_w = xi_w[max(s, 0) :], nu_w[max(s, 0) :]
        if len(nu_w) == 0:
            return None
        xi = np.empty((m + 1, NX))
        nu = np.empty((m, NU))
        nx_avail = min(len(xi_w), m + 1)
        xi[:nx_avail] = xi_w[:nx_avail]
        xi[nx_avail:] = (target - self.x_trim) / sx
        nu_avail = min(len(nu_w), m)
        nu[:nu_avail] = nu_w[:nu_avail]
        nu[nu_avail:] = 0.0
        xi[0] = (x0 - self.x_trim) / sx
        xi[-1] = (target - self.x_trim) / sx
        return np.concatenate([xi.ravel(), nu.ravel()])

    # -- checking -----------------------------------------------------------------------
    def violations(self, plan: Plan) -> dict[str, float]:
        """Constraint violations of a plan on the unscaled linear model (>= 0, physical units:
        m, m/s, rad, rad/s, N). Keys: initial, dynamics, terminal, state_bounds, input_bounds,
        deck_plane (see `constraints.violations`)."""
        return C.violations(self.model, plan)

    def check_solution(self, plan: Plan) -> float:
        """Largest constraint violation of the plan (see `violations`)."""
        return max(self.violations(plan).values())

    def simulate_linear(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Roll the discrete linear model (eq. 6.4) forward under absolute inputs u (m, 4)."""
        return self.model.simulate(x0, u)
