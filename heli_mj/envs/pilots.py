"""The pilots `DeckLanding-v0` puts in the loop, one per action mode.

- `RotorPilot` ("rotor" mode): holds the rotor inputs (a, b, T_M, T_T) the policy set.
- `OffsetLandingPilot` ("reference" mode): the thesis's landing pilot (phase machine of
  6.2.3, MPC plans, cascade of 4.3.6) with the policy's offsets added to the translational
  reference the cascade follows; zero offsets fly the thesis landing unchanged.
"""

from __future__ import annotations

import numpy as np

from heli_mj.missions.free_flight import TrajectoryPilot
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.missions.landing_pilot import LandingPilot
from heli_mj.model.params import HeliParams
from heli_mj.model.trim import trim
from heli_mj.sim.loop import BasePilot
from heli_mj.sim.observation import Observation
from heli_mj.world.deck import DeckMotion


class RotorPilot(BasePilot):
    """Rotor inputs set from outside (`u`, starting at the trim of eq. 4.41-4.43), held over
    each control tick."""

    phase = "rotor"

    def __init__(self, params: HeliParams, cfg: LandingConfig, deck: DeckMotion, dt: float,
                 predicted=None):
        self.u = trim(params).u0.astype(float)

    def command(self, obs: Observation) -> np.ndarray:
        return self.u


class OffsetLandingPilot(LandingPilot):
    """`LandingPilot` tracking its plan's reference plus `offset_position` (m) and
    `offset_velocity` (m/s), NED, set by `set_offset`; the acceleration feed-forward is the
    plan's."""

    def __init__(self, params: HeliParams, cfg: LandingConfig, deck: DeckMotion, dt: float,
                 predicted=None):
        super().__init__(params, cfg, deck, dt, predicted=predicted)
        self.offset_position = np.zeros(3)
        self.offset_velocity = np.zeros(3)
        self._offset = False
        # the cascade tracking the current plan's reference, offset
        self._track = TrajectoryPilot(self.cascade, self._offset_reference)

    def set_offset(self, position: np.ndarray, velocity: np.ndarray) -> None:
        self.offset_position[:] = position
        self.offset_velocity[:] = velocity
        self._offset = bool(np.any(self.offset_position) or np.any(self.offset_velocity))

    def _offset_reference(self, t: float):
        pos, vel, acc = self.ref_fn(t)
        if not self._offset:  # the plan's own reference, to the bit
            return pos, vel, acc
        return pos + self.offset_position, vel + self.offset_velocity, acc
