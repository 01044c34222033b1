"""The MuJoCo scene and its frame boundary (heli_mj.sim.scene, heli_mj.sim.frames): MuJoCo equals
the analytic model, frames round-trip, trim holds, the contact geometry is the MJCF's, the
prescribed deck follows eq. 6.1 and carries a box."""

import mujoco
import numpy as np
import pytest

from heli_mj.model import dynamics, trim
from heli_mj.model.params import HeliParams
from heli_mj.sim import frames
from heli_mj.sim.loop import BasePilot, Simulation
from heli_mj.sim.scene import Scene
from heli_mj.world.deck import SinusoidDeck

P = HeliParams()


def test_mujoco_matches_analytic_model():
    sc = Scene(P)
    m, d = sc.model, sc.data
    rng = np.random.default_rng(42)
    for _ in range(60):
        x = np.zeros(12)
        x[0:3] = [rng.uniform(-5, 5), rng.uniform(-5, 5), -rng.uniform(4, 10)]
        x[3:6] = rng.uniform(-3, 3, 3)
        x[6:9] = np.radians(rng.uniform(-30, 30, 3))
        x[9:12] = rng.uniform(-1, 1, 3)
        u = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2),
                      rng.uniform(30, 130), rng.uniform(-2, 10)])
        sc.prescribe_deck(SinusoidDeck(scale=0.0).state(0.0))
        sc.set_heli_state(x)
        sc.apply_rotor(u)
        mujoco.mj_forward(m, d)
        assert d.ncon == 0
        xs = sc.heli_state()
        np.testing.assert_allclose(xs, x, atol=1e-12)
        xd_mj = sc.heli_xdot(xs)
        xd = dynamics.f(P, x, u)
        scale = np.maximum(np.abs(xd), 1.0)
        assert np.max(np.abs(xd_mj - xd) / scale) < 1e-8


def test_frames_roundtrip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.normal(size=12)
        x[6:9] = rng.uniform(-1.2, 1.2, 3)
        qpos, qvel = frames.state_to_mj(x)
        np.testing.assert_allclose(frames.state_from_mj(qpos, qvel), x, atol=1e-12)
    # NED down is MuJoCo -z; FRD right is MuJoCo body -y
    np.testing.assert_allclose(frames.vec_to_mj([1, 2, 3]), [1, -2, -3])


def test_trim_holds_in_mujoco():
    sc = Scene(P)
    t = trim.trim(P)
    x0 = t.x0.copy()
    x0[2] = -8.0
    sim = Simulation(sc, SinusoidDeck(scale=0.0), _Hold(t.u0))
    sim.init_state(x0)
    sim.run(1.0)
    x = sc.heli_state()
    assert np.abs(x[0:3] - x0[0:3]).max() < 1e-3
    assert np.degrees(np.abs(x[6:9] - x0[6:9])).max() < 0.01


class _Hold(BasePilot):
    phase = "hold"

    def __init__(self, u):
        self.u = u

    def command(self, obs):
        return self.u

    def reference(self):
        return None


def test_contact_geometry_matches_the_mjcf():
    """heli_mj/geometry.py (used by the planner, which cannot import mujoco) describes the
    MJCF's skids and tail rotor."""
    from heli_mj.model import geometry as G

    sc = Scene(P)
    m = sc.model
    for name in ("skid_left", "skid_right"):
        g = m.geom(name)
        radius, half_len = g.size[0], g.size[1]
        centre_frd = frames.body_to_frd(g.pos)
        assert half_len == pytest.approx(G.SKID_HALF_LENGTH, abs=1e-9)
        assert abs(centre_frd[1]) == pytest.approx(G.SKID_HALF_TRACK, abs=1e-9)
        assert centre_frd[2] + radius == pytest.approx(G.SKID_BOTTOM, abs=1e-9)
    assert sc.skid_bottom_z == pytest.approx(-G.SKID_BOTTOM, abs=1e-9)
    tr = m.geom("tail_rotor_disc")
    c = frames.body_to_frd(tr.pos)
    r = tr.size[0]
    np.testing.assert_allclose(G.TAIL_POINTS[0], c + [0, 0, r], atol=1e-9)  # lowest point
    np.testing.assert_allclose(G.TAIL_POINTS[1], c + [-r, 0, 0], atol=1e-9)  # rearmost point


def _box_hook(spec):
    b = spec.worldbody.add_body(name="box", pos=[0, 0, 5])
    b.add_freejoint()
    b.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], mass=1.0, contype=2,
               conaffinity=1, friction=[1, 0.01, 0.001], solref=[0.004, 1],
               solimp=[0.95, 0.99, 0.001, 0.5, 2])


