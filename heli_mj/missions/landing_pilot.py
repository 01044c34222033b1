"""The landing pilot: the phase machine of thesis 6.2.3 (approach -> hover -> touchdown ->
settle, or a wave-off) feeding the cascade with MPC references. Never touches the simulation:
it returns rotor inputs and reports events and plans through `report()`."""

from __future__ import annotations

import time

import numpy as np

from heli_mj.control.cascade import CascadeController
from heli_mj.missions.free_flight import TrajectoryPilot
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.model.params import HeliParams
from heli_mj.model.rotor import reaction_torque
from heli_mj.model.state import ATTITUDE, POS, VEL
from heli_mj.planning import Plan, TrajectoryPlanner, plan_touchdown
from heli_mj.sim.loop import BasePilot, PilotReport, Reference
from heli_mj.sim.observation import Observation
from heli_mj.world.deck import DeckMotion


class LandingPilot(BasePilot):
    """Phase machine of 6.2.3 feeding the cascade with MPC references. It talks to the loop
    only through `report()` (events, adopted plans, the end of a waved-off run)."""

    def __init__(self, params: HeliParams, cfg: LandingConfig, deck: DeckMotion, dt: float):
        self.params = params
        self.cfg = cfg
        self.deck = deck
        self.dt = dt
        self.cascade = CascadeController(params, dt, cfg.cascade)
        self.planner = TrajectoryPlanner(params, cfg.mpc)
        self.phase = "approach"
        self.plan: Plan | None = None
        self.plans: list = []  # (phase, t, positions) of every adopted plan
        self.ref_fn = None
        self.qp_solves = 0
        self.qp_failures = 0
        self.qp_wall_s = 0.0
        self.waved_off = False
        self.wave_off_reason = ""
        self.hold_point: np.ndarray | None = None  # where a waved-off helicopter hovers
        self.t_touchdown_plan: float | None = None
        self.t_m: float | None = None
        self.t_touchdown: float | None = None
        self._next_replan = np.inf
        # the cascade tracking whatever plan reference is current
        self._track = TrajectoryPilot(self.cascade, lambda t: self.ref_fn(t))
        self._report = PilotReport()
        self._u_at_touchdown = None
        self.stop_at = np.inf
        self.hover_point = _deck_mean(deck) + np.array([0.0, 0.0, -cfg.hover_height])

    # -- planning ---------------------------------------------------------------------
    def _adopt(self, plan: Plan, t: float, continuous: bool = False) -> None:
        self.plan = plan
        self.plans.append((self.phase, plan.t.copy(), plan.x[:, 0:3].copy()))
        prev = self.ref_fn if continuous and hasattr(self.ref_fn, "sample") else None
        self.ref_fn = plan.reference(hold=self.cfg.reference_hold, continue_from=prev)
        self._report.plan = (plan.t, plan.x[:, 0:3])

    def _solve(self, fn, *a, **kw) -> Plan:
        t0 = time.perf_counter()
        plan = fn(*a, **kw)
        self.qp_wall_s += time.perf_counter() - t0
        self.qp_solves += max(1, getattr(plan, "attempts", 1))
        if not plan.ok:
            self.qp_failures += 1
        return plan

    def _emit(self, event: str) -> None:
        self._report.events.append(event)

    def report(self) -> PilotReport | None:
        rep = self._report
        if not rep.events and rep.plan is None and rep.stop is None:
            return None
        self._report = PilotReport()
        return rep

    def start(self, x0: np.ndarray) -> None:
        target = self.planner.hover_state(self.hover_point, psi=0.0)
        horizon = self.cfg.approach_s
        for _ in range(4):  # 6.2.3: infeasible -> a longer horizon
            plan = self._solve(self.planner.approach, x0, 0.0, horizon, target)
            if plan.ok:
                break
            horizon += 2.0
        if not plan.ok:
            # hold where it starts, but no lower than the hover height over the deck's mean
            hold = np.asarray(x0[POS], dtype=float).copy()
            hold[2] = min(hold[2], self.hover_point[2])
            self._wave_off(0.0, f"approach infeasible: {plan.reason}", hold)
            return
        self._adopt(plan, 0.0)
        self.t_touchdown_plan = plan.t_end + self.cfg.hover_s
        self._emit("approach planned")

    def _wave_off(self, t: float, reason: str, hold: np.ndarray | None = None) -> None:
        """Give up the landing and hold a hover at `hold` (default the hover point)."""
        self.waved_off = True
        self.wave_off_reason = reason
        self.phase = "waved_off"
        hp = self.hover_point if hold is None else np.asarray(hold, dtype=float)
        self.hold_point = hp
        self.ref_fn = lambda tt: (hp, np.zeros(3), np.zeros(3))
        self.stop_at = t + 3.0  # hold the hover a while, then end the run
        self._emit(f"waved off: {reason}")

    def _horizon(self) -> float:
        """Touchdown horizon: touchdown_s, shortened to fit the deck prediction."""
        return min(self.cfg.touchdown_s, self.cfg.prediction_s - 0.02)

    def _quiet_score(self, tk: float) -> tuple[float, float]:
        """(tilt of the predicted deck normal from the vertical (rad), tilt + 0.05 |omega|)."""
        ds = self.deck.state(float(tk))
        tilt = float(np.arccos(np.clip(-ds.normal_up[2], -1.0, 1.0)))
        return tilt, tilt + 0.05 * float(np.linalg.norm(ds.omega_world))

    def choose_touchdown_time(self, t: float) -> float | None:
        """t_m for a touchdown phase starting now, or None to keep hovering.

        "fixed": t + touchdown_s (the thesis). "quiescent" with a long prediction (at least
        touchdown_s + window_s): the most nearly level predicted deck (tilt plus a small rate
        term) within [t + touchdown_s, t + touchdown_s + window_s]. With a shorter prediction
        the window does not fit: the helicopter holds the hover until the deck predicted one
        horizon ahead is at a quiet minimum (tilt below `quiet_tilt_deg` and no longer falling),
        or until `max_wait_s` has passed."""
        cfg = self.cfg
        H = self._horizon()
        t_lo = t + H
        if cfg.timing == "fixed":
            return t_lo
        if cfg.prediction_s - H >= cfg.window_s - 1e-9:
            ts = np.arange(t_lo, t_lo + cfg.window_s, 0.01)
            score = [self._quiet_score(tk)[1] for tk in ts]
            return float(ts[int(np.argmin(score))])
        if t - self.t_touchdown_plan >= cfg.max_wait_s:
            return t_lo
        tilt, s0 = self._quiet_score(t_lo)
        _, s1 = self._quiet_score(min(t_lo + 0.01, t + cfg.prediction_s))
        if tilt <= np.radians(cfg.quiet_tilt_deg) and s1 >= s0:
            return t_lo
        return None

    def _begin_touchdown(self, t: float, x: np.ndarray) -> None:
        Ts = self.cfg.mpc.Ts
        t_m = self.choose_touchdown_time(t)
        if t_m is None:  # keep hovering; look again at the next control step
            return
        m = int(np.floor((t_m - t) / Ts + 1e-9))
        t0 = t_m - m * Ts
        plan = self._solve(plan_touchdown, self.planner, x, t0, self.deck,
                           horizon_s=m * Ts)
        if not plan.ok:
            self._wave_off(t, plan.reason)
            return
        self.phase = "touchdown"
        self._adopt(plan, t)
        self.t_m = plan.t_end
        self._next_replan = plan.t0 + 1.0 / self.cfg.replan_hz
        self._emit(f"touchdown plan: t_m = {self.t_m:.2f} s")

    def _replan(self, t: float, x: np.ndarray) -> None:
        remaining = self.t_m - t
        m = int(round(remaining / self.cfg.mpc.Ts))
        if m * self.cfg.mpc.Ts < self.cfg.replan_stop_s:
            self._next_replan = np.inf
            return
        # replan on the sample grid of the fixed landing time t_m
        t0 = self.t_m - m * self.cfg.mpc.Ts
        target = self.planner.touchdown_target(self.deck, self.t_m)
        x0 = np.asarray(x, dtype=float).copy()
        # the plan starts at t0, the control tick that measured x is up to one tick later:
        # carry the position back along the measured velocity (ds = v dt)
        x0[POS] -= x0[VEL] * (t - t0)
        if self.cfg.replan_from == "translation" and self.plan is not None:
            # measured position and velocity; attitude and rates from the current plan (the
            # cascade slaves the attitude to the translation, so its measured deviation from
            # the linear plan is not an error the planner should re-plan)
            planned = np.array([np.interp(t0, self.plan.t, self.plan.x[:, i])
                                for i in range(6, 12)])
            x0[ATTITUDE] = planned
        plan = self._solve(self.planner.solve, x0, t0, m, target, deck=self.deck,
                           geometric=True, warm=self.plan)
        if plan.ok:
            self._adopt(plan, t, continuous=self.cfg.replan_continuous)
        self._next_replan = t0 + 1.0 / self.cfg.replan_hz

    # -- loop -------------------------------------------------------------------------
    def on_touchdown(self, t: float) -> None:
        if self.t_touchdown is None:
            self.t_touchdown = t
            self.phase = "settle"
            self.cascade.translational.freeze_integral = True

    def command(self, obs: Observation):
        t, x = obs.t, obs.x
        cfg = self.cfg
        if t + self.dt >= self.stop_at - 1e-9 and self._report.stop is None:
            self._report.stop = "waved off"  # after holding the hover a while
        if self.phase == "settle":
            # 7.1 has no after-touchdown; here the collective is ramped down, disc level,
            # tail rotor balancing the reaction torque (no spin on the deck)
            s = cfg.cut_drop * max(0.0, 1.0 - (t - self.t_touchdown) / cfg.cut_time)
            if self._u_at_touchdown is None:
                self._u_at_touchdown = self.cascade.last_T_M
            T_M = s * self._u_at_touchdown
            T_T = reaction_torque(self.params, T_M) / -self.params.x_t
            return np.array([0.0, 0.0, T_M, T_T])
        if self.phase == "approach" and self.t_touchdown_plan is not None:
            if self.plan is not None and t >= self.plan.t_end:
                self.phase = "hover"
        if self.phase == "hover" and t >= self.t_touchdown_plan - 1e-9:
            self._begin_touchdown(t, x)
        elif self.phase == "touchdown" and cfg.planner == "receding" and t >= self._next_replan:
            self._replan(t, x)
        return self._track.command(obs)

    def reference(self) -> Reference | None:
        return None if self.phase == "settle" else self._track.reference()


def _deck_mean(deck: DeckMotion) -> np.ndarray:
    """The deck's mean position (NED); start points and the hover are relative to it."""
    return np.asarray(getattr(deck, "mean_position", (0.0, 0.0, 0.0)), dtype=float)


def deck_mean(deck: DeckMotion) -> np.ndarray:
    """The deck's mean position (NED); start points and the hover are relative to it."""
    return np.asarray(getattr(deck, "mean_position", (0.0, 0.0, 0.0)), dtype=float)
