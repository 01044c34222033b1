"""Planner settings: the linear-region limits (eq. 6.12/6.14) and the MPC configuration.

Defaults are the thesis's (sec. 6.2.2) unless a comment says otherwise. The QP is solved with
PIQP by default; OSQP remains a setting, with the tuned settings below.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import qpsolvers

from heli_mj.errors import ConfigError
from heli_mj.model.geometry import CLEARANCE_POINTS, SKID_BOTTOM


@dataclass(frozen=True)
class MPCLimits:
    """Linear-region limits of eq. 6.12/6.14.

    The angle bound is on the absolute Euler angles (eq. 6.14 writes |phi| etc.), the others on
    deviations from trim. The thesis gives no bound for the flapping angles a, b; 0.35 rad
    (20 deg, where sin a deviates 2 % from a) keeps the rotor model's small-angle linearization
    honest. In practice the 40 deg/s rate bound keeps |da|, |db| far smaller, because 0.1 s of
    da = 0.01 rad already changes q by about 0.2 rad/s (B[10, 0] ~ 208 1/s^2).
    `speed_m_s` optionally bounds each velocity component (None: unbounded, as in the thesis).
    """

    euler_deg: float = 35.0
    rate_deg_s: float = 40.0
    flap_rad: float = 0.35
    thrust_main_N: float = 50.0
    thrust_tail_N: float = 10.0
    speed_m_s: float | None = None

    def relaxed(self, factor: float) -> MPCLimits:
        """All limits times `factor` (approach phase, sec. 6.2.3), angles capped at 60 deg."""
        return MPCLimits(
            euler_deg=min(self.euler_deg * factor, 60.0),
            rate_deg_s=self.rate_deg_s * factor,
            flap_rad=self.flap_rad * factor,
            thrust_main_N=self.thrust_main_N * factor,
            thrust_tail_N=self.thrust_tail_N * factor,
            speed_m_s=None if self.speed_m_s is None else self.speed_m_s * factor,
        )


# sec. 6.2.3: the approach phase may use a wider linear region; the thesis gives no numbers.
# Rates and thrusts are widened by half, the angle bound is kept (the linear model degrades
# with the angle itself, not with how fast it changes).
APPROACH_LIMITS = MPCLimits(rate_deg_s=60.0, thrust_main_N=60.0, thrust_tail_N=15.0)

# OSQP settings (measured on the thesis's touchdown problem, 27 deck phases): at eps 1e-5 with
# polishing every answer met all constraints to < 1e-10; at 1e-4 five in 27 did not. Polishing
# solves the KKT system of the detected active set, so an accepted answer is exact to rounding.
# rho = 3 and termination checks every 5 iterations roughly halve the median time.
OSQP_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-5,
    "eps_rel": 1e-5,
    "eps_prim_inf": 1e-7,
    "eps_dual_inf": 1e-7,
    "rho": 3.0,
    "check_termination": 5,
    "max_iter": 20000,
    "polishing": True,
    "polish_refine_iter": 5,
    "delta": 1e-9,
}
# second try, warm-started from the first, when the first answer fails the check
OSQP_FALLBACK_SETTINGS: dict[str, Any] = {
    **OSQP_SETTINGS,
    "eps_abs": 1e-7,
    "eps_rel": 1e-7,
    "max_iter": 50000,
    "check_termination": 25,
}


@dataclass(frozen=True)
class MPCConfig:
    """Planner settings; defaults are the thesis's (sec. 6.2.2) unless stated.

    The QP solver is PIQP (interior point) by default; any installed `qpsolvers` name may be
    given. With `solver="osqp"` and no `solver_settings`, `OSQP_SETTINGS` apply, and an answer
    that fails the constraint check is retried once with `OSQP_FALLBACK_SETTINGS`.
    """

    Ts: float = 0.1  # sampling period, s (sec. 6.2.1)
    q_translational: float = 10.0  # Q_x = Q_xf = diag(10 I6, 50 I6) (sec. 6.2.2)
    q_attitude: float = 50.0
    # The thesis writes Q_u = 10 I6, but the model has four inputs (a, b, T_M, T_T): 10 I4.
    q_input: float = 10.0
    limits: MPCLimits = field(default_factory=MPCLimits)
    margin: float = 0.1  # delta of eq. 6.16, m
    margin_release_s: float = 0.5  # delta = 0 over the last 0.5 s (eq. 6.16)
    skid_offset: float = SKID_BOTTOM  # CG height above the skid bottom, m (not in the thesis)
    sink_rate: float = 0.1  # settling speed into the deck at t_m, m/s (not in the thesis)
    # Beyond eq. 6.15 (CG only): keep these body points (FRD; default skid corners and tail
    # rotor) above the deck plane, linearized in the attitude about a nominal trajectory
    # (re-linearized `relinearize` times). None: the thesis's CG row with skid_offset.
    clearance_points: tuple | None = tuple(map(tuple, CLEARANCE_POINTS))
    relinearize: int = 1
    # approach plans (6.2.3) also penalise input changes between samples (not in the thesis):
    # without it the plan brakes hard and then stops, a collective step at the hover
    approach_input_rate: float = 200.0
    # Beyond eq. 6.16: the margin also grows with the time to go, delta >= funnel_rate *
    # (t_m - t_k) capped at funnel_max, so the deck cannot be met early (0: thesis's margin)
    funnel_rate: float = 0.10
    funnel_max: float = 0.5
    # PIQP (interior point) by default: with the clearance rows OSQP hits its iteration limit
    # on most deck phases (README, "Deviations"); "osqp" remains a setting
    solver: str = "piqp"  # any qpsolvers solver name
    solver_settings: dict | None = None  # None: OSQP_SETTINGS when solver == "osqp"
    feas_tol: float = 1e-6  # max allowed constraint violation of an accepted plan
    cache_size: int = 128  # QP structures kept (one per horizon length and limit set)

    def __post_init__(self) -> None:
        for name in ("Ts", "q_translational", "q_attitude", "q_input", "feas_tol"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"MPCConfig.{name}={getattr(self, name)!r} must be > 0")
        for name in ("margin", "margin_release_s", "skid_offset", "sink_rate"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"MPCConfig.{name}={getattr(self, name)!r} must be >= 0")
        if self.solver not in qpsolvers.available_solvers:
            raise ConfigError(
                f"QP solver {self.solver!r} is not installed; available: "
                f"{', '.join(qpsolvers.available_solvers)}"
            )
