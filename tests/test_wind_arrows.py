"""The wind-arrow field (`--wind-arrows`, `heli_mj.io.wind_arrows`): the mean air round the
spot, in the MCAP scene (entity "wind", Foxglove arrows turned onto the air's direction) and in
the video (MuJoCo arrow geoms); nothing in still air."""

from __future__ import annotations

import json

import mujoco
import numpy as np
from mcap.reader import make_reader

from heli_mj.io.mcap.scene import arrow
from heli_mj.io.wind_arrows import SECONDS, grid_points, wind_arrows
from heli_mj.missions.landing import build_landing
from heli_mj.missions.presets import preset
from heli_mj.sim import frames


def _rotate(q: dict, v: np.ndarray) -> np.ndarray:
    w, x, y, z = q["w"], q["x"], q["y"], q["z"]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return R @ v


def test_the_arrows_are_the_mean_air_on_the_grid_and_none_in_still_air():
    run = build_landing(preset("realistic_air"))
    arrows = wind_arrows(run.sim)
    pts = grid_points(run.sim.air.spot)
    assert len(arrows) == len(pts) == 50
    v = run.sim.air.mean_field(pts)
    for (a, b), p, w in zip(arrows, pts, v, strict=True):
        assert np.allclose(a, frames.vec_to_mj(p))
        assert np.allclose(b - a, SECONDS * frames.vec_to_mj(w))
    # the ship steams into a 10 m/s wind over deck: the air moves aft (-x in MuJoCo), slower
    # in the hangar's wake over the spot than off the ship's side
    assert all((b - a)[0] < 0 for a, b in arrows)
    assert wind_arrows(build_landing(preset("thesis")).sim) == []
    assert wind_arrows(build_landing(preset("realistic")).sim) == []


def test_a_foxglove_arrow_points_from_start_to_end():
    for d in ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.3, -0.8, 0.2), (0.0, 0.0, -2.0)):
        a = np.array([1.0, 2.0, 3.0])
        b = a + np.asarray(d)
        prim = arrow(a, b, (0, 0, 1, 1))
        u = _rotate(prim["pose"]["orientation"], np.array([1.0, 0.0, 0.0]))
        assert np.allclose(u, np.asarray(d) / np.linalg.norm(d), atol=1e-9), d
        assert np.isclose(prim["shaft_length"] + prim["head_length"], np.linalg.norm(d))


def test_the_mcap_scene_and_the_video_draw_them(tmp_path):
    from heli_mj.io import McapSink
    from heli_mj.io.video.sink import VideoSink

    run = build_landing(preset("realistic_air"), sinks=[
        McapSink(tmp_path / "w.mcap", wind_arrows=True)])
    run.feed.warm_up(float(run.scene.data.time))
    run.pilot.start(run.x_pilot0)
    for s in run.sim.sinks:
        s.start(run.sim)
    for s in run.sim.sinks:
        s.finish({})
        s.close()
    with open(tmp_path / "w.mcap", "rb") as f:
        scenes = [json.loads(m.data) for _, ch, m in make_reader(f).iter_messages()
                  if ch.topic == "/scene"]
    wind = [e for e in scenes[0]["entities"] if e["id"] == "wind"]
    assert len(wind) == 1 and len(wind[0]["arrows"]) == 50
    # the video's decoration adds one arrow geom per arrow
    sink = VideoSink(tmp_path / "w.mp4", wind_arrows=True)
    sink._arrows = wind_arrows(run.sim)
    scn = mujoco.MjvScene(run.scene.model, maxgeom=500)
    n0 = scn.ngeom
    sink._with_arrows(None)(scn)
    assert scn.ngeom == n0 + 50
    assert {int(scn.geoms[i].type) for i in range(n0, scn.ngeom)} == {
        int(mujoco.mjtGeom.mjGEOM_ARROW)}
    # without the option: no wind entity
    plain = build_landing(preset("realistic_air"), sinks=[McapSink(tmp_path / "p.mcap")])
    plain.sim.sinks[0].start(plain.sim)
    plain.sim.sinks[0].finish({})
    plain.sim.sinks[0].close()
    with open(tmp_path / "p.mcap", "rb") as f:
        scenes = [json.loads(m.data) for _, ch, m in make_reader(f).iter_messages()
                  if ch.topic == "/scene"]
    assert not [e for e in scenes[0]["entities"] if e["id"] == "wind"]
