"""The collective's thrust observer (`heli_mj.control.thrust_observer`) and the gear's deck
lock (`GearConfig.deck_lock`), realistic_air's answers to the rotor's thrust in moving air."""

import dataclasses
import math

import numpy as np
import pytest

from heli_mj.control.cascade import REALISTIC_AIR_CASCADE, CascadeConfig, CascadeController
from heli_mj.control.thrust_observer import ThrustObserver
from heli_mj.errors import ConfigError
from heli_mj.model.actuators import ActuatorConfig
from heli_mj.model.params import HeliParams

P = HeliParams()
DT = 0.004


def _fly(obs: ThrustObserver, T_des, n: int, disturbance: float,
         servos_config: ActuatorConfig | None = None):
    """n ticks of a rotor delivering its applied collective plus `disturbance` (N), measured
    as the accelerometer would (f_z = -T / m). `T_des`: the cascade's collective (N), or a
    function of the tick k giving it. The rotor's servos are an Actuators object of
    `servos_config` (default: the observer's own copy's configuration), fed what the observer
    sends. Returns the d history, one entry per tick."""
    from heli_mj.model.actuators import Actuators

    schedule = T_des if callable(T_des) else (lambda k: T_des)
    servos = Actuators(servos_config or obs.model.config, DT)
    ds, applied = [], None
    for k in range(n):
        if applied is not None:
            obs.update(-(applied + disturbance) / P.m)
        u = obs.command(np.array([0.0, 0.0, schedule(k), 0.0]))
        if k == 0:
            servos.reset(u)
        applied = float(servos.step(u)[2])
        ds.append(obs.d)
    return np.array(ds)


def test_the_estimate_is_a_first_order_lag_of_the_disturbance_at_its_bandwidth():
    f = 4.0
    obs = ThrustObserver(P, DT, f)
    d = _fly(obs, 80.0, 400, 30.0)
    tau_ticks = 1.0 / (2.0 * math.pi * f) / DT  # 9.9 ticks
    # exact ZOH discretization: after k ticks of measurement 1 - exp(-k dt / tau)
    k = int(round(3 * tau_ticks))
    expect = 30.0 * (1.0 - math.exp(-(k - 1) * DT * 2.0 * math.pi * f))
    assert d[k - 1] == pytest.approx(expect, rel=1e-9)
    assert d[-1] == pytest.approx(30.0, rel=1e-6)
    # and the command sent is the cascade's less the estimate
    u = obs.command(np.array([0.0, 0.0, 80.0, 0.0]))
    assert u[2] == pytest.approx(80.0 - obs.d, rel=1e-12)


def test_no_disturbance_through_the_servos_delay_and_rate_limit_reads_zero():
    # the observer's own copy of the servos: a collective step through the 16 ms delay and
    # the rate limit is not mistaken for a disturbance
    act = ActuatorConfig.realistic()

    def steps(k):  # steps beyond the rate limit
        return 80.0 if k < 50 else (150.0 if k < 120 else 20.0)

    d = _fly(ThrustObserver(P, DT, 4.0, act), steps, 200, 0.0)
    assert np.max(np.abs(d)) < 1e-9
    # without the copy (ideal servos assumed) the same steps read as tens of newtons
    naive = _fly(ThrustObserver(P, DT, 4.0), steps, 200, 0.0, servos_config=act)
    assert np.max(np.abs(naive)) > 10.0


def test_hold_none_and_the_clamp():
    obs = ThrustObserver(P, DT, 4.0, limit=20.0)
    _fly(obs, 80.0, 300, 50.0)
    assert obs.d == pytest.approx(20.0)  # clamped
    d0 = obs.d
    obs.update(-(obs._applied + 500.0) / P.m, hold=True)  # the skids carry weight
    obs.update(None)  # no reading
    assert obs.d == d0
    obs.reset()
    assert obs.d == 0.0


