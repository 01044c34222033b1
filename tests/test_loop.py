"""The loop by control tick (heli_mj.sim.loop): the tick's steps in C give the per-step loop's
physics and contact events exactly; the deck keeps its prescribed motion between ticks;
records are built only when a sink is due; the differentiator holds at the 250 Hz tick."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from heli_mj.control.cascade import Differentiator
from heli_mj.errors import ConfigError
from heli_mj.io.trace import TraceSink
from heli_mj.model.trim import trim
from heli_mj.sim import frames
from heli_mj.sim.loop import BasePilot, Simulation, run_with_sinks
from heli_mj.sim.scene import Scene
from heli_mj.sim.touchdown import TouchdownConfig, TouchdownJudge
from heli_mj.world.deck import SinusoidDeck

DECK = SinusoidDeck(amp_position=(0.05, 0.2, 0.1), amp_euler=(0.05, 0.1, 0.04))


class HoldThenCut(BasePilot):
    """Trim inputs until t_cut, then rotors off: the same inputs at every step whatever the
    tick, so a run's physics cannot depend on the control rate."""

    phase = "hold"

    def __init__(self, u0, t_cut):
        self.u0, self.t_cut = np.asarray(u0, dtype=float), t_cut

    def command(self, obs):
        return self.u0 if obs.t < self.t_cut - 1e-9 else None


def _drop(control_every: int, judge: bool = True, steps_always: bool = False, x_off=(0, 0),
          cg_height: float = 0.9, duration: float = 2.5):
    sc = Scene()
    tr = trim(sc.params)
    jd = TouchdownJudge(sc, TouchdownConfig(settle_time=1.0)) if judge else None
    if jd is not None and steps_always:
        jd.needs_steps = lambda sim, n: True
    sim = Simulation(sc, DECK, HoldThenCut(tr.u0, 0.2), control_every=control_every,
                     observers=[jd] if jd else [])
    x0 = tr.x0.copy()
    x0[0:3] = (x_off[0], x_off[1], -cg_height)
    sim.init_state(x0)
    sim.run(duration)
    return sim, jd


def test_tick_of_four_steps_is_the_per_step_loop_exactly():
    """Same inputs at every step: a 4-step tick (rollout, held inputs, deck set per tick) and
    the 1-step tick give the same touchdown step and figures (to the deck's integration
    between ticks, 1e-6 m) and the same events."""
    s1, j1 = _drop(1)
    s4, j4 = _drop(4)
    r1, r4 = j1.result(), j4.result()
    assert r1["touched_down"] and r1["t_touchdown"] == pytest.approx(r4["t_touchdown"],
                                                                     abs=1e-12)
    for k in ("v_norm", "v_par", "s_e", "alpha_e_deg"):
        assert r4[k] == pytest.approx(r1[k], rel=1e-6, abs=1e-9), k
    # resting on the deck, the force sees the deck's integration between ticks (1e-6 m)
    assert r4["settled_normal_force"] == pytest.approx(r1["settled_normal_force"], rel=1e-4)
    assert r1["first_contact_geom"] == r4["first_contact_geom"]
    assert r1["bounces"] == r4["bounces"] and r1["slide"] == r4["slide"]
    # the settle stop ends the run at the end of its tick
    assert 0.0 <= s4.t - s1.t < 0.004 and s1.stop_reason == s4.stop_reason == "settled"


def test_touchdown_replay_leaves_the_physics_untouched():
    """The judge replays a tick up to its contact step and restores the tick's end: the run
    with the judge ends in exactly the state of the run without it."""
    with_judge, judge = _drop(4, duration=0.9)
    without, _ = _drop(4, judge=False, duration=0.9)
    assert judge.touched_down
    np.testing.assert_array_equal(with_judge.scene.data.qpos, without.scene.data.qpos)
    np.testing.assert_array_equal(with_judge.scene.data.qvel, without.scene.data.qvel)


@pytest.mark.parametrize("x_off", [(0.0, 0.0), (0.3, -0.2)])
def test_far_ticks_skip_nothing_the_judge_needs(x_off):
    """Ticks the judge proves cannot reach the deck run as one mj_step(nstep): the verdict is
    the one of a judge that reads every step of every tick."""
    _, fast = _drop(4, x_off=x_off, cg_height=1.6)
    _, full = _drop(4, x_off=x_off, cg_height=1.6, steps_always=True)
    assert fast.result() == full.result()


def test_nose_up_tail_strike_is_seen_through_the_clearance_bound():
    """A tail that hangs below the skids is inside the bound (tail sensors), so its strike is
    found in the same step as with every step read."""
    results = []
    for always in (False, True):
        sc = Scene()
        jd = TouchdownJudge(sc, TouchdownConfig(settle_time=0.5))
        if always:
            jd.needs_steps = lambda sim, n: True
        sim = Simulation(sc, SinusoidDeck(scale=0.0), HoldThenCut(np.zeros(4), 0.0),
                         control_every=4, observers=[jd])
        x0 = np.zeros(12)
        x0[2] = -1.2
        x0[7] = np.radians(40.0)  # nose up: the tail is the lowest point
        sim.init_state(x0)
        sim.run(1.5)
        results.append(jd.result())
    assert results[0]["tail_strike"] and results[0]["crash"]
    assert results[0] == results[1]


