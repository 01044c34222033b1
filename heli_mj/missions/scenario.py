"""What a landing flies in, as settings: the deck motion model and the gust, declared once
(`heli_mj.settings`) so that the command line, the Python API and scenario files share them.
`DeckSpec.build` and `GustSpec.build` turn the settings into the world's objects."""

from __future__ import annotations

from dataclasses import dataclass

from heli_mj.settings import check_settings, setting
from heli_mj.world.deck import DeckMotion, SinusoidDeck
from heli_mj.world.seastate import SEA_STATES, SHIPS, sea_state
from heli_mj.world.wind import Gust

DECK_MODELS = ("sinusoid", "seastate")
GUSTS = ("none", "impulse", "step")


@dataclass(frozen=True)
class DeckSpec:
    """The deck's motion: eq. 6.1 (phase from `LandingConfig.dt_pf`, amplitudes times `scale`)
    or a JONSWAP sea-state ship (`heli_mj.world.seastate`)."""

    model: str = setting("sinusoid", "deck motion: eq. 6.1 (sinusoid) or a JONSWAP sea-state "
                         "ship (seastate)", flag="--deck", choices=DECK_MODELS)
    scale: float = setting(1.0, "amplitude multiplier of the deck motion (1 = eq. 6.1 as "
                           "printed)", flag="--deck-scale", lo=0.0, hi=3.0)
    sea_state: int = setting(4, "WMO sea state of the seastate deck", flag="--sea-state",
                             choices=tuple(sorted(SEA_STATES)))
    heading_deg: float = setting(150.0, "seastate deck: wave heading relative to the ship, deg "
                                 "(150 = waves 30 deg on the port bow)", flag="--wave-heading",
                                 lo=-360.0, hi=360.0)
    seed: int = setting(0, "seed of the sea state's wave phases", flag="--deck-seed", lo=0)
    ship: str = setting("patrol", "seastate deck: the ship the pad rides on (patrol: 50 m, pad "
                        "20 m aft; frigate: 142 m, pad 55 m aft)", flag="--ship",
                        choices=tuple(SHIPS))

    def __post_init__(self) -> None:
        check_settings(self)

    def build(self, dt_pf: float = 0.0) -> DeckMotion:
        if self.model == "sinusoid":
            return SinusoidDeck(dt_pf=dt_pf, scale=self.scale)
        return sea_state(self.sea_state, heading_deg=self.heading_deg, seed=self.seed,
                         ship=self.ship, scale=self.scale)


@dataclass(frozen=True)
class GustSpec:
    """A gust of thesis sec. 5.3 during the landing (eq. 5.12 impulse, eq. 5.13 step), or
    none."""

    kind: str = setting("none", "gust during the landing: none, impulse (eq. 5.12) or step "
                        "(eq. 5.13)", flag="--gust", choices=GUSTS)
    amplitude: float = setting(5.0, "gust amplitude A_d, m/s (along `direction`)",
                               flag="--gust-amplitude", lo=0.0, hi=50.0)
    t0: float = setting(12.0, "gust start, s after the landing's start", flag="--gust-time",
                        lo=0.0, hi=3600.0)
    t_d: float = setting(0.3, "gust rise time t_d, s", lo=0.0, hi=10.0, open_lo=True)
    direction: tuple = setting((1.0, 1.0, 1.0), "gust direction NED (not normalised: the "
                               "thesis's V_d (i + j + k))", lo=-1.0, hi=1.0)

    def __post_init__(self) -> None:
        check_settings(self)

    def build(self) -> Gust | None:
        if self.kind == "none":
            return None
        return Gust(kind=self.kind, amplitude=self.amplitude, t_d=self.t_d, t0=self.t0,
                    direction=tuple(self.direction))
