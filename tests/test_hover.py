"""`heli-mj hover` and its mission: station keeping over the pad in moving air."""

from __future__ import annotations

import json
import math

import pytest

from heli_mj.cli.main import main
from heli_mj.missions.hover import HoverConfig, hover
from heli_mj.model.actuators import ActuatorsConfig
from heli_mj.world.air_config import AirConfig


def test_hover_json(capsys):
    rc = main(["hover", "--duration", "3", "--settle", "1", "--turbulence", "moderate",
               "--wind-over-deck", "10", "--actuators", "realistic", "--ground-effect", "on",
               "--rotor-inflow", "on", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["cascade"] == "realistic" and not r["diverged"]
    assert r["config"]["air"]["turbulence"] == "moderate"
    assert r["config"]["air"]["wind_over_deck"] == 10.0
    assert r["config"]["actuators"]["mode"] == "realistic"
    assert 0.0 < r["position_rms_m"] <= r["position_max_m"] < 1.0
    assert len(r["position_rms_axes_m"]) == 3
    i = r["inputs"]
    for k in ("a_rms_deg", "b_rms_deg", "a_max_deg", "b_max_deg", "T_M_std_N", "T_T_std_N"):
        assert math.isfinite(i[k]) and i[k] >= 0.0
    assert i["T_M_range_N"][0] <= i["T_M_mean_N"] <= i["T_M_range_N"][1]
    assert len(i["saturated_share"]) == 4
    assert isinstance(r["goal_met"], bool)
    assert r["samples"] == round(3 / 0.004)


def test_hover_bad_input_is_one_line(capsys):
    assert main(["hover", "--turbulence", "gale"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--turbulence" in err and "moderate" in err
    assert main(["hover", "--wind-over-deck", "-1"]) == 2


def test_hover_is_seeded_and_still_air_holds_exactly():
    cfg = HoverConfig(duration=2.0, settle_s=0.5, air=AirConfig(turbulence="light",
                                                                 wind_over_deck=5.0))
    assert hover(cfg) == hover(cfg)  # figures identical for the same seed
    still = hover(HoverConfig(duration=2.0, settle_s=0.5, deck_scale=0.0))
    assert still["position_max_m"] < 1e-6


def test_delay_beyond_the_margin_diverges_in_mujoco():
    """The redesigned cascade through the realistic actuators: settles with 48 ms of delay,
    goes unstable at 120 ms (linear loop-break critical delay 67 ms)."""
    def run(delay):
        return hover(HoverConfig(duration=4.0, settle_s=16.0, offset=(0.2, 0.2, 0.0),
                                 deck_scale=0.0,
                                 actuators=ActuatorsConfig("realistic", delay)))
    ok = run(0.048)
    assert not ok["diverged"] and ok["position_max_m"] < 0.02
    assert run(0.12)["diverged"]


@pytest.mark.parametrize("bad", [{"offset": (1.0, 2.0)}, {"height": 0.5}])
def test_hover_config_refuses(bad):
    from heli_mj.errors import ConfigError

    with pytest.raises(ConfigError):
        HoverConfig(**bad)
