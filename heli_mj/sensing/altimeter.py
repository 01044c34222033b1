"""A downward laser rangefinder on the helicopter (kind "altimeter").

The beam leaves `position_body` (FRD, from the CG) along the body's +z axis (down). Input: the
true range along the beam to the first surface it hits (m), as MuJoCo's `rangefinder` sensor
reports it (-1 when the beam hits nothing); `deck_range` computes it for an infinite deck
plane. Output value (1,): the measured range (m), not the height: at a bank or pitch angle the
range is longer than the height above the deck. No reading beyond `max_range_m`, below
`min_range_m`, or when nothing is hit.

Defaults: the class of a Garmin LIDAR-Lite v3 (operation manual: range 40 m, accuracy
+-2.5 cm beyond 1 m), read at 50 Hz with 20 ms latency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.model.geometry import SKID_BOTTOM, SKID_HALF_LENGTH, SKID_HALF_TRACK
from heli_mj.sensing.base import DeckPose, DropoutConfig, NoiseConfig, Sensor


def beam_range(origin: np.ndarray, direction: np.ndarray, plane_point: np.ndarray,
               plane_normal: np.ndarray) -> float:
    """Distance along the unit `direction` from `origin` to a plane; inf if the beam runs
    parallel to it or points away from it."""
    den = float(plane_normal @ direction)
    if abs(den) < 1e-12:
        return math.inf
    r = float(plane_normal @ (plane_point - origin)) / den
    return r if r >= 0.0 else math.inf


def deck_range(position: np.ndarray, R: np.ndarray, position_body: np.ndarray,
               deck: DeckPose) -> float:
    """Range of the downward beam (body +z, R body -> NED) from the sensor at `position_body`
    to the deck plane through the pad point (deck z axis as its normal)."""
    origin = position + R @ np.asarray(position_body, dtype=float)
    return beam_range(origin, R[:, 2], deck.position, deck.R[:, 2])


@dataclass(frozen=True)
class AltimeterConfig:
    rate_hz: float = 50.0
    latency_s: float = 0.02
    noise: NoiseConfig = field(default_factory=lambda: NoiseConfig(white_std=0.025))
    min_range_m: float = 0.05
    max_range_m: float = 40.0
    position_body: tuple[float, float, float] = (0.0, 0.0, 0.1)  # FRD (m)
    dropout: DropoutConfig = field(default_factory=DropoutConfig)

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise ConfigError(f"AltimeterConfig: need 0 <= min_range_m < max_range_m, got "
                              f"{self.min_range_m!r}, {self.max_range_m!r}")


class LaserAltimeter(Sensor):
    """Downward laser range. `sample(t, true_range)` (m; negative or inf: no hit)."""

    kind = "altimeter"

    def __init__(self, config: AltimeterConfig | None = None, seed: int = 0):
        self.config = cfg = config or AltimeterConfig()
        super().__init__(cfg.rate_hz, cfg.latency_s, cfg.dropout, seed)
        self.err = self._noise(cfg.noise, 1)

    def _measure(self, t, true_range):
        e = float(self.err.step()[0])
        r = float(true_range)
        cfg = self.config
        if not (math.isfinite(r) and cfg.min_range_m <= r <= cfg.max_range_m):
            return None  # nothing hit, or out of range
        return np.array([r + e]), self._cov


def skid_clearance_from_range(range_m: float, R: np.ndarray, n_up: np.ndarray,
                              position_body) -> float:
    """The lowest skid point's height above the deck plane along its normal (m), from a beam
    range: the beam from `position_body` (FRD) along body +z meets the plane at range_m, so a
    body point c sits n_up . R (c - position_body) - range_m n_up . R e_z above it; minimised
    over the skid corners (+-X, +-Y, Z) as in `heli_mj.sim.observation.skid_clearance`. R body
    -> NED (eq. 2.10), n_up the deck's upward unit normal (NED)."""
    b = R.T @ np.asarray(n_up, dtype=float)
    b0, b1, b2 = b.tolist()  # floats: numpy's per-element cost would dominate
    corner = -SKID_HALF_LENGTH * abs(b0) - SKID_HALF_TRACK * abs(b1) + SKID_BOTTOM * b2
    return float(corner - float(b @ np.asarray(position_body, dtype=float)) - range_m * b2)
