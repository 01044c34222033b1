"""The one simulation loop. Scenarios compose it; sinks observe it and never steer it.

One call of `Simulation.step` is one control tick of `control_every` physics steps:

    deck motion -> state (thesis frame) -> observation (the truth, or the onboard perception's
    estimate and sensor readings) -> pilot (planner + cascade) -> rotor wrench ->
    actuator ctrl -> the tick's physics steps in MuJoCo's C code (every substep's sensors
    kept when an observer needs them) -> touchdown judge (contact sensors of every substep)
    -> sinks (a record only when one is due)

Between ticks the inputs are held (zero-order hold) and the deck, whose pose and velocity
are set at the tick, integrates its prescribed motion under the m a and I alpha + w x I w
feed-forward. Contacts are resolved at every physics step: the judge reads per-substep
`contact` sensors, and replays a tick up to the contact step to measure a touchdown exactly.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import mujoco
import mujoco.rollout
import numpy as np

from heli_mj.errors import ConfigError, SimulationError, SinkError
from heli_mj.model.dynamics import drag_force
from heli_mj.model.state import POS, VEL
from heli_mj.sim import _kernels
from heli_mj.sim.air import AirLoop
from heli_mj.sim.observation import Observation, skid_clearance
from heli_mj.sim.scene import SKID_GEOMS, Scene
from heli_mj.world.deck import DeckMotion, DeckState, SinusoidDeck, rows_state
from heli_mj.world.wind import Wind

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False
_ZERO4 = np.zeros(4)
_ZERO4.flags.writeable = False
_NO_ROWS = np.empty((0, 0))
_F64 = np.dtype(float)


@dataclass
class Reference:
    """What the translational loop is asked to follow (NED), and the attitude it commands."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    euler: np.ndarray | None = None  # attitude reference from the outer loop (rad)
    omega: np.ndarray | None = None  # (p, q, r) reference (rad/s)


@dataclass
class StepRecord:
    """Everything a sink may want about one control tick (the state at the tick's start, i.e.
    before its first physics step). Built only when a sink is due or something happened
    (events, a plan, a phase change)."""

    t: float
    x: np.ndarray  # thesis state (s, v, Theta, omega), NED/FRD
    u: np.ndarray  # rotor inputs (a, b, T_M, T_T); zeros with rotors off
    ref: Reference | None
    deck: DeckState
    phase: str
    heli_pos_mj: np.ndarray  # MuJoCo world (z-up) pose, for renderers and /tf
    heli_quat_mj: np.ndarray  # wxyz
    deck_pos_mj: np.ndarray
    deck_quat_mj: np.ndarray
    height_above_deck: float  # lowest skid point above the deck plane, along its normal (m)
    skid_forces: dict[str, float]  # contact normal force per helicopter geom in contact (N)
    wind_ned: np.ndarray
    plan: np.ndarray | None = None  # (K, 3) planned positions NED, only on steps that replan
    plan_t: np.ndarray | None = None
    events: list[str] = field(default_factory=list)


@dataclass
class PilotReport:
    """What a pilot hands the loop besides its inputs, since its last report: events for the
    logs, a newly adopted plan (times, NED positions) for the logs and the plot, and a request
    to end the run (its reason)."""

    events: list[str] = field(default_factory=list)
    plan: tuple[np.ndarray, np.ndarray] | None = None
    stop: str | None = None


@runtime_checkable
class Pilot(Protocol):
    """Anything that turns an `Observation` (what it may know at the tick: time, state,
    covariance, deck, sensor readings) into rotor inputs (a, b, T_M, T_T); None = rotors off.
    A pilot never holds the simulation: it talks to the loop through `report()`."""

    phase: str

    def command(self, obs: Observation) -> np.ndarray | None: ...

    def reference(self) -> Reference | None: ...

    def report(self) -> PilotReport | None: ...


class BasePilot:
    """A pilot with nothing to report: subclass it and write `command(self, obs)`."""

    phase = "pilot"

    def command(self, obs: Observation) -> np.ndarray | None:
        raise NotImplementedError

    def reference(self) -> Reference | None:
        return None

    def report(self) -> PilotReport | None:
        return None


