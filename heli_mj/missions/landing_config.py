"""The landing's settings (`LandingConfig`, thesis 6.2.3, 7.1), declared once with their help,
allowed values and command-line flags. Plain data: importing this imports no mujoco, so the
command line can be built (and `--help` shown) without loading the simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

from heli_mj.control.cascade import CascadeConfig
from heli_mj.errors import ConfigError
from heli_mj.estimation.deck import PREDICTORS
from heli_mj.estimation.onboard import SensingConfig
from heli_mj.model.actuators import ActuatorsConfig
from heli_mj.planning.config import MPCConfig
from heli_mj.serde import config_to_dict
from heli_mj.settings import check_settings, setting
from heli_mj.sim.gear_config import GearConfig
from heli_mj.sim.touchdown_config import TouchdownConfig
from heli_mj.world.air_config import AirConfig

PLANNERS = ("once", "receding")
TIMINGS = ("quiescent", "fixed")
DEFAULT_PLANNER = "once"
MAX_TIMESTEP = 0.002  # s: two steps per skid-contact time constant (solref 4 ms)
# a start's CG at least this high over the deck's mean (NED z <= -1 m): the skids start 0.7 m
# above it, clear of the deck at any phase of eq. 6.1's heave
MIN_START_HEIGHT = 1.0


DECISIONS = ("auto", "nominal", "uncertain")
DECK_LIMITS = ("auto", "rms", "moment")
RETARGETS = ("auto", "on", "off")


@dataclass(frozen=True)
class DeckPredictionConfig:
    """Where the pilot's future deck states come from, and how it chooses the landing moment
    under their uncertainty (beyond the thesis, which knows the deck's motion ahead).

    `predictor`: `oracle` (the true motion, zero sigma: the thesis's assumption), or `ar` /
    `harmonic`, fed the ship data link's measurements from `observe_s` before the run.
    `decision`: `nominal` is the thesis-era timing on the predicted deck (the most nearly
    level deck, no limits, no go-around); `uncertain` scores the predicted tilt, body rate and
    heave rate each plus k times its sigma, admits only moments within the deck limits and
    goes around when the prediction fails; `auto` is nominal for the oracle and uncertain for
    a measured predictor.
    `deck_limits`: `rms` lands only while the measured deck's RMS roll, pitch and heave rate
    over `limits_window_s` are within max_*, and at moments whose |roll|, |pitch|, |heave
    rate| plus k sigma (k_commit when it is chosen, k_sigma in the last monitor_s) are within
    td_*; `moment` applies max_* to the moment itself (plus k sigma); `auto` is rms on a
    ship's deck (a sea-state deck) and moment on eq. 6.1's (no ship: level at instants, and
    far beyond any ship's RMS limits)."""

    predictor: str = setting("oracle", "deck motion the pilot plans on: the truth (the "
                             "thesis) or a predictor fed the ship data link", flag="--predictor",
                             choices=PREDICTORS)
    observe_s: float = setting(60.0, "ship data link observed this long before the run, s "
                               "(the predictor's warm-up)", flag="--observe", lo=0.0, hi=3600.0)
    decision: str = setting("auto", "landing moment: nominal (most level predicted deck), "
                            "uncertain (score + k sigma, deck limits, go-around), auto "
                            "(nominal for the oracle)", choices=DECISIONS)
    k_sigma: float = setting(2.0, "uncertain decision: sigmas added to each predicted "
                             "quantity in the last monitor_s before t_m", flag="--k-sigma",
                             lo=0.0, hi=10.0)
    k_commit: float = setting(1.0, "... and when the moment is chosen, one touchdown horizon "
                              "ahead (where sigma is larger)", lo=0.0, hi=10.0)
    # deck limits after STANAG 4154's criteria for helicopter operations (RMS roll 2.5 deg,
    # pitch 1.5 deg, vertical velocity 1 m/s): statistics of a ship's motion, so on a ship's
    # deck they are applied to the RMS over the recent measured window, not to one instant
    deck_limits: str = setting("auto", "deck limits: rms (RMS of the measured deck over "
                               "limits_window_s; the moment within td_*), moment (at the "
                               "touchdown moment), auto (rms on a ship's deck, moment on eq. "
                               "6.1's)", choices=DECK_LIMITS)
    max_roll_deg: float = setting(2.5, "deck limit: roll (RMS over the window, or at the "
                                  "moment), deg", lo=0.0, hi=45.0, open_lo=True)
    max_pitch_deg: float = setting(1.5, "deck limit: pitch, deg", lo=0.0, hi=45.0,
                                   open_lo=True)
    max_heave_rate: float = setting(1.0, "deck limit: heave rate, m/s", lo=0.0, hi=10.0,
                                    open_lo=True)
    limits_window_s: float = setting(60.0, "rms deck limits: over this much of the newest "
                                     "measured deck motion (the observation before the run "
                                     "included), s", lo=1.0, hi=600.0)
    # rms deck limits: the touchdown moment itself, each predicted value plus k sigma
    # (k_commit when chosen, k_sigma in the last monitor_s); roll and pitch default to twice
    # the RMS limits (the significant single amplitudes of a narrow-band motion), heave rate
    # to the RMS limit
    td_roll_deg: float = setting(5.0, "rms deck limits: |roll| + k sigma at the moment at "
                                 "most, deg", lo=0.0, hi=45.0, open_lo=True)
    td_pitch_deg: float = setting(3.0, "rms deck limits: |pitch| + k sigma at the moment at "
                                  "most, deg", lo=0.0, hi=45.0, open_lo=True)
    td_heave_rate: float = setting(1.0, "rms deck limits: |heave rate| + k sigma at the "
                                   "moment at most, m/s", lo=0.0, hi=10.0, open_lo=True)
    max_sigma_tilt_deg: float = setting(1.0, "sigma of the deck's roll or pitch at t_m above "
                                        "which the moment is not taken, deg", lo=0.0, hi=45.0,
                                        open_lo=True)
    max_sigma_heave: float = setting(0.4, "sigma of the deck's heave at t_m above which the "
                                     "moment is not taken, m", lo=0.0, hi=10.0, open_lo=True)
    heave_weight: float = setting(0.1, "uncertain score: rad of tilt per m/s of heave rate",
                                  lo=0.0, hi=10.0)
    monitor_s: float = setting(3.0, "go around if the measured deck departs from the "
                               "prediction in the last seconds before t_m, s", lo=0.0, hi=30.0)
    commit_s: float = setting(0.7, "... except in the last seconds, when the landing is "
                              "committed, s", lo=0.0, hi=30.0)
    depart_k: float = setting(3.0, "departure: measured minus predicted beyond this many "
                              "sigmas (prediction and link noise) plus the floors", lo=0.0,
                              hi=20.0, open_lo=True)
    depart_heave_m: float = setting(0.05, "departure floor, heave, m", lo=0.0, hi=10.0)
    depart_angle_deg: float = setting(0.5, "departure floor, roll and pitch, deg", lo=0.0,
                                      hi=45.0)
    hover_clearance: float = setting(1.5, "uncertain decision: the hover (where the helicopter "
                                     "waits) at least this high above the highest pad "
                                     "position measured, m", lo=0.0, hi=50.0)
    attempts: int = setting(3, "touchdown attempts (go-arounds + 1) before waving off",
                            flag="--attempts", lo=1, hi=20)
    recheck_s: float = setting(0.5, "uncertain decision: hovering, look for a landing moment "
                               "this often, s", lo=0.0, hi=10.0, open_lo=True)
    retarget: str = setting("auto", "receding planner: re-choose t_m from each new "
                            "prediction (auto: for a measured predictor)", choices=RETARGETS)
    retarget_s: float = setting(1.0, "retargeting: t_m moves at most this far per replan, s",
                                lo=0.0, hi=10.0)
    press_m: float = setting(0.01, "uncertain decision: over the last press_s before t_m the "
                             "reference sinks this far below the predicted deck, so a small "
                             "heave error makes the contact early rather than late, m", lo=0.0,
                             hi=0.2)
    press_s: float = setting(0.5, "... over this long, s", lo=0.0, hi=5.0, open_lo=True)
    press_rate: float = setting(0.1, "... and after t_m, until weight on skids, deeper at this "
                                "rate, m/s", lo=0.0, hi=2.0)
    # the let-down (`LandingPilot._let_down_step`): past t_m a skid resting on the deck below
    # the weight-on-skids threshold (a graze, a few N on one skid corner) is pushed down by
    # the collective itself, not only through the cascade's position gain on the press
    let_down_rate: float = setting(20.0, "uncertain decision: after t_m, until weight on skids, "
                                   "while the lowest skid corner is estimated within "
                                   "let_down_gap of the deck, the collective sinks below the "
                                   "cascade's at this rate, N/s (0: off)", lo=0.0, hi=500.0)
    let_down_gap: float = setting(0.03, "... skid clearance (lowest corner above the nowcast "
                                  "deck plane) within which it sinks; above it the deficit "
                                  "returns to zero at the same rate, m", lo=0.0, hi=0.5,
                                  open_lo=True)
    # after t_m the plan's reference is its tail on the deck it was planned on (the prediction
    # of the last replan, a second or more old): a contact late by seconds meets the pad where
    # that prediction had it, tens of cm from where it is
    pad_track_s: float = setting(0.5, "uncertain decision: after t_m, until weight on skids, "
                                 "the horizontal reference follows the newest nowcast of the "
                                 "pad instead of the plan's deck, through a critically damped "
                                 "filter of this time constant, s (0: off)", lo=0.0, hi=10.0)
    # the deck guard (beyond the thesis; `heli_mj.missions.landing_pilot.DeckGuard`): the
    # reference never closes on the deck as the newest prediction has it now (the nowcast, fed
    # the helicopter's own altimeter and tag readings) faster than a braking law allows, so a
    # deck higher or rising faster than predicted at t_m is met slowly (a flare) and a
    # go-around or a hover is lifted clear of a rising deck
    guard_decel: float = setting(0.35, "uncertain decision: the deck guard's braking, m/s^2: "
                                 "closing speed at most sqrt(guard_speed^2 + 2 guard_decel "
                                 "gap) (0: no guard)", lo=0.0, hi=20.0)
    guard_speed: float = setting(0.1, "... closing speed allowed at contact, m/s", lo=0.0,
                                 hi=5.0, open_lo=True)
    guard_sigma: float = setting(0.05, "... landing, the guard flares from the start of the "
                                 "descent when the deck's heave at t_m is predicted with a "
                                 "sigma above this (else once the deck approaches faster "
                                 "than planned), m", lo=0.0, hi=10.0)
    guard_clearance: float = setting(0.6, "... outside the touchdown phase (approach, hover, "
                                     "go-around), the skids kept this far above the deck, m",
                                     lo=0.0, hi=20.0)
    # the terminal attitude (`CascadeConfig.terminal_attitude_s`) gated on the deck's rotation:
    # a deck swinging through level (eq. 6.1's at its quiet moments, 15-30 deg/s) is met with
    # the skids rotating with it; a ship's deck rotating slowly is met with the attitude the
    # translation needs (following its tilt there drove the helicopter across the pad)
    terminal_rate_deg_s: float = setting(0.0, "the cascade's terminal attitude only when the "
                                         "deck at t_m is predicted to rotate faster than this, "
                                         "deg/s (0: always)", lo=0.0, hi=360.0)
    relative: str = setting("auto", "feed the deck predictor the pad heights the pilot's own "
                            "altimeter and tag readings give, beside the ship link (auto: for "
                            "a measured predictor; needs realistic sensing)", choices=RETARGETS)

    def __post_init__(self) -> None:
        check_settings(self)
        if self.commit_s > self.monitor_s:
            raise ConfigError(f"DeckPredictionConfig.commit_s={self.commit_s!r} must be <= "
                              f"monitor_s={self.monitor_s!r}")

    @property
    def uncertain(self) -> bool:
        """True if the landing moment is chosen under uncertainty (see `decision`)."""
        if self.decision == "auto":
            return self.predictor != "oracle"
        return self.decision == "uncertain"

    @property
    def relative_on(self) -> bool:
        """True if the predictor is fed the pilot's relative readings (`relative`; only a
        realistic pilot has readings to give)."""
        if self.relative == "auto":
            return self.predictor != "oracle"
        return self.relative == "on"

    @property
    def retargeting(self) -> bool:
        if self.retarget == "auto":
            return self.predictor != "oracle"
        return self.retarget == "on"


@dataclass(frozen=True)
class LandingConfig:
    """One landing (thesis 6.2.3, 7.1). Every field is declared once here, with its help, its
    allowed values and its command-line flag (`heli_mj.settings`)."""

    dt_pf: float = setting(0.0, "deck phase of eq. 6.1 (s)", flag="--dt-pf", lo=-1000.0,
                           hi=1000.0)
    start: tuple = setting((3.0, 3.0, -8.0),
                           "start, NED metres relative to the deck's mean position (7.1)",
                           flag="--start", lo=-100.0, hi=100.0)
    planner: str = setting(DEFAULT_PLANNER, "MPC: solve once (the thesis) or receding-horizon "
                           "replanning", flag="--planner", choices=PLANNERS)
    hover_height: float = setting(2.0, "touchdown phase starts this high over the deck's mean "
                                  "(s_z = -2 in 7.1), m", flag="--hover-height",
                                  lo=0.0, hi=100.0, open_lo=True)
    approach_s: float = setting(5.0, "approach plan horizon, s", lo=0.0, hi=120.0,
                                open_lo=True)
    hover_s: float = setting(1.0, "settle in the hover before the touchdown plan, s", lo=0.0,
                             hi=60.0)
    touchdown_s: float = setting(6.0, "touchdown horizon, s (about 6 s in 7.1)",
                                 flag="--touchdown-horizon", lo=0.0, hi=60.0, open_lo=True)
    # "fixed": t_m = start of the touchdown phase + touchdown_s (the thesis's schedule).
    # "quiescent": t_m is the moment within `window_s` after that where the predicted deck is
    # most nearly level (beyond the thesis: a landing-period choice; see README)
    timing: str = setting("quiescent", "touchdown time: when the predicted deck is level, or "
                          "the thesis's fixed 6 s after the hover", flag="--timing",
                          choices=TIMINGS)
    window_s: float = setting(7.0, "quiescent timing: window searched for a level deck, s",
                              lo=0.0, hi=60.0)
    # how far ahead the deck's motion is known (6.1 assumes at least 4 s): the touchdown time
    # is chosen, and planned to, within this horizon; the touchdown plan is shortened to fit
    prediction_s: float = setting(13.0, "how far ahead the deck motion is known, s (6.1: at "
                                  "least 4 s)", flag="--prediction", lo=2.0, hi=60.0)
    quiet_tilt_deg: float = setting(3.0, "short prediction: start when the deck one horizon "
                                    "ahead is this level, deg", lo=0.0, hi=45.0)
    max_wait_s: float = setting(30.0, "... or after hovering this long, s", lo=0.0, hi=600.0)
    # plan reconstruction (6.2.1): "foh" is the thesis's first-order hold; "hermite" also uses
    # the planned velocities, removing the 10 Hz ripple FOH puts in the acceleration reference
    reference_hold: str = setting("hermite", "plan reconstruction (6.2.1)",
                                  choices=("hermite", "foh"))
    replan_hz: float = setting(10.0, "receding-horizon replanning rate, Hz", lo=0.0, hi=100.0,
                               open_lo=True)
    # "reference": from the plan's own state at the replan time (the reference the cascade
    # tracks), so that only the deck target and t_m change and the cascade alone closes the
    # loop: a lagging inner loop (realistic actuators) makes the loop through the measured
    # state unstable (README, "Air and actuators in the loop")
    replan_from: str = setting("translation", "replan from the measured position and velocity, "
                               "the whole measured 12-state, or the plan's own state (the "
                               "reference)", choices=("translation", "state", "reference"))
    replan_continuous: bool = setting(True, "a replan's reference continues the old one's "
                                      "filter state", choices=(True, False))
    # ... with its position moved by the step of the plan's start (`plan_reference`'s
    # continue_shift): the lag and velocity continue, the acceleration stays continuous. Off,
    # a plan replanned from a noisy estimate drives the reference filter with the estimate's
    # error, an acceleration spike at every replan (realistic preset: flapping chatter of
    # +-20 deg in the descent; README, "Deck prediction from measurements", "The reference
    # across replans")
    replan_shift: bool = setting(False, "the continued reference shifted to the new plan's "
                                 "start", choices=(True, False))
    replan_stop_s: float = setting(1.0, "no replanning in the last seconds before t_m, s",
                                   lo=0.0, hi=30.0)
    cut_time: float = setting(0.3, "collective ramp-down after touchdown, s", lo=0.0, hi=10.0,
                              open_lo=True)
    cut_drop: float = setting(0.6, "at touchdown the collective drops at once to this share, "
                              "then ramps to zero", lo=0.0, hi=1.0)
    # beyond the thesis (7.1 ends at touchdown): below flat pitch after touchdown, the rotor
    # pressing the skids onto the deck, as ship-borne helicopters hold negative collective
    # until lashed down (the Westland Lynx's and AW159 Wildcat's negative pitch, with the
    # harpoon); a collective-pitch model rotor makes negative thrust just as well. Without
    # it, a helicopter at flat pitch slides on eq. 6.1's deck tilting past 30 deg, and a rotor
    # at flat pitch in the wind over a tilted deck still lifts (model.rotor_inflow)
    hold_down: float = setting(0.0, "after touchdown the collective ramps (over cut_time) to "
                               "this much thrust down, N (0: flat pitch)", lo=0.0, hi=100.0)
    max_time: float = setting(40.0, "give up after this many simulated seconds", lo=0.0,
                              hi=3600.0, open_lo=True)
    # the skid contacts' solref of 4 ms needs at least two steps per time constant: 2 ms at most
    # (and 2 ms already misjudges bounces: README, "Physics timestep")
    timestep: float | None = setting(None, "physics timestep, s (default: the scene's 0.001; "
                                     "at most 0.002, two steps per 4 ms contact time constant)",
                                     flag="--timestep", lo=0.0002, hi=MAX_TIMESTEP,
                                     optional=True)
    # 250 Hz at the 1 ms step, a flight controller's rate; the differentiator's 10 ms time
    # constant (4.3.6) is discretized at it (bilinear): its pole -100 rad/s maps to 0.667
    # (exact e^-0.4 = 0.670). Table 7.1 touchdown figures within 0.003 m/s, 0.02 cm and
    # 0.07 deg of 1 kHz.
    control_every: int = setting(4, "physics steps per control tick (4: 250 Hz at the "
                                 "1 ms step)", lo=1, hi=100)
    seed: int = setting(0, "seed of every random choice of the run", flag="--seed", lo=0)
    mpc: MPCConfig = field(default_factory=MPCConfig)
    cascade: CascadeConfig = field(default_factory=CascadeConfig)
    judge: TouchdownConfig = field(default_factory=TouchdownConfig)
    # what the pilot knows of the state: exact (the thesis) or estimated from sensors
    sensing: SensingConfig = field(default_factory=SensingConfig)
    # the air it flies in and the actuators between the pilot and the rotor (all off: the
    # thesis)
    air: AirConfig = field(default_factory=AirConfig)
    actuators: ActuatorsConfig = field(default_factory=ActuatorsConfig)
    # the landing gear (rigid: the scene file's skids; compliant: spring-damper skids) and the
    # deck's friction
    gear: GearConfig = field(default_factory=GearConfig)
    # where future deck states come from, and the landing moment under their uncertainty
    prediction: DeckPredictionConfig = field(default_factory=DeckPredictionConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.start, tuple | list) or len(self.start) != 3:
            raise ConfigError(f"LandingConfig.start={self.start!r}: needs three numbers (NED, m)")
        if self.start[2] > -MIN_START_HEIGHT:  # NED: z is down
            raise ConfigError(
                f"LandingConfig.start={tuple(self.start)!r}: z = {self.start[2]:g} m is "
                f"{'below' if self.start[2] > 0 else 'too near'} the deck; start at least "
                f"{MIN_START_HEIGHT:g} m above the deck's mean position (z <= "
                f"-{MIN_START_HEIGHT:g}, NED z is down)")
        check_settings(self)

    def to_dict(self) -> dict:
        return config_to_dict(self)
