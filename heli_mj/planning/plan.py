"""The result of one MPC solve: sampled states and inputs, what was asked, how it went."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from heli_mj.model.state import EUL, RATE
from heli_mj.planning.config import MPCLimits
from heli_mj.planning.reference import PlanReference, plan_reference
from heli_mj.world.deck import DeckMotion


@dataclass(frozen=True, eq=False)
class Plan:
    """Result of one MPC solve. States and inputs are absolute (not deviations).

    When `ok` is False, `reason` says why and the trajectories may be empty."""

    ok: bool
    reason: str
    t: np.ndarray  # (m+1,) sample times
    x: np.ndarray  # (m+1, 12)
    u: np.ndarray  # (m, 4)
    target: np.ndarray  # (12,) x at t_m (eq. 6.13)
    x0: np.ndarray  # (12,) measured initial state
    limits: MPCLimits
    Ts: float
    deck: DeckMotion | None = None
    geometric: bool = False
    skid_offset: float = 0.0
    sink_rate: float = 0.0
    # deck-plane rows (eq. 6.15, extended): dict with sample index k, coef on (s_k, Theta_k),
    # const and bound of each row: coef . (s_k, Theta_k) + const >= bound
    deck_rows: dict[str, Any] | None = None
    cost: float = math.nan
    max_violation: float = math.nan
    status: str = ""
    iterations: int = 0
    solve_time_s: float = math.nan  # wall time of the whole planner call
    solver_time_s: float = math.nan  # as reported by qpsolvers (setup + solve)
    z: np.ndarray | None = field(default=None, repr=False)  # scaled QP solution (warm start)
    attempts: int = 1

    @property
    def m(self) -> int:
        """Number of samples (steps of T_s) in the horizon."""
        return len(self.t) - 1

    # cached (the landing pilot reads t_end at every tick of its approach): a plan's sample
    # times are never changed after the solve
    @cached_property
    def t0(self) -> float:
        """Start time of the plan (s)."""
        return float(self.t[0])

    @cached_property
    def t_end(self) -> float:
        """End time t_m of the plan (s)."""
        return float(self.t[-1])

    def reference(self, **options: Any) -> PlanReference:
        """Continuous references of this plan: a hold of its samples filtered by a 2nd-order
        Butterworth low-pass (6.2.1). `options` are those of
        `heli_mj.planning.reference.plan_reference` (hold, cutoff_rad_s, dt, after, tail_s,
        press_depth, lead, continue_from), which documents them; raises PlanError for a failed
        plan."""
        return plan_reference(self, **options)

    def euler_rates(self) -> np.ndarray:
        """Theta_dot = Psi(Theta) omega at the plan's samples (eq. 2.19)."""
        # `dynamics.psi_matrix` of every sample at once (elementwise: numpy's float64 sin, cos
        # and tan give an array the bits they give each element), each applied to its rates
        # by the same matmul as `psi_matrix(x[EUL]) @ x[RATE]`
        x = self.x
        phi, theta = x[:, EUL][:, 0], x[:, EUL][:, 1]
        sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
        psi = np.empty((len(x), 3, 3))
        psi[:, 0, 0] = 1.0
        psi[:, 0, 1] = sp * tt
        psi[:, 0, 2] = cp * tt
        psi[:, 1, 0] = 0.0
        psi[:, 1, 1] = cp
        psi[:, 1, 2] = -sp
        psi[:, 2, 0] = 0.0
        psi[:, 2, 1] = sp / ct
        psi[:, 2, 2] = cp / ct
        return np.stack([p @ r for p, r in zip(psi, x[:, RATE], strict=True)])
