"""The downward camera on the AprilTag, `render` mode (kind "vision"): the camera's image is
rendered offscreen from the scene itself (the deck's textures, the tag on the pad, the sea and
sky, the helicopter's own parts where they are in view), turned into 8-bit grayscale with
read noise, and a real AprilTag detector (`pupil_apriltags`, family tag36h11) finds the tag's
corners and solves its pose (`estimate_tag_pose`) with the camera's intrinsics and the tag's
size.

The measurement is the one `heli_mj.sensing.vision.TagCamera` (`model` mode) makes: value
(t_ct, rotation vector of R_ct), the tag's pose in the OpenCV camera frame with the tag frame
of `vision` (x along the deck's x, y to port, z up), covariance from the detected corners'
Jacobian at that pose and the corner noise `model` mode is calibrated to
(`VisionConfig.corner_noise`), widened by the planar pose ambiguity
(`vision.solve_tag_pose`). Same clock, latency and dropouts
(`heli_mj.sensing.base.Sensor`). The field-of-view, distance and tilt limits are not
imposed: they are wherever the detector stops finding the tag in the image (`max_distance_m`,
`max_view_angle_deg` and `margin_px` of VisionConfig apply to `model` mode only).

Scene. The camera is the `down_camera` of assets/helicopter.xml; the tag is the `pad_tag`
geom of assets/scene.xml (tag36h11 id 0, black square 0.5 m, its printed face 1.5 mm above
the pad point: a 1.5 mm offset along the deck normal that `model` mode does not have). At
construction the sensor sets, in the scene's model and for drawing only, the camera's mount
and field of view from `VisionConfig.camera`, and the tag geom's size, place and texture from
`VisionConfig.tag` (any tag36h11 id is drawn from OpenCV's dictionary). Physics is untouched:
the tag geom is visual (no contacts), and the image is rendered from a private MjData set to
the truth the loop hands the sensor (helicopter position and attitude, deck pose; other bodies
as in the scene's data).

Intrinsics. MuJoCo's camera projects its axis to the middle of the pixel grid, and the
detector's corner coordinates put pixel centres at half-integers, so the rendered camera's
intrinsics in the detector's coordinates are `CameraConfig.K` exactly (f = (w / 2) /
tan(hfov / 2), principal point (w / 2, h / 2); with ((w - 1) / 2, (h - 1) / 2), OpenCV's
convention, the tag's position came out half a pixel off, 1.5 mm per metre of range). The
clipping planes are the RenderConfig's, not the scene's (whose near plane, 0.01 of the
model's extent, is 0.33 m).

GL. The context comes from `heli_mj._gl.open_context` (EGL, then OSMesa; the choice shared
with the video renderer) and must be used in the thread that built the sensor.
"""

from __future__ import annotations

import math
import os
import threading

import cv2
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from heli_mj._gl import NoGLContext, open_context, render_fix
from heli_mj.errors import ConfigError, SimulationError
from heli_mj.sensing.base import Sensor
from heli_mj.sensing.vision import R_BODY_CAM, VisionConfig, solve_tag_pose
from heli_mj.sim import frames

CAMERA = "down_camera"  # assets/helicopter.xml
TAG_GEOM = "pad_tag"  # assets/scene.xml
TAG_TEXTURE = "apriltag"
TAG_FAMILY = "tag36h11"
TAG36H11_CODES = 587  # ids 0..586
CELLS_BLACK, CELLS_TOTAL = 8, 10  # a 36h11 tag: 8 x 8 cells of black square, 1 white border
# the detector's tag frame (x right, y down in the upright tag image, z into the tag) is the
# deck's (the texture is laid so), and the vision tag frame is x, -y, -z of it
R_APRILTAG_TAG = np.diag([1.0, -1.0, -1.0])
# `TagConfig.corners[i]` is the detector's corners[DETECTOR_TO_TAG_CORNERS[i]]: the two lists
# run round the tag in opposite directions
DETECTOR_TO_TAG_CORNERS = (3, 2, 1, 0)


