"""Campaign config and sampling (heli_mj.campaign.config, .sampling): rows depend only on
(config, seed, index), round-trip through JSON, stay inside their ranges, and keep the bytes
(config hash, row inputs) campaigns written before were made of."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest
from _campaign_helpers import BASE, FAST

from heli_mj import ConfigError, HeliMjError
from heli_mj.campaign import CampaignConfig, build_input, deck_features, sample_row
from heli_mj.world.deck import SinusoidDeck
from heli_mj.world.seastate import SeaStateDeck
from heli_mj.world.wind import Gust


def _digest(obj) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def test_rows_depend_only_on_seed_and_index():
    cfg = CampaignConfig(seed=3)
    assert sample_row(cfg, 5) == sample_row(CampaignConfig(seed=3), 5)
    assert sample_row(cfg, 5) != sample_row(cfg, 6)
    assert sample_row(cfg, 5) != sample_row(CampaignConfig(seed=4), 5)
    models = set()
    for i in range(40):
        spec = sample_row(cfg, i)
        json.dumps(spec, allow_nan=False)  # plain JSON
        inp = build_input(spec)
        models.add(spec["deck"]["model"])
        # the LandingConfig round-trips exactly through JSON (nested dataclasses, tuples)
        back = build_input(json.loads(json.dumps(spec)))
        assert back.cfg == inp.cfg and back.deck == inp.deck and back.wind == inp.wind
        assert inp.cfg == dataclasses.replace(cfg.base, dt_pf=inp.cfg.dt_pf,
                                              start=inp.cfg.start, seed=inp.cfg.seed)
        off = np.asarray(inp.cfg.start) - np.asarray(cfg.start_center)
        assert np.all(np.abs(off) <= np.asarray(cfg.start_half_range))
        g = inp.wind
        assert isinstance(g, Gust) and 0 <= g.amplitude <= cfg.max_gust
        assert np.linalg.norm(g.direction) == pytest.approx(1.0, abs=1e-12)
        assert abs(g.direction[2]) <= np.sin(np.radians(cfg.gust_elevation_deg)) + 1e-12
        assert 0 <= g.t0 <= cfg.landing_window_s
        if isinstance(inp.deck, SinusoidDeck):
            assert 0.2 <= inp.deck.scale <= 1.2 and 0 <= inp.cfg.dt_pf < 2 * np.pi
        else:
            assert isinstance(inp.deck, SeaStateDeck) and spec["deck"]["sea_state"] in (3, 4)
    assert models == {"sinusoid", "seastate"}
    only = CampaignConfig(deck_models=("sinusoid", "seastate"), deck_share=(1.0, 0.0))
    assert {sample_row(only, i)["deck"]["model"] for i in range(20)} == {"sinusoid"}


def test_config_errors_name_the_value():
    with pytest.raises(HeliMjError, match="deck_models"):
        CampaignConfig(deck_models=("waves",))
    with pytest.raises(HeliMjError, match="deck_share"):
        CampaignConfig(deck_share=(1.0,))
    with pytest.raises(HeliMjError, match="max_gust"):
        CampaignConfig(max_gust=-1.0)
    with pytest.raises(HeliMjError, match="sea_states"):
        CampaignConfig(sea_states=(7,))


def test_config_round_trips_through_json_and_refuses_unknown_fields():
    cfg = CampaignConfig(**{k: v for k, v in FAST.items() if k != "progress"})
    d = json.loads(json.dumps(cfg.to_dict()))
    assert CampaignConfig.from_dict(d) == cfg and CampaignConfig.from_dict(d).hash() == cfg.hash()
    assert CampaignConfig.from_dict(d).base == BASE
    with pytest.raises(ConfigError, match="unknown field.*'gusts'"):
        CampaignConfig.from_dict({**d, "gusts": 3})
    with pytest.raises(ConfigError, match="base: unknown field.*'flaps'"):
        CampaignConfig.from_dict({**d, "base": {**d["base"], "flaps": 1}})


def test_config_hash_and_row_inputs_are_unchanged():
    # written by the campaigns of earlier versions: a change here would refuse to resume them
    # (0.2.0 changed them once: LandingConfig.timestep is None, "the scene's", not 0.001;
    # and again with the 250 Hz control tick, LandingConfig.control_every 1 -> 4: rows flown
    # at 1 kHz must not be resumed at 250 Hz; and with LandingConfig.prediction, the deck
    # predictor settings: the rows of a default campaign fly as before, but a folder written
    # before does not record its deck predictor; and with the terminal phase's settings,
    # DeckPredictionConfig.press_m / press_s / relative: realistic rows fly differently; and
    # with the deck guard, DeckPredictionConfig.guard_* / press_rate and the realistic
    # preset's weight-on-skids switches without debounce: realistic rows fly differently, the
    # thesis's rows as before but under a config that records the new settings; and with the
    # realistic preset's terminal attitude and DeckPredictionConfig.terminal_rate_deg_s: the
    # same, realistic rows on eq. 6.1's deck fly differently; and with the contact logic past
    # t_m, DeckPredictionConfig.let_down_rate / let_down_gap / pad_track_s: realistic rows
    # touching down late fly differently; and with LandingConfig.replan_shift, on in the
    # realistic preset: its receding replans fly differently; and with
    # CascadeConfig.thrust_observer_* and GearConfig.deck_lock / harpoon_* / grid_radius_m,
    # on in realistic_air only: the other presets' rows fly as before)
    assert CampaignConfig().hash() == "ccbec151e53006ec"
    assert CampaignConfig(seed=1).hash() == "8605aa37bdc90d51"
    fast = CampaignConfig(**{k: v for k, v in FAST.items() if k != "progress"})
    assert fast.hash() == "6a8a514b4db798ea"
    cfg = CampaignConfig(seed=1)
    digests = {i: _digest(sample_row(cfg, i)) for i in (0, 1, 2, 3, 17)}
    # (the row inputs carry the landing's sensing settings since the realistic preset, its
    # deck prediction settings since the deck predictors fly, and the RMS deck limits'
    # settings since those, and the thrust observer's and the deck lock's since those: the
    # default campaign's decks, starts and gusts are unchanged)
    assert digests == {0: "02a472d6ed5a8822", 1: "7c6916e7b8b75295", 2: "24583f66d4a37eaf",
                       3: "54f4517000908eaf", 17: "e4a635478d0afcda"}
    f0 = deck_features(build_input(sample_row(cfg, 0)).deck)  # a sea-state deck
    f1 = deck_features(build_input(sample_row(cfg, 1)).deck)  # an eq. 6.1 deck
    for got, want in ((f0, (0.9298650090986322, 0.8209586847229418, 3.1635178336083323)),
                      (f1, (0.22942191729752315, 0.05462426602321979, 6.99621623250674))):
        assert list(got) == ["deck_amplitude_m", "deck_heave_m", "deck_tilt_deg"]
        np.testing.assert_allclose(list(got.values()), want, rtol=1e-12)


def test_air_dimensions_are_drawn_after_the_rest():
    from heli_mj.missions.presets import preset

    base = preset("realistic_air")
    plain = CampaignConfig(seed=2, base=base)
    air = CampaignConfig(seed=2, base=base, wind_over_deck_range=(0.0, 15.0),
                         turbulence_levels=("light", "moderate"))
    assert air.hash() != plain.hash()
    winds, levels = [], set()
    for i in range(30):
        a, p = sample_row(air, i), sample_row(plain, i)
        # everything but the air is the row drawn without the air dimensions
        la, lp = dict(a["landing"]), dict(p["landing"])
        la.pop("air"), lp.pop("air")
        assert la == lp and a["deck"] == p["deck"] and a["wind"] == p["wind"]
        cfg = build_input(a).cfg
        assert 0.0 <= cfg.air.wind_over_deck <= 15.0
        assert cfg.air.rotor_inflow == base.air.rotor_inflow == "on"  # the rest of the base's
        winds.append(cfg.air.wind_over_deck)
        levels.add(cfg.air.turbulence)
    assert levels == {"light", "moderate"} and np.ptp(winds) > 10.0
    with pytest.raises(HeliMjError, match="wind_over_deck_range"):
        CampaignConfig(wind_over_deck_range=(5.0, 1.0))
    with pytest.raises(HeliMjError, match="turbulence_levels"):
        CampaignConfig(turbulence_levels=("stormy",))
