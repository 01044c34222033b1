"""Touchdown judge: rotors-off drops onto still, heaving and tilted decks (thesis 6.1, 7.1)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _deck_helpers import TiltedDeck
from scipy.optimize import brentq

from heli_mj.sim.loop import BasePilot, Simulation
from heli_mj.sim.scene import Scene
from heli_mj.sim.touchdown import TouchdownConfig, TouchdownJudge
from heli_mj.world.deck import SinusoidDeck

G = 9.81


class IdlePilot(BasePilot):
    """Rotors off; remembers when it was told about the touchdown."""

    phase = "idle"

    def __init__(self):
        self.told_at = None

    def command(self, obs):
        return None

    def reference(self):
        return None

    def on_touchdown(self, t):
        self.told_at = t


def run_drop(h, deck=None, pos=(0.0, 0.0), euler=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0),
             settle_time=1.0, duration=3.0, cg_height=None):
    """Release the helicopter with its skid bottom h above the deck origin (or its CG at
    cg_height above it); run until the judge says settled."""
    sc = Scene()
    pilot = IdlePilot()
    judge = TouchdownJudge(sc, TouchdownConfig(settle_time=settle_time), listeners=[pilot])
    sim = Simulation(sc, deck or SinusoidDeck(scale=0.0), pilot, observers=[judge])
    x0 = np.zeros(12)
    x0[0:2] = pos
    x0[2] = -(cg_height if cg_height is not None else h - sc.skid_bottom_z)  # NED, z down
    x0[3:6] = v
    x0[6:9] = euler
    sim.init_state(x0)
    events = []
    n = int(round(duration / sc.model.opt.timestep))
    for _ in range(n):
        if sim.stop_requested:
            break
        sim.step()
        events += [(sim.tick_t, e) for e in sim.tick_events]
    return judge.result(), events, sim, pilot


def test_still_deck_drop_speed_is_free_fall():
    h = 0.3
    r, events, sim, pilot = run_drop(h, pos=(0.1, -0.05))
    v_ff = np.sqrt(2 * G * h)
    assert r["touched_down"] and not r["crash"]
    np.testing.assert_allclose(r["v_norm"], v_ff, rtol=0.05)
    np.testing.assert_allclose(r["v_norm_cg"], v_ff, rtol=0.05)
    assert abs(r["v_par"]) < 1e-6 and abs(r["alpha_e_deg"]) < 1e-6
    np.testing.assert_allclose(r["s_e"], np.hypot(0.1, 0.05), atol=1e-6)  # CG in deck plane
    np.testing.assert_allclose(r["t_touchdown"], np.sqrt(2 * h / G), atol=3e-3)
    assert r["bounces"] == 0 and not (r["tail_strike"] or r["tipped_over"] or r["slide"])
    assert not r["success"]  # 2.4 m/s > 0.47 m/s (sec. 6.1)
    assert pilot.told_at == r["t_touchdown"]
    assert ("touchdown" in [e for _t, e in events]) and sim.stop_reason == "settled"
    json.dumps(r)


def test_resting_on_still_deck_carries_m_g():
    r, _ev, sim, _p = run_drop(0.0)
    mg = sim.scene.params.m * G
    assert r["settled"] and r["success"] and r["safe"]
    np.testing.assert_allclose(r["settled_normal_force"], mg, rtol=0.01)
    np.testing.assert_allclose(r["settled_force_ratio"], 1.0, rtol=0.01)


def test_heaving_deck_velocity_is_part_of_v_norm():
    a, h = 0.25, 0.3
    deck = SinusoidDeck(amp_position=(0.0, 0.0, a), amp_euler=(0.0, 0.0, 0.0))
    r, _ev, _sim, _p = run_drop(h, deck=deck)
    t_td = r["t_touchdown"]
    # deck top at z = a sin t (NED, moving down at first); skids at z = -h + g t^2 / 2
    v_rel_at_td = G * t_td - a * np.cos(t_td)
    np.testing.assert_allclose(r["v_norm"], v_rel_at_td, rtol=2e-3)
    t_star = brentq(lambda t: 0.5 * G * t * t - h - a * np.sin(t), 0.05, 1.0)
    np.testing.assert_allclose(t_td, t_star, atol=3e-3)
    np.testing.assert_allclose(r["v_norm"], G * t_star - a * np.cos(t_star), rtol=0.01)
    assert G * t_td - r["v_norm"] == pytest.approx(a * np.cos(t_td), abs=0.01)
    assert r["v_par"] < 1e-6


def test_tilted_deck_splits_velocity_along_its_normal():
    roll = 0.1
    h = 0.2
    # CG high enough that the lower skid is h above the rolled deck plane
    r, *_ = run_drop(h, deck=TiltedDeck((roll, 0.0, 0.0)), cg_height=h + 0.45)
    v = np.hypot(r["v_norm"], r["v_par"])
    np.testing.assert_allclose(r["v_par"] / v, np.sin(roll), rtol=1e-3)
    np.testing.assert_allclose(r["alpha_e_deg"], np.degrees(roll), rtol=1e-6)


def test_nose_up_drop_is_a_tail_strike_crash():
    sc = Scene()
    tr = sc.model.geom("tail_rotor_disc")
    (px, _py, pz), radius = tr.pos, tr.size[0]
    theta = np.radians(35.0)  # nose up (thesis pitch, FRD)
    # lowest point of the tail-rotor disc (in the body x-z plane) below the CG, FLU z
    tail_low = pz * np.cos(theta) + px * np.sin(theta) - radius
    r, events, _sim, pilot = run_drop(
        0.0, euler=(0.0, theta, 0.0), cg_height=0.08 - tail_low, settle_time=1.5
    )
    assert r["first_contact_geom"] == "tail_rotor_disc"
    assert r["crash"] and r["tail_strike"] and not r["success"] and not r["safe"]
    assert not r["tipped_over"]  # 35 deg nose-up is inside the 48 deg static pitch limit
    names = [e for _t, e in events]
    assert names.index("crash") <= names.index("touchdown")
    assert pilot.told_at == r["t_first_contact"] < r["t_touchdown"]


def test_lateral_drop_slides():
    r, *_ = run_drop(0.01, v=(3.0, 0.0, 0.0))
    assert r["slide"] and r["slide_distance"] > 0.1
    np.testing.assert_allclose(r["v_par"], 3.0, rtol=1e-6)
    assert not r["tipped_over"] and not r["safe"]


def test_sideways_drop_tips_over():
    r, *_ = run_drop(0.02, v=(0.0, 3.0, 0.0))
    assert r["tipped_over"] and r["max_tilt_deg"] > 30.0 and not r["safe"]


@pytest.mark.parametrize(
    "euler_deg, outside",
    [((34.0, 0, 0), False), ((36.0, 0, 0), True), ((-36.0, 0, 0), True),
     ((0, 47.0, 0), False), ((0, 49.0, 0), True), ((0, 0, 90.0), False), ((180.0, 0, 0), True)],
)
def test_static_tipover_limits_follow_the_skid_footprint(euler_deg, outside):
    from heli_mj.model.dynamics import rotation

    judge = TouchdownJudge(Scene())
    n_up = np.array([0.0, 0.0, -1.0])  # flat deck, N_pf in NED
    n_body = rotation(np.radians(euler_deg)).T @ n_up
    assert judge.outside_footprint(n_body) is outside  # atan(.22/.315)=34.9, atan(.35/.315)=48


def test_high_drop_bounces():
    r, events, *_ = run_drop(1.5)
    assert r["bounces"] >= 1 and "bounce" in [e for _t, e in events]
    assert not r["safe"]


def test_crossing_the_deck_plane_off_the_deck_is_a_crash():
    # 10 m north of the pad is off the 5 m deck box: no contact, but the plane is crossed
    r, events, *_ = run_drop(0.1, pos=(10.0, 0.0), duration=0.5)
    assert r["crossed"] and r["crash"] and not r["touched_down"]
    assert r["v_norm"] is None and not r["success"]
    json.dumps(r)


def test_no_touchdown_result_is_json_with_nones():
    sc = Scene()
    r = TouchdownJudge(sc).result()
    assert r["touched_down"] is False and r["t_touchdown"] is None and r["s_e"] is None
    assert not r["success"] and not r["safe"]
    json.dumps(r)