def check_pilot(pilot) -> None:
    """A ConfigError unless `pilot` has the Pilot protocol's members and a `command` that
    takes the one Observation (the old `command(t, x, deck)` says how to port it)."""
    if not isinstance(pilot, Pilot):
        missing = [n for n in ("phase", "command", "reference", "report")
                   if not hasattr(pilot, n)]
        raise ConfigError(f"pilot {type(pilot).__name__} lacks {', '.join(missing)}; "
                          "subclass heli_mj.sim.loop.BasePilot")
    try:
        sig = inspect.signature(pilot.command)
    except (TypeError, ValueError):  # a builtin without a signature: trust it
        return
    try:
        sig.bind(None)
    except TypeError:
        names = ", ".join(sig.parameters)
        raise ConfigError(
            f"pilot {type(pilot).__name__}.command({names}) must take one Observation: write "
            "command(self, obs) and read obs.t, obs.x and obs.deck (heli_mj.sim.observation)"
        ) from None


class Sink(Protocol):
    """Observes the loop. An optional `rate_hz` attribute says how often it wants a record
    (the loop hands it one at the first tick at or after each k / rate_hz, and at every tick
    with events, a plan or a phase change); without it, a sink gets every tick's record."""

    def start(self, sim: Simulation) -> None: ...

    def step(self, rec: StepRecord) -> None: ...

    def finish(self, result: dict) -> None: ...

    def close(self) -> None: ...


@dataclass
class TickBlock:
    """The physics steps of one tick as the judge sees them: `sensordata[j]` are the scene's
    sensors computed during step j, i.e. for the state at t0 + j dt (before that step)."""

    t0: float
    dt: float
    n: int
    sensordata: np.ndarray  # (n, nsensordata)

    def t(self, j: int) -> float:
        return self.t0 + j * self.dt


class BlockObserver(Protocol):
    """Part of the loop that watches every physics step of a tick (the touchdown judge).
    An optional `needs_steps(sim, n) -> bool`, asked before each tick of n steps, lets the
    loop run a tick in one `mj_step(nstep=n)` (the block then has no rows) when the observer
    can prove it needs no step's sensors. `Simulation.replay_to` is for a tick whose steps
    were kept; an optional `may_replay(sim) -> bool`, asked at such a tick of an observer
    that needs its steps, False lets the loop skip keeping the tick's start state for it
    (without it, an observer that needs the steps may replay)."""

    def observe_block(self, sim: Simulation, block: TickBlock) -> None: ...


class Perception(Protocol):
    """What stands between the truth and the pilot (optional; None: the pilot is handed
    `Observation.perfect`, the exact state, as in the thesis). `perceive(sim, t, x_true,
    deck)` at each tick's start returns the `Observation` the pilot is handed;
    `observe_block(sim, block)` after each tick's physics gets every step's sensors (e.g.
    `heli_mj.estimation.onboard.Onboard`)."""

    def perceive(self, sim: Simulation, t: float, x_true: np.ndarray,
                 deck: DeckState) -> Observation: ...

    def observe_block(self, sim: Simulation, block: TickBlock) -> None: ...


class Observer(Protocol):
    """An observer of tick records (forces a record at every tick; prefer BlockObserver)."""

    def observe(self, sim: Simulation, rec: StepRecord) -> None: ...


_CONTROL_SPEC = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED)
_FULL = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


