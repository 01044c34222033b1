"""The landing pilot: the phase machine of thesis 6.2.3 (approach -> hover -> touchdown ->
settle, or a wave-off) feeding the cascade with MPC references. Never touches the simulation:
it returns rotor inputs and reports events and plans through `report()`.

Every future deck state it uses (touchdown timing, plans, replans) comes from a deck
predictor (`heli_mj.estimation.deck.PredictedDeck`); the oracle predictor is the thesis's
known deck motion. Under a measured predictor the landing moment is chosen under uncertainty
(`DeckPredictionConfig.uncertain`): a quiescence score with k sigma, deck limits, and a
go-around (climb back to the hover point, wait for the next quiescent period, try again) when
the prediction turns out wrong. With realistic sensing a measured predictor is also fed the pad
heights of the pilot's own altimeter and tag readings (`heli_mj.estimation.deck.relative`), and
the uncertain landing ends with a small press below the predicted deck (`_press`). Under the
uncertain decision the reference is also held back by a deck guard (`DeckGuard`: a flare onto
the deck as the newest prediction has it now, a clearance above it outside the touchdown
phase), and the hover is raised when the measured pad rises above the highest position it
was set on (`_raise_hover`). With the cascade's terminal attitude on, the attitude loop follows
the plan's attitude and rates around t_m (`_terminal_attitude`), optionally only on a deck
predicted to rotate fast there (`DeckPredictionConfig.terminal_rate_deg_s`). Past t_m, until
the skids report weight, the uncertain landing lowers the collective while the skids are
estimated at the deck (`_let_down_step`) and moves the horizontal reference onto the newest
nowcast of the pad (`_pad_track`)."""

from __future__ import annotations

import math
import time

import numpy as np

from heli_mj.control.cascade import CascadeController, terminal_weight
from heli_mj.estimation.deck import DeckPrediction, PredictedDeck
from heli_mj.estimation.deck.oracle import OraclePredictor
from heli_mj.estimation.deck.relative import RelativeDeckReadings, planned_deck_state
from heli_mj.missions.free_flight import TrajectoryPilot
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.model.dynamics import rotation
from heli_mj.model.params import HeliParams
from heli_mj.model.rotor import reaction_torque
from heli_mj.model.state import ATTITUDE, EUL, POS, VEL
from heli_mj.planning import Plan, PlanReference, TrajectoryPlanner, plan_touchdown
from heli_mj.sim.loop import BasePilot, PilotReport, Reference
from heli_mj.sim.observation import Observation
from heli_mj.world.deck import DeckMotion, DeckState

_TAIL_S = 6.5  # s of deck samples after t_m a plan's reference asks for (its 5 s tail + lead)
# the hover is raised when the measured pad rises this much above the highest it was set on (m)
_RAISE_STEP = 0.1


