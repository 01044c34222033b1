"""Deck motions for the tests."""

from __future__ import annotations

import numpy as np

from heli_mj.world.deck import DeckState


class TiltedDeck:
    """A still deck with a fixed attitude (rad)."""

    def __init__(self, euler):
        self.euler = np.asarray(euler, dtype=float)

    def state(self, t):
        z = np.zeros(3)
        return DeckState(float(t), z, self.euler, z, z, z, z)