class Simulation:
    """The loop. `control_every` physics steps per control tick (1: the controller runs at
    every physics step); the physics timestep is the scene's."""

    # a tick whose steps are watched runs them one `mj_step` call each (for the few steps of
    # a tick cheaper than the rollout, which sets the state and the inputs again at every
    # step); False: through `mujoco.rollout`, the reference
    stepwise = True

    def __init__(
        self,
        scene: Scene,
        deck: DeckMotion,
        pilot: Pilot,
        wind: Wind | None = None,
        control_every: int = 1,
        sinks: list | None = None,
        observers: list | None = None,
        config: dict | None = None,
        perception: Perception | None = None,
        air: AirLoop | None = None,
    ):
        check_pilot(pilot)
        self.scene = scene
        self.deck = deck
        self.pilot = pilot
        self.wind = wind
        self.air = air  # air and actuators between the pilot and the rotor (None: the thesis)
        self.control_every = max(1, int(control_every))
        self.sinks = list(sinks or [])
        self.observers = list(observers or [])
        self.perception = perception
        if perception is not None:  # it watches every step's sensors like a block observer
            self.observers.append(perception)
        self.config = dict(config or {})
        self.u = np.zeros(4)
        self.stop_requested = False
        self.stop_reason = ""
        self.k = 0  # physics steps taken
        self.tick_t = float(scene.data.time)  # start time of the last tick
        self.tick_x: np.ndarray | None = None  # thesis state at the last tick's start
        self.tick_x_pilot: np.ndarray | None = None  # the state the pilot was handed
        self.tick_obs: Observation | None = None  # the observation the pilot was handed
        self.tick_events: list[str] = []  # events of the last tick
        self._pending_events: list[str] = []
        self._plan = None
        self._block_obs = [o for o in self.observers if hasattr(o, "observe_block")]
        self._rec_obs = [o for o in self.observers if not hasattr(o, "observe_block")]
        self._needs = [getattr(o, "needs_steps", None) for o in self._block_obs]
        self._replays = [getattr(o, "may_replay", None) for o in self._block_obs]
        self._kept = False  # the last watched tick's start state is kept (`replay_to`)
        # sinks' sampling: rate (None = every tick) and the index of the next due sample
        self._sink_rate = [_rate_of(s) for s in self.sinks]
        self._sink_next = [0] * len(self.sinks)
        self._last_phase: str | None = None
        m = scene.model
        self._rollout = mujoco.rollout.Rollout(nthread=0)
        self._models, self._datas = [m], [scene.data]
        self._state0 = np.empty((1, mujoco.mj_stateSize(m, _FULL)))
        self._warm0 = np.empty((1, m.nv))
        self._cvec = np.empty(mujoco.mj_stateSize(m, _CONTROL_SPEC))
        self._ctrl = np.empty((1, self.control_every, self._cvec.size))
        self._sd = (np.empty((1, self.control_every, m.nsensordata)) if m.nsensordata
                    else None)
        self._end_state = np.empty(self._state0.shape[1])
        self._end_warm = np.empty(m.nv)
        self._block: TickBlock | None = None
        # perfect sensing's weight-on-skids: the skid contact sensors (contact counts)
        js = scene.sensors
        self._skid_found = ([int(c) for g, c in zip(js.geom_names, js.found.tolist(),
                                                   strict=True) if g in SKID_GEOMS]
                            if js is not None else [])
        self._no_rows = TickBlock(0.0, scene.timestep, 0, _NO_ROWS)  # reused, as `_block`
        # the gear's deck lock (`GearConfig.deck_lock`): the harpoon's trigger (the skids' first
        # contact, the truth: the device's own switch), then when it engaged, or "missed"
        gear = getattr(getattr(scene, "config", None), "gear", None)
        self._harpoon = gear if gear is not None and gear.harpoon else None
        self._lock_contact_t: float | None = None
        self.deck_lock: float | str | None = None
        # the tick's deck prescription, state conversion and rotor controls in compiled
        # calls (`sim._kernels`), unless the scene's class redefines them
        cls = type(scene)
        self._compiled = all(getattr(cls, f) is getattr(Scene, f)
                             for f in ("prescribe_deck", "heli_state", "apply_rotor"))
        self._kc, self._ctrl_adr = _kernels.TickConstants.of(scene)
        # eq. 6.1's deck (the thesis's): its state computed in the same compiled call
        self._sinusoid = deck if type(deck) is SinusoidDeck else None
        # MjData's arrays as views made once (each attribute read makes a new view; the
        # buffers never move)
        d = self._data = scene.data
        self._qpos, self._qvel, self._xfrc = d.qpos, d.qvel, d.xfrc_applied
        self._ctrl_now, self._sensordata = d.ctrl, d.sensordata
        self._warm_now = d.qacc_warmstart

    @property
    def t(self) -> float:
        return float(self._data.time)

    def emit(self, event: str) -> None:
        """An event for the logs (used by observers such as the touchdown judge)."""
        self._pending_events.append(event)

    def _take_report(self, rep: PilotReport) -> None:
        self._pending_events.extend(rep.events)
        if rep.plan is not None:
            self._plan = (np.asarray(rep.plan[0]), np.asarray(rep.plan[1]))
        if rep.stop is not None and not self.stop_requested:
            self.request_stop(rep.stop)

    def request_stop(self, reason: str) -> None:
        self.stop_requested = True
        self.stop_reason = reason

    def init_state(self, x0: np.ndarray) -> None:
        sc = self.scene
        sc.set_heli_state(x0)
        sc.prescribe_deck(self.deck.state(self.t))
        mujoco.mj_forward(sc.model, sc.data)

    # -- one control tick ----------------------------------------------------------------
    def _deck_tick_in(self, t: float) -> tuple[DeckState, np.ndarray]:
        """`deck.state(t)` and `_tick_in` on it: for eq. 6.1's deck (`SinusoidDeck`) and the
        compiled path, the deck's rows, its prescription and the state in one compiled call
        (`_kernels.sinusoid_deck_and_state`, the same operations)."""
        deck = self.deck
        if deck is self._sinusoid and self._compiled:
            P, x = np.empty((6, 3)), np.empty(12)
            _kernels.sinusoid_deck_and_state(t, deck._eq61, P, self._qpos, self._qvel,
                                             self._xfrc, self._kc, x)
            return rows_state(t, P), x
        ds = deck.state(t)
        return ds, self._tick_in(ds)

    def _tick_in(self, ds: DeckState) -> np.ndarray:
        """`Scene.prescribe_deck(ds)` then `Scene.heli_state()`, in one compiled call."""
        sc = self.scene
        if self._compiled:
            x = np.empty(12)
            _kernels.deck_and_state(ds.position, ds.euler, ds.velocity, ds.euler_rate,
                                    ds.acceleration, ds.euler_acc, self._qpos, self._qvel,
                                    self._xfrc, self._kc, x)
            return x
        sc.prescribe_deck(ds)
        return sc.heli_state()

    def _skids_loaded(self) -> bool:
        """A skid in contact at the last physics step (the scene's skid contact sensors: the
        truth)."""
        sd = self._sensordata
        for c in self._skid_found:
            if sd[c] > 0.0:
                return True
        return False

    def _deck_lock(self, t: float, x: np.ndarray, ds: DeckState) -> np.ndarray | None:
        """The harpoon's pull (N, NED) on the helicopter this tick, or None
        (`GearConfig.deck_lock`): `harpoon_delay_s` after the skids' first contact it fires
        at the first tick the skids are on the deck; it holds if the centre of gravity is then
        within `grid_radius_m` of the spot along the deck (else "missed"), and pulls along
        minus the deck's normal from then on."""
        g = self._harpoon
        if self.deck_lock is None:
            touching = self._skids_loaded()
            if self._lock_contact_t is None:
                if not touching:
                    return None
                self._lock_contact_t = t
            # it fires with the skids on the deck (a skid bounced off waits for the next touch)
            if t < self._lock_contact_t + g.harpoon_delay_s - 1e-9 or not touching:
                return None
            n = ds.normal_up
            r = x[POS] - ds.position
            off = float(np.linalg.norm(r - float(r @ n) * n))
            self.deck_lock = t if off <= g.grid_radius_m else "missed"
            self.emit("deck lock" if off <= g.grid_radius_m else "deck lock missed")
        if isinstance(self.deck_lock, str):
            return None
        return -g.harpoon_force_n * ds.normal_up

    def _tick_out(self, u: np.ndarray | None) -> None:
        """The pilot's inputs held for the tick (`self.u`) and `Scene.apply_rotor(u)`."""
        if u is None:
            self.u = _ZERO4
            self.scene.apply_rotor(None)
            return
        if u.__class__ is not np.ndarray or u.dtype is not _F64:  # else asarray returns u
            u = np.asarray(u, dtype=float)
        self.u = u
        if self._compiled and u.shape == (4,):
            _kernels.rotor_ctrl(u, self._ctrl_now, self._ctrl_adr, self._kc)
        else:
            self.scene.apply_rotor(u)

    def step(self, nstep: int | None = None) -> StepRecord | None:
        """One control tick of `nstep` (default `control_every`) physics steps. Returns the
        tick's record when one was built (a sink was due, an Observer listens, or something
        happened while sinks listen), else None; `tick_t`, `tick_x` and `tick_events` are
        always set."""
        n = self.control_every if nstep is None else int(nstep)
        t = float(self._data.time)
        ds, x = self._deck_tick_in(t)  # deck pose and velocity at the tick, feed-forward, state
        perception = self.perception
        if perception is None:  # the truth: skids in contact at the last physics step
            obs = Observation.perfect(t, x, ds, self._skids_loaded())
        else:
            obs = perception.perceive(self, t, x, ds)
        self.tick_obs = obs
        self.tick_x_pilot = obs.x
        pilot = self.pilot
        u = pilot.command(obs)
        if self.air is None:
            self._tick_out(u)
        rep = pilot.report()
        if rep is not None:
            self._take_report(rep)
        if self.air is None and self.wind is None and self._harpoon is None:
            wind = _ZERO3  # the thesis: no air, drag or deck lock
        else:
            wind = self._tick_forces(t, x, ds, u)
        self.tick_t, self.tick_x = t, x
        listen = bool(self.sinks) or bool(self._rec_obs)
        poses = None
        if listen:
            sc, d = self.scene, self._data
            hq = d.qpos[sc.heli_qadr:sc.heli_qadr + 7].copy()
            dq = d.qpos[sc.deck_qadr:sc.deck_qadr + 7].copy()
            poses = (hq[0:3], hq[3:7], dq[0:3], dq[3:7])
        self._tick_ds = ds
        # the tick's steps one by one if a record may be built now (its contact
        # forces are the first step's sensors) or a block observer needs them
        steps = listen and (bool(self._rec_obs) or bool(self._pending_events)
                            or self._plan is not None or self.pilot.phase != self._last_phase
                            or self._any_sink_due(t))
        keep = steps  # with records due, the tick's start is kept for any observer
        if not steps:
            for i, need in enumerate(self._needs):
                if need is None or need(self, n):
                    steps = True
                    keep = self._may_replay(i, n)
                    break
        self._advance(n, steps, t, keep)
        self.k += n
        blk = self._block
        for ob in self._block_obs:
            ob.observe_block(self, blk)
        events, self._pending_events = self._pending_events, []
        self.tick_events = events
        if not listen:
            self._plan = None
            return None
        rec = None
        phase = self.pilot.phase
        special = bool(events) or self._plan is not None or phase != self._last_phase
        if self._rec_obs or special or self._any_sink_due(t):
            rec = self._record(t, x, ds, wind, poses, events)
            for ob in self._rec_obs:
                ob.observe(self, rec)
                if self._pending_events:  # a record observer's events go with its record
                    rec.events.extend(self._pending_events)
                    self._pending_events = []
            self._last_phase = phase
            self._deliver(rec, special or bool(rec.events))
        return rec

    def _may_replay(self, first: int, n: int) -> bool:
        """Whether a block observer that needs this tick's steps may replay it: the first
        that needs them (index `first`) or any after it (`BlockObserver.may_replay`)."""
        needs, replays = self._needs, self._replays
        for i in range(first, len(needs)):
            if i > first and needs[i] is not None and not needs[i](self, n):
                continue
            r = replays[i]
            if r is None or r(self):
                return True
        return False

    def _tick_forces(self, t: float, x: np.ndarray, ds: DeckState, u) -> np.ndarray:
        """The tick's forces besides the pilot's rotor inputs: the deck lock's pull
        (`_deck_lock`), then the air loop's actuators, rotor and drag (`self.air`), or the
        wind's drag held over the tick (eq. 2.24). Returns the wind at the helicopter (NED)."""
        sc = self.scene
        lock = None if self._harpoon is None else self._deck_lock(t, x, ds)
        if self.air is not None:  # actuators, rotor in moving air, ground effect, drag
            u_cmd = _ZERO4 if u is None else np.asarray(u, dtype=float)
            gust = None if self.wind is None else np.asarray(self.wind.velocity(t), dtype=float)
            u_rotor, drag = self.air.tick(t, x, u, ds, gust)
            self._tick_out(u_rotor)
            self.u = u_cmd  # the pilot's command (the rotor's is the actuators')
            sc.apply_external_force(drag if lock is None else drag + lock)
            return self.air.last_air_cg
        if self.wind is None:
            if lock is not None:
                sc.apply_external_force(lock)
            return _ZERO3
        wind = np.asarray(self.wind.velocity(t), dtype=float)
        drag = drag_force(sc.params, x[VEL], wind)
        sc.apply_external_force(drag if lock is None else drag + lock)
        return wind

    def _advance(self, n: int, steps: bool = True, t0: float | None = None,
                 keep: bool = True) -> None:
        """n physics steps with the inputs now in MjData: one `mj_step` call each, keeping
        every step's sensors for the block observers (`stepwise` False: one `mujoco.rollout`
        call, the same bits), or (`steps` False: no observer needs them) one
        `mj_step(nstep=n)`. `t0`: MjData's time now, if the caller has read it. `keep`
        False: no observer replays this tick, its start state is not kept (stepwise)."""
        sc = self.scene
        m, d = sc.model, sc.data
        if t0 is None:
            t0 = float(d.time)
        if self._sd is None or n < 1 or not steps:
            self._kept = False
            if n > 0:
                mujoco.mj_step(m, d, n)  # nstep positional: the binding parses it faster
            blk = self._block = self._no_rows
            blk.t0 = t0
            return
        if n > self._sd.shape[1]:
            self._ctrl = np.empty((1, n, self._cvec.size))
            self._sd = np.empty((1, n, m.nsensordata))
        self._kept = keep or not self.stepwise
        if self._kept:  # the tick's start, for `replay_to` (and the rollout's start)
            mujoco.mj_getState(m, d, self._state0[0], _FULL)
            np.copyto(self._warm0[0], self._warm_now)
            mujoco.mj_getState(m, d, self._cvec, _CONTROL_SPEC)
        full = n == self._sd.shape[1]
        sd = self._sd if full else self._sd[:, :n]
        if self.stepwise:
            # mj_step leaves in sensordata the sensors it computed for the state before it:
            # row j is step j's, as `mujoco.rollout` records them (the inputs stay in MjData)
            rows, now, step = sd[0], self._sensordata, mujoco.mj_step
            for j in range(n):
                step(m, d)
                rows[j] = now
        else:
            ctrl = self._ctrl if full else self._ctrl[:, :n]
            ctrl[0] = self._cvec  # inputs held over the tick
            # the pool-less rollout (nthread=0) with its argument checks skipped: the buffers
            # are ours, shaped once
            self._rollout.rollout_.rollout(self._models, self._datas, n, _CONTROL_SPEC,
                                           self._state0, self._warm0, ctrl, None, sd, None)
        if abs(d.time - t0 - n * sc.timestep) > 0.5 * sc.timestep:
            warned = [mujoco.mjtWarning(i).name for i in range(len(d.warning))
                      if d.warning[i].number]
            raise SimulationError(f"MuJoCo stopped the tick at t = {d.time:.4f} s "
                                  f"(warnings: {', '.join(warned) or 'none'})")
        blk = self._block
        if blk is None or blk.n != n:
            blk = self._block = TickBlock(t0, sc.timestep, n, sd[0])
        else:
            blk.t0 = t0

    # -- exact replay of one physics step of the last tick (for the judge) ------------------
    def replay_to(self, j: int) -> tuple[float, np.ndarray, DeckState]:
        """Re-run the last tick from its start up to and through its step j, leaving MjData
        as the per-step loop `mj_step1 -> mj_step2` would (contacts, forces and velocities of
        step j; `Scene.heli_deck_contacts` and `point_velocity_ned` are valid). Returns (t, x,
        deck) of step j (the state before it). Call `restore_tick_end` afterwards. A
        SimulationError if the last tick's start was not kept (its steps not watched, or every
        observer that watched them said it would not replay: `BlockObserver.may_replay`)."""
        if not self._kept:
            raise SimulationError(
                "replay_to: the last tick's start state was not kept (no block observer that "
                "needed its steps said it may replay: BlockObserver.may_replay)")
        sc = self.scene
        m, d = sc.model, sc.data
        mujoco.mj_getState(m, d, self._end_state, _FULL)
        np.copyto(self._end_warm, d.qacc_warmstart)
        mujoco.mj_setState(m, d, self._state0[0], _FULL)
        np.copyto(d.qacc_warmstart, self._warm0[0])
        mujoco.mj_setState(m, d, self._cvec, _CONTROL_SPEC)
        if j > 0:
            mujoco.mj_step(m, d, nstep=j)
        t = float(d.time)
        mujoco.mj_step1(m, d)
        x = sc.heli_state()
        mujoco.mj_step2(m, d)
        return t, x, self.deck.state(t)

    def restore_tick_end(self) -> None:
        """Back to the state at the end of the last tick (after `replay_to`)."""
        sc = self.scene
        m, d = sc.model, sc.data
        mujoco.mj_setState(m, d, self._end_state, _FULL)
        np.copyto(d.qacc_warmstart, self._end_warm)

    # -- records and sinks ---------------------------------------------------------------------
    def _any_sink_due(self, t: float) -> bool:
        for i, r in enumerate(self._sink_rate):
            if r is None or t * r + 1e-6 >= self._sink_next[i]:
                return True
        return False

    def _deliver(self, rec: StepRecord, to_all: bool) -> None:
        t = rec.t
        for i, s in enumerate(self.sinks):
            r = self._sink_rate[i]
            due = r is None or t * r + 1e-6 >= self._sink_next[i]
            if due and r is not None:
                self._sink_next[i] = math.floor(t * r + 1e-6) + 1
            if due or to_all:
                s.step(rec)

    def _record(self, t, x, ds, wind, poses, events) -> StepRecord:
        sc = self.scene
        blk = self._block
        forces = sc.contact_forces(blk.sensordata[0]) if blk is not None and blk.n else {}
        # lowest skid corner above the deck plane, along its normal, at the tick's start (the
        # truth: perfect sensing handed the pilot the same figure)
        obs = self.tick_obs
        h = (obs.height_above_deck if obs is not None and obs.sensing == "perfect"
             else skid_clearance(x, ds))
        plan_t, plan = (None, None)
        if self._plan is not None:
            plan_t, plan = self._plan
            self._plan = None
        return StepRecord(
            t=t, x=x, u=self.u, ref=self.pilot.reference(), deck=ds,
            phase=self.pilot.phase,
            heli_pos_mj=poses[0], heli_quat_mj=poses[1],
            deck_pos_mj=poses[2], deck_quat_mj=poses[3],
            height_above_deck=h, skid_forces=forces, wind_ned=wind,
            plan=plan, plan_t=plan_t, events=events,
        )

    def run(self, duration: float) -> None:
        """Step until `duration` simulated seconds have passed or a stop is requested.
        Starting and closing sinks is `run_with_sinks`'s job."""
        n = int(round(duration / self.scene.model.opt.timestep))
        done = 0
        k = self.control_every
        while done < n and not self.stop_requested:
            step = min(k, n - done)
            self.step(step)
            done += step


