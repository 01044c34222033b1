"""A downward pinhole camera on the helicopter and an AprilTag on the pad (kind "vision"),
`model` mode: the tag's corners are projected through the camera, perturbed by pixel noise and
the tag's pose is solved from them with OpenCV's `solvePnPGeneric` (IPPE_SQUARE), each of its
two solutions refined by `solvePnPRefineLM` (least squares on the reprojection error), as a
detector's corners and pose refinement would give it.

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
R_measured = R_true Exp(phi) (phi in tag axes), from the corner Jacobian and the pixel noise,
sigma^2 (J^T J)^-1, at the solved pose, widened by IPPE's second solution in proportion to its
likelihood (a tag seen nearly head-on has two poses that fit its corners almost equally: the
tilt flips about the line of sight). Defaults: 640 x 480, 90 deg horizontal field of view,
0.5 px corner noise, 20 Hz, 60 ms latency, 0.5 m tag, 8 m range, 60 deg.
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
class VisionConfig:
    rate_hz: float = 20.0
    latency_s: float = 0.06
    camera: CameraConfig = field(default_factory=CameraConfig)
    tag: TagConfig = field(default_factory=TagConfig)
    pixel_noise_px: float = 0.5
    max_distance_m: float = 8.0
    max_view_angle_deg: float = 60.0
    margin_px: float = 2.0
    min_depth_m: float = 0.05
    dropout: DropoutConfig = field(default_factory=DropoutConfig)

    def __post_init__(self) -> None:
        if self.pixel_noise_px <= 0 or self.max_distance_m <= 0:
            raise ConfigError(f"VisionConfig: pixel_noise_px and max_distance_m must be > 0, "
                              f"got {self.pixel_noise_px!r}, {self.max_distance_m!r}")
        if not 0.0 < self.max_view_angle_deg < 90.0:
            raise ConfigError(f"VisionConfig.max_view_angle_deg must be in (0, 90), got "
                              f"{self.max_view_angle_deg!r}")


def tag_in_camera(position: np.ndarray, R: np.ndarray, deck: DeckPose, camera: CameraConfig,
                  tag: TagConfig) -> tuple[np.ndarray, np.ndarray]:
    """The tag's pose in the camera frame, (R_ct, t_ct), from the helicopter's position (NED)
    and attitude R (body -> NED, eq. 2.10) and the deck's pose."""
    R_nc = R @ R_BODY_CAM
    p_cam = position + R @ np.asarray(camera.position_body, dtype=float)
    p_tag = deck.position + deck.R @ np.asarray(tag.position_deck, dtype=float)
    return R_nc.T @ deck.R @ R_DECK_TAG, R_nc.T @ (p_tag - p_cam)


def project(K: np.ndarray, X_c: np.ndarray) -> np.ndarray:
    """Pinhole projection of camera-frame points (n, 3) to pixels (n, 2)."""
    return (X_c[:, :2] / X_c[:, 2:3]) * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]


def pose_covariance(K: np.ndarray, R_ct: np.ndarray, t_ct: np.ndarray, corners: np.ndarray,
                    sigma_px: float) -> np.ndarray:
    """Covariance of (t, phi) solved from the corners with white pixel noise sigma_px:
    sigma^2 (J^T J)^-1, J = d(pixels)/d(t, phi) with R = R_ct Exp(phi)."""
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
    return sigma_px ** 2 * np.linalg.inv(J.T @ J)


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
        noise = self.rng.standard_normal((4, 2)) * self.config.pixel_noise_px
        R_ct, t_ct = tag_in_camera(np.asarray(position_ned, dtype=float), np.asarray(R), deck,
                                   self.config.camera, self.config.tag)
        uv = self.visible_corners(R_ct, t_ct)
        if uv is None:
            return None
        uv_noisy = uv + noise
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(self._corners, uv_noisy, self.K, None,
                                                 flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if n == 0:
            return None
        # IPPE's closed form is not the least-squares pose (under pixel noise its tilt errors
        # are several times the bound below): refine each solution by Levenberg-Marquardt on
        # the reprojection error, as tag detectors refine their pose, and rank them by it
        sols = []
        for i in range(n):
            r, tv = cv2.solvePnPRefineLM(self._corners, uv_noisy, self.K, None,
                                         rvecs[i].copy(), tvecs[i].copy())
            r, tv = r.ravel(), tv.ravel()
            res = project(self.K, self._corners @ Rotation.from_rotvec(r).as_matrix().T + tv)
            sols.append((float(np.sum((res - uv_noisy) ** 2)), r, tv))
        sols.sort(key=lambda s: s[0])
        sigma = self.config.pixel_noise_px
        _, rvec, tvec = sols[0]  # the lower reprojection error
        R_best = Rotation.from_rotvec(rvec).as_matrix()
        cov = pose_covariance(self.K, R_best, tvec, self._corners, sigma)
        if n > 1:
            # IPPE's second solution (the planar pose ambiguity): widen the covariance by its
            # offset, weighted by its likelihood, w d d^T (the second moment about the chosen
            # solution of the two-solution mixture)
            sse = np.array([sols[0][0], sols[1][0]]) / sigma ** 2
            w = 1.0 / (1.0 + math.exp(min(0.5 * (sse[1] - sse[0]), 700.0)))
            R_alt = Rotation.from_rotvec(sols[1][1]).as_matrix()
            d = np.concatenate([sols[1][2] - tvec,
                                Rotation.from_matrix(R_best.T @ R_alt,
                                                     assume_valid=True).as_rotvec()])
            cov = cov + w * np.outer(d, d)
        return np.concatenate([tvec, rvec]), cov
