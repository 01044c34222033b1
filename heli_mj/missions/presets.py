"""Named landing configurations: small sets of switches over `LandingConfig`, not forks.

- "thesis": everything the thesis assumes (7.1): the pilot reads the exact state, the deck's
  motion is known ahead (the deck oracle), no air or actuator effects. `LandingConfig()`.
- "realistic": the pilot flies on an EKF's estimate from an IMU, GNSS, RTK, heading, a laser
  altimeter, weight-on-skids and the tag camera model, and plans on the `ar` deck predictor fed
  the ship data link (no deck oracle), choosing the landing moment under its uncertainty with
  go-arounds; receding replanning, 120 s of run for the attempts. (The EKF's own deck
  reference is still the deck motion; air and actuator effects are not part of it yet.)
"""

from __future__ import annotations

import dataclasses

from heli_mj.errors import ConfigError
from heli_mj.estimation.onboard import SensingConfig
from heli_mj.missions.landing_config import DeckPredictionConfig, LandingConfig

PRESETS = ("thesis", "realistic")
REALISTIC_PREDICTOR = "ar"  # the deck predictor of the realistic preset (measured better)
# the realistic preset's landing settings besides sensing and prediction: receding replanning
# (it re-targets t_m from each new prediction) and time for go-arounds
REALISTIC_LANDING = {"planner": "receding", "max_time": 120.0}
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
    if name == "realistic":
        overrides = {**REALISTIC_LANDING, **overrides}
    return LandingConfig(sensing=sensing, prediction=prediction, **overrides)
