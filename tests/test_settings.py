"""Settings declared once (heli_mj.settings, heli_mj.serde, heli_mj.cli.common): a config built
with its defaults is the default run, bad values name the field and what is allowed, the CLI's
options are the config's fields, and configs round-trip through plain dicts."""

import pytest

from heli_mj.cli.main import build_parser
from heli_mj.control.cascade import CascadeConfig
from heli_mj.errors import ConfigError
from heli_mj.missions.landing import LandingConfig
from heli_mj.serde import config_from_dict, config_to_dict, jsonable


def test_defaults_built_by_hand_are_the_default_run():
    # the trap of 0.1.0: LandingConfig(cascade=CascadeConfig()) turned tilt compensation off
    assert LandingConfig(cascade=CascadeConfig()) == LandingConfig()
    assert CascadeConfig().tilt_compensation is True


@pytest.mark.parametrize("kw, msg", [
    ({"planner": "x"}, "LandingConfig.planner='x' is not one of once, receding"),
    ({"timing": "soon"}, "LandingConfig.timing='soon' is not one of quiescent, fixed"),
    ({"timestep": 0.01}, "LandingConfig.timestep=0.01 is out of range: allowed"),
    ({"dt_pf": float("nan")}, "LandingConfig.dt_pf=nan"),
    ({"start": (1.0, 2.0)}, "needs three numbers"),
    ({"start": (1.0, 2.0, -500.0)}, "LandingConfig.start=(1.0, 2.0, -500.0) is out of range"),
    ({"start": (1.0, 2.0, 0.5)}, "z = 0.5 m is below the deck"),
    ({"seed": -1}, "LandingConfig.seed=-1 is out of range"),
    ({"replan_shift": "yes"}, "LandingConfig.replan_shift='yes' is not true or false"),
    ({"replan_continuous": 1}, "LandingConfig.replan_continuous=1 is not true or false"),
])
def test_bad_values_name_the_field_and_what_is_allowed(kw, msg):
    with pytest.raises(ConfigError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        LandingConfig(**kw)


def test_cli_options_are_the_config_fields():
    from heli_mj.cli.common import config_overrides, given_options

    ap = build_parser()
    for cmd in ("land", "sweep", "campaign"):
        args = ap.parse_args([cmd])  # no flag given: the config built with its defaults
        assert LandingConfig(**config_overrides(args)) == LandingConfig(), cmd
        assert given_options(args) == []
    a = ap.parse_args(["land", "--dt-pf", "2.5", "--start", "1", "2", "-6", "--timestep",
                       "0.0005", "--prediction", "6"])
    assert (a.cfg_dt_pf, a.cfg_start, a.cfg_timestep, a.cfg_prediction_s) == (
        2.5, [1.0, 2.0, -6.0], 0.0005, 6.0)
    assert LandingConfig(**config_overrides(a)).start == (1.0, 2.0, -6.0)
    assert sorted(given_options(a)) == ["--dt-pf", "--prediction", "--start", "--timestep"]


def test_config_round_trip_and_unknown_fields():
    cfg = LandingConfig(dt_pf=1.5, start=(1.0, 2.0, -7.0), planner="receding")
    d = config_to_dict(cfg)
    assert config_from_dict(LandingConfig, d) == cfg
    with pytest.raises(ConfigError, match=r"LandingConfig: unknown field\(s\) 'flaps'; allowed:"):
        config_from_dict(LandingConfig, {**d, "flaps": 1})
    with pytest.raises(ConfigError, match=r"LandingConfig.mpc: unknown field\(s\) 'Tz'"):
        config_from_dict(LandingConfig, {**d, "mpc": {**d["mpc"], "Tz": 1}})


def test_one_json_cleaner():
    import numpy as np

    got = jsonable({"a": np.float64(1.5), 2: (np.int64(3), float("inf")), "b": np.array(
        [[1.0, np.nan]]), "c": np.bool_(True)})
    assert got == {"a": 1.5, "2": [3, None], "b": [[1.0, None]], "c": True}
    assert type(got["a"]) is float and type(got["c"]) is bool


def test_deck_and_gust_settings_on_the_land_command():
    from heli_mj.missions.scenario import DeckSpec, GustSpec
    from heli_mj.world.deck import SinusoidDeck
    from heli_mj.world.seastate import SeaStateDeck

    ap = build_parser()
    a = ap.parse_args(["land"])
    from heli_mj.cli.common import config_overrides

    assert DeckSpec(**config_overrides(a, "deckspec_")) == DeckSpec()
    assert GustSpec(**config_overrides(a, "gustspec_")).build() is None
    assert DeckSpec().build(2.0) == SinusoidDeck(dt_pf=2.0)  # the default landing's deck
    a = ap.parse_args(["land", "--deck", "seastate", "--sea-state", "5", "--deck-seed", "3",
                       "--gust", "impulse", "--gust-amplitude", "2", "--gust-time", "9"])
    deck = DeckSpec(**config_overrides(a, "deckspec_")).build()
    assert isinstance(deck, SeaStateDeck) and deck.seed == 3
    g = GustSpec(**config_overrides(a, "gustspec_")).build()
    assert (g.kind, g.amplitude, g.t0) == ("impulse", 2.0, 9.0)
    with pytest.raises(ConfigError, match="DeckSpec.sea_state=6 is not one of 3, 4, 5"):
        DeckSpec(sea_state=6)
    # the ship: the frigate's hull and pad, the same sea
    a = ap.parse_args(["land", "--deck", "seastate", "--sea-state", "4", "--ship", "frigate"])
    frigate = DeckSpec(**config_overrides(a, "deckspec_")).build()
    from heli_mj.world.seastate import sea_state

    assert frigate == sea_state(4, ship="frigate")
    assert frigate != DeckSpec(model="seastate").build()


def test_sea_state_options_on_eq61_deck_are_refused(capsys):
    from heli_mj.cli.main import main

    # a sea-state option on eq. 6.1's deck would be ignored: refused in one line, nothing flown
    assert main(["land", "--sea-state", "5", "--ship", "frigate", "--no-video"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["heli-mj: error: --sea-state, --ship apply only to a sea-state deck: add "
                   "--deck seastate"]
