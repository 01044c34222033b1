"""Helicopter contact geometry in body FRD (m, from the centre of gravity). Pure numpy.

The MJCF (assets/helicopter.xml) is the source of the shapes; these points are checked
against it in tests/test_foundation.py. The planner keeps them above the deck (beyond the
thesis, whose eq. 6.15 constrains the centre of gravity only).
"""

import math

import numpy as np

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
    for the helicopter at `position` (NED) with attitude `euler`: with n_b = R^T N_pf (N_pf in
    body FRD, R of eq. 2.7-2.10), the minimum over the corners (+-X, +-Y, Z) of n_b . r is
    -X |n_bx| - Y |n_by| + Z n_bz. Written in floats (it runs at every step of an
    environment)."""
    n0, n1, n2 = (float(v) for v in deck_normal_up)
    nb0, nb1, nb2 = body_components(euler, (n0, n1, n2))
    p0, p1, p2 = (float(v) for v in position)
    d0, d1, d2 = (float(v) for v in deck_position)
    return ((p0 - d0) * n0 + (p1 - d1) * n1 + (p2 - d2) * n2
            - SKID_HALF_LENGTH * abs(nb0) - SKID_HALF_TRACK * abs(nb1) + SKID_BOTTOM * nb2)


def body_components(euler, v_ned) -> tuple[float, float, float]:
    """R^T v: the body FRD components of the NED vector v, R = R_psi R_theta R_phi
    (eq. 2.7-2.10), in floats."""
    phi, theta, psi = (float(e) for e in euler)
    v0, v1, v2 = v_ned
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (cp * ct * v0 + sp * ct * v1 - st * v2,
            (cp * st * sf - sp * cf) * v0 + (sp * st * sf + cp * cf) * v1 + ct * sf * v2,
            (cp * st * cf + sp * sf) * v0 + (sp * st * cf - cp * sf) * v1 + ct * cf * v2)
