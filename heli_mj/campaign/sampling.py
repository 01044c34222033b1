"""One campaign row's input, drawn from (config, seed, index) alone.

The randomization (all uniform; `CampaignConfig` holds every range):

- deck model: one of `deck_models` with probabilities `deck_share` (equal by default);
  - "sinusoid": eq. 6.1 (`SinusoidDeck`) with `scale` in `sinusoid_scale` (default 0.2-1.2) and
    deck phase dt_pf in [0, 2 pi / omega) (one period of eq. 6.1);
  - "seastate": `sea_state(n, heading_deg, seed)` with n drawn from `sea_states` (3, 4), the wave
    heading in `heading_deg` (0-360 deg) and a random spectrum seed (its phases replace dt_pf,
    which is 0 for these rows);
- start point: `start_center` (default (3, 3, -8), NED relative to the deck's mean, as in 7.1)
  plus a uniform offset within +-`start_half_range` (default (2, 2, 1.5) m) per axis;
- gust (`world.wind.Gust`): kind in `gust_kinds`, amplitude in [0, `max_gust`] m/s, rise time
  t_d in `gust_t_d`, onset t0 anywhere in the nominal landing [0, approach_s + hover_s +
  touchdown_s + window_s] of the base `LandingConfig`, and a unit direction, uniform in
  azimuth and area-uniform in elevation within +-`gust_elevation_deg` (Gust multiplies its
  direction by the speed, so the amplitude is the wind speed);
- deck friction (with `friction_range` set): the deck's friction coefficient in
  `friction_range`, drawn after everything else, so that the other draws of a row are those
  of the same row without it. Without it the row's landing keeps the base's gear, and a
  default gear is left out of the row's landing dict (as in rows written before the gear
  existed);
- the air (with `wind_over_deck_range` / `turbulence_levels` set), drawn after the friction in
  that order, each only when set (so rows without them are those of earlier versions): the
  wind over deck uniform in the range (m/s), the turbulence level one of the levels with
  equal chances; the rest of the base's `AirConfig` (airwake, ground effect, rotor inflow)
  is kept.

Row i draws from `numpy.random.default_rng(SeedSequence([seed, i]))` and a fixed number of
draws, so a row depends only on (config, seed, i): not on N, the worker count, the backend or the
order in which rows finish.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from heli_mj import HeliMjError
from heli_mj.campaign.config import DECK_MODELS, CampaignConfig
from heli_mj.missions.landing import LandingConfig
from heli_mj.model.params import HeliParams
from heli_mj.serde import config_from_dict, config_to_dict, jsonable
from heli_mj.world.deck import SinusoidDeck
from heli_mj.world.seastate import SeaStateDeck, sea_state
from heli_mj.world.wind import Gust

_N_DRAWS = 14  # uniforms per row (fixed, so every row's stream has the same shape)


def row_rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def sample_row(cfg: CampaignConfig, index: int) -> dict:
    """The input of row `index`: plain dicts for the LandingConfig, deck, wind and parameters."""
    rng = row_rng(cfg.seed, index)
    u = rng.random(_N_DRAWS)
    deck_seed, landing_seed = (int(x) for x in rng.integers(0, 2**31 - 1, size=2))

    model = cfg.deck_models[min(int(np.searchsorted(np.cumsum(cfg.shares), u[0], "right")),
                                len(cfg.deck_models) - 1)]
    start = np.asarray(cfg.start_center) + (2 * u[2:5] - 1) * np.asarray(cfg.start_half_range)
    if model == "sinusoid":
        lo, hi = cfg.sinusoid_scale
        proto = SinusoidDeck()
        dt_pf = float(u[1] * 2 * np.pi / proto.omega)  # one period of eq. 6.1
        deck = SinusoidDeck(dt_pf=dt_pf, scale=float(lo + u[5] * (hi - lo)))
        deck_spec = {"model": "sinusoid", "params": config_to_dict(deck)}
    else:
        dt_pf = 0.0
        n = cfg.sea_states[min(int(u[6] * len(cfg.sea_states)), len(cfg.sea_states) - 1)]
        lo, hi = cfg.heading_deg
        deck = sea_state(n, heading_deg=float(lo + u[7] * (hi - lo)), seed=deck_seed,
                         ship=cfg.ship)
        deck_spec = {"model": "seastate", "sea_state": int(n), "params": jsonable(deck.to_dict())}

    kind = cfg.gust_kinds[min(int(u[9] * len(cfg.gust_kinds)), len(cfg.gust_kinds) - 1)]
    az = 2 * np.pi * u[11]
    sin_el = (2 * u[12] - 1) * np.sin(np.radians(cfg.gust_elevation_deg))
    cos_el = np.sqrt(1 - sin_el * sin_el)
    t_lo, t_hi = cfg.gust_t_d
    gust = Gust(kind=kind, amplitude=float(u[8] * cfg.max_gust),
                t_d=float(t_lo + u[13] * (t_hi - t_lo)),
                t0=float(u[10] * cfg.landing_window_s),
                direction=(float(cos_el * np.cos(az)), float(cos_el * np.sin(az)), float(sin_el)))
    landing = dataclasses.replace(cfg.base, dt_pf=dt_pf, start=tuple(float(x) for x in start),
                                  seed=landing_seed)
    if cfg.friction_range is not None:
        lo, hi = cfg.friction_range
        mu = float(lo + rng.random() * (hi - lo))
        landing = dataclasses.replace(
            landing, gear=dataclasses.replace(landing.gear, deck_friction=mu))
    air = landing.air
    if cfg.wind_over_deck_range is not None:
        lo, hi = cfg.wind_over_deck_range
        air = dataclasses.replace(air, wind_over_deck=float(lo + rng.random() * (hi - lo)))
    if cfg.turbulence_levels is not None:
        levels = cfg.turbulence_levels
        air = dataclasses.replace(
            air, turbulence=levels[min(int(rng.random() * len(levels)), len(levels) - 1)])
    if air is not landing.air:
        landing = dataclasses.replace(landing, air=air)
    landing_dict = config_to_dict(landing)
    # still air, ideal actuators, the rigid gear: the rows of earlier versions
    for name in ("air", "actuators", "gear"):
        v = getattr(landing, name)
        if v == type(v)():
            landing_dict.pop(name)
    if landing.cascade.flap_lag == 0.0:
        landing_dict["cascade"].pop("flap_lag")
    # issue 14's terminal attitude, when off
    for name in ("terminal_attitude_s", "terminal_lead_s", "terminal_hold_s"):
        if getattr(landing.cascade, name) == 0.0:
            landing_dict["cascade"].pop(name)
    if landing.hold_down == 0.0:  # the landings of earlier versions
        landing_dict.pop("hold_down")
    return {
        "landing": landing_dict,
        "deck": deck_spec,
        "wind": {"model": "gust", "params": config_to_dict(gust)},
        "params": config_to_dict(cfg.params),
    }


class RowInput(NamedTuple):
    cfg: LandingConfig
    deck: Any
    wind: Gust | None
    params: HeliParams


def build_input(spec: dict) -> RowInput:
    """LandingConfig, deck, wind and HeliParams of a row's `input` dict."""
    try:
        cfg = config_from_dict(LandingConfig, spec["landing"])
        d = spec["deck"]
        if d["model"] == "sinusoid":
            deck = config_from_dict(SinusoidDeck, d["params"])
        elif d["model"] == "seastate":
            deck = SeaStateDeck.from_dict(d["params"])
        else:
            raise HeliMjError(f"unknown deck model {d['model']!r}; known: {DECK_MODELS}")
        w = spec.get("wind")
        if w is None:
            wind = None
        elif w.get("model") == "gust":
            wind = config_from_dict(Gust, w["params"])
        else:
            raise HeliMjError(f"unknown wind model {w.get('model')!r}; known: gust")
        params = config_from_dict(HeliParams, spec.get("params", {}))
    except KeyError as e:
        raise HeliMjError(f"campaign row input lacks {e}") from None
    return RowInput(cfg, deck, wind, params)


def deck_features(deck, duration: float = 300.0, dt: float = 0.2) -> dict:
    """Equivalent amplitudes sqrt(2) RMS (the amplitude, for a sinusoid) over `duration` of the
    pad's excursion |s_pf - mean| (m), its heave (m) and the deck's tilt (deg)."""
    mean = np.asarray(getattr(deck, "mean_position", (0.0, 0.0, 0.0)), dtype=float)
    ts = np.arange(0.0, duration, dt)
    pos = np.empty((len(ts), 3))
    tilt = np.empty(len(ts))
    for k, t in enumerate(ts):
        s = deck.state(float(t))
        pos[k] = s.position - mean
        tilt[k] = np.arccos(np.clip(-s.normal_up[2], -1.0, 1.0))

    def eq_amp(x):
        return float(np.sqrt(2.0 * np.mean(x * x)))

    return {"deck_amplitude_m": eq_amp(np.linalg.norm(pos, axis=1)),
            "deck_heave_m": eq_amp(pos[:, 2]), "deck_tilt_deg": float(np.degrees(eq_amp(tilt)))}
