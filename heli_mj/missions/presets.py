"""Named landing configurations: small sets of switches over `LandingConfig`, not forks.

- "thesis": everything the thesis assumes (7.1): the pilot reads the exact state, the deck's
  motion is known ahead (the deck oracle), no air or actuator effects, rigid skids.
  `LandingConfig()`.
- "realistic": the pilot flies on an EKF's estimate from an IMU, GNSS, RTK, heading, a laser
  altimeter, weight-on-skids and the tag camera model, and plans on the `ar` deck predictor fed
  the ship data link and the pad heights of its own altimeter and tag readings (no deck
  oracle), choosing the landing moment under its uncertainty with go-arounds (under the deck
  limits whatever the predictor: RMS over the measured motion on a ship's deck); receding
  replanning, up to 240 s of hovering for the deck to come within its limits and 300 s of run
  for the attempts, negative thrust holding it on the deck after touchdown (`hold_down`,
  `HOLD_DOWN` 30 N), weight-on-skids switches that report the first reading above their
  threshold (`REALISTIC_SKIDS`); the compliant gear (spring-damper skids, `GearConfig`); the
  terminal attitude (`REALISTIC_TERMINAL`: realistic_air's, from 0.5 s before t_m the attitude
  loop follows the plan's attitude and rates, the deck's at t_m) on a deck predicted to rotate
  faster than 10 deg/s at t_m (`REALISTIC_TOUCHDOWN_PREDICTION`).
  (The EKF's own deck reference is the ship data link's messages,
  `heli_mj.estimation.ship_reference`, not the deck motion.)
- "realistic_air": "realistic" in the air and through the actuators of `REALISTIC_AIR` and
  `REALISTIC_ACTUATORS`: moderate turbulence, 10 m/s wind over deck with the hangar's airwake,
  ground effect, the rotor in moving air, servos with rate limits and saturation, the 0.12 s
  flapping lag and a 16 ms delay, flown by the cascade redesigned for them with the terminal
  attitude (`REALISTIC_AIR_CASCADE`: from 0.5 s before t_m to 0.35 s after it the
  attitude loop follows the plan's attitude and rates, the deck's at t_m; as in "realistic",
  only on a deck predicted to rotate faster than 10 deg/s at t_m), replanning from
  its own reference (through the lagging rotor the loop closed through the planner on the
  measured state is unstable) and holding the skids down after touchdown with the collective
  below flat pitch (`HOLD_DOWN`), without the realistic preset's contact logic past t_m
  (`REALISTIC_AIR_PREDICTION`). Kept apart from "realistic", whose figures stay those of
  ideal actuators in still air (README, "Air and actuators in the loop").

Realistic actuators without a cascade chosen by the caller get the redesigned cascade: the
thesis's is unstable with the flapping lag (heli_mj.control.margins); `preset_cascade`.

Defaults: the Python API (`preset()`, `LandingConfig()`, `land()`, `scenario_file.load`) is the
thesis's (`DEFAULT_PRESET`); the command line's `heli-mj land`, `campaign` and `config` fly
`CLI_DEFAULT_PRESET` (realistic) when neither `--preset` nor the scenario file names one, and
`heli-mj sweep` then flies both the thesis and the realistic preset side by side
(`SWEEP_PRESETS`).
"""

from __future__ import annotations

import dataclasses

from heli_mj.control.cascade import REALISTIC_AIR_CASCADE, CascadeConfig, cascade_for
from heli_mj.errors import ConfigError
from heli_mj.estimation.onboard import SensingConfig
from heli_mj.missions.landing_config import DeckPredictionConfig, LandingConfig
from heli_mj.model.actuators import ActuatorsConfig
from heli_mj.sensing.skids import SkidsConfig
from heli_mj.sim.gear_config import GearConfig
from heli_mj.world.air_config import AirConfig

PRESETS = ("thesis", "realistic", "realistic_air")
REALISTIC_AIR = AirConfig(turbulence="moderate", wind_over_deck=10.0, ground_effect="on",
                          rotor_inflow="on")
