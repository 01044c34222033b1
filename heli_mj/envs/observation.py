"""What the policy of `DeckLanding-v0` observes: one flat float32 vector, its layout declared
once (`ObservationLayout`), every field with finite bounds (values beyond them are clipped).

Fields, in order (NED, body FRD, SI units, angles in rad):

- rel_position (3, +-50 m): the CG minus the pad point (the deck's origin plus the judge's
  target offset);
- rel_velocity (3, +-20 m/s): the CG's velocity minus that of the deck-fixed point at the CG;
- euler (3, +-pi): (phi, theta, psi), psi wrapped to [-pi, pi);
- rates (3, +-20 rad/s): (p, q, r), body FRD;
- height_above_deck (1, -5..60 m): the lowest skid corner above the deck plane, along N_pf;
- deck_<k>s, for each horizon k (9: +-20 m, +-pi, +-20 m/s): the deck at t + k, its position
  minus its mean, its Euler angles and its velocity;
- phase (5, 0/1): one-hot landing-pilot phase (approach, hover, touchdown, settle,
  waved_off); zeros in rotor mode (the policy is the pilot);
- on_deck (1, 0/1): 1 once the pilot knows it has touched down (from the judge in perfect
  sensing, from its weight-on-skids switches in realistic sensing);
- time (1, 0..1): t / max_time of the landing.

The helicopter's fields are the pilot's estimate (realistic sensing) or the truth
(`observe_truth`, and always in perfect sensing). The deck fields come from
`deck_prediction`, the one place that says what the pilot knows of the deck ahead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from heli_mj.model.geometry import skid_clearance
from heli_mj.model.state import EUL, POS, RATE, VEL
from heli_mj.world.deck import DeckMotion, DeckState

PHASES = ("approach", "hover", "touchdown", "settle", "waved_off")
DEFAULT_HORIZONS_S = (0.0, 0.5, 1.0, 1.5, 2.0)
MAX_HORIZON_S = 10.0

# (name, size, low, high) of the helicopter's fields
_HELI_FIELDS = (
    ("rel_position", 3, -50.0, 50.0),
    ("rel_velocity", 3, -20.0, 20.0),
    ("euler", 3, -math.pi, math.pi),
    ("rates", 3, -20.0, 20.0),
    ("height_above_deck", 1, -5.0, 60.0),
)
_DECK_LOW = (-20.0,) * 3 + (-math.pi,) * 3 + (-20.0,) * 3
_DECK_HIGH = tuple(-v for v in _DECK_LOW)


def deck_prediction(deck: DeckMotion, t: float, horizons_s: Sequence[float]) -> list[DeckState]:
    """The deck the pilot expects at t + k for each k of `horizons_s`: for now the deck
    model's own motion (the deck oracle of thesis 6.1, which assumes the motion known at
    least 4 s ahead)."""
    return [deck.state(t + k) for k in horizons_s]


class ObservationLayout:
    """Slices and bounds of the observation vector for the given deck horizons (s)."""

    def __init__(self, horizons_s: Sequence[float] = DEFAULT_HORIZONS_S):
        self.horizons_s = tuple(float(k) for k in horizons_s)
        fields: list[tuple[str, int, tuple, tuple]] = [
            (n, size, (lo,) * size, (hi,) * size) for n, size, lo, hi in _HELI_FIELDS]
        fields += [(f"deck_{k:g}s", 9, _DECK_LOW, _DECK_HIGH) for k in self.horizons_s]
        fields += [("phase", len(PHASES), (0.0,) * len(PHASES), (1.0,) * len(PHASES)),
                   ("on_deck", 1, (0.0,), (1.0,)), ("time", 1, (0.0,), (1.0,))]
        self.slices: dict[str, slice] = {}
        low: list[float] = []
        high: list[float] = []
        for name, size, lo, hi in fields:
            self.slices[name] = slice(len(low), len(low) + size)
            low += lo
            high += hi
        self.size = len(low)
        self.low = np.array(low, dtype=np.float32)
        self.high = np.array(high, dtype=np.float32)

    def space(self) -> spaces.Box:
        return spaces.Box(self.low, self.high, dtype=np.float32)

    def build(self, x: np.ndarray, deck_now: DeckState, predicted: Sequence[DeckState],
              deck_mean: np.ndarray, pad_offset: np.ndarray, phase: str | None,
              on_deck: bool, time_fraction: float) -> np.ndarray:
        """The observation (a fresh float32 array, clipped to the bounds)."""
        pad = deck_now.position + deck_now.R @ pad_offset
        s = x[POS]
        eul = x[EUL].tolist()
        eul[2] = (eul[2] + math.pi) % (2.0 * math.pi) - math.pi
        vals = [*(s - pad).tolist(), *(x[VEL] - deck_now.point_velocity(s)).tolist(), *eul,
                *x[RATE].tolist(),
                skid_clearance(s, x[EUL], deck_now.position, deck_now.normal_up)]
        m0, m1, m2 = deck_mean.tolist()
        for ds in predicted:
            p0, p1, p2 = ds.position.tolist()
            vals += (p0 - m0, p1 - m1, p2 - m2, *ds.euler.tolist(), *ds.velocity.tolist())
        onehot = [0.0] * len(PHASES)
        if phase in PHASES:
            onehot[PHASES.index(phase)] = 1.0
        vals += onehot
        vals += (1.0 if on_deck else 0.0, time_fraction)
        obs = np.array(vals, dtype=np.float32)
        if not np.isfinite(obs).all():  # a diverged flight: the episode ends on it
            np.nan_to_num(obs, copy=False, nan=0.0)
        return np.clip(obs, self.low, self.high, out=obs)
