"""What decides a campaign: `CampaignConfig` (every randomization range, the base landing and
the helicopter parameters) and the campaign's constants (deck models, gust kinds, backends,
file names).

The config's `hash()` names a campaign: it is stored in `campaign.json` and in every row, so a
restarted campaign resumes only with the same config.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from heli_mj import HeliMjError
from heli_mj.missions.landing_config import PLANNERS, DeckPredictionConfig, LandingConfig
from heli_mj.model.params import HeliParams
from heli_mj.serde import config_from_dict, config_to_dict
from heli_mj.world.seastate import SEA_STATES, SHIPS
from heli_mj.world.turbulence import LEVELS

MAX_WIND_OVER_DECK = 40.0  # m/s, AirConfig.wind_over_deck's range

FORMAT = "heli_mj.campaign/1"
DECK_MODELS = ("sinusoid", "seastate")
GUST_KINDS = ("impulse", "step")
BACKENDS = ("local", "ray")
RESULTS = "results.jsonl"
META = "campaign.json"
SUMMARY = "summary.json"
ENVELOPE = "envelope.png"
TIMING_KEYS = ("wall_s", "qp_wall_s")  # land() figures that depend on the machine, not the run


@dataclass(frozen=True)
class CampaignConfig:
    """Everything that decides a row's input, except the row count N (so N can grow)."""

    seed: int = 0
    deck_models: tuple[str, ...] = DECK_MODELS
    deck_share: tuple[float, ...] | None = None  # probability of each deck model; None: equal
    sinusoid_scale: tuple[float, float] = (0.2, 1.2)  # eq. 6.1 amplitude multiplier range
    sea_states: tuple[int, ...] = (3, 4)  # WMO sea states (seastate.SEA_STATES)
    heading_deg: tuple[float, float] = (0.0, 360.0)  # wave heading range (from the bow)
    ship: str = "patrol"  # the sea-state decks' ship (seastate.SHIPS)
    start_center: tuple[float, float, float] = (3.0, 3.0, -8.0)  # NED rel. deck mean (7.1)
    start_half_range: tuple[float, float, float] = (2.0, 2.0, 1.5)  # m, +- per axis
    max_gust: float = 5.0  # m/s, amplitude ~ U[0, max_gust]
    gust_kinds: tuple[str, ...] = GUST_KINDS
    gust_t_d: tuple[float, float] = (0.3, 1.0)  # s, rise time (thesis: 0.3)
    gust_elevation_deg: float = 30.0  # direction within +- this of the horizontal
    # deck friction coefficient ~ U[lo, hi] (wet 0.3 to dry 0.8); None: the base landing's
    friction_range: tuple[float, float] | None = None
    # the air per landing, drawn after the friction: wind over deck ~ U[lo, hi] m/s and the
    # turbulence level, one of `turbulence_levels` with equal chances; None: the base's
    wind_over_deck_range: tuple[float, float] | None = None
    turbulence_levels: tuple[str, ...] | None = None
    base: LandingConfig = field(default_factory=LandingConfig)
    params: HeliParams = field(default_factory=HeliParams)

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> HeliMjError:
            return HeliMjError(f"campaign {name}={getattr(self, name)!r}: {why}")

        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) \
                or self.seed < 0:
            raise bad("seed", "must be an integer >= 0")
        if not self.deck_models or any(m not in DECK_MODELS for m in self.deck_models):
            raise bad("deck_models", f"choose from {', '.join(DECK_MODELS)}")
        if len(set(self.deck_models)) != len(self.deck_models):
            raise bad("deck_models", "lists a model twice")
        if self.deck_share is not None:
            s = np.asarray(self.deck_share, dtype=float)
            if s.shape != (len(self.deck_models),) or not np.all(np.isfinite(s)) \
                    or np.any(s < 0) or s.sum() <= 0:
                raise bad("deck_share", f"needs {len(self.deck_models)} finite shares >= 0 "
                                        f"(one per deck model {self.deck_models}), not all 0")
        for name in ("sinusoid_scale", "heading_deg", "gust_t_d"):
            lo, hi = _pair(self, name)
            if lo > hi or (name != "heading_deg" and lo < 0):
                raise bad(name, "needs 0 <= lo <= hi" if name != "heading_deg" else "lo <= hi")
        if self.gust_t_d[0] <= 0:
            raise bad("gust_t_d", "rise times must be > 0")
        if self.ship not in SHIPS:
            raise bad("ship", f"choose from {', '.join(SHIPS)}")
        if not self.sea_states or any(n not in SEA_STATES for n in self.sea_states):
            raise bad("sea_states", f"choose from {sorted(SEA_STATES)}")
        for name in ("start_center", "start_half_range"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or \
                    (name == "start_half_range" and np.any(v < 0)):
                raise bad(name, "needs 3 finite numbers" + (" >= 0" if "range" in name else ""))
        if not (math.isfinite(self.max_gust) and 0 <= self.max_gust <= 50):
            raise bad("max_gust", "must be in [0, 50] m/s")
        if not self.gust_kinds or any(k not in GUST_KINDS for k in self.gust_kinds):
            raise bad("gust_kinds", f"choose from {', '.join(GUST_KINDS)}")
        if not (math.isfinite(self.gust_elevation_deg) and 0 <= self.gust_elevation_deg <= 90):
            raise bad("gust_elevation_deg", "must be in [0, 90]")
        if self.friction_range is not None:
            lo, hi = _pair(self, "friction_range")
            if not 0 < lo <= hi <= 2:
                raise bad("friction_range", "needs 0 < lo <= hi <= 2 (deck friction "
                                            "coefficients, wet 0.3 to dry 0.8)")
        if self.wind_over_deck_range is not None:
            lo, hi = _pair(self, "wind_over_deck_range")
            if not 0 <= lo <= hi <= MAX_WIND_OVER_DECK:
                raise bad("wind_over_deck_range", f"needs 0 <= lo <= hi <= "
                                                  f"{MAX_WIND_OVER_DECK:g} (m/s)")
        if self.turbulence_levels is not None:
            lv = self.turbulence_levels
            if isinstance(lv, str) or not lv or any(v not in LEVELS for v in lv) \
                    or len(set(lv)) != len(lv):
                raise bad("turbulence_levels", f"needs distinct levels from {', '.join(LEVELS)}")
        if self.base.planner not in PLANNERS:
            raise HeliMjError(f"planner={self.base.planner!r} is not one of {', '.join(PLANNERS)}")

    @property
    def shares(self) -> np.ndarray:
        s = np.ones(len(self.deck_models)) if self.deck_share is None else \
            np.asarray(self.deck_share, dtype=float)
        return s / s.sum()

    @property
    def landing_window_s(self) -> float:
        b = self.base
        return float(b.approach_s + b.hover_s + b.touchdown_s + b.window_s)

    def to_dict(self) -> dict:
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict) -> CampaignConfig:
        return config_from_dict(cls, d)

    def hash(self) -> str:
        """First 16 hex digits of the SHA-256 of the sorted, compact JSON of `to_dict()`
        (without the landing's sensing, air, actuators and gear when they are the defaults,
        perfect state, still air, ideal actuators, the rigid gear on today's deck friction,
        the friction, wind over deck and turbulence draws when there are none, the ship when
        it is the patrol vessel, and the RMS deck limits' settings at their defaults when the
        landing moment is not chosen under uncertainty: the hash campaigns written before they
        existed carry)."""
        d = self.to_dict()
        for name in ("sensing", "air", "actuators", "gear"):
            v = getattr(self.base, name)
            if v == type(v)():
                d["base"].pop(name, None)
        if self.base.cascade.flap_lag == 0.0:  # the cascades of earlier versions
            d["base"]["cascade"].pop("flap_lag", None)
        # issue 14's terminal attitude, when off
        for name in ("terminal_attitude_s", "terminal_lead_s", "terminal_hold_s"):
            if getattr(self.base.cascade, name) == 0.0:
                d["base"]["cascade"].pop(name, None)
        if self.base.hold_down == 0.0:  # the landings of earlier versions
            d["base"].pop("hold_down", None)
        for name in ("friction_range", "wind_over_deck_range", "turbulence_levels"):
            if getattr(self, name) is None:
                d.pop(name, None)
        if self.ship == "patrol":
            d.pop("ship", None)
        if not self.base.prediction.uncertain:  # the deck limits' settings, unused then
            pred = d["base"]["prediction"]
            for name, default in _LIMITS_DEFAULTS.items():
                if pred.get(name) == default:
                    pred.pop(name)
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# DeckPredictionConfig fields that came with the RMS deck limits, and their defaults
_LIMITS_DEFAULTS = {name: getattr(DeckPredictionConfig(), name) for name in (
    "deck_limits", "limits_window_s", "td_roll_deg", "td_pitch_deg", "td_heave_rate")}


def _pair(cfg, name) -> tuple[float, float]:
    v = getattr(cfg, name)
    a = np.asarray(v, dtype=float)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise HeliMjError(f"campaign {name}={v!r}: needs two finite numbers (lo, hi)")
    return float(a[0]), float(a[1])