REALISTIC_ACTUATORS = ActuatorsConfig(mode="realistic")
REALISTIC_PREDICTOR = "ar"  # the deck predictor of the realistic presets (measured better)
# the realistic presets' landing settings besides sensing and prediction: receding replanning
# (it re-targets t_m from each new prediction), time to wait in the hover for the deck to come
# within its limits (minutes, as a ship's landing-period designator would) and for go-arounds
# (a 60 s RMS window of a sea-state deck beyond the limits at the start came within them within
# 240 s in 88-98 % of the decks it can: README, "Sea states 3-5"), and the rotor holding the
# helicopter on the deck after touchdown with the collective below flat pitch (on eq. 6.1's
# deck beyond about 1.05 x its amplitudes, which tilts past 30 deg, a helicopter at flat pitch
# slides; in the wind over a tilted deck a rotor at flat pitch still lifts)
HOLD_DOWN = 30.0  # N, within the realistic collective's negative pitch (model.actuators)
# (the planner's time-to-go funnel stays the landing's 0.1 m/s: 0.15 made the sweep 14 / 14 at
# seeds 0-7 but the frigate's 500-row campaign 472 safe against 477, README "Sensing")
REALISTIC_LANDING = {"planner": "receding", "max_time": 300.0, "max_wait_s": 240.0,
                     "hold_down": HOLD_DOWN, "replan_shift": True}
# the realistic presets' deck prediction: `ar`, and the landing moment chosen under the deck
# limits whatever the predictor (`--predictor oracle` then differs only in the prediction)
REALISTIC_PREDICTION = DeckPredictionConfig(predictor=REALISTIC_PREDICTOR, decision="uncertain")
# realistic_air replans from its own reference: through the lagging rotor the loop closed
# through the planner on the measured state is unstable (README, "Air and actuators in the loop")
# (its plans start on the plan's own state, so the reference's shift at a replan
# (`LandingConfig.replan_shift`) would be small; off, its figures stay those measured)
REALISTIC_AIR_LANDING = {"replan_from": "reference", "replan_shift": False}
# the realistic presets' weight-on-skids switches: the pilot's touchdown (its cut and
# hold-down) on the first reading above the threshold. A skid grazing the deck touches it in
# single physics steps (measured: a 10-18 N contact in one step of three for 80 ms), which a
# switch debounced over two samples never reports: the pilot flew on, and the skid left the
# deck again (a bounce) before it settled.
REALISTIC_SKIDS = SkidsConfig(debounce_s=0.0)
# realistic's terminal attitude (`CascadeConfig.terminal_attitude_s`), realistic_air's: the
# deck the uncertain decision lands on is the most nearly level one, which eq. 6.1's deck
# passes at its largest roll and pitch rates (measured: 15-30 deg/s at t_m); a helicopter
# whose attitude stays slaved to its translation meets it with the skids swinging against the
# deck's rotation (sweep: v_norm up to 0.36 m/s at the skid against 0.24 at the CG).
# Following the plan's attitude and rates (the deck's at t_m) over the last 0.5 s takes the
# sweep's worst v_norm to 0.24 m/s
REALISTIC_TERMINAL = {"terminal_attitude_s": 0.5, "terminal_lead_s": 0.1,
                      "terminal_hold_s": 0.35}
# ... only on a deck predicted to rotate faster than 10 deg/s at t_m
# (`DeckPredictionConfig.terminal_rate_deg_s`): on frigate decks (a few deg/s) it moved the
# skids across the pad (of 7 safe sea-state 3-5 rows, 2 became unsafe: s_e 21 cm, v_par 0.58)
REALISTIC_TOUCHDOWN_PREDICTION = dataclasses.replace(REALISTIC_PREDICTION,
                                                     terminal_rate_deg_s=10.0)
# realistic_air: without the contact logic past t_m (the let-down, the pad tracking), its
# figures those of its own sweep as measured before them (with them: 14/14 safe too, worst
# v_norm 0.421 m/s against 0.408); the terminal attitude, as realistic's, only on a deck
# predicted to rotate faster than 10 deg/s at t_m (`REALISTIC_TOUCHDOWN_PREDICTION`; on the
# frigate's sea-state decks, always on, it swung the skids across the pad: 9 of 21 campaign
# rows landed unsafe, v_par 0.42-0.74 m/s, with the air off too)
REALISTIC_AIR_PREDICTION = dataclasses.replace(REALISTIC_TOUCHDOWN_PREDICTION, let_down_rate=0.0,
                                               pad_track_s=0.0)
