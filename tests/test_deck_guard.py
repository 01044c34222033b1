"""The landing pilot's deck guard (a flare on the nowcast deck while landing, a clearance from
it otherwise) and the hover raised when the measured pad rises."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from heli_mj.errors import ConfigError
from heli_mj.estimation.deck import DeckFeed, make_predictor
from heli_mj.estimation.deck.feed import PredictedDeck
from heli_mj.missions.landing_config import DeckPredictionConfig
from heli_mj.missions.landing_pilot import DeckGuard, LandingPilot
from heli_mj.missions.presets import preset
from heli_mj.model.params import HeliParams
from heli_mj.sensing.ship_link import ShipLinkConfig
from heli_mj.world.deck import DeckState, SinusoidDeck
from heli_mj.world.seastate import sea_state

SKID = 0.315


def _deck(z: float, vz: float = 0.0, t: float = 0.0) -> DeckState:
    """A level deck at NED height z, heaving at vz (NED, + down)."""
    z0 = np.zeros(3)
    return DeckState(t, np.array([0.0, 0.0, z]), z0.copy(), np.array([0.0, 0.0, vz]),
                     z0.copy(), z0.copy(), z0.copy())


def _fly(guard: DeckGuard, plan, deck, landing: bool, t1: float, dt: float = 0.004):
    """Run the guard over a plan t -> (pos, vel, acc) and a deck t -> DeckState; returns the
    times and the guarded references' z and vz."""
    ts = np.arange(0.0, t1, dt)
    out = [guard.apply(t, *plan(t), deck, landing) for t in ts]
    return ts, np.array([o[0][2] for o in out]), np.array([o[1][2] for o in out])


def test_closing_limit_laws():
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID, clear_decel=1.0)
    assert g.closing_limit(0.0, landing=True) == pytest.approx(0.2)
    assert g.closing_limit(-0.05, landing=True) == pytest.approx(0.2)  # pressed: the floor
    assert g.closing_limit(0.5, landing=True) == pytest.approx(math.sqrt(0.04 + 0.35))
    assert g.closing_limit(0.6, landing=False) == pytest.approx(0.0)
    assert g.closing_limit(1.1, landing=False) == pytest.approx(1.0)
    assert g.closing_limit(0.1, landing=False) == pytest.approx(-1.0)  # climb away


def test_a_fast_descent_onto_the_deck_is_flared():
    # the plan dives at 1 m/s through the deck at z = 0 (skids at CG + 0.315)
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID)

    def plan(t):
        return np.array([0.0, 0.0, -2.0 + 1.0 * t]), np.array([0.0, 0.0, 1.0]), np.zeros(3)

    ts, z, vz = _fly(g, plan, lambda t: _deck(0.0, t=t), landing=True, t1=6.0)
    gap = 0.0 - z - SKID
    closing = np.diff(z) / np.diff(ts)  # each step's, limited at the gap it starts from
    allowed = np.sqrt(0.2**2 + 2 * 0.35 * np.maximum(gap[:-1], 0.0))
    assert np.all(closing <= allowed + 1e-9)
    # the plan is flown unchanged while it is slow enough, then held back
    assert z[0] == pytest.approx(-2.0) and vz[0] == pytest.approx(1.0)
    i = int(np.argmax(gap <= 0.0))
    assert gap[i - 1] > 0.0 >= gap[i]  # it reaches the deck ...
    assert 0.19 < closing[i - 1] < 0.22  # ... at the contact speed, not 1 m/s
    assert ts[i] > 2.0 - SKID + 0.5  # later than the plan's own contact (1.69 s)


def test_a_slow_plan_is_left_alone():
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID)

    def plan(t):
        return np.array([1.0, 2.0, -1.0 + 0.1 * t]), np.array([0.0, 0.0, 0.1]), np.zeros(3)

    ts, z, vz = _fly(g, plan, lambda t: _deck(0.0, t=t), landing=True, t1=5.0)
    np.testing.assert_allclose(z, -1.0 + 0.1 * ts)
    np.testing.assert_allclose(vz, 0.1)
    assert g.active is False


