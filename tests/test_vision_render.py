"""The tag camera's `render` mode: the tag and the camera in the scene (visual only), the
rendered image, the AprilTag detector's pose as the measurement `model` mode makes, limits
that come from the image, determinism, bad configurations, and the sensor in the loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from heli_mj.errors import ConfigError
from heli_mj.model.dynamics import rotation
from heli_mj.sensing.vision import RenderConfig, TagCamera, TagConfig, VisionConfig, project
from heli_mj.sensing.vision import tag_in_camera as truth_pose
from heli_mj.sim.scene import Scene

vr = pytest.importorskip("heli_mj.sensing.vision_render")
CAM_BODY = np.array(VisionConfig().camera.position_body)


class Deck:
    def __init__(self, euler_deg=(0.0, 0.0, 0.0), position=(0.0, 0.0, 0.0)):
        self.position = np.array(position, dtype=float)
        self.R = rotation(np.radians(euler_deg))


def hover(height: float, euler_deg=(0.0, 0.0, 0.0), offset=(0.0, 0.0), deck=None):
    """Helicopter position and attitude with the camera `height` over the tag."""
    deck = deck or Deck()
    R = rotation(np.radians(euler_deg))
    cam = deck.position + deck.R @ np.array([offset[0], offset[1], -height])
    return cam - R @ CAM_BODY, R, deck


def errors(value, p, R, deck, cfg=None):
    cfg = cfg or VisionConfig()
    R_ct, t_ct = truth_pose(p, R, deck, cfg.camera, cfg.tag)
    R_m = Rotation.from_rotvec(value[3:]).as_matrix()
    return (np.linalg.norm(value[:3] - t_ct),
            np.degrees(np.linalg.norm(Rotation.from_matrix(R_ct.T @ R_m).as_rotvec())))


@pytest.fixture(scope="module")
def camera():
    cam = vr.RenderedTagCamera(VisionConfig(), Scene(), seed=3)
    yield cam
    cam.close()


def test_tag_and_camera_are_in_the_scene_and_visual_only():
    sc = Scene()
    m = sc.model
    g = m.geom(vr.TAG_GEOM).id
    assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
    assert m.geom_bodyid[g] == m.body("deck").id
    tex = m.texture(vr.TAG_TEXTURE).id
    w, h = int(m.tex_width[tex]), int(m.tex_height[tex])
    a = int(m.tex_adr[tex])
    shipped = np.array(m.tex_data[a:a + w * h * 3]).reshape(h, w, 3)[:, :, 0]
    np.testing.assert_array_equal(shipped, vr.tag_image(0))  # the PNG is OpenCV's id 0
    # black square 0.5 m (TagConfig's default) inside a 10-cell tag
    np.testing.assert_allclose(m.geom_size[g, 0:2], 0.5 * 0.5 * 10 / 8)
    c = m.camera(vr.CAMERA).id
    assert m.cam_bodyid[c] == m.body("heli").id
    np.testing.assert_allclose(m.cam_pos[c], [0.0, 0.0, -0.15])  # FRD (0, 0, 0.15)
    K = VisionConfig().camera.K
    np.testing.assert_allclose(np.tan(np.radians(m.cam_fovy[c]) / 2), 240 / K[1, 1])
    # the camera's mount as the sensor sets it is the scene file's
    pos, quat, fovy = m.cam_pos[c].copy(), m.cam_quat[c].copy(), float(m.cam_fovy[c])
    cam = vr.RenderedTagCamera(VisionConfig(), sc)
    try:
        np.testing.assert_allclose(m.cam_pos[c], pos, atol=1e-12)
        np.testing.assert_allclose(np.abs(m.cam_quat[c] @ quat), 1.0, atol=1e-9)
        assert m.cam_fovy[c] == pytest.approx(fovy)
    finally:
        cam.close()


def test_detects_the_tag_at_2_m_within_5_cm(camera):
    rng = np.random.default_rng(0)
    for _ in range(4):
        p, R, deck = hover(2.0, (rng.normal(0, 3), rng.normal(0, 3), rng.uniform(-180, 180)),
                           rng.normal(0, 0.1, 2), Deck((rng.uniform(-4, 4), 3.0, 10.0)))
        m = camera._measure(0.0, p, R, deck)
        assert m is not None
        value, cov = m
        dp, da = errors(value, p, R, deck)
        # the tilt of a nearly head-on tag is what a camera sees worst (0.6 deg std at 2 m)
        assert dp < 0.05 and da < 4.0
        assert cov.shape == (6, 6) and np.all(np.linalg.eigvalsh(cov) > 0)
        assert camera.last_detection.tag_id == 0 and camera.last_image.shape == (480, 640)


def test_tag_frame_and_corner_order_match_model_mode(camera):
    """The detector's corners, reordered, are where the measured pose puts TagConfig's
    corners, and the measured rotation is the model mode's R_ct at a tilted deck."""
    p, R, deck = hover(1.5, (4.0, -3.0, 70.0), (0.1, -0.05), Deck((8.0, -6.0, 25.0)))
    value, _ = camera._measure(0.0, p, R, deck)
    R_m = Rotation.from_rotvec(value[3:]).as_matrix()
    uv = project(camera.K, VisionConfig().tag.corners @ R_m.T + value[:3])
    det = np.asarray(camera.last_detection.corners)[list(vr.DETECTOR_TO_TAG_CORNERS)]
    np.testing.assert_allclose(uv, det, atol=0.5)
    dp, da = errors(value, p, R, deck)
    assert dp < 0.01 and da < 1.0


