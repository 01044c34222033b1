"""Deck predictors: fed the ship data link's measurements, they predict the deck's future
states with a standard deviation per degree of freedom.

`oracle` (the truth, zero sigma: the upper bound), `ar` (autoregressive per degree of freedom)
and `harmonic` (a bank of damped oscillators tracked by a Kalman filter). `make_predictor`
builds one by name; `evaluate.evaluate` scores one against the truth.
"""

from __future__ import annotations

from heli_mj.errors import ConfigError
from heli_mj.estimation.deck.base import (
    DOF_NAMES,
    DeckPrediction,
    DeckPredictor,
    NotReadyError,
)
from heli_mj.estimation.deck.feed import DeckFeed, DeckForecast, PredictedDeck
from heli_mj.sensing.ship_link import ShipLinkConfig
from heli_mj.world.deck import DeckMotion

PREDICTORS = ("oracle", "ar", "harmonic")


def make_predictor(name: str, deck: DeckMotion | None = None,
                   link: ShipLinkConfig | None = None) -> DeckPredictor:
    """The predictor called `name` with its default configuration. `deck` (the truth) is
    needed by, and only given to, the oracle; `link` is the measurements' datasheet."""
    if name == "oracle":
        if deck is None:
            raise ConfigError("the oracle predictor needs the true deck motion")
        from heli_mj.estimation.deck.oracle import OraclePredictor

        return OraclePredictor(deck)
    if name == "ar":
        from heli_mj.estimation.deck.ar import ARPredictor

        return ARPredictor(link=link)
    if name == "harmonic":
        from heli_mj.estimation.deck.harmonic import HarmonicPredictor

        return HarmonicPredictor(link=link)
    raise ConfigError(f"unknown deck predictor {name!r}; choose one of {', '.join(PREDICTORS)}")


__all__ = ["DOF_NAMES", "PREDICTORS", "DeckFeed", "DeckForecast", "DeckPrediction",
           "DeckPredictor", "NotReadyError", "PredictedDeck", "make_predictor"]
