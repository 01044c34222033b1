"""The reward of `DeckLanding-v0`: shaping toward the touchdown criteria of thesis sec. 6.1,
plus a terminal term from the touchdown judge's verdict.

Per step of duration dt (s), from the true state (the referee's, not the pilot's estimate):

    r = -dt [ distance * d
              + criteria * exp(-max(h, 0) / near_deck_m) * ((v_n+ / v_norm_max)^2
                                                          + (v_par / v_par_max)^2
                                                          + (alpha / alpha_max)^2)
              + action * |a|^2 ]

- d: distance (m) from the CG to where it sits on the pad (the pad point plus the skid depth
  along the deck normal N_pf);
- h: the lowest skid corner's height above the deck plane (m): the criteria weigh most near
  the deck, where the touchdown is decided;
- v_n+: closing speed into the deck (positive part), v_par: speed along the deck, both of the
  CG relative to the deck-fixed point at the CG (sec. 7.1's v_norm_cg, v_par_cg);
- alpha: the angle between -k_B and N_pf (sec. 7.1's alpha_e);
- the limits v_norm_max, v_par_max, alpha_max are the judge's (`TouchdownConfig`, sec. 6.1);
- a: the policy's action in [-1, 1].

At the end of an episode one terminal term is added: `safe` for a touchdown the judge calls
safe (every sec. 6.1 figure within its limit, no bounce, slide, tip-over or tail strike),
`unsafe` for any other touchdown, `crash` for a crash (a non-skid part first on the deck, a
crossing of the deck plane, a tip-over, a tilt or distance beyond the environment's bounds, a
simulation failure) and `waved_off` when the landing pilot gives up (reference mode). A time
limit adds nothing (truncation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heli_mj.model.geometry import SKID_BOTTOM, body_components, skid_clearance
from heli_mj.model.state import EUL, POS, VEL
from heli_mj.settings import check_settings, setting
from heli_mj.sim.touchdown_config import TouchdownConfig
from heli_mj.world.deck import DeckState

OUTCOMES = ("safe", "unsafe", "crash", "waved_off")


@dataclass(frozen=True)
class RewardConfig:
    """The reward's weights (per second of flight) and terminal terms."""

    distance: float = setting(0.1, "per second and metre of CG distance to its place on the "
                              "pad", lo=0.0)
    criteria: float = setting(1.0, "per second, on the squared sec. 6.1 figures over their "
                              "limits, weighted by nearness to the deck", lo=0.0)
    near_deck_m: float = setting(1.0, "height over the deck at which the criteria weigh 1/e, m",
                                 lo=0.0, open_lo=True)
    action: float = setting(0.0, "per second, on the squared action", lo=0.0)
    safe: float = setting(100.0, "terminal: a safe touchdown")
    unsafe: float = setting(10.0, "terminal: a touchdown that is not safe")
    crash: float = setting(-100.0, "terminal: a crash")
    waved_off: float = setting(0.0, "terminal: the landing pilot waved off")

    def __post_init__(self) -> None:
        check_settings(self)

    def terminal(self, outcome: str) -> float:
        return float(getattr(self, outcome))


def touchdown_terms(x: np.ndarray, ds: DeckState, pad_offset: np.ndarray
                    ) -> tuple[float, float, float, float, float]:
    """(d, h, v_n, v_par, alpha_deg) of the true state `x` against the deck (see the module
    docstring); v_n > 0 when closing."""
    s = x[POS]
    n = ds.normal_up
    n0, n1, n2 = n.tolist()
    seat = (ds.position + ds.R @ pad_offset + SKID_BOTTOM * n).tolist()
    s0, s1, s2 = s.tolist()
    d = math.sqrt((s0 - seat[0]) ** 2 + (s1 - seat[1]) ** 2 + (s2 - seat[2]) ** 2)
    h = skid_clearance(s, x[EUL], ds.position, n)
    r0, r1, r2 = (x[VEL] - ds.point_velocity(s)).tolist()
    vn = -(r0 * n0 + r1 * n1 + r2 * n2)
    v_par = math.sqrt((r0 + vn * n0) ** 2 + (r1 + vn * n1) ** 2 + (r2 + vn * n2) ** 2)
    # -k_B . N_pf = -(R^T N_pf)_z, R of eq. 2.7-2.10
    cos_alpha = -body_components(x[EUL], (n0, n1, n2))[2]
    alpha = math.degrees(math.acos(min(1.0, max(-1.0, cos_alpha))))
    return d, h, vn, v_par, alpha


def step_reward(cfg: RewardConfig, limits: TouchdownConfig, x: np.ndarray, ds: DeckState,
                pad_offset: np.ndarray, action: np.ndarray, dt: float) -> float:
    """The shaping term of one step of `dt` seconds (see the module docstring)."""
    d, h, vn, v_par, alpha = touchdown_terms(x, ds, pad_offset)
    q = ((max(vn, 0.0) / limits.v_norm_max) ** 2 + (v_par / limits.v_par_max) ** 2
         + (alpha / limits.alpha_max_deg) ** 2)
    cost = (cfg.distance * d + cfg.criteria * math.exp(-max(h, 0.0) / cfg.near_deck_m) * q
            + cfg.action * float(np.dot(action, action)))
    r = -dt * cost
    return r if math.isfinite(r) else -dt * 1e3
