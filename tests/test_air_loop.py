"""The air and the actuators in the loop (heli_mj.sim.air): off by default, actuator delay and
rate limits exact at the control tick, ground effect seen by MuJoCo over the deck."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from heli_mj.missions.landing_config import LandingConfig
from heli_mj.model.actuators import Actuators, ActuatorsConfig, delay_steps
from heli_mj.model.dynamics import rotation
from heli_mj.model.ground_effect import height_over_deck, thrust_ratio
from heli_mj.model.params import HeliParams
from heli_mj.model.rotor_inflow import RotorAero
from heli_mj.model.state import POS
from heli_mj.model.trim import trim
from heli_mj.sim.air import AirLoop, air_loop
from heli_mj.sim.loop import BasePilot, Simulation
from heli_mj.sim.scene import Scene
from heli_mj.world.air_config import AirConfig
from heli_mj.world.deck import SinusoidDeck

P = HeliParams()
EVERY = 4  # 250 Hz at the 1 ms step


class StepPilot(BasePilot):
    """Trim until t_step, then trim + du."""

    phase = "step"

    def __init__(self, u0, du, t_step):
        self.u0, self.du, self.t_step = np.asarray(u0), np.asarray(du), t_step

    def command(self, obs):
        return self.u0 + (self.du if obs.t >= self.t_step - 1e-9 else 0.0)


def _sim(pilot, air, actuators, deck=None, height=3.0):
    scene = Scene(P)
    deck = deck or SinusoidDeck(scale=0.0)
    dt = scene.timestep * EVERY
    loop = AirLoop(scene, air, actuators, dt=dt, spot_ned=np.zeros(3))
    sim = Simulation(scene, deck, pilot, control_every=EVERY, air=loop)
    x0 = trim(P).x0.copy()
    x0[POS] = (0.0, 0.0, -height)
    sim.init_state(x0)
    return sim, loop


def test_all_off_is_the_thesis_loop():
    assert air_loop(LandingConfig(), None, np.zeros(3), 0.004) is None
    assert AirConfig().still and not ActuatorsConfig().realistic
    assert not AirConfig(turbulence="light").still
    assert not AirConfig(ground_effect="on").still


def test_actuator_delay_and_rate_limits_exact_in_the_loop():
    u0 = trim(P).u0
    du = np.array([0.1, -0.05, 40.0, 3.0])
    t_step = 0.2
    acts = ActuatorsConfig(mode="realistic")
    sim, loop = _sim(StepPilot(u0, du, t_step), AirConfig(), acts)
    dt = sim.scene.timestep * EVERY
    offline = Actuators(acts.build(RotorAero()), dt)
    offline.reset(u0)
    ctrl_ix = sim.scene._ctrl_ix
    applied, cmds, ctrls = [], [], []
    for _ in range(150):
        t = sim.t
        sim.step()
        applied.append(loop.last_applied.copy())
        cmds.append(sim.u.copy())
        ctrls.append(sim.scene.data.ctrl[ctrl_ix].copy())
        expect = offline.step(sim.u)
        np.testing.assert_array_equal(loop.last_applied, expect)  # the same bits
        del t
    applied = np.array(applied)
    k_step = round(t_step / dt)
    n_delay = delay_steps(acts.delay, dt)
    assert n_delay == 4
    # nothing moves until the delay has passed
    np.testing.assert_array_equal(applied[:k_step + n_delay, 2], u0[2])
    # then the collective servo moves at exactly its rate limit per tick
    rate = acts.build().T_M.rate
    steps = np.diff(applied[k_step + n_delay - 1:, 2])
    ramp = steps[: int(40.0 / (rate * dt))]
    np.testing.assert_allclose(ramp, rate * dt, rtol=0, atol=1e-9)
    assert applied[-1, 2] == pytest.approx(u0[2] + 40.0)
    # the rotor wrench MuJoCo receives is that of the applied inputs (rotor inflow and ground
    # effect off): the controls of the last tick are apply_rotor's of last_applied
    sim.scene.apply_rotor(applied[-1])
    np.testing.assert_array_equal(sim.scene.data.ctrl[ctrl_ix], ctrls[-1])


@pytest.mark.parametrize("hub_height", [0.8, 1.2, 2.0])
def test_ground_effect_seen_in_mujoco(hub_height):
    """Over a level deck the vertical force MuJoCo applies with ground effect on, over the
    same with it off, is the Cheeseman-Bennett ratio at the hub's height (within 1 %); the
    hub height comes from mj_ray against the deck."""
    u0 = trim(P).u0
    forces = {}
    for ge in ("off", "on"):
        sim, loop = _sim(StepPilot(u0, np.zeros(4), 1e9), AirConfig(ground_effect=ge),
                         ActuatorsConfig())
        sc = sim.scene
        x = sc.heli_state()
        hub = x[POS] + rotation(x[6:9]) @ P.p_main
        ds = sim.deck.state(0.0)
        # put the hub at the wanted height over the deck plane
        x[POS] = x[POS] - (height_over_deck(hub, ds.position, ds.normal_up) - hub_height) \
            * ds.normal_up
        sc.set_heli_state(x)
        mujoco.mj_forward(sc.model, sc.data)
        sim.step()
        mujoco.mj_forward(sc.model, sc.data)
        f = P.m * (sc.heli_xdot(x)[3:6] - np.array([0.0, 0.0, P.g]))  # rotor force, NED
        forces[ge] = -f[2]
        if ge == "on":
            assert loop.last_hub_height == pytest.approx(hub_height, abs=1e-6)
    ratio = forces["on"] / forces["off"]
    assert ratio == pytest.approx(thrust_ratio(hub_height, RotorAero().radius), rel=0.01)
    assert ratio > 1.0


def test_hub_height_follows_a_tilted_deck():
    """mj_ray along the deck normal gives the plane distance on a pitched, rolled deck."""
    deck = SinusoidDeck()
    sim, loop = _sim(StepPilot(trim(P).u0, np.zeros(4), 1e9), AirConfig(ground_effect="on"),
                     ActuatorsConfig(), deck=deck)
    t = 1.3  # deck rolled and pitched
    ds = deck.state(t)
    sim.scene.data.time = t
    sim.scene.prescribe_deck(ds)
    x = sim.scene.heli_state()
    hub = x[POS] + rotation(x[6:9]) @ P.p_main
    z = loop.hub_height(x, ds)
    assert math.isfinite(z)
    assert z == pytest.approx(height_over_deck(hub, ds.position, ds.normal_up), abs=1e-6)


def test_turbulence_and_wind_reach_the_fuselage_and_are_seeded():
    air = AirConfig(turbulence="moderate", wind_over_deck=10.0, airwake="off")
    runs = []
    for _ in range(2):
        sim, loop = _sim(StepPilot(trim(P).u0, np.zeros(4), 1e9), air, ActuatorsConfig())
        winds = []
        for _ in range(50):
            sim.step()
            winds.append(loop.last_air_cg.copy())
        runs.append(np.array(winds))
    np.testing.assert_array_equal(runs[0], runs[1])
    w = runs[0]
    assert w[:, 0].mean() < -5.0  # headwind: the air moves aft (south)
    assert np.std(w[:, 0]) > 0.0
    # the hangar's wake slows the mean wind over the spot
    sim, loop = _sim(StepPilot(trim(P).u0, np.zeros(4), 1e9),
                     AirConfig(wind_over_deck=10.0), ActuatorsConfig())
    sim.step()
    assert -10.0 < loop.last_air_cg[0] < -1.0


def test_presets_and_the_redesigned_cascade():
    from heli_mj.control.cascade import REALISTIC_AIR_CASCADE, REALISTIC_CASCADE, CascadeConfig
    from heli_mj.missions.presets import REALISTIC_AIR, preset

    assert preset("thesis").air.still and preset("realistic").air.still
    assert preset("thesis").cascade == CascadeConfig()
    full = preset("realistic_air")
    assert full.air == REALISTIC_AIR and full.actuators.realistic
    assert full.cascade == REALISTIC_AIR_CASCADE and full.sensing.realistic
    # realistic_air's is the redesigned cascade with the terminal attitude on (issue 14)
    assert REALISTIC_AIR_CASCADE.terminal_attitude_s > 0.0
    assert full.cascade == dataclasses.replace(REALISTIC_CASCADE, terminal_attitude_s=0.5,
                                               terminal_lead_s=0.1, terminal_hold_s=0.35,
                                               thrust_observer_hz=3.0)
    # realistic's: the landing's default with realistic_air's terminal attitude (gated on the
    # deck's rotation at t_m, DeckPredictionConfig.terminal_rate_deg_s)
    assert preset("realistic").cascade == dataclasses.replace(
        CascadeConfig(), terminal_attitude_s=0.5, terminal_lead_s=0.1, terminal_hold_s=0.35)
    assert preset("realistic_air", actuators_mode="ideal").cascade == CascadeConfig()
    # realistic actuators on any other preset get the cascade designed for them
    assert preset("thesis", actuators_mode="realistic").cascade == REALISTIC_CASCADE
    assert preset("realistic_air", air_overrides={"turbulence": "light"}).air.turbulence \
        == "light"


def test_realistic_air_replans_from_its_reference_and_holds_down():
    from heli_mj.missions.landing_pilot import settle_collective
    from heli_mj.missions.presets import HOLD_DOWN, preset
    from heli_mj.model.actuators import ActuatorConfig

    full = preset("realistic_air")
    assert full.replan_from == "reference" and full.hold_down == HOLD_DOWN == 30.0
    # realistic replans from the measured translation and holds down as well; the thesis not
    assert preset("realistic").replan_from == "translation"
    assert preset("realistic").hold_down == HOLD_DOWN
    assert preset("thesis").hold_down == 0.0
    # the settle collective: cut_drop x at touchdown, then the ramp, down to -hold_down
    for cfg in (preset("realistic"), full):
        T0 = 80.0
        assert settle_collective(cfg, T0, 0.0) == cfg.cut_drop * T0
        half = settle_collective(cfg, T0, 0.5 * cfg.cut_time)
        assert half == pytest.approx(0.5 * cfg.cut_drop * T0 - 0.5 * cfg.hold_down, rel=1e-12)
        assert settle_collective(cfg, T0, cfg.cut_time) == -cfg.hold_down
        assert settle_collective(cfg, T0, 10.0) == -cfg.hold_down
    # the hold-down is within the realistic collective's negative pitch
    assert ActuatorConfig.realistic().T_M.low <= -HOLD_DOWN


def test_the_ambient_turbulence_takes_w20_from_the_wind_over_deck():
    from heli_mj.missions.presets import REALISTIC_AIR

    sc = Scene()
    loop = AirLoop(sc, REALISTIC_AIR, ActuatorsConfig(), dt=0.004)
    assert loop.turbulence.w20 == pytest.approx(10.0)  # moderate in 10 m/s: W20 = 10 m/s
    assert loop.wake_turbulence.w20 == pytest.approx(10.0)
    light = AirLoop(sc, AirConfig(turbulence="light", wind_over_deck=10.0), ActuatorsConfig(),
                    dt=0.004)
    assert light.turbulence.w20 == pytest.approx(5.0)


def test_terminal_attitude_lands_realistic_air_row_1_5_without_the_relative_rotation():
    """Issue 14: without the terminal attitude phase the realistic_air helicopter reaches the
    deck rotating against it: at dt_pf = 1.5 s its skid closes at 0.56 m/s (unsafe) while its
    centre of gravity closes at 0.18 m/s (measured with the EKF on the ship link; before it,
    the same showed at dt_pf = 0.5). With the plan's attitude followed over the last 0.5 s the
    skid closes about as fast as the centre of gravity, and the landing is safe."""
    from heli_mj.control.cascade import REALISTIC_CASCADE
    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset

    on = land(preset("realistic_air", dt_pf=1.5))
    off = land(preset("realistic_air", dt_pf=1.5, cascade=REALISTIC_CASCADE))
    assert off["v_norm"] > 0.47 and not off["safe"]
    assert off["v_norm"] - off["v_norm_cg"] > 0.2  # the rotation's share
    assert on["safe"] and on["v_norm"] < 0.3 and on["bounces"] == 0
    assert on["v_norm"] - on["v_norm_cg"] < 0.05
