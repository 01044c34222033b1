"""Named landing configurations: small sets of switches over `LandingConfig`, not forks.

- "thesis": everything the thesis assumes (7.1): the pilot reads the exact state, the deck's
  motion is known ahead (the deck oracle), no air or actuator effects, rigid skids.
  `LandingConfig()`.
- "realistic": everything the sensing part adds: the pilot flies on an EKF's estimate from an
  IMU, GNSS, RTK, heading, a laser altimeter, weight-on-skids and the tag camera model. (The
  deck's motion is still the oracle's.) Its skids are the compliant gear (spring-damper
  skids, `GearConfig`).
- "realistic_air": "realistic" in the air and through the actuators of `REALISTIC_AIR` and
  `REALISTIC_ACTUATORS`: moderate turbulence, 10 m/s wind over deck with the hangar's airwake,
  ground effect, the rotor in moving air, servos with rate limits and saturation, the 0.12 s
  flapping lag and a 16 ms delay, flown by the cascade redesigned for them
  (`REALISTIC_CASCADE`), on the compliant gear. Kept apart from "realistic" until it lands
  the 14 of Table 7.1 (README, "Air and actuators in the loop").

Realistic actuators without a cascade chosen by the caller get the redesigned cascade: the
thesis's is unstable with the flapping lag (heli_mj.control.margins).
"""

from __future__ import annotations

import dataclasses

from heli_mj.control.cascade import REALISTIC_CASCADE
from heli_mj.errors import ConfigError
from heli_mj.estimation.onboard import SensingConfig
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.model.actuators import ActuatorsConfig
from heli_mj.sim.gear_config import GearConfig
from heli_mj.world.air_config import AirConfig

PRESETS = ("thesis", "realistic", "realistic_air")
REALISTIC_AIR = AirConfig(turbulence="moderate", wind_over_deck=10.0, ground_effect="on",
                          rotor_inflow="on")
REALISTIC_ACTUATORS = ActuatorsConfig(mode="realistic")
DEFAULT_PRESET = "thesis"


def preset(name: str = DEFAULT_PRESET, **overrides) -> LandingConfig:
    """The named configuration, with `overrides` (LandingConfig fields; `sensing_mode` and
    `vision` set the sensing switches, `air_overrides` (AirConfig fields) the air's,
    `actuators_mode` the actuators', `gear_mode` and `deck_friction` the gear's) applied on
    top."""
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is not one of {', '.join(PRESETS)}")
    air_overrides = overrides.pop("air_overrides", None) or {}
    act_mode = overrides.pop("actuators_mode", None)
    mode = overrides.pop("sensing_mode", None)
    vision = overrides.pop("vision", None)
    sensing = overrides.pop("sensing", None) or SensingConfig(
        mode="perfect" if name == "thesis" else "realistic")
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
    if actuators.realistic and "cascade" not in overrides:
        overrides["cascade"] = REALISTIC_CASCADE
    gear_kw = {k: v for k, v in (("mode", overrides.pop("gear_mode", None)),
                                 ("deck_friction", overrides.pop("deck_friction", None)))
               if v is not None}
    gear = overrides.pop("gear", None) or GearConfig(
        mode="rigid" if name == "thesis" else "compliant")
    if gear_kw:
        gear = dataclasses.replace(gear, **gear_kw)
    return LandingConfig(sensing=sensing, air=air, actuators=actuators, gear=gear,
                         **overrides)
