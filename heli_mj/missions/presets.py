"""Named landing configurations: small sets of switches over `LandingConfig`, not forks.

- "thesis": everything the thesis assumes (7.1): the pilot reads the exact state, the deck's
  motion is known ahead (the deck oracle), no air or actuator effects. `LandingConfig()`.
- "realistic": everything the sensing part adds: the pilot flies on an EKF's estimate from an
  IMU, GNSS, RTK, heading, a laser altimeter, weight-on-skids and the tag camera model. (The
  deck's motion is still the oracle's; deck prediction, air and actuator effects are not part
  of it yet.)
"""

from __future__ import annotations

import dataclasses

from heli_mj.errors import ConfigError
from heli_mj.estimation.onboard import SensingConfig
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.model.actuators import ActuatorsConfig
from heli_mj.world.air_config import AirConfig

PRESETS = ("thesis", "realistic")
DEFAULT_PRESET = "thesis"


def preset(name: str = DEFAULT_PRESET, **overrides) -> LandingConfig:
    """The named configuration, with `overrides` (LandingConfig fields; `sensing_mode` and
    `vision` set the sensing switches, `air_overrides` (AirConfig fields) the air's,
    `actuators_mode` the actuators') applied on top."""
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is not one of {', '.join(PRESETS)}")
    air_overrides = overrides.pop("air_overrides", None) or {}
    act_mode = overrides.pop("actuators_mode", None)
    mode = overrides.pop("sensing_mode", None)
    vision = overrides.pop("vision", None)
    sensing = overrides.pop("sensing", None) or SensingConfig(
        mode="realistic" if name == "realistic" else "perfect")
    if mode is not None:
        sensing = dataclasses.replace(sensing, mode=mode)
    if vision is not None:
        sensing = dataclasses.replace(sensing, vision=vision)
    air = overrides.pop("air", None) or AirConfig()
    if air_overrides:
        air = dataclasses.replace(air, **air_overrides)
    actuators = overrides.pop("actuators", None) or ActuatorsConfig()
    if act_mode is not None:
        actuators = dataclasses.replace(actuators, mode=act_mode)
    return LandingConfig(sensing=sensing, air=air, actuators=actuators, **overrides)