def test_config_refusals_and_the_presets():
    for bad in (-1.0, 51.0, math.nan):
        with pytest.raises(ConfigError, match="thrust_observer_hz"):
            CascadeConfig(thrust_observer_hz=bad)
    with pytest.raises(ConfigError, match="bandwidth_hz"):
        ThrustObserver(P, DT, 0.0)
    assert CascadeController(P, DT).thrust_observer is None  # off unless asked
    assert CascadeConfig().thrust_observer_hz == 0.0
    assert REALISTIC_AIR_CASCADE.thrust_observer_hz == 3.0
    from heli_mj.missions.presets import preset

    assert preset("realistic").cascade.thrust_observer_hz == 0.0
    assert preset("thesis").cascade.thrust_observer_hz == 0.0
    assert preset("realistic_air").gear.deck_lock == "harpoon"
    assert preset("realistic").gear.deck_lock == "none"
    from heli_mj.sim.gear_config import GearConfig

    with pytest.raises(ConfigError, match="deck_lock"):
        GearConfig(deck_lock="magnet")


def test_realistic_air_height_at_t_m_with_and_without_the_observer():
    """Seed 1, dt_pf = 1.5 s of the realistic_air sweep: the rotor in the wind and in ground
    effect delivers 40-50 N more than commanded near the deck, and without the observer the
    helicopter is 9 cm above the deck at t_m, meets it 0.2 s late and at 0.52 m/s (unsafe);
    with it the landing is safe."""
    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset

    cfg = preset("realistic_air", dt_pf=1.5, seed=1)
    on = land(cfg)
    off = land(dataclasses.replace(cfg, cascade=dataclasses.replace(cfg.cascade,
                                                                    thrust_observer_hz=0.0)))
    assert not off["safe"] and off["v_norm"] > 0.47
    assert on["safe"] and on["v_norm"] < 0.4
    assert abs(on["t_first_contact"] - on["t_m"]) < abs(off["t_first_contact"] - off["t_m"])


def test_the_harpoon_holds_the_skids_on_a_tilting_deck_in_the_wind():
    """Seed 1, dt_pf = 4.0 s: landed, then on eq. 6.1's deck tilting to 30 deg in the wind
    the rotor 30 N below flat pitch still lifts (up to +15 N) and the skids slide 0.6 m; with
    the harpoon's 40 N they stay on the spot. It engages on the first tick with the skids on
    the deck 0.1 s after their first contact."""
    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset

    cfg = preset("realistic_air", dt_pf=4.0, seed=1)
    on = land(cfg)
    off = land(dataclasses.replace(cfg, gear=dataclasses.replace(cfg.gear, deck_lock="none")))
    assert off["slide_distance"] > 0.3 and not off["safe"] and "deck_lock" not in off
    assert on["safe"] and on["slide_distance"] < 0.05
    assert on["t_first_contact"] + 0.1 - 1e-9 <= on["deck_lock"] <= on["t_first_contact"] + 0.2
    # touchdown figures are the first contact's: the same with and without the lock
    for k in ("v_norm", "v_par", "s_e", "alpha_e_deg", "t_first_contact"):
        assert on[k] == off[k]


def test_the_harpoon_pulls_along_the_normal_with_its_force_and_misses_off_the_grid():
    """On a still deck (scale 0) in still air the settled skid load rises by the harpoon's
    force; with a grid too small to reach it misses and pulls nothing."""
    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset
    from heli_mj.world.deck import SinusoidDeck

    base = preset("realistic")
    runs = {}
    for lock, radius in (("none", 0.3), ("harpoon", 0.3), ("harpoon", 1e-4)):
        cfg = dataclasses.replace(base, gear=dataclasses.replace(
            base.gear, deck_lock=lock, harpoon_force_n=40.0, grid_radius_m=radius))
        runs[(lock, radius)] = land(cfg, deck=SinusoidDeck(scale=0.0))
    free, held, missed = runs[("none", 0.3)], runs[("harpoon", 0.3)], runs[("harpoon", 1e-4)]
    assert held["settled"] and free["settled"]
    assert held["settled_normal_force"] - free["settled_normal_force"] == pytest.approx(
        40.0, abs=2.0)
    assert missed["deck_lock"] == "missed"
    assert missed["settled_normal_force"] == pytest.approx(free["settled_normal_force"],
                                                           abs=0.5)
