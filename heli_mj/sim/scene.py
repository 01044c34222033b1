"""Build the MuJoCo scene from the MJCF assets and HeliParams; cached ids and state access.

The only module besides `frames` that imports mujoco for physics; every conversion between
MuJoCo's and the thesis's frames goes through `heli_mj.sim.frames`.

From the scene file come geometry, contacts, actuators (with their control ranges), the
timestep (unless `SceneConfig.timestep` overrides it) and the `hover` keyframe; from HeliParams
come the helicopter's mass, inertia, rotor-site positions and gravity. The keyframe is the trim
of the default parameters: with other parameters it is not re-solved.

From `SceneConfig.gear` (heli_mj.sim.gear_config) come the landing gear and the deck's
friction (`build_gear`): the rigid gear is the scene file's skids, untouched; the compliant
gear puts each skid on a slide joint whose stiffness and damping come from the static
deflection, the damping ratio and the helicopter's mass, and adds the joints to the keyframes.
With a deck friction other than the scene file's (and on the compliant gear) the deck geom
gets the contact priority, so that its friction is the contact's.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from heli_mj import ASSETS_DIR
from heli_mj.errors import ConfigError
from heli_mj.model.dynamics import cross
from heli_mj.model.params import HeliParams
from heli_mj.model.rotor import rotor_wrench_floats
from heli_mj.sim import frames
from heli_mj.sim.gear_config import DEFAULT_DECK_FRICTION, GearConfig
from heli_mj.world.deck import DeckState

ROTOR_ACTUATORS = ("main_fx", "main_fy", "main_fz", "main_mx", "main_my", "main_mz", "tail_fy")
SKID_GEOMS = ("skid_left", "skid_right")
TAIL_GEOMS = ("tail_boom", "tail_rotor_disc")
_QPOS_SIZE = {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4}
_QVEL_SIZE = {mujoco.mjtJoint.mjJNT_FREE: 6, mujoco.mjtJoint.mjJNT_BALL: 3}


@dataclass(frozen=True)
class SceneConfig:
    """Which scene file to build, and an optional timestep override.

    timestep: None (the default) keeps the scene file's `<option timestep>` (1 ms in
    assets/scene.xml: the skid contacts' solref of 4 ms needs >= 2 steps per time constant).
    A value in seconds replaces it; that is the caller's explicit choice, never a silent one.
    scene_file: a file under the assets folder.
    gear: the landing gear (rigid or compliant) and the deck's friction.
    """

    timestep: float | None = None
    scene_file: str = "scene.xml"
    # the onboard sensors (`add_flight_sensors`); off by default, so a run on perfect state
    # computes no sensor it does not read
    flight_sensors: bool = False
    altimeter_body: tuple[float, float, float] = (0.0, 0.0, 0.1)  # FRD (m)
    gear: GearConfig = GearConfig()

    def __post_init__(self) -> None:
        t = self.timestep
        if t is not None and (isinstance(t, bool) or not isinstance(t, int | float)
                              or not math.isfinite(t) or t <= 0):
            raise ConfigError(f"SceneConfig.timestep={t!r}: must be None (the scene file's "
                              "timestep) or a finite number of seconds > 0")


FLIGHT_SENSORS = ("imu_gyro", "imu_accel", "altimeter_range")


def add_flight_sensors(spec: mujoco.MjSpec, altimeter_body=(0.0, 0.0, 0.1)) -> None:
    """The onboard sensors, added to the model's spec: MuJoCo's `gyro` and `accelerometer` at
    the `imu` site (body FLU axes, so contact shocks and the rotor wrench show in them) and a
    `rangefinder` along -z (FLU, i.e. down) from an `altimeter` site at `altimeter_body`
    (FRD, m). The skid contact sensors of the scene file serve as weight-on-skids."""
    heli = spec.body("heli")
    heli.add_site(name="altimeter", pos=frames.body_to_flu(altimeter_body), size=[0.005],
                  zaxis=[0.0, 0.0, -1.0])
    site = mujoco.mjtObj.mjOBJ_SITE
    for name, kind, obj in (("imu_gyro", mujoco.mjtSensor.mjSENS_GYRO, "imu"),
                            ("imu_accel", mujoco.mjtSensor.mjSENS_ACCELEROMETER, "imu"),
                            ("altimeter_range", mujoco.mjtSensor.mjSENS_RANGEFINDER,
                             "altimeter")):
        sens = spec.add_sensor(name=name, type=kind, objtype=site, objname=obj)
        if kind == mujoco.mjtSensor.mjSENS_RANGEFINDER:
            sens.intprm[0] = 1  # data: the distance


def build_gear(spec: mujoco.MjSpec, gear: GearConfig, mass: float, g: float) -> None:
    """The landing gear of `gear` and the deck's friction, in the model's spec (see the
    module's text). The rigid gear leaves the scene file's skids as they are. The compliant
    gear moves each skid geom and its corner sites onto a body of its own, `<skid>_gear`,
    whose frame is the fuselage's (at rest every point is where the rigid gear has it), on a
    slide joint `<skid>_gear` along body z (FLU, up = compression): spring k and damper c of
    `GearConfig` (the thesis has no gear: a spring-damper per skid, k = m g / (2 delta),
    c = 2 zeta sqrt(k m / 2)), the skid's inertia along the joint as the joint's armature,
    a stroke limit, and a `jointpos` sensor `gear_<skid>` (appended after the scene file's
    sensors). The skid body's own mass is negligible (1 mg, taken off the fuselage's); the
    armature has no weight and no coupling to the fuselage, so with no contact the joint
    stays at its rest and the rotor model acts on the fuselage alone. Keyframes get the
    joints at rest."""
    if gear.compliant:
        old = _joint_layout(spec)
        k, c = gear.stiffness(mass, g), gear.damping(mass, g)
        heli = spec.body("heli")
        for skid, corners in zip(SKID_GEOMS, _SKID_CORNERS, strict=True):
            body = heli.add_body(name=f"{skid}_gear")
            # inertial frame at the body's origin, the helicopter's CG (Scene.point_velocity_ned
            # takes a body's velocity at its frame origin), its mass taken off the fuselage's:
            # the helicopter's mass, CG and inertia stay HeliParams'
            body.mass, body.inertia = _SKID_MASS, [_SKID_INERTIA] * 3
            body.ipos = [0.0, 0.0, 0.0]
            body.explicitinertial = True
            heli.mass = heli.mass - _SKID_MASS
            heli.inertia = [v - _SKID_INERTIA for v in heli.inertia]
            j = body.add_joint(name=f"{skid}_gear", type=mujoco.mjtJoint.mjJNT_SLIDE,
                               axis=[0.0, 0.0, 1.0])
            # linear spring and damper (the first of MuJoCo's coefficients; the rest stay 0)
            j.stiffness = [k, *list(j.stiffness)[1:]]
            j.damping = [c, *list(j.damping)[1:]]
            j.armature = gear.skid_inertia_kg
            j.range = [-gear.stroke_m, gear.stroke_m]
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            _move(spec, spec.geom(skid), body.add_geom())
            for cn in corners:
                _move(spec, spec.site(cn), body.add_site())
            spec.add_sensor(name=f"gear_{skid}", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                            objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=j.name)
        _extend_keys(spec, old)
    deck = spec.geom("deck")
    if gear.deck_friction != DEFAULT_DECK_FRICTION or gear.compliant:
        deck.priority = 1  # the deck's contact parameters win over the helicopter geoms'
        deck.friction = [gear.deck_friction, deck.friction[1], deck.friction[2]]


_SKID_MASS, _SKID_INERTIA = 1e-6, 1e-9  # kg, kg m^2: negligible, but MuJoCo needs > 0
# each skid's corner sites (assets/helicopter.xml)
_SKID_CORNERS = (("skid_corner_fl", "skid_corner_rl"), ("skid_corner_fr", "skid_corner_rr"))
_NOT_COPIED = frozenset(("alt", "classname", "compiler", "frame", "id", "info", "name",
                         "parent", "plugin", "signature", "userdata"))


def _move(spec: mujoco.MjSpec, src, dst) -> None:
    """Give `dst` (a new geom or site) every attribute of `src`, then delete `src`."""
    for attr in dir(src):
        if attr.startswith("_") or attr in _NOT_COPIED:
            continue
        v = getattr(src, attr)
        if callable(v):
            continue
        setattr(dst, attr, v)
    name = src.name
    spec.delete(src)
    dst.name = name


def _joint_layout(spec: mujoco.MjSpec) -> list[tuple[str, int, int]]:
    """(name, qpos size, qvel size) of every joint in the compiled model's order (the body
    tree depth first, each body's joints in order)."""
    out = []

    def walk(body) -> None:
        for j in body.joints:
            out.append((j.name, _QPOS_SIZE.get(j.type, 1), _QVEL_SIZE.get(j.type, 1)))
        for child in body.bodies:
            walk(child)

    walk(spec.worldbody)
    return out


