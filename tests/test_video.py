"""VideoSink: the MP4 reads back with the asked size and frame count, its frames are not blank
and show the verdict at the end, rendering changes nothing in the simulation, its defaults are
`heli-mj land`'s, and a run stopped with Ctrl-C leaves a playable MP4 and a readable MCAP.
(Cameras, renderer, overlay and encoder have their own test_video_*.py.)"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from _sink_helpers import Recorder, film, frames_of, make_sim
from mcap.reader import make_reader

from heli_mj import HeliMjError
from heli_mj.io.video.sink import VideoSink
from heli_mj.sim.loop import run_with_sinks

DURATION = 2.0
FPS = 30
W, H = 320, 240
HOLD = 0.5


@pytest.fixture(scope="module")
def filmed(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "run.mp4"
    return film(path, DURATION, fps=FPS, size=(W, H), hold_s=HOLD)


def test_size_and_frame_count(filmed):
    frames = filmed["frames"]
    assert frames.shape[1:] == (H, W, 3)
    n_run = len(filmed["sink"].frame_times)
    assert abs(n_run - DURATION * FPS) <= 1
    assert len(frames) == n_run + round(HOLD * FPS)
    np.testing.assert_allclose(np.diff(filmed["sink"].frame_times), 1 / FPS, atol=1.5e-3)


def test_frames_are_not_blank_and_change(filmed):
    frames = filmed["frames"].astype(float)
    assert all(f.std() > 15 for f in frames)
    lower = frames[:, H // 3:]  # below the text overlay
    diffs = [np.abs(lower[k + 5] - lower[k]).mean() for k in range(0, 55, 5)]
    assert min(diffs) > 0.5
    # the held verdict frames differ from the last flown frame only by the verdict text
    n_run = len(filmed["sink"].frame_times)
    assert np.abs(frames[n_run] - frames[n_run - 1]).mean() > 0.2
    assert np.abs(frames[-1] - frames[n_run]).mean() < 1.0


def test_rendering_changes_nothing(filmed):
    rec = Recorder()
    sim, _, make_result = make_sim([rec])
    run_with_sinks(sim, DURATION, make_result)
    np.testing.assert_array_equal(np.array(rec.x), np.array(filmed["rec"].x))
    np.testing.assert_array_equal(sim.scene.data.qpos, filmed["sim"].scene.data.qpos)
    np.testing.assert_array_equal(sim.scene.data.qvel, filmed["sim"].scene.data.qvel)
    m0, m1 = sim.scene.model, filmed["sim"].scene.model
    assert m1.vis.quality.offsamples == m0.vis.quality.offsamples


def test_both_views_side_by_side(tmp_path):
    path = tmp_path / "both.mp4"
    sink = VideoSink(path, fps=20, size=(2 * W, H), view="both", shadows=False, hold_s=0)
    sim, _, make_result = make_sim([sink])
    run_with_sinks(sim, 0.5, make_result)
    frames = frames_of(path)
    assert frames.shape == (10, H, 2 * W, 3)
    assert frames[:, :, :W].std() > 15 and frames[:, :, W:].std() > 15
    assert [p.view for p in sink.cameras[0]] == ["chase", "wide"]
    t = sink.frame_times[-1]
    assert all(p.in_view(sim.scene.data.qpos[0:3]) for p in sink.cameras[-1]), t


def test_bad_options_are_one_line_errors(tmp_path):
    for kw, msg in ((dict(size=(300, 240)), "multiples of 16"), (dict(view="top"), "view"),
                    (dict(fps=0), "fps")):
        with pytest.raises(HeliMjError, match=msg):
            VideoSink(tmp_path / "x.mp4", **kw)
    with pytest.raises(HeliMjError, match="mp4"):
        VideoSink(tmp_path / "x.avi")
    with pytest.raises(HeliMjError, match="does not exist"):
        VideoSink(tmp_path / "no" / "x.mp4")


def test_defaults_are_the_cli_defaults(tmp_path):
    """`heli-mj land` passes fps, size, view and shadows (the [outputs] of its scenario:
    defaults < file < options); a VideoSink made without them films the same way (shadows
    off: --shadows is opt-in)."""
    import inspect

    from heli_mj.cli.common import scenario
    from heli_mj.cli.main import build_parser

    o = scenario(build_parser().parse_args(["land"])).outputs
    defaults = inspect.signature(VideoSink).parameters
    assert o.shadows is False
    for name in ("fps", "size", "view", "shadows"):
        assert defaults[name].default == getattr(o, name), name
    assert VideoSink(tmp_path / "x.mp4").shadows is False


SCRIPT = """
import sys
from _sink_helpers import make_sim
from heli_mj.sim.loop import run_with_sinks
from heli_mj.io import McapSink, VideoSink

out = sys.argv[1]

class Progress:
    def start(self, sim): self.k = 0
    def step(self, rec):
        if rec.t >= 0.5 * self.k:
            print(f"t={rec.t:.2f}", flush=True)
            self.k += 1
    def finish(self, result): pass
    def close(self): pass

sinks = [McapSink(out + "/run.mcap"), VideoSink(out + "/run.mp4", size=(320, 240),
         shadows=False), Progress()]
sim, _, make_result = make_sim(sinks, t_drop=1e9)
run_with_sinks(sim, 60.0, make_result)
print("not interrupted", flush=True)
"""


def test_sigint_leaves_readable_mcap_and_playable_mp4(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(SCRIPT))
    tests_dir = Path(__file__).resolve().parent
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(tests_dir), str(tests_dir.parent), env.get("PYTHONPATH", "")])
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.startswith("t=1.50"):
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "KeyboardInterrupt" in err
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        state_t, logs = [], []
        for _, ch, m in reader.iter_messages():
            if ch.topic == "/state":
                state_t.append(m.log_time * 1e-9)
            elif ch.topic == "/log":
                logs.append(json.loads(m.data)["message"])
            assert ch.topic != "/touchdown"
    assert state_t[0] == 0.0 and 1.5 <= state_t[-1] < 30.0
    assert np.all(np.diff(state_t) > 0)
    assert logs[-1].startswith("run interrupted")
    frames = frames_of(tmp_path / "run.mp4")
    assert frames.shape[1:] == (240, 320, 3) and len(frames) >= 45
    assert frames[-1].std() > 15
