"""Landing on the moving deck (thesis ch. 6-7): strategy, planner modes, verdicts."""

import json
import subprocess
import sys
from dataclasses import replace

import pytest

from heli_mj.missions.landing import LandingConfig, land

KEYS = {"success", "safe", "waved_off", "v_norm", "v_par", "s_e", "alpha_e_deg", "t_touchdown",
        "bounces", "tail_strike", "tipped_over", "slide", "planner", "qp_solves"}


@pytest.fixture(scope="module")
def default_landing():
    return land(LandingConfig(dt_pf=0.0))


def test_default_landing_at_dt_pf_0_is_safe(default_landing):
    r = default_landing
    assert KEYS <= set(r)
    assert r["safe"] and r["success"] and not r["waved_off"]
    # better than the thesis's worst row of Table 7.1
    assert r["v_norm"] < 0.42 and r["v_par"] < 0.40 and r["s_e"] < 0.05
    assert r["alpha_e_deg"] < 9.4
    assert r["settled_force_ratio"] == pytest.approx(1.0, abs=0.05)  # resting on its skids


def test_other_start_and_deck_phase():
    r = land(LandingConfig(dt_pf=1.3, start=(-4.0, 2.0, -6.0)))
    assert r["safe"], r


def test_receding_planner_lands():
    r = land(LandingConfig(dt_pf=2.0, planner="receding"))
    assert r["success"] and r["qp_solves"] > 10


def test_impossible_request_is_waved_off_not_an_exception():
    # 0.3 s to come down 10 m: even the retries of 6.3.1 (horizon + 1 s, later starts) cannot
    # make it feasible within the linear-region limits (a 1.3 s touchdown from 2 m is feasible)
    cfg = LandingConfig(touchdown_s=0.3, timing="fixed", max_time=30.0, hover_height=10.0)
    cfg = replace(cfg, approach_s=0.3)
    r = land(cfg)
    assert r["waved_off"] and not r["success"] and not r["safe"]
    assert r["touched_down"] is False
    assert "infeasible" in r["wave_off_reason"] or "waved off" in r["wave_off_reason"]


def test_sinks_change_no_number(default_landing, tmp_path):
    from heli_mj.io.mcap.sink import McapSink
    from heli_mj.io.trace import TraceSink

    r = land(LandingConfig(dt_pf=0.0), sinks=[McapSink(tmp_path / "x.mcap"), TraceSink()])
    for k, v in default_landing.items():
        if k not in ("wall_s", "qp_wall_s"):
            assert r[k] == v, k