class LandingPilot(BasePilot):
    """Phase machine of 6.2.3 feeding the cascade with MPC references. It talks to the loop
    only through `report()` (events, adopted plans, the end of a waved-off run)."""

    def __init__(self, params: HeliParams, cfg: LandingConfig, deck: DeckMotion, dt: float,
                 predicted: PredictedDeck | None = None):
        """`deck` gives only the deck's mean position (where the hover point is); every future
        deck state comes from `predicted` (default: the oracle on `deck`)."""
        self.params = params
        self.cfg = cfg
        self.pcfg = cfg.prediction
        # the pilot's deck: the predictor (the true motion only through the oracle)
        self.deck = predicted if predicted is not None else PredictedDeck(OraclePredictor(deck))
        self.uncertain = self.pcfg.uncertain
        self.attempts: list[dict] = []  # each go-around: {"t", "reason"}
        self._committed: DeckPrediction | None = None  # the prediction t_m was chosen on
        self.committed: list[DeckPrediction] = []  # that of every touchdown attempt
        self._next_look = -np.inf  # uncertain timing: when to look for a moment again
        self._next_check = -np.inf  # touchdown phase: when to check the prediction again
        self._hover_since: float | None = None
        self.wait_reason = ""  # why the hovering helicopter does not descend yet
        self.deck_wait_s = 0.0  # seconds hovered waiting for a landing moment, all attempts
        self.deck_rms: dict | None = None  # the newest measured deck RMS (`_measured_rms`)
        # the deck limits: RMS over the measured window on a ship's deck (`DeckPredictionConfig`)
        self.rms_limits = self.pcfg.deck_limits == "rms" or (
            self.pcfg.deck_limits == "auto" and hasattr(deck, "ship_motion"))
        feed = self.deck.feed
        if self.uncertain and self.rms_limits and feed is not None:  # keep the window
            feed.keep_s = max(feed.keep_s, self.pcfg.limits_window_s)
        self.dt = dt
        self.cascade = CascadeController(params, dt, cfg.cascade, cfg.actuators.build())
        self._terminal_on = not cfg.cascade.terminal_attitude_s <= 0.0  # `_terminal_attitude`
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
        self._t_m0 = np.inf  # the t_m first planned for this attempt
        self._replan_fails = 0  # replans in a row that found no plan
        self._wave_off_at_hover = ""  # the last go-around's wave-off, once back at the hover
        self.t_touchdown: float | None = None
        self._next_replan = np.inf
        # the cascade tracking whatever plan reference is current
        self._track = TrajectoryPilot(self.cascade, self._reference_at, self._plain_reference)
        # the pilot's own altimeter and tag readings as pad heights for the deck predictor
        # (None: not in use)
        sensing = cfg.sensing
        self.relative = (RelativeDeckReadings(
            sensing.altimeter.position_body,
            sensing.camera if sensing.vision != "off" else None)
            if self.pcfg.relative_on and sensing.realistic and not self.deck.is_oracle
            else None)
        # the deck guard (`DeckGuard`) under the uncertain decision
        self.guard = (DeckGuard(self.pcfg.guard_decel, self.pcfg.guard_speed,
                                self.pcfg.guard_clearance, cfg.mpc.skid_offset)
                      if self.uncertain and self.pcfg.guard_decel > 0.0 else None)
        self._report = PilotReport()
        self._u_at_touchdown = None
        self._turning: tuple | None = None  # (t_m, the deck rotates fast there: `_deck_turning`)
        # the let-down (`_let_down_step`): the collective's deficit below the cascade's (N),
        # and the collective last commanded with it (None: never in use)
        self._let_down = 0.0
        self._let_down_T: float | None = None
        self._pad: list | None = None  # the pad tracking's filter state (`_pad_track`)
        self._skid_corners = np.array([p for p in cfg.mpc.clearance_points
                                       if p[2] >= cfg.mpc.skid_offset - 1e-9], dtype=float)
        self.stop_at = np.inf
        self.hover_point = deck_mean(deck) + np.array([0.0, 0.0, -cfg.hover_height])

    @property
    def predictor_ready(self) -> bool:
        return self.deck.ready

    # -- planning ---------------------------------------------------------------------
    def _adopt(self, plan: Plan, t: float, continuous: bool = False) -> None:
        self.plan = plan
        self.plans.append((self.phase, plan.t.copy(), plan.x[:, 0:3].copy()))
        prev = self.ref_fn if continuous and hasattr(self.ref_fn, "sample") else None
        self.ref_fn = plan.reference(hold=self.cfg.reference_hold, continue_from=prev,
                                     continue_shift=prev is not None and self.cfg.replan_shift)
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
        feed = self.deck.feed
        z_min = feed.z_min if feed is not None else math.inf
        if self.uncertain and getattr(self.deck, "is_oracle", False):
            # the oracle knows the true past motion: the highest pad over observe_s
            ts = np.arange(-self.pcfg.observe_s, 1e-9, 0.04)
            z_min = min(z_min, float(np.min(self.deck.predict(ts).position[:, 2])))
        if self.uncertain and math.isfinite(z_min):
            # wait clear of the deck: above the highest pad position measured
            self.hover_point[2] = min(self.hover_point[2], z_min - self.pcfg.hover_clearance)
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

    def _quiet_score(self, tk: float, deck: DeckMotion | None = None) -> tuple[float, float]:
        """(tilt of the predicted deck normal from the vertical (rad), tilt + 0.05 |omega|)."""
        ds = (self.deck if deck is None else deck).state(float(tk))
        tilt = float(np.arccos(np.clip(-ds.normal_up[2], -1.0, 1.0)))
        return tilt, tilt + 0.05 * float(np.linalg.norm(ds.omega_world))

    def choose_touchdown_time(self, t: float) -> float | None:
        """t_m for a touchdown phase starting now, or None to keep hovering.

        "fixed": t + touchdown_s (the thesis). "quiescent" with a long prediction (at least
        touchdown_s + window_s): the most nearly level predicted deck (tilt plus a small rate
        term) within [t + touchdown_s, t + touchdown_s + window_s]. With a shorter prediction
        the window does not fit: the helicopter holds the hover until the deck predicted one
        horizon ahead is at a quiet minimum (tilt below `quiet_tilt_deg` and no longer falling),
        or until `max_wait_s` has passed. Under uncertainty (`DeckPredictionConfig.uncertain`)
        see `_choose_uncertain`. None while the predictor is still warming up."""
        cfg = self.cfg
        H = self._horizon()
        t_lo = t + H
        if not self.deck.ready:
            self.wait_reason = "deck predictor warming up"
            return None
        if self.uncertain:
            return self._choose_uncertain(t)
        if cfg.timing == "fixed":
            return t_lo
        if cfg.prediction_s - H >= cfg.window_s - 1e-9:
            ts = np.arange(t_lo, t_lo + cfg.window_s, 0.01)
            score = quiet_scores(ts, self.deck.forecast(ts))
            return float(ts[int(np.argmin(score))])
        if t - self.t_touchdown_plan >= cfg.max_wait_s:
            return t_lo
        t1 = min(t_lo + 0.01, t + cfg.prediction_s)
        deck = self.deck.forecast([t_lo, t1])
        tilt, s0 = self._quiet_score(t_lo, deck)
        _, s1 = self._quiet_score(t1, deck)
        if tilt <= np.radians(cfg.quiet_tilt_deg) and s1 >= s0:
            return t_lo
        return None

    # -- the landing moment under uncertainty -------------------------------------------
    def _assess(self, pred: DeckPrediction, k: float, reasons: bool = True
                ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Score (rad, lower is quieter) and admissibility of each predicted time, and for
        each inadmissible one the first limit it breaks.

        Score: the tilt of the deck with roll and pitch each moved k sigma away from level,
        plus 0.05 x (|omega| + k sigma) and heave_weight x (|heave rate| + k sigma): the
        quiescent timing's score on the pessimistic deck (an energy-index-like measure).
        Admissible: |roll|, |pitch| and |heave rate|, each plus k sigma, within the deck
        limits (max_*; with RMS deck limits, which `_beyond_limits` checks on the measured
        window, within the moment's td_*), and the sigmas of roll, pitch and heave within
        their caps. reasons=False leaves every reason "" (for a caller that drops them)."""
        pc = self.pcfg
        phi, theta = np.abs(pred.euler[:, 0]), np.abs(pred.euler[:, 1])
        s_phi, s_theta = pred.euler_std[:, 0], pred.euler_std[:, 1]
        phi_u, theta_u = phi + k * s_phi, theta + k * s_theta
        tilt_u = np.arccos(np.clip(np.cos(phi_u) * np.cos(theta_u), -1.0, 1.0))
        omega = np.linalg.norm(pred.omega_body, axis=1)
        s_omega = np.linalg.norm(pred.euler_rate_std, axis=1)
        hdot = np.abs(pred.velocity[:, 2])
        s_hdot = pred.velocity_std[:, 2]
        hdot_u = hdot + k * s_hdot
        score = tilt_u + 0.05 * (omega + k * s_omega) + pc.heave_weight * hdot_u
        lims = ((pc.td_roll_deg, pc.td_pitch_deg, pc.td_heave_rate) if self.rms_limits
                else (pc.max_roll_deg, pc.max_pitch_deg, pc.max_heave_rate))
        checks = (
            (np.degrees(phi_u), lims[0], "roll {:.2f} deg > {:g}"),
            (np.degrees(theta_u), lims[1], "pitch {:.2f} deg > {:g}"),
            (hdot_u, lims[2], "heave rate {:.2f} m/s > {:g}"),
            (np.degrees(np.maximum(s_phi, s_theta)), pc.max_sigma_tilt_deg,
             "sigma of roll/pitch {:.2f} deg > {:g}"),
            (pred.position_std[:, 2], pc.max_sigma_heave, "sigma of heave {:.2f} m > {:g}"),
        )
        ok = np.ones(len(pred), dtype=bool)
        why = [""] * len(pred)
        for val, lim, fmt in checks:
            bad = ~(val <= lim)
            if reasons:
                for i in np.flatnonzero(bad & ok):
                    why[i] = fmt.format(float(val[i]), lim)
            ok &= ~bad
        return score, ok, why

    def _measured_rms(self, t: float) -> dict | None:
        """RMS roll and pitch (deg) and heave rate (m/s) of the deck over the newest
        `limits_window_s` of its measured motion (the ship data link's messages, the
        observation before the run included; the oracle reads the true past motion), and the
        span they cover (s); None without measurements. RMS about zero: a list or a trim
        counts against the limits."""
        W = self.pcfg.limits_window_s
        if getattr(self.deck, "is_oracle", False):
            ts = np.arange(t - W, t + 1e-9, 0.04)
            pred = self.deck.predict(ts)
            roll, pitch, hdot = pred.euler[:, 0], pred.euler[:, 1], pred.velocity[:, 2]
            span = W
        else:
            latest = self.deck.latest
            if latest is None:
                return None
            msgs = self.deck.recent(latest.t_valid - W)
            if not msgs:
                return None
            roll = np.array([m.euler[0] for m in msgs])
            pitch = np.array([m.euler[1] for m in msgs])
            hdot = np.array([m.velocity[2] for m in msgs])
            span = float(msgs[-1].t_valid - msgs[0].t_valid)

        def rms(v):
            return float(np.sqrt(np.mean(np.square(v))))

        return {"roll_deg": math.degrees(rms(roll)), "pitch_deg": math.degrees(rms(pitch)),
                "heave_rate": rms(hdot), "span_s": span}

    def _beyond_limits(self, t: float) -> str:
        """Why the measured deck is beyond the RMS deck limits over the window, or '' (also
        without RMS deck limits)."""
        pc = self.pcfg
        if not self.rms_limits:
            return ""
        rms = self._measured_rms(t)
        if rms is None:
            return ""
        self.deck_rms = rms
        over = [f"RMS {name} {rms[key]:.2f} {unit} > {lim:g}"
                for name, key, unit, lim in (("roll", "roll_deg", "deg", pc.max_roll_deg),
                                             ("pitch", "pitch_deg", "deg", pc.max_pitch_deg),
                                             ("heave rate", "heave_rate", "m/s",
                                              pc.max_heave_rate))
                if not rms[key] <= lim]
        if not over:
            return ""
        return f"deck beyond the limits: {', '.join(over)} over the last {rms['span_s']:.0f} s"

    def _end_wait(self, t: float) -> None:
        """The hover's wait for a landing moment ends (a moment is taken, or a wave-off)."""
        if self._hover_since is not None:
            self.deck_wait_s += max(0.0, t - self._hover_since)
        self._hover_since = None

    def _choose_uncertain(self, t: float) -> float | None:
        """The earliest admissible predicted moment at a local minimum of the score
        (`_assess`) within 0.02 rad of the lowest, within the window after the earliest
        touchdown, taken only once it is within `recheck_s` of that earliest time (until then
        the hover goes on and a fresher prediction decides); None (keep hovering) while the
        measured deck is beyond the deck limits (`_beyond_limits`) or no moment is
        admissible. Looks again every `recheck_s`."""
        cfg, pc = self.cfg, self.pcfg
        if t < self._next_look - 1e-9:
            return None
        self._next_look = t + pc.recheck_s
        if self._hover_since is None:
            self._hover_since = t
        beyond = self._beyond_limits(t)
        if beyond:
            self.wait_reason = beyond
            return None
        H = self._horizon()
        t_lo = t + H
        span = max(min(cfg.window_s, cfg.prediction_s - H), 0.0)
        ts = t_lo + np.arange(0.0, span + 1e-9, 0.02)
        pred = self.deck.predict(ts)
        score, ok, why = self._assess(pred, pc.k_commit)
        if not ok.any():
            best = int(np.argmin(score))
            self.wait_reason = (f"no moment within the deck limits (the quietest, "
                                f"{ts[best]:.2f} s: {why[best]})")
            return None
        # the earliest admissible moment that is a local minimum of the score and nearly as
        # quiet (0.02 rad) as the window's best: a periodic deck's next quiet moment, not the
        # marginally quieter one a period later
        best = float(np.min(score[ok]))
        sc = np.where(ok, score, np.inf)
        left = np.concatenate([[np.inf], sc[:-1]])
        right = np.concatenate([sc[1:], [np.inf]])
        cand = np.flatnonzero(ok & (sc <= left) & (sc <= right) & (sc <= best + 0.02))
        i = int(cand[0]) if len(cand) else int(np.flatnonzero(ok)[np.argmin(score[ok])])
        if ts[i] - t_lo > pc.recheck_s + 1e-9:
            self.wait_reason = f"next quiescent moment predicted at {ts[i]:.2f} s"
            return None
        # what the departure check compares the measurements with, from now to past t_m
        self._committed = self.deck.predict(np.arange(t, ts[i] + 1.0, 0.05))
        return float(ts[i])

    def _check_prediction(self, t: float, x: np.ndarray) -> bool:
        """In the touchdown phase, between `monitor_s` and `commit_s` before t_m (checked at
        10 Hz): go around (True) if the measured deck departs from the prediction t_m was
        chosen on, three replans in a row found no plan, or the newest prediction puts the deck
        at t_m beyond the limits with k_sigma (retargeting, at each replan, looks for a moment
        within them first)."""
        pc = self.pcfg
        if self.t_m is None or not self.uncertain or self.phase != "touchdown":
            return False
        if t < self._next_check - 1e-9:
            return False
        self._next_check = t + 0.1
        to_go = self.t_m - t
        if to_go > pc.monitor_s + 1e-9 or to_go < pc.commit_s - 1e-9:
            return False
        reason = self._departure(t)
        if not reason and self._replan_fails >= 3:
            reason = f"{self._replan_fails} replans in a row infeasible on the newest prediction"
        if not reason:
            pred = self.deck.predict(np.array([self.t_m]))
            _, ok, why = self._assess(pred, pc.k_sigma)
            if not ok[0]:
                reason = f"deck at t_m now predicted beyond the limits: {why[0]}"
        if reason:
            self._go_around(t, x, reason)
            return True
        return False

    def _departure(self, t: float) -> str:
        """Why the measured deck of the last 0.4 s departs from the committed prediction
        (heave, roll or pitch: the mean measured minus predicted error beyond depart_k sigmas
        of the prediction and the averaged link noise, plus a floor), or ''."""
        pc = self.pcfg
        com = self._committed
        latest = self.deck.latest
        if com is None or latest is None:
            return ""
        msgs = self.deck.recent(latest.t_valid - 0.4)
        if not msgs:
            return ""
        tv = np.array([m.t_valid for m in msgs])
        if tv[0] < com.times[0] - 1.0:  # the committed prediction does not cover them
            return ""
        meas = np.array([[m.position[2], m.euler[0], m.euler[1]] for m in msgs]).mean(axis=0)
        pose = np.column_stack([com.position[:, 2], com.euler[:, 0], com.euler[:, 1]])
        std = np.column_stack([com.position_std[:, 2], com.euler_std[:, 0],
                               com.euler_std[:, 1]])
        pred = np.array([np.interp(tv, com.times, pose[:, j]).mean() for j in range(3)])
        sig = np.array([np.interp(tv, com.times, std[:, j]).mean() for j in range(3)])
        link = self.deck.feed.link_config if self.deck.feed is not None else None
        noise = (np.array([link.position_std_m[2], link.euler_std_rad[0],
                           link.euler_std_rad[1]]) if link is not None else np.zeros(3))
        floor = np.array([pc.depart_heave_m, np.radians(pc.depart_angle_deg),
                          np.radians(pc.depart_angle_deg)])
        lim = pc.depart_k * np.sqrt(sig**2 + noise**2 / len(msgs)) + floor
        err = meas - pred
        for j, (name, unit, f) in enumerate((("heave", "m", 1.0), ("roll", "deg", 180 / np.pi),
                                             ("pitch", "deg", 180 / np.pi))):
            if abs(err[j]) > lim[j]:
                # (heave as NED z: + is the deck lower than predicted)
                return (f"measured deck departs from the prediction: {name} off by "
                        f"{f * err[j]:+.2f} {unit} (allowed {f * lim[j]:.2f})")
        return ""

    def _go_around(self, t: float, x: np.ndarray, reason: str) -> None:
        """Abort this touchdown: climb back to the hover point and wait for the next quiescent
        period; after `attempts` touchdown attempts, wave off."""
        self.attempts.append({"t": float(t), "reason": reason})
        n = len(self.attempts)
        self._emit(f"go-around {n}: {reason}")
        self.t_m = None
        self._let_down = 0.0
        self._committed = None
        self._replan_fails = 0
        self._next_replan = np.inf
        self._hover_since = None
        self._next_look = -np.inf
        last = n >= self.pcfg.attempts
        if last:  # climb back to the hover point first, then wave off there
            self._wave_off_at_hover = f"{n} touchdown attempts aborted; last: {reason}"
        target = self.planner.hover_state(self.hover_point, psi=0.0)
        plan = self._solve(self.planner.approach, np.asarray(x, dtype=float), t,
                           self.cfg.approach_s, target)
        if not plan.ok:
            self._wave_off(t, f"go-around infeasible: {plan.reason}")
            return
        self.phase = "approach"
        self._adopt(plan, t)
        self.t_touchdown_plan = plan.t_end + self.cfg.hover_s
        self._emit("go-around planned" + (", then wave-off" if last else ""))

    def _out_of_time(self, t: float, t_m: float) -> bool:
        """Uncertain timing: no time left in the run for a touchdown at t_m and its watch."""
        return self.uncertain and t_m + 3.5 > self.cfg.max_time

    def _raise_hover(self, t: float, x: np.ndarray) -> bool:
        """Under uncertainty, hovering: once the measured pad has risen more than
        `_RAISE_STEP` above the highest position the hover was set on, move the hover up to
        `hover_clearance` above the new highest and fly there (an approach plan; the wait for
        a landing moment goes on). True if the hover was raised."""
        feed = self.deck.feed
        if not self.uncertain or feed is None or not math.isfinite(feed.z_min):
            return False
        z = feed.z_min - self.pcfg.hover_clearance
        if z >= self.hover_point[2] - _RAISE_STEP:
            return False
        self.hover_point[2] = z
        plan = self._solve(self.planner.approach, np.asarray(x, dtype=float), t,
                           self.cfg.approach_s, self.planner.hover_state(self.hover_point,
                                                                         psi=0.0))
        if not plan.ok:  # stay where it is; the deck guard keeps it clear meanwhile
            return False
        self.phase = "approach"
        self._adopt(plan, t)
        self.t_touchdown_plan = plan.t_end + self.cfg.hover_s
        self._emit(f"hover raised to {-z:.2f} m above the deck's mean: the measured pad "
                   f"rose to {-feed.z_min:.2f} m")
        return True

    def _begin_touchdown(self, t: float, x: np.ndarray) -> None:
        Ts = self.cfg.mpc.Ts
        if self._raise_hover(t, x):
            return
        t_m = self.choose_touchdown_time(t)
        if t_m is None:  # keep hovering; look again at the next control step
            if self.uncertain:
                since = self._hover_since if self._hover_since is not None else t
                if t - since >= self.cfg.max_wait_s or self._out_of_time(
                        t, t + self._horizon()):
                    self._end_wait(t)
                    self._wave_off(t, f"no landing moment after hovering {t - since:.1f} s: "
                                      f"{self.wait_reason}")
            return
        if self.uncertain:
            self._end_wait(t)
        if self._out_of_time(t, t_m):
            self._wave_off(t, f"no time left in the run for a touchdown at {t_m:.2f} s")
            return
        m = int(np.floor((t_m - t) / Ts + 1e-9))
        t0 = t_m - m * Ts
        # the plan's samples, those of plan_touchdown's retries (up to 3 s later) and of the
        # reference's tail after t_m
        deck = self.deck.forecast(t0 + Ts * np.arange(m + 1 + int(round((3.0 + _TAIL_S) / Ts))))
        plan = self._solve(plan_touchdown, self.planner, x, t0, deck,
                           horizon_s=m * Ts)
        if not plan.ok:
            self._wave_off(t, plan.reason)
            return
        self.phase = "touchdown"
        self._adopt(plan, t)
        if self._committed is not None:
            self.committed.append(self._committed)
        self.t_m = self._t_m0 = plan.t_end
        if self.guard is not None:
            self.guard.reset()
            # a deck predicted with a heave sigma beyond guard_sigma at t_m: guarded from the
            # start of the descent (it may be anywhere within a few sigma of the prediction)
            if float(self.deck.sigma(self.t_m)[2]) > self.pcfg.guard_sigma:
                self.guard.engage(t)
        self._hover_since = None
        self._next_replan = plan.t0 + 1.0 / self.cfg.replan_hz
        self._emit(f"touchdown plan: t_m = {self.t_m:.2f} s")

    def _retarget(self, t: float) -> bool:
        """Receding retargeting: re-choose t_m within `retarget_s` of the t_m first planned,
        from the newest prediction, moving it only for a clearly better (0.005 rad) admissible
        moment. True if t_m moved."""
        pc = self.pcfg
        if self.t_m is None or not pc.retargeting or not self.uncertain:
            return False
        lo = max(self._t_m0 - pc.retarget_s, t + self.cfg.replan_stop_s + self.cfg.mpc.Ts)
        hi = self._t_m0 + pc.retarget_s
        if hi <= lo:
            return False
        ts = np.concatenate([[self.t_m], np.arange(lo, hi + 1e-9, 0.02)])
        pred = self.deck.predict(ts)
        k = pc.k_sigma if self.t_m - t <= pc.monitor_s + 1e-9 else pc.k_commit
        score, ok, _ = self._assess(pred, k, reasons=False)
        if not ok[1:].any():
            return False
        cand = np.flatnonzero(ok[1:]) + 1
        i = int(cand[np.argmin(score[cand])])
        if (not ok[0] or score[i] < score[0] - 0.005) and abs(ts[i] - self.t_m) > 1e-9:
            self.t_m = float(ts[i])
            return True
        return False

    def _replan(self, t: float, x: np.ndarray) -> None:
        t_m_old = self.t_m
        moved = self._retarget(t)
        ok = self._replan_to(t, x)
        if not ok and moved:
            self.t_m = t_m_old  # the new moment cannot be reached: keep the old one
            ok = self._replan_to(t, x)
        # a plan that cannot follow the newest prediction is flown on an older one: under
        # uncertainty, three failures in a row are a reason to go around (`_check_prediction`)
        self._replan_fails = 0 if ok else self._replan_fails + 1

    def _replan_to(self, t: float, x: np.ndarray) -> bool:
        """Replan to the current t_m; True if a plan was adopted (or none is due)."""
        remaining = self.t_m - t
        m = int(round(remaining / self.cfg.mpc.Ts))
        if m * self.cfg.mpc.Ts < self.cfg.replan_stop_s:
            self._next_replan = np.inf
            return True
        # replan on the sample grid of the fixed landing time t_m
        t0 = self.t_m - m * self.cfg.mpc.Ts
        Ts = self.cfg.mpc.Ts
        deck = self.deck.forecast(t0 + Ts * np.arange(m + 1 + int(round(_TAIL_S / Ts))))
        target = self.planner.touchdown_target(deck, self.t_m)
        x0 = np.asarray(x, dtype=float).copy()
        if self.cfg.replan_from == "reference" and self.plan is not None:
            # the current plan's state at t0: no feedback through the planner
            x0 = np.array([np.interp(t0, self.plan.t, self.plan.x[:, i]) for i in range(12)])
        else:
            press = self._press(t)
            if press is not None:  # planned without the terminal press
                x0[POS] -= press[0]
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
        plan = self._solve(self.planner.solve, x0, t0, m, target, deck=deck,
                           geometric=True, warm=self.plan)
        if plan.ok:
            self._adopt(plan, t, continuous=self.cfg.replan_continuous)
        self._next_replan = t0 + 1.0 / self.cfg.replan_hz
        return plan.ok

    # -- the terminal phase: the predictor fed relative readings, the press ------------
    def _reference_at(self, t: float):
        """The plan's reference, with the terminal press (`_press`) added, held back by the
        deck guard (`DeckGuard`) where it would close on the deck too fast."""
        pos, vel, acc = self.ref_fn(t)
        if not self.uncertain and self.guard is None:  # the thesis: no press, pad, guard
            self._pad = None
            return pos, vel, acc
        press = self._press(t)
        if press is not None:
            pos, vel = pos + press[0], vel + press[1]
        pos, vel, acc = self._pad_track(t, pos, vel, acc)
        if self.guard is not None and self.phase in ("approach", "hover", "touchdown") \
                and self.deck.ready:
            landing = self.phase == "touchdown"
            planned = (self.plan.deck if landing and self.plan is not None
                       and self.plan.deck is not None else None)
            pos, vel, acc = self.guard.apply(
                t, pos, vel, acc, self.deck.state, landing,
                None if planned is None else (lambda tt: planned_deck_state(planned, tt)))
        return pos, vel, acc

    def _plain_reference(self) -> PlanReference | None:
        """The plan's reference when `_reference_at` is exactly its sample (no terminal press,
        pad tracking or deck guard: not under the uncertain decision), else None."""
        ref = self.ref_fn
        if ref.__class__ is PlanReference and not self.uncertain and self.guard is None:
            return ref
        return None

    def _pad_track(self, t: float, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Under uncertainty, after t_m and until weight on skids: the reference moved
        horizontally by an offset that follows how far the newest nowcast's touchdown point
        (eq. 6.13's: the pad raised skid_offset along N_pf) is from the plan's deck's, and how
        fast. Past t_m the plan's reference is its
        tail on the deck it was planned on, which no replan updates any more; a contact late
        by seconds would meet the pad where that older prediction had it. The offset is a
        critically damped second-order filter of that difference (natural frequency
        1/`pad_track_s`; zero at t_m, the reference continuous), fed its rate as well, so it
        follows a pad drifting at a steady speed without lag while the nowcast's jumps (a tag
        reading's correction) reach the attitude only smoothed. Position and velocity offsets
        only: the filter's acceleration, fed forward, would step the attitude reference at t_m
        (measured on the sweep's dt_pf = 5.0, contact 14 ms after t_m: v_norm 0.359 -> 0.368
        with it, 0.360 without). Vertical: unchanged (the press and the deck guard work on the
        nowcast)."""
        pc = self.pcfg
        if (not self.uncertain or pc.pad_track_s <= 0.0 or self.phase != "touchdown"
                or self.t_m is None or t <= self.t_m or self.plan is None
                or self.plan.deck is None or not self.deck.ready):
            self._pad = None
            return pos, vel, acc
        if self._pad is None:  # [t, offset, its rate]
            self._pad = [self.t_m, np.zeros(3), np.zeros(3)]
        pad = self._pad
        dt = t - pad[0]
        if dt > 0.0:
            off = self.cfg.mpc.skid_offset
            now, was = self.deck.state(float(t)), planned_deck_state(self.plan.deck, float(t))
            p_now = now.position + off * now.normal_up
            p_was = was.position + off * was.normal_up
            dp = p_now - p_was
            dv = now.point_velocity(p_now) - was.point_velocity(p_was)
            dp[2] = dv[2] = 0.0
            w = 1.0 / pc.pad_track_s
            a = w * w * (dp - pad[1]) + 2.0 * w * (dv - pad[2])
            pad[2] = pad[2] + a * dt  # semi-implicit Euler, one step per control tick
            pad[1] = pad[1] + pad[2] * dt
            pad[0] = t
        return pos + pad[1], vel + pad[2], acc

    def _feed_relative(self, obs: Observation) -> None:
        """Hand the predictor the pad heights the pilot's altimeter and tag readings give
        (`RelativeDeckReadings`) while flying to the deck: the predictor then predicts the
        deck as the helicopter sees it, not only as the ship's link reports it."""
        rel = self.relative
        if rel is None or self.phase not in ("approach", "hover", "touchdown") \
                or not self.deck.ready:
            return
        predictor = self.deck.predictor

        def deck_at(tv: float):
            p = predictor.predict(np.array([tv]))
            return p.state(0), float(p.position_std[0, 2])

        # the covariance read only at a new reading (the estimate's P costs a 12 x 18 product)
        for m in rel.heave(obs.t, obs.x, obs.readings, deck_at, P=lambda: obs.P):
            predictor.update_relative(m.t_valid, 2, m.z, m.var, m.z_rate)

    def _press(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Under uncertainty, over the last `press_s` before t_m the reference moves down
        along the deck normal, smoothly (a cubic ramp), to `press_m` below the plan at t_m:
        with the prediction's heave a few millimetres off, the skids then meet the deck a
        little before t_m, while the attitude still follows the plan to the deck's, rather
        than after t_m, when the deck's rotation has moved on. After t_m, until the skids
        report weight, the press deepens at `press_rate`. (position, velocity) offsets, or
        None."""
        pc = self.pcfg
        if (not self.uncertain or pc.press_m <= 0.0 or self.phase != "touchdown"
                or self.t_m is None or self.plan is None or self.plan.deck is None):
            return None
        s = (t - (self.t_m - pc.press_s)) / pc.press_s
        if s <= 0.0:
            return None
        # N_pf (sec. 6.2.2): eq. 6.13's terminal point and the plan before it, pressed along it
        n = planned_deck_state(self.plan.deck, min(t, self.t_m)).normal_up
        if s >= 1.0:
            # after t_m, still without weight on skids, the press deepens at press_rate: a deck
            # lower than predicted is met (not grazed) instead of hovered over
            late = max(0.0, t - self.t_m)
            return -(pc.press_m + pc.press_rate * late) * n, -pc.press_rate * n
        f, df = s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s) / pc.press_s
        return -pc.press_m * f * n, -pc.press_m * df * n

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
            # tail rotor balancing the reaction torque (no spin on the deck), and with
            # `hold_down` on into negative thrust that holds the skids on the deck
            if self._u_at_touchdown is None:  # the collective last commanded
                self._u_at_touchdown = (self.cascade.last_T_M if self._let_down_T is None
                                        else self._let_down_T)
            T_M = settle_collective(cfg, self._u_at_touchdown, t - self.t_touchdown)
            T_T = reaction_torque(self.params, T_M) / -self.params.x_t
            return np.array([0.0, 0.0, T_M, T_T])
        if self.phase == "approach" and self.t_touchdown_plan is not None:
            if self.plan is not None and t >= self.plan.t_end:
                self.phase = "hover"
                if self._wave_off_at_hover:
                    self._wave_off(t, self._wave_off_at_hover)
        if self.relative is not None:
            self._feed_relative(obs)
        if self.phase == "hover" and t >= self.t_touchdown_plan - 1e-9:
            self._begin_touchdown(t, x)
        elif self.phase == "touchdown" and not (self.uncertain and self._check_prediction(t, x)) \
                and cfg.planner == "receding" and t >= self._next_replan:
            self._replan(t, x)
        if self._terminal_on:
            self._terminal_attitude(t)
        u = self._track.command(obs)
        return self._let_down_step(t, x, u) if self.uncertain else u

    def _skid_clearance(self, t: float, x: np.ndarray) -> float:
        """The lowest skid corner's height (m) above the nowcast deck plane, on the estimate
        `x` (the corners: the planner's clearance points at the skid bottoms)."""
        ds = self.deck.state(float(t))
        R = rotation(x[EUL])  # body FRD -> NED
        p = np.asarray(x[POS], dtype=float) + self._skid_corners @ R.T
        return float(np.min((p - ds.position) @ ds.normal_up))

    def _let_down_step(self, t: float, x: np.ndarray, u):
        """Under uncertainty, past t_m and still without weight on skids: while the lowest skid
        corner is estimated within `let_down_gap` of the deck, the collective sinks below the
        cascade's at `let_down_rate` (and the deficit returns to zero at that rate once it is
        not), the tail rotor moved with the main rotor's reaction torque (sec. 2.2.2). A skid
        that grazes the deck on its corner with a few N, below the switches' threshold, is
        so pressed onto it until they report weight, rather than held there by a hovering
        rotor until the deck moves away (a bounce); the press of the reference alone works
        only through the cascade's position gain. Returns the inputs to apply."""
        pc = self.pcfg
        if (not self.uncertain or pc.let_down_rate <= 0.0 or self.phase != "touchdown"
                or self.t_m is None or u is None or (t < self.t_m and self._let_down == 0.0)):
            return u
        near = t >= self.t_m and self._skid_clearance(t, x) <= pc.let_down_gap
        step = pc.let_down_rate * self.dt
        self._let_down = self._let_down + step if near else max(0.0, self._let_down - step)
        u = np.array(u, dtype=float)
        T0 = float(u[2])
        T1 = max(T0 - self._let_down, self.cfg.cascade.T_M_limits[0])
        u[2] = T1
        # T_T balances Q_M (sec. 2.2.2): the deficit's change of reaction torque
        u[3] += (reaction_torque(self.params, T1) - reaction_torque(self.params, T0)) \
            / -self.params.x_t
        self._let_down_T = T1
        return u

    def _terminal_attitude(self, t: float) -> None:
        """Around t_m (`terminal_weight`), hand the attitude loop the plan's attitude and
        Euler rates `terminal_lead_s` ahead: the deck's at t_m (eq. 6.13) and the deck's after
        it (the reference's tail), so the skids meet a deck rotating with the helicopter
        (`CascadeConfig.terminal_attitude_s`)."""
        c = self.cfg.cascade
        if (c.terminal_attitude_s <= 0.0 or self.phase != "touchdown" or self.t_m is None
                or not hasattr(self.ref_fn, "sample")):
            return
        w = terminal_weight(t, self.t_m, c.terminal_attitude_s, c.terminal_hold_s)
        if w > 0.0 and self._deck_turning():
            ref = self.ref_fn.sample(float(t + c.terminal_lead_s))
            self.cascade.set_attitude_target(ref[9:12], ref[12:15], w)

    def _deck_turning(self) -> bool:
        """True unless `DeckPredictionConfig.terminal_rate_deg_s` gates the terminal attitude
        off: the deck the plan was made on rotates at t_m slower than that (|omega|, deg/s).
        Decided once per t_m."""
        lim = self.pcfg.terminal_rate_deg_s
        if lim <= 0.0:
            return True
        if self._turning is None or self._turning[0] != self.t_m:
            deck = self.plan.deck if self.plan is not None and self.plan.deck is not None \
                else self.deck
            omega = np.asarray(deck.state(float(self.t_m)).omega_world, dtype=float)
            self._turning = (self.t_m, bool(math.degrees(np.linalg.norm(omega)) > lim))
        return self._turning[1]

    def reference(self) -> Reference | None:
        return None if self.phase == "settle" else self._track.reference()


class DeckGuard:
    """A limit on how fast the reference closes on the deck, applied to the plan's reference
    every control tick (beyond the thesis, whose pilot knows the deck it lands on).

    The deck is the newest prediction's nowcast (`deck_at(t)`: the predictor fed the ship link
    and, with realistic sensing, the helicopter's own altimeter and tag readings), its plane at
    the reference's horizontal position; the gap is the skid bottom's height above it
    (`skid_offset` below the CG). Landing, once engaged (`engage`: the pilot engages it for
    the whole descent when the deck's heave at t_m is predicted with a large sigma) or once
    the deck is higher than the plan's own deck (`planned_at(t)`, the prediction the plan was
    made on) by more than `tol_z`, or rises faster than it by more than `tol_v` (the deck
    approaches faster than planned; from then on for the attempt), the reference's vertical
    closing speed on that deck point is held to at most sqrt(speed^2 + 2 decel gap), a
    constant-deceleration flare ending at `speed`.
    Outside the touchdown phase it is always held to sqrt(2 clear_decel (gap - clearance)),
    the law that brakes the gap to `clearance` (below it the same law with the sign turned:
    the reference climbs away from a rising deck). Where the plan is slower, the plan is flown
    unchanged; the guarded reference rejoins it from above. Vertical only: the attitude and
    the horizontal reference are the plan's."""

    def __init__(self, decel: float, speed: float, clearance: float, skid_offset: float,
                 clear_decel: float = 1.0, tol_z: float = 0.03, tol_v: float = 0.1):
        self.decel = decel
        self.clear_decel = clear_decel
        self.speed = speed
        self.clearance = clearance
        self.skid_offset = skid_offset
        self.tol_z = tol_z
        self.tol_v = tol_v
        self._t: float | None = None
        self._z = 0.0
        self._out: tuple | None = None
        self.engaged = False  # landing: the deck approached faster than planned
        self.t_engaged: float | None = None
        self.active = False  # the reference of the last tick was held back

    def reset(self) -> None:
        """A new touchdown attempt: disengaged (the reference's continuity is kept)."""
        self.engaged, self.t_engaged = False, None

    def engage(self, t: float) -> None:
        """Flare from now on in this attempt, whatever the plan's deck."""
        if not self.engaged:
            self.engaged, self.t_engaged = True, t

    def closing_limit(self, gap: float, landing: bool) -> float:
        """Largest closing speed (m/s, + towards the deck) allowed at `gap` (m)."""
        if landing:
            return math.sqrt(self.speed**2 + 2.0 * self.decel * max(gap, 0.0))
        e = gap - self.clearance
        return math.copysign(math.sqrt(2.0 * self.clear_decel * abs(e)), e)

    @staticmethod
    def _below(ds: DeckState, pos: np.ndarray) -> tuple[float, float]:
        """NED height and vertical velocity of the deck plane's point below `pos`."""
        # in floats (np.cross's per-call cost dominated the deck guard): the same operations
        n0, n1, n2 = ds.normal_up.tolist()
        d0, d1, d2 = ds.position.tolist()
        r0, r1 = float(pos[0]) - d0, float(pos[1]) - d1
        # on the plane (NED z down; n points up, n_z < 0)
        r2 = -(n0 * r0 + n1 * r1) / n2 if abs(n2) > 1e-6 else 0.0
        w0, w1, _ = ds.omega_world.tolist()
        # (omega x r)_z = w0 r1 - w1 r0, as np.cross computes it
        return d2 + r2, float(ds.velocity[2]) + (w0 * r1 - w1 * r0)

    def apply(self, t: float, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, deck_at,
              landing: bool, planned_at=None):
        """(pos, vel, acc) of the reference at t, guarded; `deck_at(t)` the deck's DeckState
        now, `planned_at(t)` that of the deck the plan was made on (landing; None: engaged
        at once)."""
        if self._t is not None and t == self._t and self._out is not None:
            return self._out
        z_prev = pos[2] if self._t is None else self._z
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        ds = deck_at(t)
        deck_z, deck_vz = self._below(ds, pos)
        if landing and not self.engaged:
            if planned_at is None:
                self.engaged = True
            else:
                plan_z, plan_vz = self._below(planned_at(t), pos)
                # NED: a higher deck is a smaller z, a faster rising one a smaller vz
                self.engaged = bool(deck_z < plan_z - self.tol_z
                                    or deck_vz < plan_vz - self.tol_v)
            if self.engaged:
                self.t_engaged = t
        self.active = False
        if self.engaged or not landing:
            gap = deck_z - z_prev - self.skid_offset
            c_max = self.closing_limit(gap, landing)
            z_allowed = z_prev + dt * (deck_vz + c_max)
            self.active = bool(pos[2] > z_allowed)
        if self.active:
            pos, vel, acc = pos.copy(), vel.copy(), acc.copy()
            pos[2] = z_allowed
            vel[2] = min(vel[2], deck_vz + c_max)
            brake = self.decel if landing else self.clear_decel
            acc[2] = float(ds.acceleration[2]) - (brake if c_max > 0.0 else 0.0)
        self._t, self._z = t, float(pos[2])
        self._out = (pos, vel, acc)
        return self._out


def settle_collective(cfg: LandingConfig, T_touchdown: float, since: float) -> float:
    """The collective (N) `since` seconds after touchdown: dropped at once to `cut_drop` times
    its value at touchdown, then ramped to zero over `cut_time`, and with `hold_down` on
    along the same ramp to -hold_down (below flat pitch, the rotor pressing the skids down)."""
    f = min(1.0, since / cfg.cut_time)
    T_M = cfg.cut_drop * (1.0 - f) * T_touchdown
    if cfg.hold_down:
        T_M -= f * cfg.hold_down
    return T_M


def quiet_scores(ts: np.ndarray, deck: DeckMotion) -> np.ndarray:
    """`LandingPilot._quiet_score(tk, deck)[1]` at every time of `ts` (the quiescent timing's
    window): tilt of the deck normal from the vertical plus 0.05 |omega| (rad), with the
    per-sample form's floating-point operations in the same order on arrays. The deck's
    states are asked one by one (any `DeckMotion`); the trigonometry, N_pf's z (sec. 6.2.2),
    Psi^-1 Theta_dot (eq. 2.18) and R (eq. 2.10) are elementwise (numpy's float64 cos, sin
    and arccos give an array the bits they give each element), R omega_b is a stacked
    matmul (the per-sample matrix-vector product, per matrix) and |omega| the square root of
    each row's `dot` (what `np.linalg.norm` computes). A test pins both forms."""
    states = [deck.state(float(tk)) for tk in ts]
    E = np.array([s.euler for s in states], dtype=float).reshape(-1, 3)
    D = np.array([s.euler_rate for s in states], dtype=float).reshape(-1, 3)
    phi, theta, psi = E[:, 0], E[:, 1], E[:, 2]
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    # DeckState.normal_up's z, then _quiet_score's clipped arccos of its negative
    tilt = np.arccos(np.clip(-(-ct * cf), -1.0, 1.0))
    # DeckState.omega_body (`body_rates`), then omega_world = R omega_body
    dphi, dth, dpsi = D[:, 0], D[:, 1], D[:, 2]
    omega_b = np.stack([dphi - dpsi * st, dth * cf + dpsi * sf * ct,
                        -dth * sf + dpsi * cf * ct], axis=1)
    R = np.ascontiguousarray(np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ]).transpose(2, 0, 1))
    w = np.matmul(R, omega_b[:, :, None])[:, :, 0]
    norm = np.array([math.sqrt(r.dot(r)) for r in w])
    return tilt + 0.05 * norm


def deck_mean(deck: DeckMotion) -> np.ndarray:
    """The deck's mean position (NED); start points and the hover are relative to it."""
    return np.asarray(getattr(deck, "mean_position", (0.0, 0.0, 0.0)), dtype=float)
