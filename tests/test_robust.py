"""Nothing lost, nothing misreported: the faults and bad inputs a hostile user tried, one test
per finding (false trim failures, disk full, a wave-off hiding a crash, --replay ignoring
options, TOML tables, MUJOCO_GL, locks, byte-identical logs, checks at the edge, deck motions,
hand-edited rows). Signals are in test_robust_signals.py, the fuzz test in test_fuzz.py."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from _robust_helpers import cli, env, one_line, readable, run_main, short_flights

from heli_mj import ConfigError, HeliMjError, SimulationError, SinkError
from heli_mj.model.params import HeliParams
from heli_mj.model.trim import TRIM_TOL, check_hover, trim


def _toml(tmp_path, text: str | bytes, name: str = "p.toml"):
    f = tmp_path / name
    (f.write_bytes if isinstance(text, bytes) else f.write_text)(text)
    return f


def _refused(rc: int, out: str, err: str, *needles: str) -> None:
    assert rc == 2, (rc, out, err)
    assert one_line(err) and err.startswith("heli-mj: error: "), err
    assert "Traceback" not in err + out
    for n in needles:
        assert n in err, (n, err)


# -- 1. the trim is judged by its residual; a helicopter that cannot hover is refused -------
def test_trim_of_valid_parameters_is_judged_by_its_residual():
    """fsolve says "xtol too small" for 27 of these 200 sets (and m = 8.1, 8.3, 10.1, 10.2 kg)
    at a residual of 1e-15: they are trims."""
    rng = np.random.default_rng(0)
    sets = [dict(m=8.2 * f[0], Ixx=0.18 * f[1], Iyy=0.34 * f[2], Izz=0.28 * f[3])
            for f in rng.uniform(0.8, 1.2, (200, 4))]
    sets += [dict(m=m) for m in (8.1, 8.3, 10.1, 10.2)] + [dict(Ixx=0.2)]
    for kw in sets:
        t = trim(HeliParams(**kw))
        assert t.residual <= TRIM_TOL, kw
        assert t.u0[2] == pytest.approx(kw.get("m", 8.2) * 9.81, rel=0.01)


def test_trim_and_analyze_accept_the_parameter_file_that_failed(tmp_path):
    f = _toml(tmp_path, "[helicopter]\nIxx = 0.2\n")
    for cmd in ("trim", "analyze"):
        rc, out, err = run_main([cmd, "--params", f, "--json"])
        assert rc == 0 and err == "", err
    assert json.loads(out)["attitude_ctrb_rank"] == 6


def test_a_helicopter_that_cannot_hover_is_refused_up_front_by_how_much(tmp_path):
    f = _toml(tmp_path, "m = 1000.0\n")
    for argv in (["trim"], ["land", "--no-video", "--out", tmp_path / "land"],
                 ["campaign", "-n", "1", "--workers", "1", "--out", tmp_path / "camp"]):
        _refused(*run_main([*argv, "--params", f]), "cannot hover",
                 "T_M = 9030.7 N, 8780.7 N above the collective's limit 250 N")
    assert not (tmp_path / "camp").exists()  # refused before the folder was made
    with pytest.raises(SimulationError, match="flapping limit"):
        check_hover(trim(HeliParams()), flap_rad=1e-4)


# -- 2. a sink that fails fails the run; the verdict is printed, marked as not saved --------
def test_a_failed_log_write_fails_the_run_and_keeps_the_verdict(monkeypatch, tmp_path):
    from heli_mj.io.mcap import sink

    def full(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(sink._WriterThread, "_drain", full)
    short_flights(monkeypatch)
    rc, out, err = run_main(["land", "--json", "--no-video", "--no-plot", "--out", tmp_path])
    _refused(rc, out, err, "landing.mcap", "No space left on device", "removed")
    r = json.loads(out)  # the verdict, marked as not saved
    assert r["not_saved"] == [str(tmp_path / "landing.mcap")] and "touched_down" in r
    assert not (tmp_path / "landing.mcap").exists()


def test_a_full_disk_is_an_error_not_a_safe_landing(tmp_path):
    """`land --out <full tmpfs>` (a real 256 kB tmpfs, where the system lets us mount one)."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if shutil.which("mount") is None or subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
            capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (the injected-error test covers the logic)")
    try:
        p = cli("land", "--preset", "thesis", "--no-video", "--out", mnt)
        assert p.returncode == 2, p.stderr
        assert one_line(p.stderr) and "Traceback" not in p.stderr
        assert "No space left on device" in p.stderr and "landing.mcap" in p.stderr
        assert p.stdout.startswith("SAFE: touchdown") and "NOT SAVED" in p.stdout
        assert sorted(os.listdir(mnt)) == []  # nothing unreadable left behind
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# -- 3. a wave-off never hides what the judge saw; the waved-off helicopter holds a hover ---
def test_verdict_lines_of_wave_offs():
    from heli_mj.io.verdict import verdict_line, verdict_word

    base = {"touched_down": False, "success": False, "safe": False, "waved_off": True,
            "wave_off_reason": "approach infeasible"}
    held = {**base, "hover_held": True, "hold_error_m": 0.02, "hold_max_tilt_deg": 3.0}
    assert verdict_line(held) == "WAVED OFF: approach infeasible; held the hover within 0.02 m"
    lost = {**base, "hover_held": False, "hold_error_m": 44.0, "hold_max_tilt_deg": 179.0,
            "crash": True}
    assert verdict_word(lost) == "WAVED OFF and CRASHED"
    assert verdict_line(lost) == (
        "WAVED OFF and CRASHED: approach infeasible; could not hold the hover: 44.00 m off the "
        "hold point, tilted up to 179 deg; events: crash")
    drift = {**base, "hover_held": False, "hold_error_m": 3.0, "hold_max_tilt_deg": 10.0}
    assert verdict_word(drift) == "WAVED OFF, hover NOT held"