def _extend_keys(spec: mujoco.MjSpec, old: list[tuple[str, int, int]]) -> None:
    """Keyframes written for the joints `old`: the joints added since at rest (0: the slide
    joints' reference position)."""
    new = _joint_layout(spec)
    for key in spec.keys:
        for attr, col in (("qpos", 1), ("qvel", 2)):
            vals = list(getattr(key, attr))
            if len(vals) != sum(o[col] for o in old):
                continue  # not given: MuJoCo's default
            at, parts = 0, {}
            for o in old:
                parts[o[0]] = vals[at:at + o[col]]
                at += o[col]
            setattr(key, attr, [v for n in new for v in parts.get(n[0], [0.0] * n[col])])


@dataclass(frozen=True)
class JudgeSensors:
    """Column indices of the touchdown judge's sensors (assets/scene.xml) in
    `MjData.sensordata`, for the helicopter collision geoms `geom_names` (G of them):

    found (G,): each geom's number of contacts with the deck; normal (G, C): the contact-frame
    normal force of each of its C reported contacts (0 where there is none); corner_z (4,):
    the skid corners' heights above the deck plane; footprint (3,): the footprint centre in
    the deck frame (FLU); quat (4,): the helicopter's attitude relative to the deck (wxyz);
    clear_z, clear_margin: see below; gear (0 or 2,): the compliant gear's joint positions
    (each skid's compression, m), none for the rigid gear."""

    geom_names: tuple[str, ...]
    found: np.ndarray
    normal: np.ndarray
    corner_z: np.ndarray
    footprint: np.ndarray
    quat: np.ndarray
    # heights above the deck plane of points each within `clear_margin` of every point of a
    # collision geom: min(z - margin) bounds every helicopter geom's clearance from below
    clear_z: np.ndarray
    clear_margin: np.ndarray
    gear: np.ndarray

    # the same columns as indices for a step-by-column array: slices (views, no copy) where
    # the columns are evenly spaced, which they are in assets/scene.xml
    @property
    def found_ix(self):
        return _index(self.found)

    @property
    def normal_ix(self):
        return _index(self.normal.ravel())

    @property
    def corner_z_ix(self):
        return _index(self.corner_z)

    @property
    def footprint_xy_ix(self):
        return _index(self.footprint[0:2])

    @property
    def quat_ix(self):
        return _index(self.quat)

    @property
    def gear_ix(self):
        return _index(self.gear) if len(self.gear) else None

    @staticmethod
    def of(m: mujoco.MjModel) -> JudgeSensors | None:
        """The columns, or None if the scene file lacks the sensors."""
        try:
            adr = {n: int(m.sensor_adr[m.sensor(n).id])
                   for n in ("deck_footprint", "deck_heli_quat")}
            geoms, found, normal = [], [], []
            for g in SKID_GEOMS + TAIL_GEOMS:
                sid = m.sensor(f"contact_{g}").id
                a, dim = int(m.sensor_adr[sid]), int(m.sensor_dim[sid])
                geoms.append(g)
                found.append(a)
                # each reported contact is (found, normal force, two friction forces)
                normal.append([a + 1 + 4 * i for i in range(dim // 4)])
            corners = [int(m.sensor_adr[m.sensor(f"deck_skid_corner_{c}").id]) + 2
                       for c in ("fl", "fr", "rl", "rr")]
            tails = [int(m.sensor_adr[m.sensor(f"deck_{n}").id]) + 2
                     for n in ("tail_boom_root", "tail_boom_tip", "tail_rotor_centre")]
            skid_r = float(m.geom_size[m.geom(SKID_GEOMS[0]).id][0])
            boom_r = float(m.geom_size[m.geom("tail_boom").id][0])
            disc = m.geom_size[m.geom("tail_rotor_disc").id]
        except KeyError:
            return None
        gear = [int(m.sensor_adr[m.sensor(f"gear_{g}").id]) for g in SKID_GEOMS
                if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"gear_{g}") >= 0]
        fp, q = adr["deck_footprint"], adr["deck_heli_quat"]
        # a skid corner is its tube's axis end less one radius: the tube is within 2 r of it
        margins = [2.0 * skid_r] * 4 + [boom_r, boom_r, float(math.hypot(disc[0], disc[1]))]
        return JudgeSensors(tuple(geoms), np.array(found), np.array(normal), np.array(corners),
                            np.arange(fp, fp + 3), np.arange(q, q + 4),
                            np.array(corners + tails), np.array(margins),
                            np.array(gear, dtype=int))


def _index(cols: np.ndarray):
    """A slice selecting `cols` if they are evenly spaced and increasing, else the array."""
    c = np.asarray(cols, dtype=int)
    if len(c) == 1:
        return slice(int(c[0]), int(c[0]) + 1)
    step = int(c[1] - c[0])
    if step > 0 and np.all(np.diff(c) == step):
        return slice(int(c[0]), int(c[-1]) + 1, step)
    return c


def build_spec(params: HeliParams, config: SceneConfig) -> mujoco.MjSpec:
    """The scene file's spec with the helicopter's parameters, the timestep override, the
    flight sensors and the gear of `config` applied (not compiled)."""
    spec = mujoco.MjSpec.from_file(str(ASSETS_DIR / config.scene_file))
    p = params
    body = spec.body("heli")
    body.mass = p.m
    body.inertia = [p.Ixx, p.Iyy, p.Izz]
    body.ipos = [0.0, 0.0, 0.0]
    spec.site("main_rotor").pos = frames.body_to_flu(p.p_main)
    spec.site("tail_rotor").pos = frames.body_to_flu(p.p_tail)
    if config.timestep is not None:  # the caller's explicit override
        spec.option.timestep = config.timestep
    spec.option.gravity = [0.0, 0.0, -p.g]
    if config.flight_sensors:
        add_flight_sensors(spec, config.altimeter_body)
    build_gear(spec, config.gear, p.m, p.g)
    return spec


@lru_cache(maxsize=16)
def _compiled(params: HeliParams, config: SceneConfig) -> mujoco.MjModel:
    """`build_spec` compiled, once per parameter set and scene configuration in a process
    (every landing of a campaign builds a scene); each `Scene` works on its own copy."""
    return build_spec(params, config).compile()


class Scene:
    """MjModel + MjData with ids cached at construction (never looked up in the loop).

    `timestep` is the physics timestep in force (s): the scene file's, or the config's
    override.
    """

    def __init__(
        self,
        params: HeliParams | None = None,
        config: SceneConfig | None = None,
        spec_hook=None,
    ):
        self.params = params or HeliParams()
        self.config = config or SceneConfig()
        p = self.params
        if spec_hook is None:  # a copy of the model compiled once per process
            self.model = copy.copy(_compiled(p, self.config))
        else:  # e.g. tests adding a free box on the deck
            spec = build_spec(p, self.config)
            spec_hook(spec)
            self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.timestep = float(m.opt.timestep)
        self.heli_body = m.body("heli").id
        self.deck_body = m.body("deck").id
        self.heli_qadr = int(m.jnt_qposadr[m.joint("heli_root").id])
        self.heli_vadr = int(m.jnt_dofadr[m.joint("heli_root").id])
        self.deck_qadr = int(m.jnt_qposadr[m.joint("deck_root").id])
        self.deck_vadr = int(m.jnt_dofadr[m.joint("deck_root").id])
        self.ctrl_adr = np.array(
            [int(m.actuator_ctrladr[m.actuator(n).id]) if hasattr(m, "actuator_ctrladr")
             else m.actuator(n).id for n in ROTOR_ACTUATORS]
        )
        self._ctrl_ix = _index(self.ctrl_adr)  # a slice when the motors are in order
        self.skid_geoms = tuple(m.geom(n).id for n in SKID_GEOMS)
        self.tail_geoms = tuple(m.geom(n).id for n in TAIL_GEOMS)
        self.deck_geom = m.geom("deck").id
        self.geom_names = [m.geom(g).name for g in range(m.ngeom)]
        # the helicopter's bodies: the fuselage and (on either gear) the skid bodies
        self.heli_bodies = frozenset(b for b in range(m.nbody)
                                     if m.body_rootid[b] == self.heli_body)
        self.heli_geoms = tuple(
            g for g in range(m.ngeom)
            if m.geom_bodyid[g] in self.heli_bodies and m.geom_contype[g] != 0
        )
        gear = self.config.gear
        self.gear = gear
        # the compliant gear's joints (qpos addresses; empty for the rigid gear)
        self.gear_qadr = tuple(int(m.jnt_qposadr[m.joint(f"{n}_gear").id])
                               for n in SKID_GEOMS if gear.compliant)
        self.gear_stiffness = gear.stiffness(p.m, p.g) if gear.compliant else math.inf
        self.gear_damping = gear.damping(p.m, p.g) if gear.compliant else math.nan
        self.deck_mass = float(m.body_mass[self.deck_body])
        self.deck_inertia = np.array(m.body_inertia[self.deck_body])
        self._deck_I = tuple(self.deck_inertia.tolist())
        self._g = float(-m.opt.gravity[2])
        # skid bottom below the centre of gravity (FLU z of the lowest skid point)
        g = self.skid_geoms[0]
        self.skid_bottom_z = float(m.geom_pos[g][2] - m.geom_size[g][0])
        self.sensors = JudgeSensors.of(m)

    # -- the judge's sensors (scene.xml), read from one step's sensordata row -----------------
    def contact_forces(self, row: np.ndarray) -> dict[str, float]:
        """Normal force per helicopter geom touching the deck (N), from one sensordata row."""
        s = self.sensors
        if s is None:
            return {}
        out = {}
        for name, fc, cols in zip(s.geom_names, s.found.tolist(), s.normal.tolist(),
                                  strict=True):
            if row[fc] > 0:
                out[name] = float(sum(row[c] for c in cols))
        return out

    def skid_height(self, row: np.ndarray) -> float:
        """Lowest skid corner above the deck plane, along its normal (m), from one row."""
        s = self.sensors
        return math.nan if s is None else float(min(row[c] for c in s.corner_z.tolist()))

    # -- helicopter ----------------------------------------------------------
    def heli_state(self) -> np.ndarray:
        d = self.data
        return frames.state_from_mj(
            d.qpos[self.heli_qadr:self.heli_qadr + 7], d.qvel[self.heli_vadr:self.heli_vadr + 6]
        )

    def set_heli_state(self, x: np.ndarray) -> None:
        qpos, qvel = frames.state_to_mj(x)
        self.data.qpos[self.heli_qadr:self.heli_qadr + 7] = qpos
        self.data.qvel[self.heli_vadr:self.heli_vadr + 6] = qvel

    def heli_xdot(self, x: np.ndarray) -> np.ndarray:
        return frames.xdot_from_mj(x, self.data.qacc[self.heli_vadr:self.heli_vadr + 6])

    def apply_rotor(self, u: np.ndarray | None) -> None:
        """Rotor inputs (a, b, T_M, T_T) -> site-motor controls. None: rotors off."""
        if u is None:
            self.data.ctrl[self._ctrl_ix] = 0.0
            return
        a, b, T_M, T_T = u.tolist() if isinstance(u, np.ndarray) else u
        self.data.ctrl[self._ctrl_ix] = frames.rotor_ctrl_floats(
            rotor_wrench_floats(self.params, a, b, T_M, T_T))

    def apply_external_force(self, f_ned: np.ndarray | None) -> None:
        """An extra force at the helicopter's centre of gravity (e.g. gust drag)."""
        xf = self.data.xfrc_applied[self.heli_body]
        xf[:] = 0.0
        if f_ned is not None:
            xf[0:3] = frames.vec_to_mj(f_ned)

    # -- deck ------------------------------------------------------------------
    def prescribe_deck(self, ds: DeckState) -> None:
        """Set the deck's pose and velocity to the motion model and feed forward m a and
        I alpha + w x I w, so that the step carries it along the motion and contacts see its
        true velocity (a mocap body has zero velocity for contacts: MuJoCo manual, "mocap
        bodies")."""
        d = self.data
        qa, va = self.deck_qadr, self.deck_vadr
        qpos, qvel, alpha, acc = frames.deck_to_mj(ds)
        d.qpos[qa:qa + 7] = qpos
        d.qvel[va:va + 6] = qvel  # free joint: body-frame angular velocity
        # tau_b = I alpha_b + w_b x I w_b in the body frame, then rotated to the world
        Ix, Iy, Iz = self._deck_I
        wx, wy, wz = qvel[3], qvel[4], qvel[5]
        tx = Ix * alpha[0] + (Iz - Iy) * wy * wz
        ty = Iy * alpha[1] + (Ix - Iz) * wz * wx
        tz = Iz * alpha[2] + (Iy - Ix) * wx * wy
        # rotate by the unit quaternion (w, u): tau + 2 w (u x tau) + 2 u x (u x tau)
        qw, ux, uy, uz = qpos[3], qpos[4], qpos[5], qpos[6]
        cx, cy, cz = uy * tz - uz * ty, uz * tx - ux * tz, ux * ty - uy * tx
        tx, ty, tz = (tx + 2.0 * (qw * cx + uy * cz - uz * cy),
                      ty + 2.0 * (qw * cy + uz * cx - ux * cz),
                      tz + 2.0 * (qw * cz + ux * cy - uy * cx))
        m, g = self.deck_mass, self._g
        d.xfrc_applied[self.deck_body] = (m * acc[0], m * acc[1], m * (acc[2] + g), tx, ty, tz)

    def deck_pose_ned(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        qa = self.deck_qadr
        return frames.vec_to_ned(d.qpos[qa:qa + 3]), frames.quat_to_euler(d.qpos[qa + 3:qa + 7])

    # -- contacts ----------------------------------------------------------------
    def gear_deflection(self) -> np.ndarray:
        """Each skid's compression (m, > 0 pushed up into the fuselage); empty for the rigid
        gear."""
        return np.array([self.data.qpos[a] for a in self.gear_qadr])

    def heli_deck_contacts(self) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
        """(helicopter geom id, contact point NED, deck-normal force N, penetration) for each
        helicopter-deck contact. Valid after mj_step2 / mj_forward."""
        m, d = self.model, self.data
        out = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if g1 == self.deck_geom:
                hg = g2
            elif g2 == self.deck_geom:
                hg = g1
            else:
                continue
            if m.geom_bodyid[hg] not in self.heli_bodies:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            out.append((hg, frames.vec_to_ned(c.pos.copy()), float(f6[0]), float(c.dist)))
        return out

    def point_velocity_ned(self, body: int, p_ned: np.ndarray) -> np.ndarray:
        """World velocity (NED) of the material point of `body` at p_ned."""
        d = self.data
        v6 = np.zeros(6)
        # velocity of the body frame at its origin (world-aligned): rot then lin
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, body, v6, 0)
        p_mj = frames.vec_to_mj(p_ned)
        r = p_mj - d.xpos[body]
        v = v6[3:6] + cross(v6[0:3], r)
        return frames.vec_to_ned(v)
