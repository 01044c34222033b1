"""The air and the actuators in the loop: one object the loop asks once per control tick.

At each tick, from the truth at the tick's start (the state in the thesis's frames and the
deck's pose in MuJoCo), `AirLoop.tick` turns the pilot's command into the rotor inputs the
helicopter receives and the drag on its fuselage, both held over the tick's physics steps:

    command -> actuators (delay, saturation, rate limits, flapping lag; model.actuators)
            -> rotor in moving air (flap-back, thrust with inflow; model.rotor_inflow)
            -> ground effect of the deck on the main rotor (model.ground_effect)
            -> rotor inputs (a, b, T_M, T_T)

The air's velocity at a point p (NED) is the mean wind over deck, reshaped by the hangar's
airwake at p relative to the landing spot (world.airwake), plus turbulence (world.turbulence):
the ambient Dryden field of the chosen level (MIL-F-8785C, with W20 read from the wind over
deck: `world.turbulence.ambient_w20`, moderate W20 = U), and the wake's own,
a second field with W20 = the wind over deck U (sigma_u = 0.2 U at deck height: the intensity
the ship's wind carries), scaled by (kappa - 1) where kappa is the airwake's intensity factor
at p. (Multiplying the ambient level by kappa instead would put 7-8 m/s RMS of moderate
turbulence at the hover point over the spot, where the wake's mean wind is 3 m/s in a 10 m/s
wind over deck.) It is evaluated at the main rotor's hub (for the rotor) and at the centre of
gravity (for the fuselage's drag, eq. 2.24, from the air-relative velocity).

The rotor is the X-Cell-class rotor of `RotorAero` with the stabiliser bar's flap-back gain
0.2 (Gavrilets et al.), the same flybar whose Lock number sets the flapping lag. A gust of the
caller (`heli_mj.world.wind`, eq. 5.12-5.13) adds to the air at both points. The ship steams
north (ship axes = NED), the simulation flying relative to its steady cruise (the wind over
deck is the relative wind).

Ground effect: the hub's distance to the deck is measured by MuJoCo's ray test from the hub
along minus the deck's normal against the deck geom alone (`mujoco.mju_rayGeom`, the primitive
of `mj_ray`, so that the pad's painted markings and the hull do not count), so it follows the
moving, tilting deck; a hub that is not over the deck feels no ground effect.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from heli_mj.model.actuators import Actuators, ActuatorsConfig
from heli_mj.model.dynamics import drag_force, rotation
from heli_mj.model.ground_effect import GroundEffect
from heli_mj.model.rotor_inflow import RotorAero, RotorInflow
from heli_mj.model.state import EUL, POS, RATE, VEL
from heli_mj.sim import frames
from heli_mj.sim.scene import Scene
from heli_mj.world.air_config import AirConfig
from heli_mj.world.airwake import Airwake, WindOverDeck
from heli_mj.world.deck import DeckState
from heli_mj.world.turbulence import Turbulence, ambient_w20

TURBULENCE_DT = 0.01  # s, the turbulence generator's own clock (interpolated between samples)
FLYBAR_FLAPBACK = 0.2  # flap-back gain of the X-Cell's stabiliser-bar rotor (Gavrilets et al.)


class AirLoop:
    """Air and actuators between the pilot and the rotor (see the module docstring).

    `spot_ned` is the landing spot's mean position (the ship's origin for the airwake);
    `dt` the control tick (s), at which the actuators run; `seed` the turbulence's."""

    def __init__(self, scene: Scene, air: AirConfig | None = None,
                 actuators: ActuatorsConfig | None = None, *, dt: float,
                 spot_ned: np.ndarray | None = None, seed: int = 0,
                 rotor: RotorAero | None = None):
        self.scene = scene
        self.air = air or AirConfig()
        self.actuators_config = actuators or ActuatorsConfig()
        self.rotor = rotor or RotorAero(flapback_gain=FLYBAR_FLAPBACK)
        self.params = scene.params
        self.dt = float(dt)
        self.spot = np.zeros(3) if spot_ned is None else np.asarray(spot_ned, dtype=float)
        a = self.air
        self.wod = WindOverDeck.relative(a.wind_over_deck, a.wind_direction)
        self._mean = self.wod.velocity_ned
        self.airwake = (Airwake(self.wod) if a.airwake == "on" and a.wind_over_deck > 0
                        else None)
        heading = math.atan2(self._mean[1], self._mean[0]) if a.wind_over_deck > 0 else 0.0
        self.turbulence = (Turbulence(a.turbulence, seed, TURBULENCE_DT,
                                      w20=ambient_w20(a.turbulence, a.wind_over_deck),
                                      spectrum=a.spectrum, wind_heading=heading)
                           if a.turbulence != "none" else None)
        # the wake's own turbulence (scaled by kappa - 1 where the wake raises it)
        self.wake_turbulence = (Turbulence("moderate", seed + 7919, TURBULENCE_DT,
                                           w20=a.wind_over_deck, spectrum=a.spectrum,
                                           wind_heading=heading)
                                if self.airwake is not None and a.turbulence != "none"
                                else None)
        self.inflow = RotorInflow(self.rotor, enabled=a.rotor_inflow == "on")
        self.ground = GroundEffect(self.rotor.radius, enabled=a.ground_effect == "on")
        self.actuators = Actuators(self.actuators_config.build(self.rotor), self.dt)
        self._act_started = False
        self._r_hub = self.params.p_main  # hub in body FRD (Table 2.1)
        # what the last tick applied (for logs and tests)
        self.last_applied: np.ndarray | None = None  # after the actuators
        self.last_rotor: np.ndarray | None = None  # what the rotor delivered
        self.last_air_cg = np.zeros(3)
        self.last_air_hub = np.zeros(3)
        self.last_hub_height = math.inf
        self.last_thrust_ratio = 1.0

    # -- the air -------------------------------------------------------------------------
    def _mean_at(self, p_ned: np.ndarray) -> tuple[np.ndarray, float]:
        if self.airwake is None:
            return self._mean, 1.0
        s = self.airwake.velocity(p_ned - self.spot)  # ship axes = NED (heading north)
        return s.mean_wind, s.turbulence_scale

    def mean_field(self, points_ned: np.ndarray) -> np.ndarray:
        """(n, 3) NED m/s: the mean air at each point (the wind over deck reshaped by the
        airwake), without the turbulence (what the video and the MCAP scene draw)."""
        pts = np.asarray(points_ned, dtype=float).reshape(-1, 3)
        return np.array([self._mean_at(p)[0] for p in pts]).reshape(-1, 3)

    def air_velocity(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(air velocity at the hub, at the centre of gravity), NED m/s."""
        R = rotation(x[EUL])
        hub = x[POS] + R @ self._r_hub
        v_hub = x[VEL] + R @ np.cross(x[RATE], self._r_hub)
        m_hub, k_hub = self._mean_at(hub)
        m_cg, k_cg = self._mean_at(x[POS])
        if self.turbulence is None:
            return m_hub, m_cg
        height = -float((hub - self.spot)[2])  # above the deck's mean plane
        airspeed = float(np.linalg.norm(m_hub - v_hub))
        w = self.turbulence.velocity(t, height, airspeed)
        if self.wake_turbulence is None:
            return m_hub + w, m_cg + w
        ww = self.wake_turbulence.velocity(t, height, airspeed)
        return m_hub + w + (k_hub - 1.0) * ww, m_cg + w + (k_cg - 1.0) * ww

    def hub_height(self, x: np.ndarray, ds: DeckState) -> float:
        """The hub's distance to the deck along the deck's normal (m), by MuJoCo's ray test
        against the deck geom; inf when the ray misses the deck."""
        sc = self.scene
        m, d = sc.model, sc.data
        mujoco.mj_kinematics(m, d)  # the deck's pose prescribed at this tick
        g = sc.deck_geom
        hub = x[POS] + rotation(x[EUL]) @ self._r_hub
        pnt = frames.vec_to_mj(hub).astype(float)
        vec = -frames.vec_to_mj(ds.normal_up).astype(float)
        dist = mujoco.mju_rayGeom(d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g], pnt, vec,
                                  int(m.geom_type[g]))
        return math.inf if dist < 0 else float(dist)

    # -- one tick --------------------------------------------------------------------------
    def tick(self, t: float, x: np.ndarray, u_cmd: np.ndarray | None, ds: DeckState,
             gust_ned: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray]:
        """(rotor inputs to apply or None for rotors off, drag force on the fuselage NED)."""
        v_hub_air, v_cg_air = self.air_velocity(t, x)
        if gust_ned is not None:
            v_hub_air = v_hub_air + gust_ned
            v_cg_air = v_cg_air + gust_ned
        self.last_air_hub, self.last_air_cg = v_hub_air, v_cg_air
        drag = drag_force(self.params, x[VEL], v_cg_air)  # eq. 2.24, air-relative
        if u_cmd is None:
            self.last_applied = self.last_rotor = None
            return None, drag
        if not self._act_started:  # servos and rotor at rest at the first command
            self.actuators.reset(u_cmd)
            self._act_started = True
        u = self.actuators.step(u_cmd)
        self.last_applied = u
        R = rotation(x[EUL])
        if self.inflow.enabled or self.ground.enabled:
            v_hub = x[VEL] + R @ np.cross(x[RATE], self._r_hub)
            rel_body = R.T @ (v_hub - v_hub_air)  # hub through the air, body FRD
            u = self.inflow(u, rel_body)
            if self.ground.enabled:
                z = self.hub_height(x, ds)
                vi = self.rotor.hover_induced_velocity(max(u[2], 1e-9))
                # forward speed over the induced velocity (Cheeseman-Bennett's V / v_i)
                ratio = self.ground.ratio(z, math.hypot(rel_body[0], rel_body[1]) / vi)
                self.last_hub_height, self.last_thrust_ratio = z, ratio
                u = u.copy()
                u[2] *= ratio
        self.last_rotor = u
        return u, drag


def air_loop(cfg, scene: Scene, spot_ned: np.ndarray, dt: float) -> AirLoop | None:
    """The `AirLoop` of a run's config (any object with `air`, `actuators` and `seed`, e.g. a
    `LandingConfig`), or None when the air is still and the actuators ideal: the loop is then
    the thesis's, bit for bit."""
    if cfg.air.still and not cfg.actuators.realistic:
        return None
    return AirLoop(scene, cfg.air, cfg.actuators, dt=dt, spot_ned=spot_ned, seed=cfg.seed)