def test_a_waved_off_helicopter_holds_its_hover():
    from heli_mj.missions.landing import LandingConfig, land

    cfg = replace(LandingConfig(touchdown_s=0.3, timing="fixed", hover_height=10.0),
                  approach_s=0.3)
    r = land(cfg)
    assert r["waved_off"] and r["hover_held"] and r["hold_error_m"] < 0.05
    assert not r["crash"] and r["hold_point"] == [0.0, 0.0, -10.0]


def test_a_tumble_far_from_the_deck_is_reported_as_a_crash():
    """--start 100 100 -100: the approach tumbles (it fell 44 m through the deck's plane);
    the verdict says so, not just "waved off"."""
    from heli_mj.io.verdict import verdict_word
    from heli_mj.missions.landing import LandingConfig, land

    r = land(LandingConfig(start=(100.0, 100.0, -100.0)))
    assert r["crash"] and not r["safe"]
    assert "CRASH" in verdict_word(r) or verdict_word(r) == "NO TOUCHDOWN"
    if r["waved_off"]:
        assert r["hover_held"] is False and verdict_word(r) == "WAVED OFF and CRASHED"


# -- 4. --replay refuses the options it would ignore; 14. hand-edited rows ------------------
@pytest.fixture()
def results_file(tmp_path):
    from heli_mj.campaign import CampaignConfig, sample_row

    row = {"index": 0, "config_hash": "x", "input": sample_row(CampaignConfig(), 0),
           "result": {"safe": True}}
    f = tmp_path / "results.jsonl"
    f.write_text(json.dumps(row) + "\n")
    return f, row


def test_replay_refuses_options_it_would_ignore(results_file, tmp_path):
    f, _ = results_file
    p = _toml(tmp_path, "m = 8.0\n")
    _refused(*run_main(["land", "--replay", f"{f}:0", "--planner", "receding", "--dt-pf", "1",
                        "--params", p, "--out", tmp_path]),
             "--planner, --dt-pf, --params would be ignored")
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"n": 1}, indent=1))
    _refused(*run_main(["land", "--replay", f"{summary}:0", "--out", tmp_path]),
             "is not a campaign results file", "results.jsonl:ROW")


def test_a_hand_edited_row_of_the_wrong_type_is_one_line(results_file, tmp_path):
    f, row = results_file
    for path, value, needle in ((("landing", "dt_pf"), "0.5", "LandingConfig.dt_pf='0.5'"),
                                (("wind", "params", "amplitude"), [1], "Gust.amplitude=[1]"),
                                (("landing", "mpc", "Ts"), "fast", "LandingConfig.mpc.Ts"),
                                (("landing", "judge", "v_par_max"), -1.0, "v_par_max")):
        bad = json.loads(json.dumps(row))
        d = bad["input"]
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
        f.write_text(json.dumps(bad) + "\n")
        _refused(*run_main(["land", "--replay", f"{f}:0", "--out", tmp_path]), needle)


