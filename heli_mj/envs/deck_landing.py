"""`DeckLanding-v0`: one landing on the moving deck as a Gymnasium episode.

An episode is the package's own landing (`heli_mj.missions.landing.build_landing`: the scene,
the deck, the sensing of the preset, the touchdown judge, the loop), started as `heli-mj land`
starts it, and flown one control tick (250 Hz at the default 1 ms physics step and 4 steps a
tick) per `step`, or `frame_skip` ticks with the action held. The loop runs as in every other
scenario: MuJoCo's physics in C per tick, the judge reading every physics step's contacts, the
onboard sensing (realistic preset) fed every step's sensors.

Actions (`action_mode`), a Box in [-1, 1] (clipped):
- "rotor" (4): (a, b, T_M, T_T) = trim + `rotor_scale` * action, the trim of eq. 4.41-4.43;
  the default scale (0.1 rad, 0.1 rad, T_M0, T_T0) reaches 0 N and twice the trim thrusts.
- "reference" (6): offsets (position, m; velocity, m/s; NED) = `reference_scale` * action added
  to the translational reference of the thesis's landing pilot (6.2.3, its MPC plans tracked
  by the cascade of 4.3.6): zero offsets fly the thesis landing to the bit. After touchdown
  the pilot cuts the collective whatever the offsets.

Observations: `heli_mj.envs.observation` (the estimate, or the truth with `observe_truth`, the
helicopter relative to the deck, the deck over a short horizon, the phase). Reward:
`heli_mj.envs.reward` (shaping toward sec. 6.1's criteria plus a terminal term from the judge).

An episode ends (`terminated`) when the judge has watched the touchdown for its settle time
(verdict safe or unsafe), on a crash (the judge's: a non-skid part first on the deck, a crossing
of the deck plane, a tip-over; the environment's: a tilt beyond `max_tilt_deg` before the
first contact, the CG farther than `max_distance_m` from the deck's origin, a non-finite
state, MuJoCo failing), or when the landing pilot waves off (reference mode); it is
`truncated` at the landing's `max_time` (simulated seconds). `info` holds `t`, `x` (the
12-state the onboard pilot is handed: the estimate in realistic sensing), `phase`,
`t_contact` (when the pilot learnt of its touchdown, or None) and, at the end, `outcome`
(safe, unsafe, crash, waved_off, or time_limit when truncated), `why` (the reason in words)
and `verdict` (the judge's result).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from heli_mj.envs.observation import (
    DEFAULT_HORIZONS_S,
    MAX_HORIZON_S,
    ObservationLayout,
    deck_prediction,
)
from heli_mj.envs.pilots import OffsetLandingPilot, RotorPilot
from heli_mj.envs.reward import RewardConfig, step_reward
from heli_mj.errors import ConfigError, SimulationError
from heli_mj.missions.landing import LandingSetup, build_landing
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.missions.landing_pilot import deck_mean
from heli_mj.missions.presets import PRESETS, preset
from heli_mj.missions.scenario import DeckSpec, GustSpec
from heli_mj.model.params import HeliParams
from heli_mj.model.state import EUL, POS
from heli_mj.model.trim import trim
from heli_mj.sim.loop import close_sinks
from heli_mj.sim.observation import Observation

ACTION_MODES = ("rotor", "reference")
OPTIONS = ("preset", "landing")


class DeckLandingEnv(gymnasium.Env):
    """The landing as a Gymnasium environment (see the module docstring).

    Arguments (every one has a documented default):
      preset          "thesis" (the pilot reads the exact state) or "realistic" (it reads the
                      EKF's estimate from the onboard sensors)
      landing         a LandingConfig flown instead of the preset's (its `sensing` decides)
      action_mode     "reference" (offsets to the landing pilot's reference) or "rotor"
      frame_skip      control ticks per step, the action held over them
      observe_truth   observe the true state even when the pilot flies on an estimate
      deck            a DeckSpec (default: eq. 6.1's sinusoid, phase from the landing's dt_pf)
      gust            a GustSpec (default: none)
      randomize       per episode, draw from the environment's seed the deck phase dt_pf
                      (uniform over eq. 6.1's period 2 pi s), the sensor noise seed and a
                      sea-state deck's wave seed; False flies the configuration as given
      horizons_s      the deck times ahead (s) in the observation, each in [0, 10]
      reward          RewardConfig
      rotor_scale     (a, b, T_M, T_T) per unit action, rad, rad, N, N (rotor mode)
      reference_scale (position m, velocity m/s) per unit action (reference mode)
      max_tilt_deg    a tilt of the body from the vertical beyond this (before the first
                      contact) is a crash
      max_distance_m  a CG farther than this from the deck's origin is a crash
      render_mode     None or "rgb_array" (the video's EGL renderer, chase camera)
      render_size     (width, height) of rendered frames, pixels
      params          HeliParams (default Table 2.1)
      scenario        a scenario file (heli_mj.io.scenario_file, `heli-mj config --defaults`):
                      its preset, [landing], [deck], [gust] and [helicopter] instead of the
                      arguments of those names (which it then refuses)
      sinks           sinks(n) -> the loop's sinks for episode n = 0, 1, ... (e.g.
                      [McapSink(f"ep{n}.mcap")], heli_mj.io): started at reset, handed the
                      verdict and closed at the episode's end (at the next reset or close()
                      if it is left unfinished); they observe, they change no number
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 250}

    def __init__(
        self,
        preset: str = "thesis",
        landing: LandingConfig | None = None,
        action_mode: str = "reference",
        frame_skip: int = 1,
        observe_truth: bool = False,
        deck: DeckSpec | None = None,
        gust: GustSpec | None = None,
        randomize: bool = True,
        horizons_s: tuple = DEFAULT_HORIZONS_S,
        reward: RewardConfig | None = None,
        rotor_scale: tuple | None = None,
        reference_scale: tuple = (1.0, 0.5),
        max_tilt_deg: float = 60.0,
        max_distance_m: float = 40.0,
        render_mode: str | None = None,
        render_size: tuple = (640, 480),
        params: HeliParams | None = None,
        sinks: Callable[[int], list] | None = None,
        scenario: str | os.PathLike | None = None,
    ):
        if scenario is not None:  # the file's preset, [landing], [deck], [gust], [helicopter]
            given = [n for n, v in (("preset", preset if preset != "thesis" else None),
                                    ("landing", landing), ("deck", deck), ("gust", gust),
                                    ("params", params)) if v is not None]
            if given:
                raise ConfigError(f"scenario={str(scenario)!r} sets the preset, landing, deck, "
                                  f"gust and helicopter; {', '.join(given)} would be ignored: "
                                  "set them in the file")
            from heli_mj.io.scenario_file import load

            sc = load(scenario)
            preset, landing, deck, gust, params = (sc.preset, sc.landing, sc.deck, sc.gust,
                                                   sc.helicopter)
        _check_choice("preset", preset, PRESETS)
        _check_choice("action_mode", action_mode, ACTION_MODES)
        _check_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        if sinks is not None and not callable(sinks):
            raise ConfigError(f"sinks={sinks!r} must be a function of the episode number "
                              "returning a list of sinks")
        if landing is not None and not isinstance(landing, LandingConfig):
            raise ConfigError(f"landing={landing!r} must be a LandingConfig")
        if deck is not None and not isinstance(deck, DeckSpec):
            raise ConfigError(f"deck={deck!r} must be a heli_mj.missions.scenario.DeckSpec")
        if gust is not None and not isinstance(gust, GustSpec):
            raise ConfigError(f"gust={gust!r} must be a heli_mj.missions.scenario.GustSpec")
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, int) or not (
                1 <= frame_skip <= 1000):
            raise ConfigError(f"frame_skip={frame_skip!r} must be an integer in 1..1000")
        hs = _numbers("horizons_s", horizons_s, None, 0.0, MAX_HORIZON_S)
        if not hs:
            raise ConfigError("horizons_s=() needs at least one time ahead, s, in [0, 10]")
        self.params = params or HeliParams()
        u0 = trim(self.params).u0
        if rotor_scale is None:
            rotor_scale = (0.1, 0.1, float(u0[2]), float(u0[3]))
        self.rotor_scale = np.array(_numbers("rotor_scale", rotor_scale, 4, 0.0, 1000.0,
                                             positive=True))
        self.reference_scale = np.array(_numbers("reference_scale", reference_scale, 2, 0.0,
                                                 100.0))
        self.max_tilt_deg = _numbers("max_tilt_deg", (max_tilt_deg,), 1, 0.0, 180.0,
                                     positive=True)[0]
        self.max_distance_m = _numbers("max_distance_m", (max_distance_m,), 1, 0.0, 50.0,
                                       positive=True)[0]
        try:
            w, h = (int(render_size[0]), int(render_size[1]))
        except (TypeError, ValueError, IndexError):
            raise ConfigError(f"render_size={render_size!r} must be (width, height)") from None
        if w <= 0 or h <= 0:
            raise ConfigError(f"render_size={render_size!r} must be positive pixels")
        self.preset = preset
        self.landing = landing
        self.action_mode = action_mode
        self.frame_skip = frame_skip
        self.observe_truth = bool(observe_truth)
        self.deck_spec = deck
        self.gust = gust
        self.randomize = bool(randomize)
        self.reward_config = reward or RewardConfig()
        self.render_mode = render_mode
        self.render_size = (w, h)
        self.layout = ObservationLayout(hs)
        self.observation_space = self.layout.space()
        n = 4 if action_mode == "rotor" else 6
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.u_trim = np.asarray(u0, dtype=float)
        self.tick_s: float | None = None  # s per control tick (the episode's scene's)
        self.episode: LandingSetup | None = None  # the landing being flown
        self._ahead: _PerceiveAhead | None = None
        self._renderer = None
        self._done = True
        self.sinks = sinks
        self._episodes = 0  # episodes started
        self._open_sinks: list = []
        self._x_pilot: np.ndarray | None = None

    # -- actions -----------------------------------------------------------------------------
    def rotor_inputs(self, action: np.ndarray) -> np.ndarray:
        """Rotor inputs (a, b, T_M, T_T) of a rotor-mode action (clipped to [-1, 1])."""
        return self.u_trim + self.rotor_scale * np.clip(action, -1.0, 1.0)

    def rotor_action(self, u: np.ndarray) -> np.ndarray:
        """The rotor-mode action (float32, clipped to [-1, 1]) that gives rotor inputs u."""
        a = (np.asarray(u, dtype=float) - self.u_trim) / self.rotor_scale
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    # -- Gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new landing. `options`: "preset" (a preset's name) or "landing" (a
        LandingConfig) for this episode instead of the environment's; with `randomize`, the
        deck phase, the sensor noise seed and a sea-state deck's wave seed are drawn from the
        environment's generator (seeded by `seed`)."""
        super().reset(seed=seed)
        options = dict(options or {})
        bad = sorted(set(options) - set(OPTIONS))
        if bad:
            raise ConfigError(f"reset options {', '.join(map(repr, bad))} unknown; allowed: "
                              f"{', '.join(OPTIONS)}")
        cfg = options.get("landing")
        if cfg is not None and not isinstance(cfg, LandingConfig):
            raise ConfigError(f"reset option landing={cfg!r} must be a LandingConfig")
        if cfg is not None and options.get("preset") is not None:
            raise ConfigError("reset options preset and landing: give one (a preset is a "
                              "LandingConfig, heli_mj.missions.presets.preset(name))")
        if cfg is None:
            name = options.get("preset")
            if name is None:
                cfg = self.landing or _preset(self.preset)
            else:
                _check_choice("reset option preset", name, PRESETS)
                cfg = _preset(name)
        deck_spec = self.deck_spec
        if self.randomize:
            rng = self.np_random
            dt_pf = float(rng.uniform(0.0, 2.0 * math.pi))
            seed_run = int(rng.integers(0, 2**31 - 1))
            seed_deck = int(rng.integers(0, 2**31 - 1))
            cfg = dataclasses.replace(cfg, dt_pf=dt_pf, seed=seed_run)
            if deck_spec is not None and deck_spec.model == "seastate":
                deck_spec = dataclasses.replace(deck_spec, seed=seed_deck)
        deck = None if deck_spec is None else deck_spec.build(cfg.dt_pf)
        wind = None if self.gust is None else self.gust.build()
        far = float(np.linalg.norm(cfg.start))
        if far >= self.max_distance_m:
            raise ConfigError(f"start {tuple(cfg.start)!r} is {far:.1f} m from the deck, not "
                              f"within max_distance_m={self.max_distance_m:g} m")
        make_pilot = OffsetLandingPilot if self.action_mode == "reference" else RotorPilot
        self._close_sinks()  # an unfinished episode's
        sinks = [] if self.sinks is None else list(self.sinks(self._episodes))
        self._episodes += 1
        run = build_landing(cfg, self.params, deck, sinks=sinks, wind=wind,
                            make_pilot=make_pilot)
        self.episode = run
        self.tick_s = run.scene.timestep * cfg.control_every
        self.metadata = {**self.metadata, "render_fps": 1.0 / (self.tick_s * self.frame_skip)}
        self._deck_mean = deck_mean(run.deck)
        self._pad_offset = np.asarray(cfg.judge.target_offset, dtype=float)
        self._ahead = None
        if run.onboard is not None:  # the estimate is made at each tick's start, before the
            self._ahead = _PerceiveAhead(run.onboard)  # policy acts on it
            run.sim.perception = self._ahead
        run.feed.warm_up(float(run.scene.data.time))  # the deck observed before the run
        if isinstance(run.pilot, OffsetLandingPilot):
            run.pilot.start(run.x_pilot0)
        self._done = False
        self._outcome: str | None = None
        self._t_contact: float | None = None
        self._now()
        self._look()
        self._start_sinks(run)
        return self._observation(), self._info()

    def step(self, action):
        """Fly `frame_skip` control ticks with the action (clipped to [-1, 1]) held."""
        if self._done or self.episode is None:
            raise ConfigError("the episode is over: call reset() before step()")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ConfigError(f"action of shape {a.shape} for action_mode "
                              f"{self.action_mode!r}: needs {self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"action {a.tolist()} is not finite")
        a = np.clip(a, -1.0, 1.0)
        run = self.episode
        pilot = run.pilot
        if isinstance(pilot, OffsetLandingPilot):
            sp, sv = self.reference_scale
            pilot.set_offset(sp * a[0:3], sv * a[3:6])
        else:
            pilot.u = self.rotor_inputs(a)
        terminated = truncated = False
        ticks = 0
        for _ in range(self.frame_skip):
            try:
                run.sim.step()
            except SimulationError as e:
                self._outcome, self._why = "crash", f"simulation failed: {e}"
            ticks += 1
            self._now()
            if self._outcome is None:
                self._outcome = self._judge()
            if self._outcome is not None:
                terminated = True
            elif run.sim.t >= run.cfg.max_time - 1e-9:
                truncated = True
            if self._finite:
                self._look()  # the next tick's estimate (and the observation's)
            if terminated or truncated:
                break
        self._done = terminated or truncated
        r = step_reward(self.reward_config, run.cfg.judge, self._x_true, self._ds,
                        self._pad_offset, a,
                        ticks * self.tick_s)
        if terminated:
            r += self.reward_config.terminal(self._outcome)
        info = self._info()
        if self._done and self._open_sinks:
            for sk in self._open_sinks:
                sk.finish(info["verdict"])
            self._close_sinks()
        return self._observation(), float(r), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self.episode is None:
            return None
        if self._renderer is None:
            from heli_mj.envs.render import ChaseRenderer

            self._renderer = ChaseRenderer(*self.render_size)
        run = self.episode
        return self._renderer.frame(run.scene, run.sim.t, self._ds.normal_up)

    def close(self) -> None:
        self._close_sinks()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- the episode -------------------------------------------------------------------------
    def _start_sinks(self, run: LandingSetup) -> None:
        try:
            for sk in run.sim.sinks:
                sk.start(run.sim)
                self._open_sinks.append(sk)
        except BaseException:
            self._close_sinks()
            raise

    def _close_sinks(self) -> None:
        """Close every open sink; a sink that failed to write fails here, as in
        `run_with_sinks` (a SinkError naming its files, once all are closed)."""
        sinks, self._open_sinks = self._open_sinks, []
        close_sinks(sinks)

    def _now(self) -> None:
        """The truth and the deck at the simulation's time (after a tick, or at the start)."""
        run = self.episode
        self._x_true = x = run.scene.heli_state()
        self._ds = run.deck.state(run.sim.t)
        self._finite = bool(np.isfinite(x).all())

    def _look(self) -> None:
        """At a tick's start: the 12-state the pilot will be handed (the estimate is made now,
        once, and handed to the loop's tick when it asks), and when the pilot learnt of its
        touchdown."""
        run = self.episode
        sim = run.sim
        t = sim.t
        if self._ahead is not None:
            self._x_pilot = self._ahead.ahead(sim, t, self._x_true, self._ds).x
            t_c = run.onboard.t_weight_on_skids
        else:
            self._x_pilot = self._x_true
            t_c = run.judge.t_first_contact
        self._t_contact = t_c

    def _judge(self) -> str | None:
        """The outcome decided at the end of the tick just run, or None to fly on."""
        run = self.episode
        j = run.judge
        if j.crash or j.tipped_over:
            self._why = "tipped over" if j.tipped_over and not j.crash else "crash"
            return "crash"
        if j.settled:
            self._why = "settled"
            return "safe" if j.result()["safe"] else "unsafe"
        sim = run.sim
        if sim.stop_requested and sim.stop_reason == "waved off":
            self._why = sim.stop_reason
            return "waved_off"
        x = self._x_true
        if not self._finite:
            self._why = "non-finite state"
            return "crash"
        if j.t_first_contact is None:
            phi, theta = float(x[EUL][0]), float(x[EUL][1])
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta)))))
            if tilt > self.max_tilt_deg:
                self._why = f"tilt {tilt:.0f} deg > {self.max_tilt_deg:g} deg"
                return "crash"
        dist = float(np.linalg.norm(x[POS] - self._ds.position))
        if dist > self.max_distance_m:
            self._why = f"{dist:.0f} m from the pad > {self.max_distance_m:g} m"
            return "crash"
        return None

    def _observation(self) -> np.ndarray:
        run = self.episode
        t = run.sim.t
        x = self._x_true if self.observe_truth else self._x_pilot
        ds = self._ds
        pilot = run.pilot
        phase = pilot.phase if isinstance(pilot, OffsetLandingPilot) else None
        return self.layout.build(
            x, ds, deck_prediction(run.deck, t, self.layout.horizons_s), self._deck_mean,
            self._pad_offset, phase, self._t_contact is not None,
            min(1.0, t / run.cfg.max_time))

    def _info(self) -> dict[str, Any]:
        run = self.episode
        info: dict[str, Any] = {"t": run.sim.t, "x": np.array(self._x_pilot),
                                "phase": run.pilot.phase, "t_contact": self._t_contact}
        if self._done:
            verdict = run.judge.result()
            pilot = run.pilot
            if isinstance(pilot, OffsetLandingPilot):
                verdict.update(waved_off=pilot.waved_off, wave_off_reason=pilot.wave_off_reason)
            info["outcome"] = self._outcome or "time_limit"
            info["why"] = getattr(self, "_why", "") if self._outcome else "time limit"
            info["verdict"] = verdict
        return info