def test_a_rising_deck_lifts_the_hover():
    # hovering at z = -2 while the deck rises at 0.5 m/s from z = 0: outside the touchdown
    # phase the reference keeps the skids about the clearance above it
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID, clear_decel=1.0)

    def plan(t):
        return np.array([0.0, 0.0, -2.0]), np.zeros(3), np.zeros(3)

    ts, z, vz = _fly(g, plan, lambda t: _deck(-0.5 * t, -0.5, t), landing=False, t1=6.0)
    gap = -0.5 * ts - z - SKID
    assert gap.min() > 0.6 - 0.15  # braked into the clearance, not through it
    assert z[-1] < -2.0 - 1.5  # the reference climbed with the deck
    assert vz[-1] == pytest.approx(-0.5, abs=0.05)


def _pilot(deck, **pc):
    cfg = preset("realistic")
    cfg = dataclasses.replace(cfg, prediction=dataclasses.replace(cfg.prediction, **pc))
    link = ShipLinkConfig(seed=3)
    pred = make_predictor("ar", None, link)
    feed = DeckFeed(deck, pred, link, observe_s=60.0)
    pilot = LandingPilot(HeliParams(), cfg, deck, 0.004, predicted=PredictedDeck(pred, feed))
    feed.warm_up(0.0)
    return pilot


def test_the_guard_is_the_uncertain_decisions_only():
    assert _pilot(SinusoidDeck()).guard is not None
    assert _pilot(SinusoidDeck(), guard_decel=0.0).guard is None
    thesis = LandingPilot(HeliParams(), preset("thesis"), SinusoidDeck(), 0.004)
    assert thesis.guard is None  # the thesis's landings are unchanged
    with pytest.raises(ConfigError, match="guard_speed"):
        DeckPredictionConfig(guard_speed=0.0)


def test_hover_raised_when_the_measured_pad_rises():
    deck = sea_state(4, seed=1)
    p = _pilot(deck)
    x0 = np.zeros(12)
    x0[0:3] = (3.0, 3.0, -8.0)
    p.start(x0)
    z_hover = float(p.hover_point[2])
    feed = p.deck.feed
    assert z_hover == pytest.approx(feed.z_min - p.pcfg.hover_clearance)
    x = np.zeros(12)
    x[0:3] = p.hover_point
    assert p._raise_hover(60.0, x) is False  # the deck has not risen
    feed.z_min -= 0.05  # within the step: kept
    assert p._raise_hover(60.0, x) is False
    feed.z_min -= 0.3  # the pad measured 0.35 m higher than the hover was set on
    assert p._raise_hover(60.0, x) is True
    assert p.hover_point[2] == pytest.approx(z_hover - 0.35)
    assert p.phase == "approach" and p.plan is not None and p.plan.ok
    assert p.plan.x[-1, 2] == pytest.approx(p.hover_point[2], abs=0.02)
    assert any("hover raised" in e for e in p._report.events)


def test_landing_engages_only_when_the_deck_approaches_faster_than_planned():
    def plan(t):
        return np.array([0.0, 0.0, -2.0 + 1.0 * t]), np.array([0.0, 0.0, 1.0]), np.zeros(3)

    def deck(t):
        return _deck(0.0, t=t)

    # the deck where the plan expected it: the plan is flown as it is, however fast
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID)
    out = [g.apply(t, *plan(t), deck, True, planned_at=deck) for t in np.arange(0, 1.5, 0.004)]
    assert g.engaged is False and g.t_engaged is None
    np.testing.assert_allclose([o[0][2] for o in out], [plan(t)[0][2]
                                                        for t in np.arange(0, 1.5, 0.004)])
    # the deck 10 cm higher than planned: engaged at once, the flare holds the reference back
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID)
    lower = lambda t: _deck(0.1, t=t)  # noqa: E731
    for t in np.arange(0, 1.5, 0.004):
        pos = g.apply(t, *plan(t), deck, True, planned_at=lower)[0]
    assert g.engaged is True and g.t_engaged == 0.0
    assert pos[2] < plan(1.5 - 0.004)[0][2] - 0.05
    # rising 0.2 m/s faster than planned: engaged too; a new attempt starts disengaged
    g = DeckGuard(decel=0.35, speed=0.2, clearance=0.6, skid_offset=SKID)
    g.apply(0.0, *plan(0.0), lambda t: _deck(0.0, -0.2, t), True, planned_at=deck)
    assert g.engaged is True
    g.reset()
    assert g.engaged is False
    g.engage(3.0)  # the pilot's: a deck predicted with a large heave sigma at t_m
    g.engage(4.0)
    assert g.engaged is True and g.t_engaged == 3.0
