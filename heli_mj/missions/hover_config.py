"""The settings of a station-keeping run (`HoverConfig`, `heli_mj.missions.hover`), declared
once with their help, allowed values and flags. Plain data: importing this imports no mujoco,
so the command line can be built without loading the simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

from heli_mj.control.cascade import CascadeConfig, cascade_for
from heli_mj.errors import ConfigError
from heli_mj.model.actuators import ActuatorsConfig
from heli_mj.settings import check_settings, setting
from heli_mj.world.air_config import AirConfig

GOAL_RMS_M = 0.3  # moderate turbulence, 10 m/s wind over deck (issue 14)


@dataclass(frozen=True)
class HoverConfig:
    """One station-keeping run."""

    height: float = setting(2.0, "hold point above the deck's mean position (CG), m",
                            flag="--height", lo=1.0, hi=100.0)
    duration: float = setting(60.0, "measured time after the settling, s", flag="--duration",
                              lo=0.0, hi=3600.0, open_lo=True)
    settle_s: float = setting(10.0, "left out of the statistics at the start, s",
                              flag="--settle", lo=0.0, hi=600.0)
    seed: int = setting(0, "seed of the turbulence", flag="--seed", lo=0)
    control_every: int = setting(4, "physics steps per control tick (4: 250 Hz)", lo=1, hi=100)
    deck_scale: float = setting(1.0, "deck motion amplitude, times eq. 6.1's",
                                flag="--deck-scale", lo=0.0, hi=2.0)
    offset: tuple = setting((0.0, 0.0, 0.0), "start this far from the hold point, NED m",
                            lo=-3.0, hi=3.0)
    air: AirConfig = field(default_factory=AirConfig)
    actuators: ActuatorsConfig = field(default_factory=ActuatorsConfig)
    # None: the landing's cascade with ideal actuators, the redesigned one with realistic
    cascade: CascadeConfig | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.offset, tuple | list) or len(self.offset) != 3:
            raise ConfigError(f"HoverConfig.offset={self.offset!r}: needs three numbers (NED)")
        check_settings(self)

    @property
    def cascade_config(self) -> CascadeConfig:
        if self.cascade is not None:
            return self.cascade
        return cascade_for(self.actuators.realistic)
