"""A disturbance observer on the collective (beyond the thesis): the thrust the rotor really
delivers, measured by the accelerometer, against the thrust commanded.

The cascade (4.3.6) maps its collective T_M straight to the rotor's thrust, as the thesis's
rotor model does (eq. 2.20). A real rotor at a fixed collective pitch delivers more or less
than that as the air moves through it: in the wind over a tilted deck, with the airwake's up-
and downwash and in ground effect, the thrust at one pitch moves by tens of newtons (measured
in a realistic_air landing: 24-32 N commanded, 70-75 N delivered, 0.1-0.3 s before t_m), and the
height loop follows its reference by +-10 cm at the landing moment. The accelerometer sees the
thrust directly: the specific force along the body's z axis is f_z = -(T + X_z) / m (T the
main rotor's thrust along the shaft, X_z the fuselage's drag on that axis, FRD, so a
hovering helicopter reads f_z = -g). The observer low-passes

    d = -m f_z - T_applied,

where T_applied is what the pilot's own copy of its actuators (the servos' delay, rate limit and
range: `heli_mj.model.actuators`, the same configuration the servos are built from) made of its
past commands over the tick the reading covers, and subtracts d from the next commands, so the
rotor delivers what the cascade asked for up to the observer's bandwidth (a first-order low
pass of `bandwidth_hz`, discretized exactly at the control tick). Everything the linear loop
does not model and that pushes along the shaft (inflow, ground effect, vertical drag, a mass
error) is lumped into d. The estimate is held while the skids carry weight (the accelerometer
then also reads the deck's push) and clamped to +-`limit` N.

With `bandwidth_hz` = 0 there is no observer (the thesis's and the other presets' cascade)."""

from __future__ import annotations

import math

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.model.actuators import ActuatorConfig, Actuators
from heli_mj.model.params import HeliParams


class ThrustObserver:
    """See the module docstring. `update(f_z, hold)` once per tick with the newest
    accelerometer reading (m/s^2, body z, FRD; None: no reading), before `command(u)` turns the
    cascade's inputs (a, b, T_M, T_T) into the ones sent."""

    def __init__(self, params: HeliParams, dt: float, bandwidth_hz: float,
                 actuators: ActuatorConfig | None = None, limit: float = 60.0,
                 T_M_limits: tuple = (0.0, 250.0)):
        if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0.0):
            raise ConfigError(f"thrust observer bandwidth_hz={bandwidth_hz!r} must be > 0 Hz")
        if not (math.isfinite(limit) and limit > 0.0):
            raise ConfigError(f"thrust observer limit={limit!r} must be > 0 N")
        self.m = float(params.m)
        self.dt = float(dt)
        # y_{k+1} = y_k + alpha (u_k - y_k): 1 / (s / w + 1) with a zero-order hold
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * bandwidth_hz * self.dt)
        self.limit = float(limit)
        self.T_M_limits = (float(T_M_limits[0]), float(T_M_limits[1]))
        self.model = Actuators(actuators or ActuatorConfig(), self.dt)
        self.reset()

    def reset(self) -> None:
        self.d = 0.0  # N, the thrust delivered beyond the commanded
        self._applied: float | None = None  # T_M the model actuators applied over the last tick
        self._started = False

    def update(self, specific_force_z: float | None, hold: bool = False) -> None:
        """One accelerometer reading of the tick just flown (body z, m/s^2, FRD)."""
        if specific_force_z is None or hold or self._applied is None:
            return
        measured = -self.m * float(specific_force_z)
        d = self.d + self.alpha * (measured - self._applied - self.d)
        self.d = min(max(d, -self.limit), self.limit)

    def command(self, u: np.ndarray) -> np.ndarray:
        """The inputs to send: u with its collective less the estimate (within T_M_limits);
        the model actuators step on them."""
        u = np.array(u, dtype=float)
        lo, hi = self.T_M_limits
        u[2] = min(max(float(u[2]) - self.d, lo), hi)
        if not self._started:  # the servos at rest at the first command, as the real ones
            self.model.reset(u)
            self._started = True
        self._applied = float(self.model.step(u)[2])
        return u