def test_rendering_leaves_the_simulation_alone():
    sc = Scene()
    d = sc.data
    d.qpos[2] = 3.0
    before = (d.qpos.copy(), d.qvel.copy(), d.xpos.copy(), float(d.time))
    cam = vr.RenderedTagCamera(VisionConfig(), sc)
    try:
        p, R, deck = hover(2.0)
        assert cam._measure(0.0, p, R, deck) is not None
    finally:
        cam.close()
    np.testing.assert_array_equal(d.qpos, before[0])
    np.testing.assert_array_equal(d.qvel, before[1])
    np.testing.assert_array_equal(d.xpos, before[2])
    assert d.time == before[3]


def test_limits_come_from_the_image(camera):
    # the tag half out of the image: no detection (model mode's margin rule agrees)
    p, R, deck = hover(1.0, offset=(0.0, 0.8))
    assert camera._measure(0.0, p, R, deck) is None
    assert TagCamera()._measure(0.0, p, R, deck) is None
    # far away: a few pixels of tag
    p, R, deck = hover(40.0)
    assert camera._measure(0.0, p, R, deck) is None
    # seen nearly edge-on: the deck rolled 85 degrees under the camera
    p, R, deck = hover(2.0, deck=Deck((85.0, 0.0, 0.0)))
    p = deck.position + np.array([0.0, 0.0, -2.0]) - R @ CAM_BODY
    assert camera._measure(0.0, p, R, deck) is None
    # straight over it again: found
    p, R, deck = hover(3.0)
    assert camera._measure(0.0, p, R, deck) is not None


def test_other_tag_ids_are_drawn_and_told_apart():
    cfg = VisionConfig(tag=TagConfig(tag_id=17, size_m=0.4))
    sc = Scene()
    cam = vr.RenderedTagCamera(cfg, sc)
    try:
        p, R, deck = hover(2.0, (2.0, 1.0, 30.0))
        m = cam._measure(0.0, p, R, deck)
        assert m is not None and cam.last_detection.tag_id == 17
        dp, da = errors(m[0], p, R, deck, cfg)
        assert dp < 0.05 and da < 2.0
        g = sc.model.geom(vr.TAG_GEOM).id
        np.testing.assert_allclose(sc.model.geom_size[g, 0:2], 0.5 * 0.4 * 10 / 8)
    finally:
        cam.close()
    # a camera looking for id 17 does not take the shipped id 0 for it
    zero = vr.RenderedTagCamera(VisionConfig(), Scene())
    try:
        image = zero.render(p, R, deck)
        assert zero.detect(image).tag_id == 0
    finally:
        zero.close()
    assert cam.detect(image) is None


def test_same_seed_same_measurements():
    def run(seed):
        cam = vr.RenderedTagCamera(VisionConfig(), Scene(), seed=seed)
        try:
            out = []
            for h in (1.0, 2.5):
                p, R, deck = hover(h, (1.0, -2.0, 15.0))
                out.append(cam._measure(0.0, p, R, deck)[0])
            return np.array(out)
        finally:
            cam.close()

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)  # the image noise is the seed's


def test_bad_configurations_are_one_line_errors():
    sc = Scene()
    with pytest.raises(ConfigError, match="tag36h11"):
        vr.RenderedTagCamera(VisionConfig(tag=TagConfig(family="tag25h9")), sc)
    with pytest.raises(ConfigError, match="ids 0-586"):
        vr.RenderedTagCamera(VisionConfig(tag=TagConfig(tag_id=587)), sc)
    with pytest.raises(ConfigError, match="antialias_samples"):
        RenderConfig(antialias_samples=3)
    with pytest.raises(ConfigError, match="near_m"):
        RenderConfig(near_m=0.0)
    big = dataclasses.replace(VisionConfig().camera, width_px=4000)
    with pytest.raises(ConfigError, match="offscreen buffer"):
        vr.RenderedTagCamera(VisionConfig(camera=big), sc)


def test_no_gl_backend_is_a_one_line_error(monkeypatch):
    class Broken:
        def __init__(self, w, h):
            raise RuntimeError("no display here\nsecond line")

    from heli_mj import _gl

    monkeypatch.setattr(_gl, "context_classes", lambda choice=None: [("broken", Broken)])
    with pytest.raises(ConfigError) as e:
        vr.RenderedTagCamera(VisionConfig(), Scene())
    msg = str(e.value)
    assert "\n" not in msg and "broken: no display here" in msg and "--vision model" in msg