def _rate_of(sink) -> float | None:
    r = getattr(sink, "rate_hz", None)
    return float(r) if isinstance(r, int | float) and r > 0 else None


def run_with_sinks(sim: Simulation, duration: float, make_result) -> dict:
    """Run, then hand the result to every sink; sinks are always closed (even on Ctrl-C),
    so an interrupted run leaves readable logs and playable videos up to that point.

    A sink that fails to write or close fails the run: once every sink is closed, a SinkError
    names the files and the OS error, and carries the finished run's verdict (`e.result`, not
    saved). While another exception is on its way (Ctrl-C, a bug), that one is raised instead.
    """
    started = []
    result = None
    try:
        for s in sim.sinks:
            s.start(sim)
            started.append(s)
        sim.run(duration)
        result = make_result()
        for s in sim.sinks:
            s.finish(result)
    finally:
        failures = _close_each(started)
    _raise_sink_failures(failures, result)
    return result


def close_sinks(sinks, result: dict | None = None) -> None:
    """Close every sink of `sinks`; then, if any failed, raise as `run_with_sinks` does (the
    first failure that is not a SinkError, else one SinkError naming every failed file and
    carrying `result`)."""
    _raise_sink_failures(_close_each(sinks), result)


def _close_each(sinks) -> list[Exception]:
    failures: list[Exception] = []
    for s in sinks:
        try:
            s.close()
        except Exception as e:  # noqa: BLE001 - every sink is closed; reported after
            failures.append(e)
    return failures


def _raise_sink_failures(failures: list[Exception], result: dict | None) -> None:
    if failures:
        bugs = [e for e in failures if not isinstance(e, SinkError)]
        if bugs:
            raise bugs[0]
        raise SinkError("; ".join(str(e) for e in failures), result=result,
                        files=[f for e in failures for f in e.files])