def tag_image(tag_id: int, cell_px: int = 32) -> np.ndarray:
    """The tag36h11 marker `tag_id` with its one-cell white border, (10 c, 10 c) uint8 gray
    (OpenCV's aruco DICT_APRILTAG_36h11; assets/apriltag_36h11_0.png is id 0 at c = 32)."""
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    img = cv2.aruco.generateImageMarker(d, int(tag_id), CELLS_BLACK * cell_px)
    b = (CELLS_TOTAL - CELLS_BLACK) // 2 * cell_px
    return cv2.copyMakeBorder(img, b, b, b, b, cv2.BORDER_CONSTANT, value=255)


_DETECTORS: dict[tuple, object] = {}


def detector(quad_decimate: float = 1.0, quad_sigma: float = 0.0, refine_edges: bool = True,
             decode_sharpening: float = 0.25):
    """A tag36h11 `pupil_apriltags.Detector` with these settings, one per process, thread and
    settings for the process's life (a forked worker makes its own): pupil-apriltags frees a
    detector's tag families before the detector itself, which crashes the process when a
    second detector is collected (pupil-labs/apriltags#46), so none is ever freed (a tag
    family's decoding table is a few MB)."""
    try:
        from pupil_apriltags import Detector
    except ImportError:
        raise ConfigError("--vision render needs the AprilTag detector: pip install "
                          "pupil-apriltags (or use --vision model)") from None
    key = (os.getpid(), threading.get_ident(), float(quad_decimate), float(quad_sigma),
           bool(refine_edges), float(decode_sharpening))
    det = _DETECTORS.get(key)
    if det is None:

        class _Kept(Detector):
            def __del__(self):  # never freed (see above)
                pass

        det = _DETECTORS[key] = _Kept(families=TAG_FAMILY, nthreads=1,
                                      quad_decimate=quad_decimate, quad_sigma=quad_sigma,
                                      refine_edges=int(refine_edges),
                                      decode_sharpening=decode_sharpening)
    return det