# realistic_air's deck lock (`GearConfig.deck_lock`): in its wind over eq. 6.1's deck, tilting
# to 30 deg, the rotor 30 N below flat pitch still lifted by up to 30 N in the up-flow through
# the tilted disc, and the skids slid 0.3-0.8 m down the deck on 5 of seed 1's 14 sweep rows
# (README, "Landing in it"); a harpoon's 40 N onto the deck keeps every one on its spot
REALISTIC_AIR_DECK_LOCK = "harpoon"
DEFAULT_PRESET = "thesis"  # the Python API's: LandingConfig() is the thesis's landing
# the command line's (`land`, `campaign`, `config`) when no --preset and no file's preset: the
# pilot on its sensors and the predicted deck, as a real landing system would fly
CLI_DEFAULT_PRESET = "realistic"
# what `heli-mj sweep` flies without a preset: the thesis's assumptions beside the realistic
SWEEP_PRESETS = ("thesis", "realistic")


def preset_cascade(name: str, actuators: ActuatorsConfig) -> CascadeConfig:
    """The cascade preset `name` flies through `actuators` unless one is chosen: the one
    redesigned for realistic actuators (`cascade_for`), with the terminal attitude on in
    realistic_air (`REALISTIC_AIR_CASCADE`); the landing's default with ideal ones; in
    realistic, either with the terminal attitude on (`REALISTIC_TERMINAL`)."""
    if name == "realistic_air" and actuators.realistic:
        return REALISTIC_AIR_CASCADE
    if name == "realistic":
        return dataclasses.replace(cascade_for(actuators.realistic), **REALISTIC_TERMINAL)
    return cascade_for(actuators.realistic)


def preset(name: str = DEFAULT_PRESET, **overrides) -> LandingConfig:
    """The named configuration, with `overrides` (LandingConfig fields; `sensing_mode` and
    `vision` set the sensing switches, `predictor` the deck predictor, `air_overrides`
    (AirConfig fields) the air's, `actuators_mode` the actuators', `gear_mode` and
    `deck_friction` the gear's) applied on top."""
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is not one of {', '.join(PRESETS)}")
    air_overrides = overrides.pop("air_overrides", None) or {}
    act_mode = overrides.pop("actuators_mode", None)
    mode = overrides.pop("sensing_mode", None)
    vision = overrides.pop("vision", None)
    predictor = overrides.pop("predictor", None)
    sensing = overrides.pop("sensing", None) or (
        SensingConfig(mode="perfect") if name == "thesis"
        else SensingConfig(mode="realistic", skids=REALISTIC_SKIDS))
    if mode is not None:
        sensing = dataclasses.replace(sensing, mode=mode)
    if vision is not None:
        sensing = dataclasses.replace(sensing, vision=vision)
    real = name == "realistic_air"
    air = overrides.pop("air", None) or (REALISTIC_AIR if real else AirConfig())
    if air_overrides:
        air = dataclasses.replace(air, **air_overrides)
    actuators = overrides.pop("actuators", None) or (REALISTIC_ACTUATORS if real
                                                     else ActuatorsConfig())
    if act_mode is not None:
        actuators = dataclasses.replace(actuators, mode=act_mode)
    if "cascade" not in overrides:
        overrides["cascade"] = preset_cascade(name, actuators)
    gear_kw = {k: v for k, v in (("mode", overrides.pop("gear_mode", None)),
                                 ("deck_friction", overrides.pop("deck_friction", None)))
               if v is not None}
    gear = overrides.pop("gear", None) or GearConfig(
        mode="rigid" if name == "thesis" else "compliant",
        deck_lock=REALISTIC_AIR_DECK_LOCK if name == "realistic_air" else "none")
    if gear_kw:
        gear = dataclasses.replace(gear, **gear_kw)
    prediction = overrides.pop("prediction", None) or (
        DeckPredictionConfig() if name == "thesis"
        else REALISTIC_AIR_PREDICTION if real else REALISTIC_TOUCHDOWN_PREDICTION)
    if predictor is not None:
        prediction = dataclasses.replace(prediction, predictor=predictor)
    if name != "thesis":
        overrides = {**REALISTIC_LANDING, **(REALISTIC_AIR_LANDING if real else {}),
                     **overrides}
    return LandingConfig(sensing=sensing, air=air, actuators=actuators, gear=gear,
                         prediction=prediction, **overrides)