def test_cli_land_json_and_bad_values(tmp_path):
    cmd = [sys.executable, "-m", "heli_mj.cli.main", "land", "--json", "--no-video", "--no-plot",
           "--out", str(tmp_path), "--dt-pf", "2.5", "--preset", "thesis"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert KEYS <= set(r) and r["safe"]
    assert (tmp_path / "landing.mcap").stat().st_size > 0
    for bad in (["--planner", "twice"], ["--start", "1", "2"], ["--size", "641x480"],
                ["--dt-pf", "inf"], ["--out", "/proc/heli_mj_cannot_write"]):
        p = subprocess.run([sys.executable, "-m", "heli_mj.cli.main", "land", *bad],
                           capture_output=True, text=True)
        assert p.returncode == 2, bad
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, bad


def test_cli_land_interrupted_leaves_readable_outputs(tmp_path):
    """Ctrl-C in the middle of `heli-mj land`: exit 130, one line, a readable MCAP and a
    playable MP4 up to that point."""
    import os
    import signal
    import time

    import imageio.v3 as iio
    from mcap.reader import make_reader

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen([sys.executable, "-m", "heli_mj.cli.main", "land", "--out", str(tmp_path),
                          "--size", "320x240", "--fps", "10", "--no-plot"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    mcap_path = tmp_path / "landing.mcap"
    t0 = time.time()
    # (a long bound: on a loaded machine the start-up alone took over 60 s; the wait ends as
    # soon as the log has its first records)
    while time.time() - t0 < 300 and (not mcap_path.exists() or mcap_path.stat().st_size < 20000):
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err
    with open(mcap_path, "rb") as f:
        n = sum(1 for _ in make_reader(f).iter_messages(topics=["/state"]))
    assert n > 10
    frames = iio.imread(tmp_path / "landing.mp4", index=None)
    assert frames.shape[1:] == (240, 320, 3) and len(frames) > 3


def test_cli_json_equals_the_mcap_touchdown_message(tmp_path):
    """Equal but for the wall-clock figures, which stay out of the log (same seed, same
    bytes) and are printed with the JSON verdict only. `heli-mj land` with no preset flies
    the realistic one (the EKF on the sensors, the `ar` deck predictor)."""
    from mcap.reader import make_reader

    p = subprocess.run([sys.executable, "-m", "heli_mj.cli.main", "land", "--json", "--no-video",
                        "--no-plot", "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "landing.mcap", "rb") as f:
        msgs = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(
            topics=["/touchdown"])]
    printed = json.loads(p.stdout)
    assert {"wall_s", "qp_wall_s"} <= set(printed)
    assert "estimation" in printed and printed["predictor"] == "ar"  # the realistic preset
    assert printed["gear"] == "compliant" and printed["planner"] == "receding"
    # the README's first command (`heli-mj land`) quotes this landing's verdict line first
    import re
    from pathlib import Path

    from heli_mj.io.verdict import verdict_line

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    quoted = re.search(r"^(\w+: touchdown at .*)$", readme, flags=re.M).group(1)
    assert verdict_line(printed) == quoted
    assert msgs == [{k: v for k, v in printed.items() if not k.endswith("wall_s")}]


def test_short_deck_prediction_waits_for_a_quiet_deck():
    """With the deck known only 5 s ahead (6.1 assumes >= 4 s) there is no window to choose
    t_m from: the helicopter holds the hover until the deck predicted one horizon ahead is
    level, then lands."""
    import numpy as np

    from heli_mj.world.deck import SinusoidDeck

    cfg = LandingConfig(dt_pf=1.0, prediction_s=5.0)
    r = land(cfg)
    assert r["safe"], r
    ds = SinusoidDeck(dt_pf=1.0).state(r["t_m"])
    assert np.degrees(np.arccos(-ds.normal_up[2])) < cfg.quiet_tilt_deg


def test_realistic_touchdown_follows_the_deck_rotation():
    # the realistic preset's uncertain decision lands on the most nearly level predicted deck,
    # which eq. 6.1's deck passes at 15-30 deg/s of roll and pitch rate; with the attitude
    # slaved to the translation the skids met it at v_norm 0.361 m/s (dt_pf = 0.5, against
    # 0.237 at the CG). The terminal attitude (the plan's attitude and rates, the deck's at
    # t_m, over the last 0.5 s) meets it at 0.19 m/s; realistic_air keeps its own cascade
    import dataclasses

    from heli_mj.control.cascade import REALISTIC_AIR_CASCADE
    from heli_mj.missions.presets import REALISTIC_TERMINAL, preset

    cfg = preset("realistic", dt_pf=0.5)
    for k, v in REALISTIC_TERMINAL.items():
        assert getattr(cfg.cascade, k) == v
    assert preset("realistic_air").cascade == REALISTIC_AIR_CASCADE
    assert preset("thesis").cascade.terminal_attitude_s == 0.0
    r = land(cfg)
    assert r["safe"] and not r["attempts"]
    assert r["v_norm"] <= 0.3 and r["v_par"] <= 0.3, r
    # the same landing with the attitude slaved to the translation (the old realistic)
    old = land(dataclasses.replace(cfg, cascade=dataclasses.replace(
        cfg.cascade, terminal_attitude_s=0.0, terminal_lead_s=0.0, terminal_hold_s=0.0)))
    assert old["v_norm"] > 0.3


def test_terminal_attitude_gate_on_the_deck_rotation():
    # realistic and realistic_air: the terminal attitude only on a deck predicted to rotate
    # faster than terminal_rate_deg_s at t_m (eq. 6.1's at its quiet moments; not a frigate's)
    from heli_mj.errors import ConfigError
    from heli_mj.missions.landing_config import DeckPredictionConfig
    from heli_mj.missions.presets import REALISTIC_PREDICTION, preset

    assert preset("realistic").prediction.terminal_rate_deg_s == 10.0
    assert preset("realistic_air").prediction.terminal_rate_deg_s == 10.0
    assert REALISTIC_PREDICTION.terminal_rate_deg_s == 0.0  # the base: always
    with pytest.raises(ConfigError, match="terminal_rate_deg_s"):
        DeckPredictionConfig(terminal_rate_deg_s=-1.0)
