"""What a pilot receives at each control tick: one `Observation`.

The loop builds one per tick and hands it to `pilot.command(obs)`. Its fields are the same
whatever the sensing: with perfect sensing (the thesis preset) they carry the truth, with
realistic sensing (`heli_mj.estimation.onboard.Onboard`) the estimator's output and the latest
reading of each sensor, so a pilot written against one runs unchanged on the other. All in the
thesis's frames: NED world, FRD body, Euler ZYX (eq. 2.10), SI units, rad.

The touchdown judge never reads an Observation: it is the referee and reads the truth.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np

from heli_mj.model.geometry import SKID_BOTTOM, SKID_HALF_LENGTH, SKID_HALF_TRACK
from heli_mj.world.deck import DeckState

SENSING = ("perfect", "realistic")
NO_READINGS: Mapping[str, Any] = MappingProxyType({})  # an empty, read-only mapping


@dataclass(frozen=True, kw_only=True)
class Observation:
    """Everything the pilot may use at time `t` (s). Every field is given (keywords only);
    `Observation.perfect(t, x, deck)` builds the perfect-sensing one.

    x: the 12-state (s, v, Theta, omega) the pilot may fly on (NED m, m/s; rad; FRD rad/s):
       the estimate (realistic) or the exact state (perfect).
    P: the 12 x 12 covariance of x, or None (perfect sensing: x is exact).
    deck: the deck's state at t as the pilot is given it (`DeckState`: pad position, attitude,
       their rates and accelerations): the truth (perfect); realistic, the pose of the ship
       link's fit corrected by the filter's pad error, and the rates and accelerations the
       deck predictor's nowcast at t, the velocity the mean of its recent forecasts less the
       drift the relative readings measure (`heli_mj.estimation.relative_velocity`; the
       reference's own rates without a measured predictor).
    deck_prediction: the deck predictor the landing pilot flies on (a
       `heli_mj.estimation.deck.PredictedDeck`: `state(t)`, `predict(times)`, a per-dof
       `sigma(t)`) for future t, in a realistic landing; None otherwise.
    height_above_deck: the lowest skid point's height above the deck plane along its normal
       (m): the exact clearance (perfect), or the laser altimeter's latest range turned into
       the same clearance with the estimated attitude and the given deck (realistic; NaN before
       the first reading).
    weight_on_skids: a skid is loaded: the skid contact sensors of the last physics step
       (perfect), or the debounced weight-on-skids switches' latest reading (realistic).
    tag: the latest tag pose from the camera (a `heli_mj.sensing.base.Measurement` of kind
       "vision": value (tag position in the camera frame (m), rotation vector (rad)),
       `t_valid`, `t_arrival`, covariance), or None (none yet, or no camera).
    ship: the latest ship data-link message (`heli_mj.sensing.ship_link.ShipLinkMessage`: the
       pad's pose, velocity and body rates from the ship's motion reference unit), or None.
    sensing: "perfect" or "realistic".
    readings: the latest `Measurement` of every onboard sensor by kind ("imu", "gnss", "rtk",
       "heading", "altimeter", "skids", "vision"); empty with perfect sensing.
    """

    t: float
    x: np.ndarray
    P: np.ndarray | None
    deck: DeckState
    deck_prediction: Any
    height_above_deck: float
    weight_on_skids: bool
    tag: Any
    ship: Any
    sensing: str
    readings: Mapping[str, Any]

    @classmethod
    def perfect(cls, t: float, x: np.ndarray, deck: DeckState,
                weight_on_skids: bool = False) -> Observation:
        """The observation of perfect sensing: the exact state x and deck, no covariance and no
        sensor readings; its `height_above_deck`, the exact skid clearance, is computed when
        first read (a pilot that never reads it costs the loop nothing for it)."""
        obs = object.__new__(_PerfectObservation)
        obs.__dict__.update(t=t, x=x, P=None, deck=deck, deck_prediction=None,
                            weight_on_skids=weight_on_skids, tag=None, ship=None,
                            sensing="perfect", readings=NO_READINGS)
        return obs


class _PerfectObservation(Observation):
    """`Observation.perfect`'s: the same frozen fields, the clearance computed on first read."""

    @cached_property
    def height_above_deck(self) -> float:  # noqa: D102 - Observation's field
        return skid_clearance(self.x, self.deck)


def skid_clearance(x: np.ndarray, ds: DeckState) -> float:
    """The lowest skid corner's height above the deck plane, along its normal (m), for the
    state x and deck ds: min over the corners (+-X, +-Y, Z) (body FRD) of n_b . r is
    -X |n_bx| - Y |n_by| + Z n_bz, with n_b = R^T n_up and R = R_psi R_theta R_phi (eq. 2.10)."""
    s0, s1, s2, _, _, _, phi, theta, psi = x[0:9].tolist()
    n0, n1, n2 = ds.normal_up.tolist()
    p0, p1, p2 = ds.position.tolist()
    return (n0 * (s0 - p0) + n1 * (s1 - p1) + n2 * (s2 - p2)
            + body_clearance(phi, theta, psi, n0, n1, n2))


def body_clearance(phi: float, theta: float, psi: float, n0: float, n1: float,
                   n2: float) -> float:
    """min over the skid corners c (body FRD, from the CG) of n . R c (m): how far the lowest
    corner sits along the NED direction n from the CG's plane, for attitude (phi, theta, psi)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    # n_b = R^T n, columns of R = R_psi R_theta R_phi (eq. 2.10)
    b0 = ct * cp * n0 + ct * sp * n1 - st * n2
    b1 = (sf * st * cp - cf * sp) * n0 + (sf * st * sp + cf * cp) * n1 + sf * ct * n2
    b2 = (cf * st * cp + sf * sp) * n0 + (cf * st * sp - sf * cp) * n1 + cf * ct * n2
    return -SKID_HALF_LENGTH * abs(b0) - SKID_HALF_TRACK * abs(b1) + SKID_BOTTOM * b2