# -- 5. TOML: top-level keys beside a [helicopter] table; 13. a binary file ----------------
def test_parameter_files_refuse_what_they_would_drop(tmp_path):
    f = _toml(tmp_path, "m = 3.0\n[helicopter]\nIxx = 0.2\n")
    with pytest.raises(HeliMjError, match="'m' outside the \\[helicopter\\] table"):
        HeliParams.from_toml(f)
    assert HeliParams.from_toml(_toml(tmp_path, "[helicopter]\nm = 3.0\n")).m == 3.0
    for text, needle in ((bytes(range(256)), "is not UTF-8 text"),
                         ("helicopter = 5\n", "must be a table"),
                         (f"m = 1{'0' * 5000}\n", "is not valid TOML"),
                         (f"m = 1{'0' * 400}\n", "must be a finite number"),
                         ("m = [1]\n", "is not a number")):
        with pytest.raises(HeliMjError, match=needle):
            HeliParams.from_toml(_toml(tmp_path, text))
        _refused(*run_main(["trim", "--params", tmp_path / "p.toml"]), needle)


# -- 6. mujoco and GL only when a command needs them; a bad MUJOCO_GL is one line ----------
def test_help_and_version_load_no_mujoco_and_gl_errors_are_one_line(tmp_path):
    code = ("import sys; from heli_mj.cli.main import build_parser; build_parser(); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'OpenGL')))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env())
    assert p.stdout.strip() == "[]", p.stderr
    p = cli("--help", MUJOCO_GL="osmesa")
    assert p.returncode == 0 and "mcap-recover" in p.stdout and p.stderr == ""
    p = cli("--version", MUJOCO_GL="bogus")
    assert p.returncode == 0 and p.stdout.startswith("heli-mj ") and p.stderr == ""
    p = cli("gust", MUJOCO_GL="bogus")
    assert p.returncode == 2 and one_line(p.stderr)
    assert "MUJOCO_GL='bogus' is not one of egl, osmesa, glx, glfw, disable" in p.stderr
    # a backend that cannot load: mujoco 4.0.0 failed at its import (a command without video
    # then refused in one line); 4.0.1 loads the backend when a context is made, so a
    # command that renders nothing runs, and one that renders fails in one line at its
    # first context (no traceback, not even the "Exception ignored" of a half-made context)
    probe = subprocess.run([sys.executable, "-c", "import mujoco"], capture_output=True,
                           text=True, env=env(MUJOCO_GL="osmesa"))
    p = cli("gust", "--duration", "0.1", "--t-gust", "0", MUJOCO_GL="osmesa")
    if probe.returncode != 0:
        assert p.returncode == 2 and one_line(p.stderr) and "Traceback" not in p.stderr
        assert "cannot load its osmesa OpenGL backend" in p.stderr
    else:
        assert p.returncode == 0 and p.stderr == "" and "step gust" in p.stdout
    p = cli("land", "--preset", "thesis", "--out", tmp_path / "osmesa", "--size", "320x240",
            MUJOCO_GL="osmesa")
    if p.returncode != 0:  # no OSMesa on this machine (the usual case): one line
        assert p.returncode == 2 and one_line(p.stderr), p.stderr
        assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr
        assert "OpenGL" in p.stderr and "--no-video" in p.stderr
    p = cli("land", "--out", tmp_path, PYOPENGL_PLATFORM="osmesa")
    assert p.returncode == 2 and one_line(p.stderr) and "{!r}" not in p.stderr
    assert "PYOPENGL_PLATFORM='osmesa' contradicts MUJOCO_GL='egl': unset" in p.stderr


# -- 10. output folders are locked for the run -----------------------------------------------
def test_a_second_run_into_a_locked_folder_is_refused(tmp_path):
    from heli_mj.campaign import run_campaign
    from heli_mj.files import LOCK_NAME, FolderLock

    with FolderLock(tmp_path):  # as another run holding it
        _refused(*run_main(["land", "--no-video", "--out", tmp_path]),
                 f"is in use by another heli-mj run (pid {os.getpid()})")
        with pytest.raises(SinkError, match="in use"):
            run_campaign(1, out_dir=tmp_path, progress=False)
        assert sorted(os.listdir(tmp_path)) == [LOCK_NAME]
    assert os.listdir(tmp_path) == []  # released and removed


# -- 12. the same seed gives the same MCAP bytes ---------------------------------------------
def test_two_identical_runs_write_byte_identical_logs(tmp_path):
    for d in ("a", "b"):
        p = cli("land", "--no-video", "--no-plot", "--json", "--out", tmp_path / d)
        assert p.returncode == 0, p.stderr
        assert "wall_s" in json.loads(p.stdout)  # wall-clock figures: on stdout only
    assert subprocess.run(["cmp", tmp_path / "a/landing.mcap", tmp_path / "b/landing.mcap"]
                          ).returncode == 0


# -- 13. everything a user types is checked once, at the edge -------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["gust", "--t-gust", "100", "--duration", "10"], "outside the run"),
    (["land", "--start", "0", "0", "0"], "too near the deck"),
    (["land", "--start", "0", "0", "0.5"], "below the deck"),
    (["land", "--timestep", "0.004"], "--timestep=0.004 is out of range: allowed <= 0.002"),
    (["land", "--dt-pf", "-inf"], "--dt-pf must be finite, got '-inf'"),
    (["land", "--dt-pf", "-1e5"], "--dt-pf=-1e5 is out of range"),
    (["land", "--out", "/proc"], "does not accept new files"),
    (["land", "--replay", "nofile"], "must be FILE:ROW"),
    (["campaign", "--backend", "ray", "--ray-address", "127.0.0.1:1"], "Ray"),
])
def test_bad_input_is_refused_at_the_edge(argv, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _refused(*run_main(argv), needle)
    assert os.listdir(tmp_path) == []  # refused before anything was written


def test_a_symlink_loop_is_named(tmp_path):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    _refused(*run_main(["land", "--out", tmp_path / "a"]), "symlink loop")


def test_ray_missing_leaves_no_folder(monkeypatch, tmp_path):
    from heli_mj.campaign import run_campaign

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails
    with pytest.raises(HeliMjError, match="needs Ray"):
        run_campaign(1, out_dir=tmp_path / "c", backend="ray", progress=False)
    assert not (tmp_path / "c").exists()


def test_campaign_files_get_the_users_umask(monkeypatch, tmp_path):
    from heli_mj.campaign import run_campaign, runners

    monkeypatch.setattr(runners, "land", lambda *a, **k: {"touched_down": False,
                                                           "success": False, "safe": False})
    old = os.umask(0o022)
    try:
        run_campaign(2, out_dir=tmp_path, progress=False)
    finally:
        os.umask(old)
    for name in ("campaign.json", "summary.json", "results.jsonl"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


def test_a_video_without_a_frame_is_removed(tmp_path):
    from heli_mj.io.video.sink import VideoSink
    from heli_mj.sim.loop import BasePilot, Simulation
    from heli_mj.sim.scene import Scene
    from heli_mj.world.deck import SinusoidDeck

    class Idle(BasePilot):
        def command(self, obs):
            return None

    v = VideoSink(tmp_path / "x.mp4", size=(64, 64))
    v.start(Simulation(Scene(), SinusoidDeck(), Idle()))
    v.close()  # interrupted before the first frame
    assert not (tmp_path / "x.mp4").exists() and v.removed == "no frame yet"


# -- 14. a user's deck motion is checked against its own poses ------------------------------
def test_an_inconsistent_deck_motion_is_refused_naming_the_dof():
    from heli_mj.missions.landing import land
    from heli_mj.world.deck import DeckState, SinusoidDeck
    from heli_mj.world.deck_check import check_deck_motion

    class Heave:
        mean_position = (0.0, 0.0, 0.0)

        def __init__(self, rate: float):
            self.rate = rate

        def state(self, t):
            z = 0.4 * np.sin(0.8 * t)
            zero = np.zeros(3)
            return DeckState(t=t, position=np.array([0.0, 0.0, z]), euler=zero,
                             velocity=np.array([0.0, 0.0, self.rate * np.cos(0.8 * t)]),
                             euler_rate=zero,
                             acceleration=np.array([0.0, 0.0, -0.256 * np.sin(0.8 * t)]),
                             euler_acc=zero)

    check_deck_motion(Heave(0.32))  # the README's heaving deck: consistent
    check_deck_motion(SinusoidDeck())
    with pytest.raises(ConfigError, match=r"velocity in down \(z\) is not the derivative"):
        land(deck=Heave(0.0))  # zero velocities: refused before anything is flown


def test_results_stay_readable_after_a_campaign(monkeypatch, tmp_path):
    """Every file a campaign leaves is whole (written atomically or line by line)."""
    from heli_mj.campaign import run_campaign, runners

    monkeypatch.setattr(runners, "land", lambda *a, **k: {"touched_down": False,
                                                           "success": False, "safe": False})
    run_campaign(3, out_dir=tmp_path, progress=False)
    for name in os.listdir(tmp_path):
        assert readable(tmp_path / name) is None, name
