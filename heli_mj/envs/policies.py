"""The thesis's landing pilot as a policy of `DeckLanding-v0` (the baseline a learnt policy
has to beat), a seeded random policy, and `evaluate` (one episode per seed).

`LandingPilotPolicy(env)(obs, info)`:
- reference mode: zero offsets, so the environment's own landing pilot flies the thesis
  landing (6.2.3: approach plan, hover, touchdown plan to the predicted deck, collective cut);
- rotor mode: a landing pilot of its own, built for each episode from the environment's
  configuration and deck, run on `info["x"]` (the 12-state the onboard pilot is handed) and told
  of the touchdown by `info["t_contact"]`; its cascade's rotor inputs, normalised around the
  trim, are the action.
"""

from __future__ import annotations

import numpy as np

from heli_mj.missions.landing_pilot import LandingPilot
from heli_mj.sim.observation import Observation


class LandingPilotPolicy:
    """The thesis's landing pilot as a policy of one (not vectorised) environment, which it
    reads for each episode's configuration (see the module docstring)."""

    def __init__(self, env):
        self.env = env.unwrapped
        self._episode = None
        self._pilot: LandingPilot | None = None

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        env = self.env
        if env.action_mode == "reference":
            return np.zeros(env.action_space.shape, dtype=np.float32)
        run = env.episode
        if run is not self._episode:  # a new episode: a fresh pilot, started where it starts
            self._episode = run
            self._pilot = LandingPilot(run.params, run.cfg, run.deck, env.tick_s,
                                       predicted=run.feed.deck())
            self._pilot.start(run.x_pilot0)
        pilot = self._pilot
        t_c = info.get("t_contact")
        if t_c is not None and pilot.t_touchdown is None:
            pilot.on_touchdown(float(t_c))
        t = float(info["t"])
        u = _command(pilot, t, info["x"], run.deck.state(t))
        pilot.report()  # events and plans are the loop's business; nobody reads them here
        return env.rotor_action(u)


class RandomPolicy:
    """Uniform actions in the action space, from its own seeded generator."""

    def __init__(self, env, seed: int = 0):
        self.space = env.action_space
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        lo, hi = self.space.low, self.space.high
        return self.rng.uniform(lo, hi).astype(np.float32)


def _command(pilot, t: float, x: np.ndarray, deck) -> np.ndarray:
    """The one call of a pilot from outside the loop: the state the environment observes and
    the deck, as a perfect-sensing observation."""
    return pilot.command(Observation.perfect(t, x, deck))


def evaluate(env, policy, seeds) -> list[dict]:
    """One episode per seed (`env.reset(seed=s)`), flown by `policy(obs, info)` to its end:
    per episode its seed, return, outcome (safe, unsafe, crash, waved_off, time_limit), steps,
    simulated end time and the judge's verdict."""
    out = []
    for s in seeds:
        obs, info = env.reset(seed=int(s))
        ret, n = 0.0, 0
        while True:
            obs, r, terminated, truncated, info = env.step(policy(obs, info))
            ret += float(r)
            n += 1
            if terminated or truncated:
                break
        out.append({"seed": int(s), "return": ret, "outcome": info["outcome"], "steps": n,
                    "t": float(info["t"]), "verdict": info["verdict"]})
    return out
