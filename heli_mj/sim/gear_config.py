"""The landing gear and its contact with the deck: `GearConfig`. Plain data: importing this
imports no mujoco, so configs and the CLI's options can use it without loading the simulator.

The thesis has no landing gear (its touchdown is the CG crossing the deck plane, sec. 7.1).
Two gears are modelled (assets/helicopter.xml):

- "rigid": the skids are capsules fixed to the fuselage on a stiff contact (solref 4 ms); the
  touchdown load is whatever the contact solver makes of the impact.
- "compliant": each skid on a slide joint along body z with a spring-damper, standing for the
  bending cross tubes of a skid gear. The stiffness comes from a static deflection: the two
  skids share the weight m g, so each has k = m g / (2 delta); the damping from a damping
  ratio of each skid with its share of the mass, c = 2 zeta sqrt(k m / 2). The default delta
  of 2.5 cm is a choice, not a measured figure: bent-tube skid gears of 60-size model
  helicopters (about 8 kg) visibly flex by a couple of centimetres under the helicopter's
  weight; zeta 0.4 damps the rebound within about one period. The deck contact stays stiff.

Each skid's inertia along its joint (`skid_inertia_kg`, the tube's share of the gear) is
0.1 kg: MuJoCo's Euler step integrates the joint damper implicitly, but its contact solve sees
the damper as an explicit force, so c dt / inertia must stay below 1 (0.65 at the 1 ms step);
with 0.05 kg a drop test's peak load moved by 14 % between a 1 ms and a 0.5 ms step, with
0.1 kg by 0.3 %.

`deck_lock` "harpoon" (beyond the thesis): a ship's deck lock, a harpoon under the fuselage
into a grid round the landing spot (the Westland Lynx's, held down by negative collective as
here, and the securing systems offered for ship-borne unmanned helicopters).
`harpoon_delay_s` after the skids' first contact the harpoon, if the
centre of gravity is within `grid_radius_m` of the spot (along the deck), engages and from
then on pulls the helicopter onto the deck along the deck's normal with `harpoon_force_n`
(applied at the centre of gravity, straight below which the harpoon sits). It acts after the
touchdown only (the judge's touchdown figures are those of the first contact); without it a
rotor in the wind over a deck tilted by 30 deg lifts by tens of newtons even below flat pitch
and the skids slide down the deck.

`deck_friction` is the deck geom's sliding friction coefficient (the deck's contact
parameters are the ones used, whatever the helicopter's geoms say): about 0.3 for a wet,
oily deck, 0.8 for a dry non-slip deck; the default 1.0 is the scene file's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from heli_mj.settings import check_settings, setting

GEAR_MODES = ("rigid", "compliant")
DECK_LOCKS = ("none", "harpoon")
N_SKIDS = 2
DEFAULT_DECK_FRICTION = 1.0  # assets/scene.xml's deck geom


@dataclass(frozen=True)
class GearConfig:
    """The skid gear and the deck's friction (see the module's text)."""

    mode: str = setting("rigid", "skid gear: rigid capsules, or skids on spring-damper "
                        "joints", flag="--gear", choices=GEAR_MODES)
    static_deflection_m: float = setting(0.025, "compliant gear: deflection under 1 g of "
                                         "weight shared by the skids, m", lo=0.002, hi=0.2)
    damping_ratio: float = setting(0.4, "compliant gear: damping ratio of each skid with its "
                                   "share of the mass", lo=0.0, hi=2.0)
    stroke_m: float = setting(0.08, "compliant gear: travel of each skid before it bottoms "
                              "out on its joint limit, m", lo=0.0, hi=0.3, open_lo=True)
    skid_inertia_kg: float = setting(0.1, "compliant gear: each skid's inertia along its "
                                     "joint (the tube's mass), kg", lo=0.001, hi=1.0)
    deck_friction: float = setting(DEFAULT_DECK_FRICTION, "deck's sliding friction "
                                   "coefficient (wet 0.3 to dry 0.8)", flag="--deck-friction",
                                   lo=0.0, hi=2.0, open_lo=True)

    deck_lock: str = setting("none", "deck lock after touchdown: none, or a harpoon into "
                             "a grid round the spot", flag="--deck-lock", choices=DECK_LOCKS)
    harpoon_force_n: float = setting(40.0, "harpoon: the pull onto the deck along its normal, "
                                     "N", lo=0.0, hi=1000.0, open_lo=True)
    harpoon_delay_s: float = setting(0.1, "harpoon: from the skids' first contact to the "
                                     "harpoon's hold, s", lo=0.0, hi=5.0)
    grid_radius_m: float = setting(0.3, "harpoon: the grid's radius round the landing spot, "
                                   "m", lo=0.0, hi=5.0, open_lo=True)

    def __post_init__(self) -> None:
        check_settings(self)

    @property
    def harpoon(self) -> bool:
        return self.deck_lock == "harpoon"

    @property
    def compliant(self) -> bool:
        return self.mode == "compliant"

    def stiffness(self, mass: float, g: float) -> float:
        """Each skid's spring, N/m: k = m g / (N_SKIDS delta)."""
        return mass * g / (N_SKIDS * self.static_deflection_m)

    def damping(self, mass: float, g: float) -> float:
        """Each skid's damper, N s/m: c = 2 zeta sqrt(k m / N_SKIDS)."""
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness(mass, g) * mass / N_SKIDS)
