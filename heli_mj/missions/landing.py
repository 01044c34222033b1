"""Landing on the moving deck (thesis 6.2.3, 7.1): the wiring of one landing — scene, deck,
the landing pilot, the touchdown judge, the loop — and its verdict.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.estimation.deck import DeckFeed, DeckPredictor, make_predictor
from heli_mj.estimation.onboard import REFERENCE_LEAD_S, Onboard
from heli_mj.missions.landing_config import (  # noqa: F401 - the landing's public names
    DEFAULT_PLANNER,
    PLANNERS,
    TIMINGS,
    LandingConfig,
)
from heli_mj.missions.landing_pilot import LandingPilot, deck_mean
from heli_mj.model.geometry import skid_clearance
from heli_mj.model.params import HeliParams
from heli_mj.model.state import EUL, POS
from heli_mj.model.trim import check_hover, trim
from heli_mj.sensing.ship_link import ShipLinkConfig
from heli_mj.sim.air import air_loop
from heli_mj.sim.loop import Simulation, TickBlock, run_with_sinks
from heli_mj.sim.scene import Scene, SceneConfig
from heli_mj.sim.touchdown import TouchdownJudge
from heli_mj.world.deck import DeckMotion, SinusoidDeck
from heli_mj.world.deck_check import check_deck_motion
from heli_mj.world.seastate import SeaStateDeck

TRUSTED_DECKS = (SinusoidDeck, SeaStateDeck)  # the package's own deck models (tested exact)
HOLD_TOLERANCE_M = 1.0  # a waved-off hover that strays further than this is not held
HOLD_MAX_TILT_DEG = 45.0
MIN_START_CLEARANCE = 0.1  # m between the skids and the deck plane at the start


def make_deck(cfg: LandingConfig) -> DeckMotion:
    return SinusoidDeck(dt_pf=cfg.dt_pf)


def make_deck_feed(cfg: LandingConfig, deck: DeckMotion, t0: float = 0.0,
                   predictor: DeckPredictor | None = None) -> DeckFeed:
    """The ship data link (seeded by the landing's seed) and the configured predictor (or the
    caller's `predictor`), fed from `prediction.observe_s` before t0 (the oracle is the true
    `deck` and needs no warm-up)."""
    pc = cfg.prediction
    link = ShipLinkConfig(seed=int(cfg.seed))
    if predictor is None:
        predictor = make_predictor(pc.predictor, deck if pc.predictor == "oracle" else None,
                                   link)
    observe = 0.0 if predictor.name == "oracle" else pc.observe_s
    return DeckFeed(deck, predictor, link, observe_s=observe, t0=t0)


def land(
    cfg: LandingConfig | None = None,
    params: HeliParams | None = None,
    deck: DeckMotion | None = None,
    sinks: list | None = None,
    wind=None,
) -> dict:
    """Fly one landing; returns the verdict dict (never raises on an infeasible plan)."""
    return fly(cfg, params, deck, sinks, wind)[0]


def fly(
    cfg: LandingConfig | None = None,
    params: HeliParams | None = None,
    deck: DeckMotion | None = None,
    sinks: list | None = None,
    wind=None,
) -> tuple[dict, LandingPilot]:
    """`land`, also returning the pilot (its plans, for plots)."""
    r, pilot, _ = fly_sim(cfg, params, deck, sinks, wind)
    return r, pilot


@dataclass
class LandingSetup:
    """One landing wired and ready to fly (`build_landing`): the scene at its start state
    `x0`, the pilot (not yet started), the judge, the onboard sensing of a realistic run (None
    in the thesis's perfect sensing), the wave-off watch of a `LandingPilot` and the loop."""

    cfg: LandingConfig
    params: HeliParams
    deck: DeckMotion
    scene: Scene
    pilot: Any
    judge: TouchdownJudge
    onboard: Onboard | None
    watch: _WaveOffWatch | None
    sim: Simulation
    x0: np.ndarray
    feed: DeckFeed

    @property
    def x_pilot0(self) -> np.ndarray:
        """The start state the pilot plans from: its filter's initial estimate in a realistic
        run (the true x0 plus a draw from the filter's initial spreads), x0 itself in the
        thesis's perfect sensing."""
        return self.x0 if self.onboard is None else self.onboard.x_init.copy()


def build_landing(
    cfg: LandingConfig | None = None,
    params: HeliParams | None = None,
    deck: DeckMotion | None = None,
    sinks: list | None = None,
    wind=None,
    keep_history: bool = False,
    make_pilot: Callable[..., Any] = LandingPilot,
    predictor: DeckPredictor | None = None,
) -> LandingSetup:
    """The wiring of one landing, shared by `fly_sim` and the Gymnasium environment:
    `make_pilot(params, cfg, deck, dt, predicted=...)` builds the pilot the loop calls (the
    landing pilot by default) on the deck prediction of `feed` (the ship data link into the
    configured predictor, or `predictor`; call `feed.warm_up(t0)` before flying). A pilot with
    `on_touchdown` is told of the touchdown by the judge (perfect sensing) or by its weight-on-
    skids switches (realistic).
    Refusals: see `fly_sim`."""
    cfg = cfg or LandingConfig()
    params = params or HeliParams()
    lim = cfg.mpc.limits
    check_hover(trim(params), cfg.cascade.T_M_limits, lim.flap_rad, lim.euler_deg)
    if deck is None:
        deck = make_deck(cfg)
    elif type(deck) not in TRUSTED_DECKS:
        check_deck_motion(deck)
    _check_start(cfg, params, deck)
    sensing = cfg.sensing
    scene = Scene(params, SceneConfig(timestep=cfg.timestep,
                                      flight_sensors=sensing.realistic,
                                      altimeter_body=sensing.altimeter.position_body,
                                      gear=cfg.gear))
    dt = float(scene.model.opt.timestep) * cfg.control_every
    feed = make_deck_feed(cfg, deck, float(scene.data.time), predictor)
    pilot = make_pilot(params, cfg, deck, dt, predicted=feed.deck())
    x0 = trim(params).x0.copy()
    x0[POS] = deck_mean(deck) + np.asarray(cfg.start, dtype=float)
    # the pilot learns of its touchdown from the judge (perfect sensing: the thesis) or from
    # its own weight-on-skids switches (realistic); the judge keeps reading the truth
    told = [pilot] if hasattr(pilot, "on_touchdown") else []
    # one ship data link: the observation's ship readings are the messages the predictor gets
    onboard = (Onboard(sensing, scene, deck, x0, float(scene.data.time), seed=cfg.seed,
                       listeners=told, keep=keep_history,
                       ship_link=feed.tap(float(scene.data.time) - REFERENCE_LEAD_S),
                       predicted=feed.deck())
               if sensing.realistic else None)
    judge = TouchdownJudge(scene, cfg.judge, listeners=[] if onboard else told)
    watch = _WaveOffWatch(pilot) if isinstance(pilot, LandingPilot) else None
    sim = Simulation(scene, deck, pilot, wind=wind, control_every=cfg.control_every,
                     sinks=sinks, observers=[judge] + ([watch] if watch else []) + [feed],
                     perception=onboard,
                     config={"landing": cfg.to_dict(), "seed": cfg.seed},
                     air=air_loop(cfg, scene, deck_mean(deck), dt))
    sim.deck_feed = feed  # for sinks that log the prediction
    sim.init_state(x0)
    return LandingSetup(cfg, params, deck, scene, pilot, judge, onboard, watch, sim, x0, feed)


def fly_sim(
    cfg: LandingConfig | None = None,
    params: HeliParams | None = None,
    deck: DeckMotion | None = None,
    sinks: list | None = None,
    wind=None,
    keep_history: bool = False,
    predictor: DeckPredictor | None = None,
) -> tuple[dict, LandingPilot, Simulation]:
    """`fly`, also returning the simulation (`sim.perception` is the onboard sensing of a
    realistic run; `keep_history` keeps its every estimate beside the truth; `sim.deck_feed`
    the ship data link and deck predictor). `predictor` replaces the configured deck
    predictor (the landing decision still follows `cfg.prediction`).

    Refused up front, each in one line: a helicopter that cannot hover within the cascade's
    and the planner's input limits (SimulationError), a deck motion of the caller's whose
    velocities and accelerations are not the derivatives of its poses, and a start on or
    below the deck's plane (ConfigError)."""
    run = build_landing(cfg, params, deck, sinks, wind, keep_history, predictor=predictor)
    cfg, pilot, sim, judge, onboard, watch = (run.cfg, run.pilot, run.sim, run.judge,
                                              run.onboard, run.watch)
    wall0 = time.perf_counter()
    run.feed.warm_up(float(run.scene.data.time))  # the observation before the run
    pilot.start(run.x_pilot0)

    def result() -> dict:
        r = judge.result()
        r.update(
            waved_off=pilot.waved_off,
            wave_off_reason=pilot.wave_off_reason,
            planner=cfg.planner,
            qp_solves=pilot.qp_solves,
            qp_failures=pilot.qp_failures,
            qp_wall_s=pilot.qp_wall_s,
            dt_pf=cfg.dt_pf,
            start=list(cfg.start),
            t_m=pilot.t_m,
            predictor=run.feed.predictor_name,
            attempts=[dict(a) for a in pilot.attempts],
            t_end=sim.t,
            stop_reason=sim.stop_reason,
            wall_s=time.perf_counter() - wall0,
        )
        if cfg.gear.harpoon:  # when the deck lock held (s), "missed", or None (never fired)
            r["deck_lock"] = sim.deck_lock
        if getattr(pilot, "uncertain", False):  # its wait for a moment, the deck it measured
            r["deck_wait_s"] = pilot.deck_wait_s
            r["deck_rms"] = pilot.deck_rms
        if onboard is not None:  # over the last 2 s before touchdown (or the run's end)
            t_td = r.get("t_touchdown")
            r["estimation"] = onboard.summary(sim.t if t_td is None else float(t_td))
        if pilot.waved_off:
            r["success"] = False
            r["safe"] = False
            r.update(watch.result(bool(r.get("t_first_contact") is not None)))
        return r

    return run_with_sinks(sim, cfg.max_time, result), pilot, sim


class _WaveOffWatch:
    """Block observer: after a wave-off, how far the helicopter strays from its hold point and
    how far it tilts (the truth at every tick, as the judge sees it), so the verdict can say
    whether the hover was held. Needs no per-step sensors."""

    def __init__(self, pilot: LandingPilot):
        self.pilot = pilot
        self.max_error = 0.0
        self.max_tilt = 0.0

    def needs_steps(self, sim: Simulation, n: int) -> bool:
        return False

    def observe_block(self, sim: Simulation, block: TickBlock) -> None:
        hp = self.pilot.hold_point
        x = sim.tick_x
        if hp is None or x is None:
            return
        err = float(np.linalg.norm(x[POS] - hp))
        if not np.isfinite(err):
            err = np.inf
        self.max_error = max(self.max_error, err)
        phi, theta = float(x[EUL][0]), float(x[EUL][1])
        tilt = float(np.degrees(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))))
        self.max_tilt = max(self.max_tilt, tilt)

    def result(self, contact: bool) -> dict:
        held = bool(self.max_error <= HOLD_TOLERANCE_M and self.max_tilt <= HOLD_MAX_TILT_DEG
                    and not contact)
        hp = self.pilot.hold_point
        return {"hover_held": held, "hold_error_m": self.max_error,
                "hold_max_tilt_deg": self.max_tilt,
                "hold_point": None if hp is None else [float(v) for v in hp]}


def _check_start(cfg: LandingConfig, params: HeliParams, deck: DeckMotion) -> None:
    """The skids must start above the deck's plane (the judge calls a crossing a crash)."""
    ds = deck.state(0.0)
    s = deck_mean(deck) + np.asarray(cfg.start, dtype=float)
    # lowest skid corner above the plane, along its normal (as the loop measures it)
    h = skid_clearance(s, trim(params).euler0, ds.position, ds.normal_up)
    if h < MIN_START_CLEARANCE:
        raise ConfigError(
            f"start {tuple(float(v) for v in cfg.start)!r} puts the skids {h:+.2f} m from the "
            f"deck's plane at t = 0 (needs >= {MIN_START_CLEARANCE:g} m): start higher")


def plan_for_plot(pilot: LandingPilot):
    """The approach plan followed by the last touchdown plan, as (t, positions)."""
    segs = []
    last_td = None
    for phase, t, p in pilot.plans:
        if phase == "approach":
            segs.append((t, p))
        else:
            last_td = (t, p)
    if last_td is not None:
        segs.append(last_td)
    if not segs:
        return None
    return np.concatenate([s[0] for s in segs]), np.concatenate([s[1] for s in segs])