def test_in_the_loop_at_its_rate_with_its_latency():
    """Onboard with `vision` "render": the camera samples at its rate, its readings arrive
    `latency_s` after the image, and the EKF fuses them."""
    from heli_mj.estimation.onboard import Onboard, SensingConfig
    from heli_mj.model.params import HeliParams
    from heli_mj.model.state import EUL, POS
    from heli_mj.model.trim import trim
    from heli_mj.sim.scene import SceneConfig
    from heli_mj.world.deck import SinusoidDeck

    cfg = SensingConfig(mode="realistic", vision="render")
    scene = Scene(config=SceneConfig(flight_sensors=True))
    deck = SinusoidDeck()
    x = trim(HeliParams()).x0.copy()
    x[POS] = (0.0, 0.0, -2.5)
    on = Onboard(cfg, scene, deck, x, 0.0)
    cam = on.truth_sensors["vision"]
    assert isinstance(cam, vr.RenderedTagCamera)
    seen = []
    f_body = rotation(x[EUL]).T @ np.array([0.0, 0.0, -9.81])  # hovering still: specific force
    for k in range(61):
        t = k * 0.01
        for j in range(10):  # the IMU's 1 ms samples of the tick
            on._arrived += on.imu.sample(t + 0.001 * (j - 10), f_body, np.zeros(3))
        on.perceive(None, t, x, deck.state(t))
        m = on.latest.get("vision")
        if m is not None and (not seen or seen[-1].t_valid != m.t_valid):
            seen.append(m)
    try:
        assert cam.n_sampled == 13  # 20 Hz over 0.6 s, the first at t = 0
        assert len(seen) >= 10
        for m in seen:
            assert m.t_arrival - m.t_valid == pytest.approx(cfg.camera.latency_s)
        assert on.ekf.stats["vision"]["fused"] >= 10
    finally:
        cam.close()


def test_corner_noise_of_fitted_edges():
    """The corner errors of both modes' noise model: each edge a fitted line whose end errors
    (perpendicular to it) have the configured deviation and correlation; rho = 0 and a square
    image of the tag: independent corners."""
    from heli_mj.sensing.vision import corner_noise_matrix

    square = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    np.testing.assert_allclose(corner_noise_matrix(square, 0.1, 0.0) @ corner_noise_matrix(
        square, 0.1, 0.0).T, 0.01 * np.eye(8), atol=1e-12)
    quad = np.array([[10.0, 5.0], [120.0, 20.0], [110.0, 140.0], [-5.0, 118.0]])
    A = corner_noise_matrix(quad, 0.2, -0.5)
    C = A @ A.T
    e = quad[1] - quad[0]
    n = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # edge 0: corner 0 -> corner 1
    g0, g1 = np.zeros(8), np.zeros(8)
    g0[0:2], g1[2:4] = n, n
    s0, s1 = np.sqrt(g0 @ C @ g0), np.sqrt(g1 @ C @ g1)
    np.testing.assert_allclose([s0, s1], 0.2, rtol=1e-9)
    assert g0 @ C @ g1 / (s0 * s1) == pytest.approx(-0.5)


def test_camera_images_in_the_mcap_log(tmp_path):
    """A landing flown with `--vision render` logs the camera's images on /camera/down as
    Foxglove CompressedImage (JPEG), one per image taken, stamped with its time."""
    import base64
    import json

    import cv2
    from mcap.reader import make_reader

    from heli_mj.io.mcap.sink import McapSink
    from heli_mj.missions.landing import fly_sim
    from heli_mj.missions.presets import preset

    path = tmp_path / "render.mcap"
    cfg = preset("realistic", vision="render", max_time=0.4, start=(0.0, 0.0, -3.0))
    _, _, sim = fly_sim(cfg, sinks=[McapSink(path, rate_hz=50.0)])
    cam = sim.perception.truth_sensors["vision"]
    cam.close()
    with open(path, "rb") as f:
        msgs = [(schema.name, m.log_time, json.loads(m.data))
                for schema, ch, m in make_reader(f).iter_messages(topics=["/camera/down"])]
    assert [n for n, _, _ in msgs] == ["foxglove.CompressedImage"] * cam.n_sampled
    assert cam.n_sampled >= 8  # 20 Hz over 0.4 s
    times = [t for _, t, _ in msgs]
    # one image a 50 ms clock tick, taken at the first control tick (4 ms) at or after it
    assert all(48e6 <= b - a <= 56e6 for a, b in zip(times, times[1:], strict=False))
    img = cv2.imdecode(np.frombuffer(base64.b64decode(msgs[-1][2]["data"]), np.uint8),
                       cv2.IMREAD_GRAYSCALE)
    assert msgs[-1][2]["format"] == "jpeg" and img.shape == (480, 640)
    assert np.abs(img.astype(float) - cam.last_image).mean() < 3.0  # the image taken
