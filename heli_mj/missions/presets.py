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
from heli_mj.missions.landing_config import DeckPredictionConfig, LandingConfig

PRESETS = ("thesis", "realistic")
REALISTIC_PREDICTOR = "oracle"  # the deck predictor of the realistic preset
DEFAULT_PRESET = "thesis"


def preset(name: str = DEFAULT_PRESET, **overrides) -> LandingConfig:
    """The named configuration, with `overrides` (LandingConfig fields; `sensing_mode` and
    `vision` set the sensing switches, `predictor` the deck predictor) applied on top."""
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is not one of {', '.join(PRESETS)}")
    mode = overrides.pop("sensing_mode", None)
    vision = overrides.pop("vision", None)
    predictor = overrides.pop("predictor", None)
    sensing = overrides.pop("sensing", None) or SensingConfig(
        mode="realistic" if name == "realistic" else "perfect")
    if mode is not None:
        sensing = dataclasses.replace(sensing, mode=mode)
    if vision is not None:
        sensing = dataclasses.replace(sensing, vision=vision)
    prediction = overrides.pop("prediction", None) or DeckPredictionConfig(
        predictor=REALISTIC_PREDICTOR if name == "realistic" else "oracle")
    if predictor is not None:
        prediction = dataclasses.replace(prediction, predictor=predictor)
    return LandingConfig(sensing=sensing, prediction=prediction, **overrides)