def test_deck_follows_eq_6_1_and_carries_a_box():
    sc = Scene(P, spec_hook=_box_hook)
    m, d = sc.model, sc.data
    deck = SinusoidDeck(dt_pf=0.7)
    ds = deck.state(0.0)
    sc.prescribe_deck(ds)
    sc.set_heli_state(np.r_[20.0, 20.0, -10.0, np.zeros(9)])
    mujoco.mj_forward(m, d)
    jq = m.jnt_qposadr[m.body("box").jntadr[0]]
    jv = m.jnt_dofadr[m.body("box").jntadr[0]]
    local = np.array([1.0, 0.5, 0.1])  # deck frame (z-up), box resting on the top surface
    R = d.xmat[sc.deck_body].reshape(3, 3)
    d.qpos[jq:jq + 3] = d.xpos[sc.deck_body] + R @ local
    d.qpos[jq + 3:jq + 7] = d.xquat[sc.deck_body]
    p_ned = frames.vec_to_ned(d.qpos[jq:jq + 3])
    d.qvel[jv:jv + 3] = frames.vec_to_mj(ds.point_velocity(p_ned))
    d.qvel[jv + 3:jv + 6] = d.qvel[sc.deck_vadr + 3:sc.deck_vadr + 6]
    max_pos = max_ang = max_box = 0.0
    for _ in range(10000):
        sc.prescribe_deck(deck.state(d.time))
        mujoco.mj_step1(m, d)
        sc.apply_rotor(None)
        mujoco.mj_step2(m, d)
        ref = deck.state(d.time)
        pos, _ = sc.deck_pose_ned()
        Rm = frames.rot_to_ned(frames.quat_to_rot(d.qpos[sc.deck_qadr + 3:sc.deck_qadr + 7]))
        cosang = np.clip((np.trace(Rm.T @ ref.R) - 1) / 2, -1, 1)
        max_pos = max(max_pos, np.abs(pos - ref.position).max())
        max_ang = max(max_ang, np.degrees(np.arccos(cosang)))
        R = d.xmat[sc.deck_body].reshape(3, 3)
        rel = R.T @ (d.qpos[jq:jq + 3] - d.xpos[sc.deck_body])
        max_box = max(max_box, np.linalg.norm(rel - local))
    assert max_pos < 0.01
    assert max_ang < 0.5
    assert max_box < 0.01


def test_resting_on_still_deck_normal_force_is_mg():
    sc = Scene(P)
    x0 = np.zeros(12)
    x0[2] = sc.skid_bottom_z - 0.002  # skids 2 mm above the deck (NED z of the CG)
    sim = Simulation(sc, SinusoidDeck(scale=0.0), _Hold(None))
    sim.init_state(x0)
    sim.run(2.0)
    forces = [fn for gid, _p, fn, _d in sc.heli_deck_contacts()]
    geoms = {gid for gid, *_ in sc.heli_deck_contacts()}
    assert geoms == set(sc.skid_geoms)
    assert sum(forces) == pytest.approx(P.m * P.g, rel=0.01)


def test_deck_feed_forward_is_the_rigid_body_wrench():
    """prescribe_deck's closed-form feed-forward equals m (a - g) and I_w alpha + w x I_w w
    built from the deck state's world-frame quantities."""
    from heli_mj.model.dynamics import cross

    sc = Scene(P)
    deck = SinusoidDeck(dt_pf=0.4)
    for t in (0.0, 1.3, 2.9, 5.1):
        ds = deck.state(t)
        sc.prescribe_deck(ds)
        xf = sc.data.xfrc_applied[sc.deck_body]
        R = frames.rot_to_mj(ds.R)
        w = frames.vec_to_mj(ds.omega_world)
        I_w = R @ np.diag(sc.deck_inertia) @ R.T
        tau = I_w @ frames.vec_to_mj(ds.alpha_world) + cross(w, I_w @ w)
        force = sc.deck_mass * (frames.vec_to_mj(ds.acceleration) - sc.model.opt.gravity)
        np.testing.assert_allclose(xf[3:], tau, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(xf[:3], force, rtol=1e-12)
        np.testing.assert_allclose(sc.data.qvel[sc.deck_vadr + 3:sc.deck_vadr + 6], R.T @ w,
                                   atol=1e-12)


def test_scenes_share_one_compile_but_not_their_models():
    """The compiled model is cached per (parameters, scene configuration); each Scene works on
    its own copy, equal to a fresh compile, so a change to one scene's model (a test's, a
    user's) reaches no other scene."""
    from heli_mj.sim.scene import SceneConfig, _compiled, build_spec

    a, b = Scene(), Scene()
    assert a.model is not b.model and a.model is not _compiled(a.params, a.config)
    fresh = build_spec(HeliParams(), SceneConfig()).compile()
    for name in ("geom_friction", "geom_size", "body_mass", "body_inertia", "opt.timestep",
                 "sensor_type", "jnt_stiffness"):
        obj_a, obj_f = a.model, fresh
        for part in name.split("."):
            obj_a, obj_f = getattr(obj_a, part), getattr(obj_f, part)
        np.testing.assert_array_equal(obj_a, obj_f)
    a.model.geom_friction[a.deck_geom, 0] = 0.123
    assert b.model.geom_friction[b.deck_geom, 0] != 0.123
    assert Scene().model.geom_friction[a.deck_geom, 0] != 0.123
    other = Scene(config=SceneConfig(flight_sensors=True))
    assert other.model.nsensor > a.model.nsensor  # another configuration, another compile
