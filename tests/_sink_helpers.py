"""A trivial scenario for the sink tests (before the real landing exists): the helicopter
holds the trim inputs above the moving deck, then its rotors stop and it drops onto the deck."""

from __future__ import annotations

import numpy as np

from heli_mj.model.trim import trim
from heli_mj.sim.loop import BasePilot, PilotReport, Reference, Simulation
from heli_mj.sim.scene import Scene
from heli_mj.world.deck import SinusoidDeck


class HoverThenDrop(BasePilot):
    """Trim inputs until t_drop, then rotors off (None)."""

    def __init__(self, u0: np.ndarray, x0: np.ndarray, t_drop: float):
        self.u0 = np.asarray(u0, dtype=float)
        self.t_drop = t_drop
        self.phase = "hover"
        self.pending_plan = None
        self._ref = Reference(position=x0[0:3].copy(), velocity=np.zeros(3),
                              acceleration=np.zeros(3), euler=x0[6:9].copy(), omega=np.zeros(3))

    def command(self, obs):
        if obs.t < self.t_drop:
            self.phase = "hover"
            return self.u0
        self.phase = "drop"
        return None

    def reference(self):
        return self._ref

    def report(self):
        plan, self.pending_plan = self.pending_plan, None
        return None if plan is None else PilotReport(plan=plan)


class FirstContact:
    """Stands in for the touchdown judge: emits "touchdown" at the first skid contact."""

    def __init__(self):
        self.t = None
        self.v_normal = None

    def observe(self, sim, rec):
        if self.t is None and rec.skid_forces:
            self.t = rec.t
            n_up = rec.deck.normal_up
            v_rel = rec.x[3:6] - rec.deck.point_velocity(rec.x[0:3])
            self.v_normal = float(-(v_rel @ n_up))
            sim.emit("touchdown")


class Recorder:
    """Keeps every step's MuJoCo poses, rebuilt from the thesis state and the deck state the
    step describes (an independent path through the frame boundary)."""

    def __init__(self):
        self.t, self.heli_qpos, self.deck_qpos, self.x = [], [], [], []
        self.sim = None

    def start(self, sim):
        self.sim = sim

    def step(self, rec):
        from heli_mj.sim import frames

        self.t.append(rec.t)
        self.heli_qpos.append(frames.state_to_mj(rec.x)[0])
        self.deck_qpos.append(np.concatenate([frames.vec_to_mj(rec.deck.position),
                                              frames.euler_to_quat(rec.deck.euler)]))
        self.x.append(rec.x.copy())

    def finish(self, result):
        pass

    def close(self):
        pass


def make_sim(sinks, height: float = 1.2, t_drop: float = 0.8, seed: int = 7,
             plan: bool = False):
    scene = Scene()
    tr = trim(scene.params)
    x0 = tr.x0.copy()
    x0[2] = -height
    pilot = HoverThenDrop(tr.u0, x0, t_drop)
    judge = FirstContact()
    sim = Simulation(scene, SinusoidDeck(dt_pf=0.0), pilot, sinks=sinks, observers=[judge],
                     config={"scenario": "hover_then_drop", "height": height,
                             "t_drop": t_drop, "seed": seed})
    sim.init_state(x0)
    if plan:
        ts = np.linspace(0.0, 2.0, 21)
        pilot.pending_plan = (ts, np.column_stack([0.1 * ts, 0 * ts, -height + 0.3 * ts]))

    def make_result():
        return {
            "touched_down": judge.t is not None,
            "success": judge.t is not None,
            "t_touchdown": judge.t,
            "v_norm": judge.v_normal,
            "reason": "test scenario",
        }

    return sim, judge, make_result


def frames_of(path):
    """Every frame of a video file, (N, H, W, 3) uint8."""
    import imageio.v2 as iio

    with iio.get_reader(path) as r:
        return np.array([f for f in r])


def film(path, duration: float = 2.0, **video_kw):
    """Fly the hover-then-drop scenario with a VideoSink (and a Recorder) on it."""
    from heli_mj.io.video.sink import VideoSink
    from heli_mj.sim.loop import run_with_sinks

    sink = VideoSink(path, **video_kw)
    rec = Recorder()
    sim, judge, make_result = make_sim([sink, rec])
    result = run_with_sinks(sim, duration, make_result)
    return dict(path=path, sink=sink, rec=rec, sim=sim, judge=judge, result=result,
                frames=frames_of(path))
