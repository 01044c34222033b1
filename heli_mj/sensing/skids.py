"""Weight-on-skids switches (kind "skids"), one per skid, as real helicopters carry.

Input: the normal contact force on each skid (N, >= 0), e.g. from MuJoCo `contact` or `touch`
sensors on the skid geoms, in the order of `names`. A switch's raw state is "force above
`threshold_n`"; the reported state follows the raw state only once it has held for
`debounce_s` (a debounced switch: contact chatter and single-step bounces do not toggle it).
Output value: a bool array, True = weight on that skid. Sampled at 500 Hz, no latency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.sensing.base import _EPS_T, DropoutConfig, Sensor


@dataclass(frozen=True)
class SkidsConfig:
    rate_hz: float = 500.0
    latency_s: float = 0.0
    threshold_n: float = 5.0
    debounce_s: float = 0.03
    names: tuple[str, ...] = ("skid_left", "skid_right")
    dropout: DropoutConfig = field(default_factory=DropoutConfig)

    def __post_init__(self) -> None:
        if self.threshold_n < 0 or self.debounce_s < 0:
            raise ConfigError(f"SkidsConfig: threshold_n and debounce_s must be >= 0, got "
                              f"{self.threshold_n!r}, {self.debounce_s!r}")


class WeightOnSkids(Sensor):
    """Debounced weight-on-skids switches. `sample(t, normal_forces)`."""

    kind = "skids"

    def __init__(self, config: SkidsConfig | None = None, seed: int = 0):
        self.config = cfg = config or SkidsConfig()
        super().__init__(cfg.rate_hz, cfg.latency_s, cfg.dropout, seed)
        n = len(cfg.names)
        self.state = np.zeros(n, dtype=bool)
        self._since = np.full(n, np.nan)  # when the raw state started to differ

    def _measure(self, t, normal_forces):
        # per switch, in floats (two switches: numpy's per-call cost would dominate); the
        # arrays rebuilt only when a switch's state or its pending change moved
        thr = self.config.threshold_n
        late = self.config.debounce_s - _EPS_T
        state = self.state.tolist()
        since = self._since.tolist()
        forces = (normal_forces if type(normal_forces) is list
                  else np.asarray(normal_forces, dtype=float).tolist())
        moved = False
        for i, f in enumerate(forces):
            raw = f > thr
            s = since[i]
            if raw == state[i]:
                if s == s:  # a pending change ends
                    since[i] = math.nan
                    moved = True
                continue
            moved = True
            if s != s:  # the raw state starts to differ
                since[i] = s = t
            if t - s >= late:  # held for the debounce time: the switch follows
                state[i] = raw
                since[i] = math.nan
        if moved:
            self.state = np.array(state, dtype=bool)
            self._since = np.array(since)
        return np.array(state, dtype=bool), None
