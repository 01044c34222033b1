"""The Gymnasium environment: one landing on the moving deck as an episode.

`DeckLanding-v0` (`heli_mj.envs.deck_landing.DeckLandingEnv`) flies the package's own landing
(scene, deck, sensing, touchdown judge, loop: `heli_mj.missions.landing.build_landing`) one
control tick (or `frame_skip` ticks) per step, with a policy either setting the rotor inputs
(`action_mode="rotor"`) or offsetting the translational reference of the thesis's cascade
(`action_mode="reference"`). Importing this package registers it as
`heli_mj/DeckLanding-v0`, so `gymnasium.make("heli_mj/DeckLanding-v0")` works;
`LandingPilotPolicy` is the thesis's landing pilot as a policy (the baseline), `evaluate`
flies one episode per seed.
"""

from __future__ import annotations

import importlib

try:
    import gymnasium
except ImportError:  # pragma: no cover - depends on the install
    raise ImportError("heli_mj.envs needs gymnasium: pip install 'heli-mj[gym]'") from None

ENV_ID = "heli_mj/DeckLanding-v0"

_EXPORTS = {
    "DeckLandingEnv": "heli_mj.envs.deck_landing",
    "LandingPilotPolicy": "heli_mj.envs.policies",
    "RandomPolicy": "heli_mj.envs.policies",
    "evaluate": "heli_mj.envs.policies",
    "RewardConfig": "heli_mj.envs.reward",
}

__all__ = ["ENV_ID", *_EXPORTS]


def register() -> None:
    """Register `heli_mj/DeckLanding-v0` with Gymnasium (once; importing this package does)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="heli_mj.envs.deck_landing:DeckLandingEnv")


register()


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'heli_mj.envs' has no attribute {name!r}")