class _PerceiveAhead:
    """The loop's perception with the estimate of a tick made before the tick (so the policy
    sees it before it acts): `ahead(sim, t, x_true, deck)` runs the onboard sensing's
    `perceive` once for the tick starting at t; the loop's own call at that tick gets the same
    estimate. Called with the same inputs in the same order as in `fly_sim`, so the estimate
    is the same to the bit."""

    def __init__(self, onboard):
        self.onboard = onboard
        self._t: float | None = None
        self._x: Observation | None = None

    def ahead(self, sim, t: float, x_true: np.ndarray, deck) -> Observation:
        if self._t != t:
            self._x = self.onboard.perceive(sim, t, x_true, deck)
            self._t = t
        return self._x

    def perceive(self, sim, t: float, x_true: np.ndarray, deck) -> Observation:
        return self.ahead(sim, t, x_true, deck)

    @property
    def taps(self) -> list:
        """The onboard sensing's taps (the MCAP's sensor topics listen there)."""
        return self.onboard.taps


def _preset(name: str) -> LandingConfig:
    return preset(name)


def _check_choice(name: str, v, choices: tuple) -> None:
    if v not in choices:
        raise ConfigError(f"{name}={v!r} is not one of "
                          f"{', '.join(repr(c) for c in choices)}")


def _numbers(name: str, v, n: int | None, lo: float, hi: float,
             positive: bool = False) -> tuple[float, ...]:
    """v as a tuple of finite floats in [lo, hi] (> lo with `positive`), n of them."""
    try:
        out = tuple(float(e) for e in v)
    except (TypeError, ValueError):
        out = None
    ok = out is not None and (n is None or len(out) == n) and all(
        math.isfinite(e) and (e > lo if positive else e >= lo) and e <= hi for e in out)
    if not ok:
        what = f"{n} numbers" if n else "numbers"
        raise ConfigError(f"{name}={v!r} must be {what} in {'(' if positive else '['}{lo:g}, "
                          f"{hi:g}]")
    return out