def test_deck_pose_between_ticks_stays_on_eq_6_1():
    """At 4 steps a tick the deck is set at each tick and integrates its feed-forward in
    between: over 10 s of eq. 6.1 its pose stays within 1e-5 m and 1e-3 deg of the equation at
    every step (the per-step loop: 1.6e-6 m)."""
    sc = Scene()
    m, d = sc.model, sc.data
    deck = SinusoidDeck(dt_pf=0.7)
    class EveryStep:  # a block observer without needs_steps: every tick is a rollout
        def observe_block(self, sim, blk):
            pass

    sim = Simulation(sc, deck, HoldThenCut(np.zeros(4), 0.0), control_every=4,
                     observers=[EveryStep()])
    x0 = np.zeros(12)
    x0[0:3] = (20.0, 20.0, -10.0)
    sim.init_state(x0)
    worst_pos = worst_ang = 0.0
    for _ in range(2500):
        sim.step()
        # replay the tick step by step from its start and compare every step's deck pose
        s0 = sim._state0[0].copy()
        mujoco.mj_setState(m, d, s0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for _j in range(4):
            mujoco.mj_step(m, d)
            ref = deck.state(d.time)
            pos, _ = sc.deck_pose_ned()
            Rm = frames.rot_to_ned(frames.quat_to_rot(d.qpos[sc.deck_qadr + 3:sc.deck_qadr + 7]))
            cosang = np.clip((np.trace(Rm.T @ ref.R) - 1) / 2, -1, 1)
            worst_pos = max(worst_pos, float(np.abs(pos - ref.position).max()))
            worst_ang = max(worst_ang, float(np.degrees(np.arccos(cosang))))
    assert worst_pos < 1e-5, worst_pos
    assert worst_ang < 1e-3, worst_ang


class CountingSink:
    def __init__(self, rate_hz=None):
        if rate_hz is not None:
            self.rate_hz = rate_hz
        self.t = []

    def start(self, sim):
        pass

    def step(self, rec):
        self.t.append(rec.t)

    def finish(self, result):
        pass

    def close(self):
        pass


def test_records_only_when_a_sink_is_due():
    sc = Scene()
    tr = trim(sc.params)
    trace, every, slow = TraceSink(rate_hz=100.0), CountingSink(), CountingSink(rate_hz=10.0)
    sim = Simulation(sc, SinusoidDeck(scale=0.0), HoldThenCut(tr.u0, 10.0), control_every=4,
                     sinks=[trace, every, slow])
    x0 = tr.x0.copy()
    x0[2] = -5.0
    sim.init_state(x0)
    run_with_sinks(sim, 1.0, lambda: {})
    assert len(every.t) == 250  # a sink without a rate: every tick
    assert len(trace) == 100 and len(slow.t) == 10  # 1 s at 100 Hz and 10 Hz
    # each sample is the first tick at or after its time k / rate
    np.testing.assert_allclose(slow.t, 0.004 * np.ceil(np.arange(10) * 0.1 / 0.004 - 1e-6))
    # nobody listening: no record at all
    quiet = Simulation(sc, SinusoidDeck(scale=0.0), HoldThenCut(tr.u0, 10.0), control_every=4)
    quiet.init_state(x0)
    assert quiet.step() is None and quiet.tick_x is not None


def test_differentiator_at_the_250_hz_tick():
    """s/(1 + 0.01 s)^2 discretized (bilinear) at 4 ms: gain and phase within 2 % and 0.02 rad
    of the continuous filter up to 5 Hz (the attitude loop's poles are below 3.3 Hz)."""
    dt, T = 0.004, 0.01
    d = Differentiator(dt, T, n=1)
    for f in (0.5, 2.0, 5.0):
        w = 2 * np.pi * f
        z = np.exp(1j * w * dt)
        H_d = d.Cd @ np.linalg.solve(z * np.eye(2) - d.Ad, d.Bd) + d.Dd
        H_c = 1j * w / (1 + 1j * w * T) ** 2
        assert abs(H_d) == pytest.approx(abs(H_c), rel=0.02)
        assert np.angle(H_d) == pytest.approx(np.angle(H_c), abs=0.02)


def test_a_sinks_record_has_the_contacts_of_its_tick_start():
    """Without any judge, a record's contact forces are the first step's sensors of its tick
    (the tick is then run step by step): resting on the deck they carry m g."""
    sc = Scene()
    tr = trim(sc.params)
    trace = TraceSink(rate_hz=50.0)
    sim = Simulation(sc, SinusoidDeck(scale=0.0), HoldThenCut(tr.u0, 0.0), control_every=4,
                     sinks=[trace])
    x0 = np.zeros(12)
    x0[2] = -(0.05 - sc.skid_bottom_z)  # level, skids 5 cm above the deck, rotors off
    sim.init_state(x0)
    run_with_sinks(sim, 2.0, lambda: {})
    mg = sc.params.m * sc.params.g
    assert trace.contact_force[0] == 0.0 and trace.height[0] == pytest.approx(0.05, abs=1e-6)
    np.testing.assert_allclose(trace.contact_force[-10:], mg, rtol=0.01)


def test_deck_carries_a_box_between_ticks():
    """Contacts see the deck's true velocity at 4-step ticks too: a free box resting on the
    moving deck of eq. 6.1 stays on its spot (within 1 cm over 10 s)."""
    def box(spec):
        b = spec.worldbody.add_body(name="box", pos=[0, 0, 5])
        b.add_freejoint()
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], mass=1.0, contype=2,
                   conaffinity=1, friction=[1, 0.01, 0.001], solref=[0.004, 1],
                   solimp=[0.95, 0.99, 0.001, 0.5, 2])

    sc = Scene(spec_hook=box)
    m, d = sc.model, sc.data
    deck = SinusoidDeck(dt_pf=0.7)
    sim = Simulation(sc, deck, HoldThenCut(np.zeros(4), 0.0), control_every=4)
    x0 = np.zeros(12)
    x0[0:3] = (20.0, 20.0, -10.0)
    sim.init_state(x0)
    jq = m.jnt_qposadr[m.body("box").jntadr[0]]
    jv = m.jnt_dofadr[m.body("box").jntadr[0]]
    local = np.array([1.0, 0.5, 0.1])  # deck frame, resting on the top surface
    R = d.xmat[sc.deck_body].reshape(3, 3)
    d.qpos[jq:jq + 3] = d.xpos[sc.deck_body] + R @ local
    d.qpos[jq + 3:jq + 7] = d.xquat[sc.deck_body]
    ds = deck.state(0.0)
    d.qvel[jv:jv + 3] = frames.vec_to_mj(ds.point_velocity(frames.vec_to_ned(d.qpos[jq:jq + 3])))
    d.qvel[jv + 3:jv + 6] = d.qvel[sc.deck_vadr + 3:sc.deck_vadr + 6]
    worst = 0.0
    for _ in range(2500):
        sim.step()
        mujoco.mj_kinematics(m, d)
        R = d.xmat[sc.deck_body].reshape(3, 3)
        rel = R.T @ (d.qpos[jq:jq + 3] - d.xpos[sc.deck_body])
        worst = max(worst, float(np.linalg.norm(rel - local)))
    assert worst < 0.01, worst


