"""Helicopter contact geometry in body FRD (m, from the centre of gravity). Pure numpy.

The MJCF (assets/helicopter.xml) is the source of the shapes; these points are checked
against it in tests/test_foundation.py. The planner keeps them above the deck (beyond the
thesis, whose eq. 6.15 constrains the centre of gravity only).
"""

import numpy as np

from heli_mj.model.dynamics import rotation

SKID_HALF_LENGTH = 0.35
SKID_HALF_TRACK = 0.22
SKID_BOTTOM = 0.315  # below the CG (FRD +z): skid tube axis 0.30 + radius 0.015

SKID_CORNERS = np.array([
    [sx, sy, SKID_BOTTOM]
    for sx in (SKID_HALF_LENGTH, -SKID_HALF_LENGTH)
    for sy in (SKID_HALF_TRACK, -SKID_HALF_TRACK)
])
# lowest and rearmost points of the tail-rotor disc (radius 0.15 at FRD (-0.91, -0.04, -0.08))
TAIL_POINTS = np.array([[-0.91, -0.04, 0.07], [-1.06, -0.04, -0.08]])
CLEARANCE_POINTS = np.vstack([SKID_CORNERS, TAIL_POINTS])


def skid_clearance(position: np.ndarray, euler: np.ndarray, deck_position: np.ndarray,
                   deck_normal_up: np.ndarray) -> float:
    """Height of the lowest skid corner above the deck plane, along its up normal N_pf (m),
    for the helicopter at `position` (NED) with attitude `euler`: with n_b = N_pf in body FRD,
    the minimum over the corners (+-X, +-Y, Z) of n_b . r is -X |n_bx| - Y |n_by| + Z n_bz."""
    n_up = np.asarray(deck_normal_up, dtype=float)
    n_b = rotation(euler).T @ n_up
    return float((np.asarray(position, dtype=float) - deck_position) @ n_up) + (
        -SKID_HALF_LENGTH * abs(n_b[0]) - SKID_HALF_TRACK * abs(n_b[1]) + SKID_BOTTOM * n_b[2])