class RenderedTagCamera(Sensor):
    """Downward camera on an AprilTag, `render` mode (see the module docstring).
    `sample(t, position_ned, R, deck)` as `TagCamera`'s: R body -> NED, `deck` the deck's
    pose (`.position`, `.R`). `scene` is the flight's `heli_mj.sim.scene.Scene` (its model is
    drawn). After each sample, `last_image` is the gray image rendered (as the detector got
    it), `last_image_t` the time it was taken and `last_detection` the detector's result used
    (or None)."""

    kind = "vision"

    def __init__(self, config: VisionConfig | None = None, scene=None, seed: int = 0):
        self.config = cfg = config or VisionConfig()
        super().__init__(cfg.rate_hz, cfg.latency_s, cfg.dropout, seed)
        if scene is None:
            raise ConfigError("RenderedTagCamera needs the flight's scene (it renders it)")
        tag, cam, rc = cfg.tag, cfg.camera, cfg.render
        if tag.family != TAG_FAMILY or not 0 <= tag.tag_id < TAG36H11_CODES:
            raise ConfigError(f"--vision render draws {TAG_FAMILY} tags with ids 0-"
                              f"{TAG36H11_CODES - 1}, got family {tag.family!r} id "
                              f"{tag.tag_id!r}")
        m = scene.model
        if cam.width_px > m.vis.global_.offwidth or cam.height_px > m.vis.global_.offheight:
            raise ConfigError(f"camera image {cam.width_px}x{cam.height_px} exceeds the scene's "
                              f"offscreen buffer {m.vis.global_.offwidth}x"
                              f"{m.vis.global_.offheight}")
        try:
            self._cam = m.camera(CAMERA).id
            self._tag_geom = m.geom(TAG_GEOM).id
            self._tex = m.texture(TAG_TEXTURE).id
        except KeyError as e:
            raise ConfigError(f"--vision render needs the scene's {CAMERA!r} camera, "
                              f"{TAG_GEOM!r} geom and {TAG_TEXTURE!r} texture: {e}") from None
        self.model, self._scene = m, scene
        self._heli_q = slice(scene.heli_qadr, scene.heli_qadr + 7)
        self._deck_q = slice(scene.deck_qadr, scene.deck_qadr + 7)
        self._place_camera_and_tag()
        # the detector's pixel coordinates put pixel centres at half-integers, so the rendered
        # image's centre, its principal point, is (w / 2, h / 2): CameraConfig.K's own
        self.K = K = cam.K
        self.camera_params = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
        self._corners = tag.corners
        self.detector = detector(rc.quad_decimate, rc.quad_sigma, rc.refine_edges,
                                 rc.decode_sharpening)
        self._data = mujoco.MjData(m)
        self._w, self._h = cam.width_px, cam.height_px
        self.thread = threading.get_ident()
        self._gl = self._con = None
        self._open_gl()
        self.last_image: np.ndarray | None = None
        self.last_image_t: float | None = None  # when it was taken
        self.last_detection = None

    # -- the scene's camera and tag, from the config (drawing only) -------------------------
    def _place_camera_and_tag(self) -> None:
        m, cfg = self.model, self.config
        cam, tag = cfg.camera, cfg.tag
        m.cam_pos[self._cam] = frames.body_to_flu(np.asarray(cam.position_body, dtype=float))
        # camera axes in the body: OpenCV's (x right, y down, z ahead) are R_BODY_CAM in FRD;
        # MuJoCo's camera is x right, y up, z back: both flips are diag(1, -1, -1)
        m.cam_quat[self._cam] = frames.rot_to_quat(frames.rot_to_mj(R_BODY_CAM))
        m.cam_fovy[self._cam] = math.degrees(2.0 * math.atan(0.5 * cam.height_px
                                                              / float(cam.K[1, 1])))
        g = self._tag_geom
        half = 0.5 * tag.size_m * CELLS_TOTAL / CELLS_BLACK
        m.geom_size[g, 0:2] = half
        # its bottom at the tag's place (the pad point in scene.xml), its printed face the
        # geom's thickness above it
        p = frames.body_to_flu(np.asarray(tag.position_deck, dtype=float))  # deck FRD -> body
        m.geom_pos[g] = (p[0], p[1], p[2] + float(m.geom_size[g, 2]))
        w, h = int(m.tex_width[self._tex]), int(m.tex_height[self._tex])
        nc, adr = int(m.tex_nchannel[self._tex]), int(m.tex_adr[self._tex])
        img = cv2.resize(tag_image(tag.tag_id), (w, h), interpolation=cv2.INTER_NEAREST)
        m.tex_data[adr:adr + w * h * nc] = np.repeat(img.reshape(-1), nc)[:w * h * nc]

    def _open_gl(self) -> None:
        m, rc = self.model, self.config.render
        q = m.vis.quality
        saved = int(q.offsamples)

        def setup():
            q.offsamples = rc.antialias_samples  # the context copies it at creation
            try:
                return mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_50)
            finally:
                q.offsamples = saved

        try:
            self.backend, self._gl, self._con = open_context(self._w, self._h, setup)
        except NoGLContext as e:
            raise ConfigError("--vision render: no OpenGL backend for offscreen rendering "
                              f"works ({'; '.join(e.errors)}); {render_fix()} "
                              "(or use --vision model)") from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._mjv = mujoco.MjvScene(m, maxgeom=max(100, 2 * m.ngeom))
        opt = self._opt = mujoco.MjvOption()
        opt.geomgroup[3] = 1  # the skids are collision geoms (group 3): a camera sees them
        opt.sitegroup[:] = 0  # sites are markers, not things
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._vcam = mujoco.MjvCamera()
        self._vcam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._vcam.fixedcamid = self._cam
        self._rect = mujoco.MjrRect(0, 0, self._w, self._h)
        self._rgb = np.empty((self._h, self._w, 3), dtype=np.uint8)

    def close(self) -> None:
        """Free the GL context (also done when the sensor is collected)."""
        con, gl = self._con, self._gl
        self._con = self._gl = None
        try:
            if con is not None:
                gl.make_current()
                con.free()
            if gl is not None:
                gl.free()
        except Exception:  # noqa: BLE001 - a context torn down at exit
            pass

    def __del__(self):
        if getattr(self, "_gl", None) is not None:
            self.close()

    # -- one frame ------------------------------------------------------------------------
    def render(self, position_ned, R, deck) -> np.ndarray:
        """The camera's 8-bit gray image (h, w), top row first, at this truth (noise-free)."""
        if threading.get_ident() != self.thread:
            raise SimulationError("the rendered camera must be used in the thread that built "
                                  "it (its GL context is that thread's)")
        if self._con is None:
            raise SimulationError("the rendered camera was closed")
        m, d = self.model, self._data
        d.qpos[:] = self._scene.data.qpos  # other bodies as the scene has them
        d.qpos[self._heli_q] = np.concatenate([
            frames.vec_to_mj(np.asarray(position_ned, dtype=float)),
            frames.rot_to_quat(frames.rot_to_mj(np.asarray(R, dtype=float)))])
        d.qpos[self._deck_q] = np.concatenate([
            frames.vec_to_mj(np.asarray(deck.position, dtype=float)),
            frames.rot_to_quat(frames.rot_to_mj(np.asarray(deck.R, dtype=float)))])
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        self._gl.make_current()
        mujoco.mjv_updateScene(m, d, self._opt, None, self._vcam, mujoco.mjtCatBit.mjCAT_ALL,
                               self._mjv)
        rc = self.config.render
        for c in self._mjv.camera:  # the camera's own clipping planes; the same frustum
            s = rc.near_m / float(c.frustum_near)
            c.frustum_near, c.frustum_far = rc.near_m, rc.far_m
            c.frustum_top, c.frustum_bottom = c.frustum_top * s, c.frustum_bottom * s
            c.frustum_width, c.frustum_center = c.frustum_width * s, c.frustum_center * s
        mujoco.mjr_render(self._rect, self._mjv, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return cv2.cvtColor(self._rgb[::-1], cv2.COLOR_RGB2GRAY)

    def detect(self, gray: np.ndarray):
        """The detector's pose of the configured tag in `gray` (kept only if its decoding is
        sure enough), or None."""
        rc, tag = self.config.render, self.config.tag
        best = None
        for det in self.detector.detect(gray, estimate_tag_pose=True,
                                        camera_params=self.camera_params, tag_size=tag.size_m):
            if (det.tag_id == tag.tag_id and det.hamming <= rc.max_hamming
                    and det.decision_margin >= rc.min_decision_margin
                    and (best is None or det.decision_margin > best.decision_margin)):
                best = det
        return best

    def _measure(self, t, position_ned, R, deck):
        gray = self.render(position_ned, R, deck)
        rc = self.config.render
        if rc.blur_sigma_px > 0:
            gray = cv2.GaussianBlur(gray, (0, 0), rc.blur_sigma_px)
        if rc.image_noise_std > 0:
            noisy = gray + self.rng.standard_normal(gray.shape, dtype=np.float32) * np.float32(
                rc.image_noise_std)
            gray = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        self.last_image, self.last_image_t = gray, float(t)
        det = self.last_detection = self.detect(gray)
        if det is None:
            return None
        R_ct = np.asarray(det.pose_R, dtype=float) @ R_APRILTAG_TAG
        R_ct = Rotation.from_matrix(R_ct).as_matrix()  # re-orthonormalised
        t_ct = np.asarray(det.pose_t, dtype=float).ravel()
        uv = np.asarray(det.corners, dtype=float)[list(DETECTOR_TO_TAG_CORNERS)]
        return solve_tag_pose(self.K, self._corners, uv, self.config.corner_noise(uv),
                              pose=(R_ct, t_ct))
