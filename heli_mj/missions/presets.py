"""Named landing configurations: small sets of switches over `LandingConfig`, not forks.

- "thesis": everything the thesis assumes (7.1): the pilot reads the exact state, the deck's
  motion is known ahead (the deck oracle), no air or actuator effects, rigid skids.
  `LandingConfig()`.
- "realistic": everything the sensing part adds: the pilot flies on an EKF's estimate from an
  IMU, GNSS, RTK, heading, a laser altimeter, weight-on-skids and the tag camera model. (The
  deck's motion is still the oracle's; deck prediction, air and actuator effects are not part
  of it yet.) Its skids are the compliant gear (spring-damper skids, `GearConfig`).
"""

from __future__ import annotations

import dataclasses

from heli_mj.errors import ConfigError
from heli_mj.estimation.onboard import SensingConfig
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.sim.gear_config import GearConfig

PRESETS = ("thesis", "realistic")
DEFAULT_PRESET = "thesis"


def preset(name: str = DEFAULT_PRESET, **overrides) -> LandingConfig:
    """The named configuration, with `overrides` (LandingConfig fields; `sensing_mode` and
    `vision` set the sensing switches, `gear_mode` and `deck_friction` the gear's) applied on
    top."""
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is not one of {', '.join(PRESETS)}")
    mode = overrides.pop("sensing_mode", None)
    vision = overrides.pop("vision", None)
    sensing = overrides.pop("sensing", None) or SensingConfig(
        mode="realistic" if name == "realistic" else "perfect")
    if mode is not None:
        sensing = dataclasses.replace(sensing, mode=mode)
    if vision is not None:
        sensing = dataclasses.replace(sensing, vision=vision)
    gear_kw = {k: v for k, v in (("mode", overrides.pop("gear_mode", None)),
                                 ("deck_friction", overrides.pop("deck_friction", None)))
               if v is not None}
    gear = overrides.pop("gear", None) or GearConfig(
        mode="compliant" if name == "realistic" else "rigid")
    if gear_kw:
        gear = dataclasses.replace(gear, **gear_kw)
    return LandingConfig(sensing=sensing, gear=gear, **overrides)
