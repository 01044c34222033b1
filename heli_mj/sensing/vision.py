"""A downward pinhole camera on the helicopter and an AprilTag on the pad (kind "vision"),
`model` mode: the tag's corners are projected through the camera, perturbed by corner noise and
the tag's pose is solved from them with OpenCV's `solvePnPGeneric` (IPPE_SQUARE) refined by
`solvePnPRefineLM`, as a detector's corners would be (`render` mode, which renders the image
and runs a real detector, is `heli_mj.sensing.vision_render`).

Frames. Camera (OpenCV): x right, y down in the image, z along the optical axis. It looks
along the body's +z (down) with the image's top towards the nose: camera x = body y, camera
y = -body x, camera z = body z (`R_BODY_CAM`, columns = camera axes in body FRD), centred at
`CameraConfig.position_body`. Tag (OpenCV's square-marker frame): origin at the tag's centre,
z out of the tag (up from the deck), x along the deck's x (forward), y = -deck y (to port)
(`R_DECK_TAG`), centred at `TagConfig.position_deck` in deck axes from the pad point. The
tag's size is the edge of its black square (the side of 8 of the 10 cells of a 36h11 tag).

Detection needs all four corners in the image (at least `margin_px` inside its edges, in
front of the camera), the tag within `max_distance_m` of the camera and seen within
`max_view_angle_deg` of its normal (angle between the tag's z axis and the line of sight from
the tag to the camera). Output value (6,): the tag's pose in the camera frame, (t_ct (3, m),
r_ct (3, rotation vector of R_ct, tag -> camera)); covariance 6 x 6 of (t error, phi) with
R_measured = R_true Exp(phi) (phi in tag axes), from the corner Jacobian J and the corners'
error covariance C, (J^T C^-1 J)^-1, at the solved pose, widened by IPPE's second solution in
proportion to its likelihood (a tag seen nearly head-on has two poses that fit its corners
almost equally: the tilt flips about the line of sight). Defaults: 640 x 480, 90 deg
horizontal field of view, 20 Hz, 60 ms latency, 0.5 m tag, 8 m range, 60 deg. Corner
noise: each edge of the tag is a fitted line (as a detector fits them) whose perpendicular
errors at its two ends have standard deviation sigma and correlation -0.5, and a corner is
where two edges cross; sigma is 0.065 px for a tag 100 px across, growing as (100 px /
size)^0.1 (0.062 px at 1 m, 0.071 px at 4 m): calibrated against `render` mode's detector
at 1, 2 and 4 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from heli_mj.errors import ConfigError
from heli_mj.sensing.base import DeckPose, DropoutConfig, Sensor

R_BODY_CAM = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
R_DECK_TAG = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraConfig:
    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 90.0
    position_body: tuple[float, float, float] = (0.0, 0.0, 0.15)  # FRD (m)

    def __post_init__(self) -> None:
        if self.width_px <= 0 or self.height_px <= 0 or not 0.0 < self.hfov_deg < 180.0:
            raise ConfigError(f"CameraConfig: need positive image size and 0 < hfov_deg < 180, "
                              f"got {self.width_px}x{self.height_px}, {self.hfov_deg!r}")

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix: square pixels, principal point at the image centre."""
        f = 0.5 * self.width_px / math.tan(math.radians(self.hfov_deg) / 2.0)
        return np.array([[f, 0.0, 0.5 * self.width_px], [0.0, f, 0.5 * self.height_px],
                         [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class TagConfig:
    family: str = "tag36h11"
    tag_id: int = 0
    size_m: float = 0.5
    position_deck: tuple[float, float, float] = (0.0, 0.0, 0.0)  # from the pad point (m)

    def __post_init__(self) -> None:
        if not self.size_m > 0:
            raise ConfigError(f"TagConfig.size_m must be > 0 m, got {self.size_m!r}")

    @property
    def corners(self) -> np.ndarray:
        """Corner points in the tag frame, (4, 3), in the order IPPE_SQUARE expects."""
        h = 0.5 * self.size_m
        return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True)
class RenderConfig:
    """The rendered camera of `render` mode (`heli_mj.sensing.vision_render`).

    antialias_samples: multisampling of the offscreen image (0 = none): a sensor's pixel
    integrates the light over its area rather than sampling its centre. blur_sigma_px: the
    optics' blur, a Gaussian point spread of this standard deviation (0: none).
    image_noise_std: white read noise added to each 8-bit gray level. quad_decimate,
    quad_sigma, refine_edges, decode_sharpening: the AprilTag detector's own settings
    (`pupil_apriltags.Detector`; decimation 1: corners found at full resolution).
    max_hamming, min_decision_margin: a detection is kept only with at most this many
    corrected bits and at least this margin (the detector's confidence in its decoding).
    near_m, far_m: the camera's clipping planes.
    """

    antialias_samples: int = 4
    blur_sigma_px: float = 0.0
    image_noise_std: float = 2.0
    quad_decimate: float = 1.0
    quad_sigma: float = 0.0
    refine_edges: bool = True
    decode_sharpening: float = 0.25
    max_hamming: int = 0
    min_decision_margin: float = 20.0
    near_m: float = 0.05
    far_m: float = 200.0

    def __post_init__(self) -> None:
        if self.antialias_samples not in (0, 2, 4, 8):
            raise ConfigError(f"RenderConfig.antialias_samples must be 0, 2, 4 or 8, got "
                              f"{self.antialias_samples!r}")
        if not (self.image_noise_std >= 0 and self.blur_sigma_px >= 0
                and self.quad_decimate >= 1.0
                and self.quad_sigma >= 0 and self.max_hamming >= 0
                and self.min_decision_margin >= 0):
            raise ConfigError("RenderConfig: image_noise_std, blur_sigma_px, quad_sigma, "
                              "max_hamming and min_decision_margin must be >= 0 and "
                              "quad_decimate >= 1, got "
                              f"{self.image_noise_std!r}, {self.blur_sigma_px!r}, "
                              f"{self.quad_sigma!r}, "
                              f"{self.max_hamming!r}, {self.min_decision_margin!r}, "
                              f"{self.quad_decimate!r}")
        if not 0.0 < self.near_m < self.far_m:
            raise ConfigError(f"RenderConfig: need 0 < near_m < far_m, got {self.near_m!r}, "
                              f"{self.far_m!r}")


@dataclass(frozen=True)
class VisionConfig:
    rate_hz: float = 20.0
    latency_s: float = 0.06
    camera: CameraConfig = field(default_factory=CameraConfig)
    tag: TagConfig = field(default_factory=TagConfig)
    # corner noise, calibrated against `render` mode (tools/vision_calibration.py): sigma =
    # pixel_noise_px (pixel_noise_ref_px / L)^pixel_noise_size_exp, L the tag's apparent edge
    # length (px); a smaller tag's corners come from shorter edges
    pixel_noise_px: float = 0.065
    pixel_noise_ref_px: float = 100.0
    pixel_noise_size_exp: float = 0.1
    # the detector fits a line to each edge: the perpendicular errors at an edge's two ends
    # are correlated (-0.5 for a least-squares line through evenly weighted points)
    edge_noise_correlation: float = -0.5
    max_distance_m: float = 8.0
    max_view_angle_deg: float = 60.0
    margin_px: float = 2.0
    min_depth_m: float = 0.05
    dropout: DropoutConfig = field(default_factory=DropoutConfig)
    render: RenderConfig = field(default_factory=RenderConfig)

    def __post_init__(self) -> None:
        if self.pixel_noise_px <= 0 or self.max_distance_m <= 0 or self.pixel_noise_ref_px <= 0:
            raise ConfigError(f"VisionConfig: pixel_noise_px, pixel_noise_ref_px and "
                              f"max_distance_m must be > 0, got {self.pixel_noise_px!r}, "
                              f"{self.pixel_noise_ref_px!r}, {self.max_distance_m!r}")
        if not -1.0 < self.edge_noise_correlation < 1.0:
            raise ConfigError(f"VisionConfig.edge_noise_correlation must be in (-1, 1), got "
                              f"{self.edge_noise_correlation!r}")
        if not 0.0 <= self.pixel_noise_size_exp <= 2.0:
            raise ConfigError(f"VisionConfig.pixel_noise_size_exp must be in [0, 2], got "
                              f"{self.pixel_noise_size_exp!r}")
        if not 0.0 < self.max_view_angle_deg < 90.0:
            raise ConfigError(f"VisionConfig.max_view_angle_deg must be in (0, 90), got "
                              f"{self.max_view_angle_deg!r}")

    def corner_noise(self, uv: np.ndarray) -> np.ndarray:
        """A of the corner errors A z (`corner_noise_matrix`) of a tag seen at pixels uv."""
        return corner_noise_matrix(uv, self.corner_noise_px(uv), self.edge_noise_correlation)

    def corner_noise_px(self, uv: np.ndarray) -> float:
        """The corner noise (px) of a tag whose corners are at pixels uv (4, 2)."""
        if self.pixel_noise_size_exp == 0.0:
            return self.pixel_noise_px
        edge = float(np.mean(np.linalg.norm(uv - np.roll(uv, 1, axis=0), axis=1)))
        return self.pixel_noise_px * (self.pixel_noise_ref_px
                                      / max(edge, 1.0)) ** self.pixel_noise_size_exp


def tag_in_camera(position: np.ndarray, R: np.ndarray, deck: DeckPose, camera: CameraConfig,
                  tag: TagConfig) -> tuple[np.ndarray, np.ndarray]:
    """The tag's pose in the camera frame, (R_ct, t_ct), from the helicopter's position (NED)
    and attitude R (body -> NED, eq. 2.10) and the deck's pose."""
    return tag_pose_and_point(position, R, deck, camera, tag)[0:2]


def tag_pose_and_point(position: np.ndarray, R: np.ndarray, deck: DeckPose,
                       camera: CameraConfig, tag: TagConfig
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`tag_in_camera`'s (R_ct, t_ct) and the tag centre's NED position p_tag it is made from
    (for a caller that needs both)."""
    R_nc = R @ R_BODY_CAM
    p_cam = position + R @ np.asarray(camera.position_body, dtype=float)
    p_tag = deck.position + deck.R @ np.asarray(tag.position_deck, dtype=float)
    return R_nc.T @ deck.R @ R_DECK_TAG, R_nc.T @ (p_tag - p_cam), p_tag


def project(K: np.ndarray, X_c: np.ndarray) -> np.ndarray:
    """Pinhole projection of camera-frame points (n, 3) to pixels (n, 2)."""
    return (X_c[:, :2] / X_c[:, 2:3]) * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]


def pose_covariance(K: np.ndarray, R_ct: np.ndarray, t_ct: np.ndarray, corners: np.ndarray,
                    sigma_px: float, noise: np.ndarray | None = None) -> np.ndarray:
    """Covariance of (t, phi) solved from the corners with white pixel noise sigma_px:
    sigma^2 (J^T J)^-1, J = d(pixels)/d(t, phi) with R = R_ct Exp(phi). `noise`: instead, the
    corner pixels' errors are A z with z white (A (8, 8), `corner_noise_matrix`):
    (J^T (A A^T)^-1 J)^-1."""
    X = np.asarray(corners, dtype=float)
    n = len(X)
    x, y, z = (X @ R_ct.T + t_ct).T
    fx, fy = K[0, 0], K[1, 1]
    du = np.zeros((n, 2, 3))  # d(pixel)/d(camera-frame point), per corner
    du[:, 0, 0], du[:, 0, 2] = fx / z, -fx * x / z ** 2
    du[:, 1, 1], du[:, 1, 2] = fy / z, -fy * y / z ** 2
    Xx = np.zeros((n, 3, 3))  # [X]x: d(R Exp(phi) X)/d(phi) = -R [X]x
    Xx[:, 0, 1], Xx[:, 0, 2], Xx[:, 1, 2] = -X[:, 2], X[:, 1], -X[:, 0]
    Xx[:, 1, 0], Xx[:, 2, 0], Xx[:, 2, 1] = X[:, 2], -X[:, 1], X[:, 0]
    J = np.concatenate([du, -(du @ R_ct) @ Xx], axis=2).reshape(2 * n, 6)
    if noise is not None:
        Jw = np.linalg.solve(noise, J)
        return np.linalg.inv(Jw.T @ Jw)
    return sigma_px ** 2 * np.linalg.inv(J.T @ J)


def corner_noise_matrix(uv: np.ndarray, sigma_px: float, rho: float) -> np.ndarray:
    """A (8, 8): the corner pixels' errors (uv (4, 2) raveled) are A z, z 8 white normals,
    when each of the tag's four edges is a fitted line whose perpendicular errors at its two
    ends have standard deviation sigma_px and correlation rho (edge i runs from corner i to
    corner i + 1; z[2 i] drives its offset, z[2 i + 1] its turn), and each corner is where
    its two edges cross. rho = 0 with a square image of the tag: independent corners of
    standard deviation sigma_px per coordinate."""
    uv = np.asarray(uv, dtype=float)
    e = np.roll(uv, -1, axis=0) - uv  # edge i: corner i -> corner i + 1
    nrm = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
    so, sa = sigma_px * math.sqrt(0.5 * (1.0 + rho)), sigma_px * math.sqrt(0.5 * (1.0 - rho))
    A = np.zeros((8, 8))
    for k in range(4):
        i, j = (k - 1) % 4, k  # corner k: the end of edge k - 1, the start of edge k
        N = np.stack([nrm[i], nrm[j]])  # n_i . d = (end of i), n_j . d = (start of j)
        D = np.zeros((2, 8))
        D[0, 2 * i], D[0, 2 * i + 1] = so, sa
        D[1, 2 * j], D[1, 2 * j + 1] = so, -sa
        A[2 * k:2 * k + 2] = np.linalg.solve(N, D)
    return A


class TagCamera(Sensor):
    """Downward camera on an AprilTag, `model` mode. `sample(t, position_ned, R, deck)` with
    R body -> NED and `deck` the deck's pose (anything with `.position` and `.R`)."""

    kind = "vision"

    def __init__(self, config: VisionConfig | None = None, seed: int = 0):
        self.config = cfg = config or VisionConfig()
        super().__init__(cfg.rate_hz, cfg.latency_s, cfg.dropout, seed)
        self.K = cfg.camera.K
        self._corners = cfg.tag.corners
        self._cos_max = math.cos(math.radians(cfg.max_view_angle_deg))

    def visible_corners(self, R_ct: np.ndarray, t_ct: np.ndarray) -> np.ndarray | None:
        """The tag's corner pixels (4, 2) if the tag is detectable at this pose, else None."""
        cfg = self.config
        dist = float(np.linalg.norm(t_ct))
        if not 0.0 < dist <= cfg.max_distance_m:
            return None
        if float(R_ct[:, 2] @ -t_ct) < self._cos_max * dist:  # seen too obliquely, or from behind
            return None
        X_c = self._corners @ R_ct.T + t_ct
        if np.any(X_c[:, 2] < cfg.min_depth_m):
            return None
        uv = project(self.K, X_c)
        m = cfg.margin_px
        if (np.any(uv < m) or np.any(uv[:, 0] > cfg.camera.width_px - m)
                or np.any(uv[:, 1] > cfg.camera.height_px - m)):
            return None
        return uv

    def _measure(self, t, position_ned, R, deck):
        z = self.rng.standard_normal((4, 2))  # drawn every tick, detected or not
        R_ct, t_ct = tag_in_camera(np.asarray(position_ned, dtype=float), np.asarray(R), deck,
                                   self.config.camera, self.config.tag)
        uv = self.visible_corners(R_ct, t_ct)
        if uv is None:
            return None
        A = self.config.corner_noise(uv)
        return solve_tag_pose(self.K, self._corners, uv + (A @ z.ravel()).reshape(4, 2), A)


def solve_tag_pose(K: np.ndarray, corners: np.ndarray, uv: np.ndarray, noise: np.ndarray,
                   pose: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """The tag's pose from its corner pixels `uv` (4, 2) (in the order of `corners`, the tag
    frame's corner points), as (t_ct, rotation vector of R_ct) and its covariance for corner
    errors A z (`noise` = A, `corner_noise_matrix`; z white); None if OpenCV's IPPE_SQUARE
    finds no pose. IPPE's two solutions
    are refined on the reprojection error (Levenberg-Marquardt) and the lower one is kept.
    `pose` = (R_ct, t_ct): a pose solved elsewhere from the same corners (e.g. by the
    AprilTag detector) to report instead, with the same covariance model."""
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(corners, uv, K, None,
                                             flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if n == 0:
        return None
    # IPPE's closed form is a start, not the least-squares pose: from a 4-point homography
    # it amplifies corner noise about tenfold (0.03 px of noise: 1-3 deg of tilt error at
    # 1-4 m); Levenberg-Marquardt on the reprojection error refines each solution, as a
    # detector's pose estimate does; the lower error first
    sols = []
    for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True):
        rv, tv = cv2.solvePnPRefineLM(corners, uv, K, None, rv.copy(), tv.copy())
        res = cv2.projectPoints(corners, rv, tv, K, None)[0].reshape(-1) - uv.reshape(-1)
        w = np.linalg.solve(noise, res)  # whitened residual
        sols.append((float(w @ w), rv.ravel(), tv.ravel()))
    sols.sort(key=lambda x: x[0])
    rvecs, tvecs = [x[1] for x in sols], [x[2] for x in sols]
    sse = np.array([x[0] for x in sols])
    if pose is None:
        rvec, tvec = rvecs[0].ravel(), tvecs[0].ravel()  # the lower reprojection error
        R_best = Rotation.from_rotvec(rvec).as_matrix()
    else:
        R_best, tvec = np.asarray(pose[0], dtype=float), np.asarray(pose[1], dtype=float)
        rvec = Rotation.from_matrix(R_best).as_rotvec()
    cov = pose_covariance(K, R_best, tvec, corners, 1.0, noise)
    if n > 1:
        # IPPE's second solution (the planar pose ambiguity): widen the covariance by its
        # offset, weighted by its likelihood, w d d^T (the second moment about the chosen
        # solution of the two-solution mixture)
        w = 1.0 / (1.0 + math.exp(min(0.5 * (sse[1] - sse[0]), 700.0)))
        R_alt = Rotation.from_rotvec(rvecs[1].ravel()).as_matrix()
        d = np.concatenate([tvecs[1].ravel() - tvec,
                            Rotation.from_matrix(R_best.T @ R_alt,
                                                 assume_valid=True).as_rotvec()])
        cov = cov + w * np.outer(d, d)
    return np.concatenate([tvec, rvec]), cov