class _Watch(HoldThenCut):
    """HoldThenCut that keeps every Observation it is handed."""

    def __init__(self, u0, t_cut):
        super().__init__(u0, t_cut)
        self.seen = []

    def command(self, obs):
        self.seen.append(obs)
        return super().command(obs)


def test_perfect_observation_carries_the_truth():
    """With perfect sensing the pilot is handed the exact state and deck, the exact skid
    clearance (the records' figure), no covariance and no readings, and weight on the skids
    from the contact sensors once the dropped helicopter sits on the deck."""
    sc = Scene()
    tr = trim(sc.params)
    pilot = _Watch(tr.u0, 0.2)
    trace = TraceSink()
    jd = TouchdownJudge(sc, TouchdownConfig(settle_time=1.0))
    sim = Simulation(sc, DECK, pilot, observers=[jd], sinks=[trace], control_every=4)
    x0 = tr.x0.copy()
    x0[0:3] = (0.0, 0.0, -0.9)
    sim.init_state(x0)
    run_with_sinks(sim, 2.0, jd.result)
    obs = pilot.seen
    assert len(obs) == sim.k // 4
    rows = {t: i for i, t in enumerate(trace.t.tolist())}
    by_t = {o.t: o for o in obs}
    assert len(rows) > 100
    for t, i in rows.items():  # the records' truth is what the pilot was handed
        o = by_t[t]
        assert o.sensing == "perfect" and o.P is None and o.tag is None and o.ship is None
        assert not o.readings and o.deck_prediction is None
        np.testing.assert_array_equal(o.x, trace.x[i])
        assert o.height_above_deck == trace.height[i]
        np.testing.assert_array_equal(o.deck.position, trace.deck_pos[i])
    with pytest.raises(dataclasses.FrozenInstanceError):
        obs[0].t = 1.0
    t_td = jd.result()["t_touchdown"]
    loaded = [o.t for o in obs if o.weight_on_skids]
    assert loaded and t_td <= loaded[0] <= t_td + 0.008  # a tick plus the sensors' step
    assert not any(o.weight_on_skids for o in obs if o.t < t_td)
    h = [o.height_above_deck for o in obs]
    assert h[0] > 0.4 and abs(h[-1]) < 0.01  # resting on the skids at the end


def test_old_three_argument_pilot_is_refused_with_how_to_port():
    class Old(BasePilot):
        def command(self, t, x, deck):
            return None

    with pytest.raises(ConfigError, match=r"command\(t, x, deck\) must take one "
                       r"Observation: write command\(self, obs\)"):
        Simulation(Scene(), DECK, Old())
