"""Station keeping over the pad (beyond the thesis): the cascade holds a point `height` metres
above the deck's mean position in the air of `AirConfig` (wind over deck, airwake, turbulence,
ground effect, rotor inflow) through the actuators of `ActuatorsConfig`, and the run reports
how well it held: position error RMS and maximum, and how much of the inputs it used.

A small composition of scene + deck + pilot + air + loop (no copy of the loop). The helicopter
starts trimmed at the hold point (or `offset` from it); the statistics leave out the first
`settle_s` seconds, in which the integrator takes up the mean wind's drag.
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj.control.cascade import CascadeController
from heli_mj.missions.free_flight import TrajectoryPilot
from heli_mj.missions.hover_config import GOAL_RMS_M, HoverConfig
from heli_mj.missions.landing_pilot import deck_mean
from heli_mj.model.actuators import ActuatorConfig
from heli_mj.model.params import HeliParams
from heli_mj.model.state import EUL, POS
from heli_mj.model.trim import trim
from heli_mj.serde import config_to_dict
from heli_mj.sim.air import AirLoop
from heli_mj.sim.loop import Simulation, TickBlock
from heli_mj.sim.scene import Scene, SceneConfig
from heli_mj.world.deck import SinusoidDeck

__all__ = ["GOAL_RMS_M", "HoverConfig", "hover"]
DIVERGED_M = 5.0  # a position error beyond this ends the run as diverged
DIVERGED_TILT_DEG = 60.0


class _HoverWatch:
    """Block observer: the truth and the inputs at every tick (needs no per-step sensors)."""

    def __init__(self, hold: np.ndarray, t0: float, air: AirLoop):
        self.hold, self.t0, self.air = hold, t0, air
        self.err: list[np.ndarray] = []
        self.cmd: list[np.ndarray] = []
        self.applied: list[np.ndarray] = []
        self.diverged = ""

    def needs_steps(self, sim: Simulation, n: int) -> bool:
        return False

    def observe_block(self, sim: Simulation, block: TickBlock) -> None:
        x = sim.tick_x
        e = x[POS] - self.hold
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(x[EUL][0])
                                                   * math.cos(x[EUL][1])))))
        if not np.all(np.isfinite(e)) or np.linalg.norm(e) > DIVERGED_M \
                or tilt > DIVERGED_TILT_DEG:
            self.diverged = (f"at t = {sim.tick_t:.2f} s: position error "
                             f"{float(np.linalg.norm(e)):.2f} m, tilt {tilt:.1f} deg")
            sim.request_stop("diverged")
            return
        if sim.tick_t + 1e-9 < self.t0:
            return
        self.err.append(e)
        self.cmd.append(sim.u.copy())
        a = self.air.last_applied
        self.applied.append(sim.u.copy() if a is None else a.copy())


class _AccelerometerPilot(TrajectoryPilot):
    """The hover's pilot with the cascade's thrust observer on: the hover flies on perfect
    sensing (no IMU reading), so the observer reads the scene's accelerometer itself (exact,
    body z in FRD) at each tick."""

    def __init__(self, cascade: CascadeController, trajectory, scene: Scene):
        super().__init__(cascade, trajectory)
        m = scene.model
        self._sd = scene.data.sensordata
        self._z = int(m.sensor_adr[m.sensor("imu_accel").id]) + 2  # FLU z = -FRD z

    def specific_force_z(self, obs) -> float:
        return -float(self._sd[self._z])


def hover(cfg: HoverConfig | None = None, params: HeliParams | None = None,
          observer_actuators: ActuatorConfig | None = None) -> dict:
    """Fly one station-keeping run; returns its figures (see the module docstring).
    `observer_actuators`: the servos the cascade's thrust observer assumes (default: the
    run's own; another delay than the run's measures its margin, tools/delay_margin_mujoco.py)."""
    cfg = cfg or HoverConfig()
    params = params or HeliParams()
    observer = cfg.cascade_config.thrust_observer_hz > 0.0
    scene = Scene(params, SceneConfig(flight_sensors=observer))
    deck = SinusoidDeck(scale=cfg.deck_scale)
    dt = scene.timestep * cfg.control_every
    hold = deck_mean(deck) + np.array([0.0, 0.0, -cfg.height])
    cascade = CascadeController(params, dt, cfg.cascade_config,
                                observer_actuators or cfg.actuators.build())
    target = lambda t: (hold, np.zeros(3), np.zeros(3))  # noqa: E731
    pilot = (_AccelerometerPilot(cascade, target, scene) if observer
             else TrajectoryPilot(cascade, target))
    air = AirLoop(scene, cfg.air, cfg.actuators, dt=dt, spot_ned=deck_mean(deck),
                  seed=cfg.seed)
    watch = _HoverWatch(hold, cfg.settle_s, air)
    sim = Simulation(scene, deck, pilot, control_every=cfg.control_every, observers=[watch],
                     air=air)
    x0 = trim(params).x0.copy()
    x0[POS] = hold + np.asarray(cfg.offset, dtype=float)
    sim.init_state(x0)
    sim.run(cfg.settle_s + cfg.duration)
    return _result(cfg, watch, air, sim.t)


def _result(cfg: HoverConfig, watch: _HoverWatch, air: AirLoop, t_end: float) -> dict:
    out: dict = {"config": config_to_dict(cfg), "t_end": t_end,
                 "diverged": bool(watch.diverged), "diverged_reason": watch.diverged or None,
                 "cascade": "realistic" if cfg.cascade_config.flap_lag > 0 else "thesis"}
    if watch.diverged or not watch.err:
        out.update(position_rms_m=None, position_max_m=None, goal_met=False)
        return out
    e = np.array(watch.err)
    dist = np.linalg.norm(e, axis=1)
    u = np.array(watch.applied)
    c = np.array(watch.cmd)
    lim = air.actuators
    sat = (np.isclose(u, lim.low) | np.isclose(u, lim.high)) & np.isfinite(lim.low)
    out.update(
        position_rms_m=float(np.sqrt(np.mean(dist**2))),
        position_max_m=float(dist.max()),
        position_rms_axes_m=np.sqrt(np.mean(e**2, axis=0)).tolist(),  # N, E, D
        inputs={
            "a_rms_deg": float(np.degrees(np.sqrt(np.mean(u[:, 0] ** 2)))),
            "b_rms_deg": float(np.degrees(np.sqrt(np.mean(u[:, 1] ** 2)))),
            "a_max_deg": float(np.degrees(np.abs(u[:, 0]).max())),
            "b_max_deg": float(np.degrees(np.abs(u[:, 1]).max())),
            "T_M_mean_N": float(u[:, 2].mean()), "T_M_std_N": float(u[:, 2].std()),
            "T_M_range_N": [float(u[:, 2].min()), float(u[:, 2].max())],
            "T_T_mean_N": float(u[:, 3].mean()), "T_T_std_N": float(u[:, 3].std()),
            "T_T_range_N": [float(u[:, 3].min()), float(u[:, 3].max())],
            "saturated_share": [float(v) for v in sat.mean(axis=0)],  # a, b, T_M, T_T
            "command_minus_applied_rms": np.sqrt(np.mean((c - u) ** 2, axis=0)).tolist(),
        },
        samples=int(len(e)),
    )
    out["goal_met"] = bool(out["position_rms_m"] <= GOAL_RMS_M)
    return out

