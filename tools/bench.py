#!/usr/bin/env python
"""heli_mj benchmark: prints one JSON object of measured figures (no test asserts a time).

Every ratio is measured within this one run (the machines are shared and noisy).
  python tools/bench.py                 # all sections
  python tools/bench.py --sections loop landing profile
  python tools/bench.py --sections floor     # the share with free Python: physics + QP solves only
  python tools/bench.py --sections predict   # deck predictors: update and predict costs
  python tools/bench.py --sections mcap      # MCAP: today's JSON writer vs the Foxglove SDK's
  python tools/bench.py --sections env       # the Gymnasium environment: env_steps_per_s
  python tools/bench.py --sections vision    # tag camera: vision_model_us, vision_render_ms
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def _rate(fn, seconds: float = 1.5) -> float:
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def bench_loop() -> dict:
    """Bare mj_step of the scene vs the closed loop (deck, state, cascade every step)."""
    import mujoco

    from heli_mj.control.cascade import CascadeController
    from heli_mj.missions import free_flight as S
    from heli_mj.model.params import HeliParams
    from heli_mj.sim.scene import Scene

    p = HeliParams()
    sc = Scene(p)
    x0 = S._hover_x0(p, np.array([0.0, 0.0, -5.0]))
    sc.set_heli_state(x0)
    mujoco.mj_forward(sc.model, sc.data)
    m, d = sc.model, sc.data

    def bare_block():
        for _ in range(1000):
            mujoco.mj_step(m, d)

    def fresh_sim():
        cas = CascadeController(p, 0.001)
        o = x0[0:3]
        pilot = S.TrajectoryPilot(cas, lambda t: (o, np.zeros(3), np.zeros(3)))
        return S._make_sim(S.make_scene(p), pilot, x0)

    sim = fresh_sim()

    def loop_block():
        for _ in range(1000):
            sim.step()

    bare = _rate(bare_block) * 1000
    loop = _rate(loop_block) * 1000
    return {"bare_steps_per_s": bare, "closed_loop_steps_per_s": loop,
            "closed_loop_ratio": loop / bare, "closed_loop_target_ratio": 0.30}


def standard_problem(dt_pf: float = 0.0):
    """The thesis's touchdown problem (7.1): hover at (0, 0, -2) NED, deck of eq. 6.1, 6 s.

    Returns (x0, t0, horizon_s, deck)."""
    from heli_mj.model import trim
    from heli_mj.model.params import HeliParams
    from heli_mj.model.state import POS
    from heli_mj.world.deck import SinusoidDeck

    tr = trim.trim(HeliParams())
    x0 = tr.x0.copy()
    x0[POS] = (0.0, 0.0, -2.0)
    return x0, 0.0, 6.0, SinusoidDeck(dt_pf=dt_pf)


def qp_report(repeats: int = 15, dt_pf: float = 0.0, solver: str = "piqp",
              seed: int = 0) -> dict:
    """Median wall times (ms) of the standard touchdown problem (horizon 60, `standard_problem`).

    qp_cold_ms: a whole planner call (deck sampling, QP, check) without warm start, QP
      structure cached.
    qp_warm_ms: a 10 Hz receding-horizon re-solve: fixed touchdown time (the horizon shrinks by
      one step), started from the previous plan's next state perturbed by a seeded tracking
      error (1 cm, 1 cm/s, 0.1 deg, 0.1 deg/s rms), warm-started from the previous plan,
      structure cached (its build time is `qp_build_ms`, paid once per horizon length).
    qp_cold_sweep_*: cold solves over the 14 deck phases of Table 7.1 (dt_pf = 0..6.5 s).
    Also: iterations, the worst constraint violation over all solves, and whether all were ok.
    """
    import math

    from heli_mj.model.state import NX
    from heli_mj.planning import MPCConfig, TrajectoryPlanner
    from heli_mj.world.deck import SinusoidDeck

    planner = TrajectoryPlanner(config=MPCConfig(solver=solver))
    x0, t0, H, deck = standard_problem(dt_pf)
    first = planner.touchdown(x0, t0, H, deck)  # builds the structure
    m = first.m
    build_ms = planner.structure_build_time_s(m) * 1e3
    cold, warm, worst, iters_c, iters_w, builds = [], [], [first.max_violation], [], [], []
    t_m = t0 + m * planner.config.Ts
    target = planner.touchdown_target(deck, t_m)
    ok = first.ok
    for _ in range(repeats):
        planner.forget_deck_samples()  # a cold call samples the deck afresh
        p = planner.touchdown(x0, t0, H, deck)
        cold.append(p.solve_time_s)
        iters_c.append(p.iterations)
        worst.append(p.max_violation)
        ok &= p.ok
    rng = np.random.default_rng(seed)
    noise = np.array([0.01] * 6 + [math.radians(0.1)] * 6)
    prev = first
    for k in range(1, repeats + 1):
        if m - k < 10 or not prev.ok:
            break
        tk = t0 + k * planner.config.Ts
        xk = prev.x[1] + noise * rng.normal(size=NX)
        builds.append(planner.structure_build_time_s(m - k))
        p = planner.solve(xk, tk, m - k, target, deck=deck, warm=prev)
        warm.append(p.solve_time_s)
        iters_w.append(p.iterations)
        worst.append(p.max_violation)
        ok &= p.ok
        prev = p
    sweep = []
    for phase in np.arange(0.0, 6.51, 0.5):  # the 14 deck phases of Table 7.1
        p = planner.touchdown(x0, t0, H, SinusoidDeck(dt_pf=float(phase)))
        sweep.append(p.solve_time_s)
        worst.append(p.max_violation)
        ok &= p.ok
    return {
        "solver": solver,
        "qp_cold_sweep_median_ms": float(np.median(sweep) * 1e3),
        "qp_cold_sweep_max_ms": float(np.max(sweep) * 1e3),
        "qp_cold_ms": float(np.median(cold) * 1e3),
        "qp_warm_ms": float(np.median(warm) * 1e3),
        "qp_build_ms": float(np.median(builds + [build_ms / 1e3]) * 1e3),
        "iterations_cold": float(np.median(iters_c)),
        "iterations_warm": float(np.median(iters_w)),
        "max_violation": float(np.nanmax(worst)),
        "all_ok": bool(ok),
        "horizon_steps": m,
    }


def bench_qp() -> dict:
    """The MPC's QP (PIQP): `qp_report`'s timings, worst violation and whether all were ok."""
    r = qp_report()
    return {k: r[k] for k in r if k.startswith("qp_") or k in ("max_violation", "all_ok")}


def _bare_seconds(steps: int) -> float:
    """Wall time of `steps` bare physics steps of the landing scene (helicopter hovering at
    the trim in the air, deck held by its feed-forward), one `mj_step(nstep=steps)` call."""
    import mujoco

    from heli_mj.sim.scene import Scene

    sc = Scene()
    m, d = sc.model, sc.data
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_forward(m, d)
    d.xfrc_applied[sc.deck_body] = (0.0, 0.0, sc.deck_mass * float(-m.opt.gravity[2]), 0, 0, 0)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    return time.perf_counter() - t0


def bench_landing(repeats: int = 5) -> dict:
    """The default landing without sinks, thesis and realistic presets: wall time (median of
    `repeats`, the presets' landings interleaved) and `landing_physics_share` = bare
    `mj_step` time for as many steps as it took (measured between the landings, so in the
    same conditions) / its wall time. The bare steps are taken in the air, where a step is
    cheapest, so the share is a lower bound. BLAS runs one thread, as under `heli-mj` and in
    campaign workers; `landing_wall_s_*_blas_unpinned` are the same landings with the BLAS
    library's default threads, in the same rounds."""
    from threadpoolctl import threadpool_limits

    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset

    cfgs = {"thesis": preset("thesis"), "realistic": preset("realistic")}
    for cfg in cfgs.values():
        land(cfg)  # warm caches (trim grid, QP structure, compiled kernels)
    walls = {k: [] for k in cfgs}
    unpinned = {k: [] for k in cfgs}
    bares = {k: [] for k in cfgs}
    res: dict = {}
    for _ in range(repeats):
        for k, cfg in cfgs.items():
            with threadpool_limits(1):
                t0 = time.perf_counter()
                res[k] = land(cfg)
                walls[k].append(time.perf_counter() - t0)
                bares[k].append(_bare_seconds(int(round(res[k]["t_end"] / 0.001))))
            t0 = time.perf_counter()
            land(cfg)
            unpinned[k].append(time.perf_counter() - t0)
    out: dict = {}
    for k in cfgs:
        wall, bare = float(np.median(walls[k])), float(np.median(bares[k]))
        out[f"landing_physics_share_{k}"] = bare / wall
        out[f"landing_wall_s_{k}"] = wall
        out[f"landing_wall_s_{k}_blas_unpinned"] = float(np.median(unpinned[k]))
        out[f"landing_sim_s_{k}"] = res[k]["t_end"]
    r, cfg = res["thesis"], cfgs["thesis"]
    wall, bare = float(np.median(walls["thesis"])), float(np.median(bares["thesis"]))
    out.update({"landing_sim_s": r["t_end"], "landing_wall_s": wall,
                "landing_bare_physics_s": bare,
                "landing_physics_share": bare / wall,
                "landing_physics_share_target": 0.33,
                "landing_physics_share_realistic_target": 0.2,
                "landing_realtime_factor": r["t_end"] / wall, "landing_qp_wall_s": r["qp_wall_s"],
                "landing_control_hz": 1.0 / (0.001 * cfg.control_every),
                "load_average_1min": os.getloadavg()[0]})
    return out


def bench_levers(rounds: int = 5) -> dict:
    """The fast loop's levers: the default landing at a control tick of 1, 2 and 4 physics
    steps (1 kHz, 500 Hz, 250 Hz), and at 250 Hz with every tick a rollout (the judge's
    clearance bound off); landings interleaved in rounds, median wall, share = bare steps /
    wall."""
    from heli_mj.missions.landing import LandingConfig, land
    from heli_mj.sim import touchdown

    orig = touchdown.TouchdownJudge.needs_steps
    variants = {"1kHz": (LandingConfig(control_every=1), False),
                "500Hz": (LandingConfig(control_every=2), False),
                "250Hz_rollout_every_tick": (LandingConfig(), True),
                "250Hz": (LandingConfig(), False)}

    def one(cfg, always):
        if always:
            touchdown.TouchdownJudge.needs_steps = lambda self, sim, n: True
        try:
            t0 = time.perf_counter()
            r = land(cfg)
            return time.perf_counter() - t0, r
        finally:
            touchdown.TouchdownJudge.needs_steps = orig

    for cfg, always in variants.values():
        one(cfg, always)
    walls: dict[str, list[float]] = {k: [] for k in variants}
    bare, r = [], {}
    for _ in range(rounds):
        for k, (cfg, always) in variants.items():
            dt, r = one(cfg, always)
            walls[k].append(dt)
        bare.append(_bare_seconds(int(round(r["t_end"] / 0.001))))
    b = float(np.median(bare))
    out = {"levers_bare_s": b}
    for k, v in walls.items():
        out[f"levers_{k}_wall_s"] = float(np.median(v))
        out[f"levers_{k}_share"] = b / float(np.median(v))
    return out


class _Sections:
    """Exclusive wall times of wrapped methods: a section's time less the time of the
    sections it called (`exclusive[key]`), so every second counts once; `top_level` is the
    time of the sections not called from another; `open[key]` counts the calls of key in
    progress."""

    def __init__(self):
        from collections import defaultdict

        self.exclusive: defaultdict[str, float] = defaultdict(float)
        self.open: defaultdict[str, int] = defaultdict(int)
        self.top_level = 0.0
        self._nested: list[float] = []  # per open section: the time of the ones it called

    def wrap(self, cls, name: str, key: str, when=None):
        """Wrap cls.name into section key (only while `when()` is true, if given); returns
        the undo."""
        orig = getattr(cls, name)
        sec = self

        def wrapper(*a, **kw):
            if when is not None and not when():
                return orig(*a, **kw)
            t0 = time.perf_counter()
            sec._nested.append(0.0)
            sec.open[key] += 1
            try:
                return orig(*a, **kw)
            finally:
                el = time.perf_counter() - t0
                sec.open[key] -= 1
                sec.exclusive[key] += el - sec._nested.pop()
                if sec._nested:
                    sec._nested[-1] += el
                else:
                    sec.top_level += el

        setattr(cls, name, wrapper)
        return lambda: setattr(cls, name, orig)


def bench_profile() -> dict:
    """`profile_*_pct`: where the thesis preset's landing's time goes (`_profile`, with the
    sinks of `heli-mj land --no-video`); `profile_realistic_*_pct`: the realistic preset's,
    with its sensing, estimation and deck prediction apart."""
    from heli_mj.missions.presets import preset

    out = _profile(preset("thesis"), "profile")
    out.update(_profile(preset("realistic"), "profile_realistic"))
    return out


def _profile(land_cfg, prefix: str) -> dict:
    """Where a landing's wall time goes, in % (the landing `land_cfg` with the sinks of
    `heli-mj land --no-video`: in-memory trace and MCAP log). Measured by timing the loop's
    parts in place (no profiler overhead), each second counted once (`_Sections`: a part's
    time less that of the timed parts it called, e.g. a deck prediction inside the deck
    guard's reference is deck_prediction's, not control's):
      physics = the tick's C stepping;
      control = the cascade's tick (`TrajectoryPilot.command`), the rotor and deck
        prescription and the state conversion;
      pilot = the rest of the landing pilot's tick (its phase machine, timing and checks);
      deck_prediction = the deck predictor as the pilot uses it: its predictions and frozen
        forecasts outside the planner's solves, the relative readings fed to it
        (`LandingPilot._feed_relative`) and the ship link's messages fed to it after each
        tick (`DeckFeed.observe_block`);
      planner = the MPC solves (the pilot's own clock); reference = the plans' continuous
        references (`Plan.reference`);
      judge = the touchdown judge; sensing = the onboard sensors (`Onboard`'s per-step
        sensors and its perception less the filter's step and the MCAP log's tap);
      estimation = the EKF's steps; sinks = building records, the sinks' step/finish/close
        and the MCAP log's sensing tap; setup = outside every timed part (the scene,
        controllers and pilot before the loop; the first plan's solve is the planner's);
      other = the loop's own code between its timed parts.
    `{prefix}_cpu_s` is the process CPU time of the same landing (the machine is shared)."""
    import tempfile
    from pathlib import Path

    from heli_mj.estimation import ekf, onboard
    from heli_mj.estimation.deck import base as deck_base
    from heli_mj.estimation.deck import feed as deck_feed
    from heli_mj.io.mcap.sensing import SensingTopics
    from heli_mj.io.mcap.sink import McapSink
    from heli_mj.io.trace import TraceSink
    from heli_mj.missions import free_flight, landing_pilot
    from heli_mj.missions.landing import fly
    from heli_mj.planning import plan as plan_mod
    from heli_mj.sim import loop, scene, touchdown

    fly(land_cfg)  # warm caches
    sec = _Sections()
    # a prediction inside a planner solve is the planner's, inside the relative feed the
    # feed's: predictions are timed apart only outside those two
    apart = lambda: not (sec.open["planner"] or sec.open["feed_relative"])  # noqa: E731
    undo = [
        sec.wrap(landing_pilot.LandingPilot, "command", "command"),
        sec.wrap(landing_pilot.LandingPilot, "_solve", "planner"),
        sec.wrap(landing_pilot.LandingPilot, "_feed_relative", "feed_relative"),
        sec.wrap(free_flight.TrajectoryPilot, "command", "cascade"),
        sec.wrap(plan_mod.Plan, "reference", "reference"),
        sec.wrap(deck_feed.DeckFeed, "observe_block", "deck_feed"),
        sec.wrap(loop.Simulation, "_advance", "physics"),
        sec.wrap(loop.Simulation, "run", "run"),
        sec.wrap(loop.Simulation, "_record", "records"),
        sec.wrap(scene.Scene, "prescribe_deck", "prescribe"),
        sec.wrap(scene.Scene, "apply_rotor", "prescribe"),
        sec.wrap(scene.Scene, "heli_state", "prescribe"),
        sec.wrap(loop.Simulation, "_tick_in", "prescribe"),  # the compiled forms
        sec.wrap(loop.Simulation, "_tick_out", "prescribe"),
        sec.wrap(touchdown.TouchdownJudge, "observe_block", "judge"),
        sec.wrap(touchdown.TouchdownJudge, "needs_steps", "judge"),
        sec.wrap(onboard.Onboard, "perceive", "perceive"),
        sec.wrap(onboard.Onboard, "observe_block", "onboard_block"),
        sec.wrap(ekf.Ekf, "step", "ekf"),
        sec.wrap(SensingTopics, "on_tick", "taps"),  # the MCAP log's tap in perceive
    ]
    # every predictor's predictions, and the frozen forecasts' states, outside the planner
    # and the relative feed (those count there)
    predictors = {c for c in _subclasses(deck_base.DeckPredictor) if "predict" in vars(c)}
    for cls in predictors:
        undo.append(sec.wrap(cls, "predict", "predict", when=apart))
    undo.append(sec.wrap(deck_feed.DeckForecast, "__init__", "predict", when=apart))
    for cls in (TraceSink, McapSink):
        undo.append(sec.wrap(cls, "step", "sinks"))
        for name in ("start", "finish", "close"):
            undo.append(sec.wrap(cls, name, "sinks_outer"))
    try:
        with tempfile.TemporaryDirectory() as tmp:
            c0, t0 = time.process_time(), time.perf_counter()
            fly(land_cfg, sinks=[TraceSink(), McapSink(Path(tmp) / "p.mcap")])
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        for u in reversed(undo):
            u()
    b = sec.exclusive
    parts = {
        "physics": b["physics"],
        "control": b["cascade"] + b["prescribe"],
        "pilot": b["command"],
        "deck_prediction": b["predict"] + b["feed_relative"] + b["deck_feed"],
        "planner": b["planner"],
        "reference": b["reference"],
        "judge": b["judge"],
        "sensing": b["perceive"] + b["onboard_block"],
        "estimation": b["ekf"],
        "sinks": b["sinks"] + b["records"] + b["sinks_outer"] + b["taps"],
        # outside every timed section: the scene, controllers and pilot before the loop
        "setup": wall - sec.top_level,
        "other": b["run"],  # the loop's own code between its timed parts
    }
    out = {f"{prefix}_wall_s": wall, f"{prefix}_cpu_s": cpu}
    out.update({f"{prefix}_{k}_pct": 100.0 * v / wall for k, v in parts.items()})
    return out


def bench_floor(repeats: int = 3) -> dict:
    """How high `landing_physics_share_realistic` could go if every line of Python in the
    realistic landing cost nothing: the landing's time in compiled code it cannot skip, its
    physics steps (`mujoco.mj_step`) and its QP solves (PIQP's `setup` and `solve`), timed as
    cProfile's own time of those C calls (the profiler's cost is at the call boundaries, a
    fraction of a microsecond a call), against the bench's bare steps for as many steps
    (`_bare_seconds`, as in `bench_landing`). `floor_share_ceiling_realistic` = bare /
    (physics + QP): the share with free Python; the thesis preset's the same way. Medians of
    `repeats` profiled landings per preset."""
    import cProfile
    import pstats

    from threadpoolctl import threadpool_limits

    from heli_mj.missions.landing import land
    from heli_mj.missions.presets import preset

    out: dict = {}
    for name in ("thesis", "realistic"):
        cfg = preset(name)
        land(cfg)  # warm caches
        phys, qp, bare = [], [], []
        for _ in range(repeats):
            pr = cProfile.Profile()
            with threadpool_limits(1):
                pr.enable()
                r = land(cfg)
                pr.disable()
            st = pstats.Stats(pr).stats
            p_s = q_s = 0.0
            nstep = nsolve = 0
            for (_f, _ln, fn), (_cc, nc, tt, _ct, _cl) in st.items():
                if "mj_step" in fn or ("rollout" in fn and fn.startswith("<built-in")):
                    p_s += tt
                    nstep += nc
                elif "piqp" in fn and fn.endswith(".solve>"):
                    q_s += tt
                    nsolve += nc
                elif "piqp" in fn and fn.endswith(".setup>"):
                    q_s += tt
            phys.append(p_s)
            qp.append(q_s)
            bare.append(_bare_seconds(int(round(r["t_end"] / 0.001))))
        p_m, q_m, b_m = (float(np.median(v)) for v in (phys, qp, bare))
        out.update({f"floor_physics_s_{name}": p_m, f"floor_qp_s_{name}": q_m,
                    f"floor_bare_s_{name}": b_m, f"floor_mj_step_calls_{name}": nstep,
                    f"floor_qp_calls_{name}": nsolve,
                    f"floor_share_ceiling_{name}": b_m / (p_m + q_m)})
    return out


def _subclasses(cls) -> list:
    out = []
    for c in cls.__subclasses__():
        out += [c] + _subclasses(c)
    return out


def _render_fps(n_frames: int = 30, shadows: bool = False, antialias: bool = False
                ) -> dict[str, float]:
    """Offscreen render rate (frames/s, rendering and readback, no overlay or encoding) of the
    chase view of a helicopter hovering over the deck, at 640x480 and 1280x720."""
    import math

    import mujoco

    from heli_mj.io.video.cameras import chase_camera, tan_half_fov_min
    from heli_mj.io.video.renderer import Offscreen
    from heli_mj.sim.scene import Scene

    scene = Scene()
    m, d = scene.model, scene.data
    x = np.zeros(12)
    x[2] = -2.5
    scene.set_heli_state(x)
    mujoco.mj_forward(m, d)
    out = {}
    gl = Offscreen(m, 1280, 720, antialias=antialias)
    gl.set_flags(shadows, False)
    try:
        for w, h in ((640, 480), (1280, 720)):
            cam = chase_camera()
            fovy = math.radians(float(m.vis.global_.fovy))
            cam.update(0.0, d.xpos[scene.heli_body], d.xpos[scene.deck_body],
                       tan_half_fov_min(fovy, w, h))
            rect = mujoco.MjrRect(0, 0, w, h)
            buf = np.empty((h, w, 3), dtype=np.uint8)

            def one(cam=cam, rect=rect, buf=buf):
                mujoco.mjv_updateScene(m, d, gl.option, None, cam.cam,
                                       mujoco.mjtCatBit.mjCAT_ALL, gl.scene)
                mujoco.mjr_render(rect, gl.scene, gl.con)
                mujoco.mjr_readPixels(buf, None, rect, gl.con)

            for _ in range(3):
                one()
            t0 = time.perf_counter()
            for _ in range(n_frames):
                one()
            out[f"render_fps_{w}x{h}"] = n_frames / (time.perf_counter() - t0)
    finally:
        gl.close()
    return out


def bench_render() -> dict:
    """Frames per second with the video's default settings (no shadows), and with shadows."""
    r = _render_fps(shadows=False)
    r.update({f"{k}_shadows": v for k, v in _render_fps(shadows=True).items()})
    return r


def bench_video_landing() -> dict:
    import tempfile
    from pathlib import Path

    from heli_mj.io.video.sink import VideoSink
    from heli_mj.missions.landing import LandingConfig, land

    with tempfile.TemporaryDirectory() as tmp:
        out = {}
        for shadows in (True, False):
            t0 = time.perf_counter()
            r = land(LandingConfig(), sinks=[VideoSink(Path(tmp) / "v.mp4", fps=30,
                                                       size=(640, 480), shadows=shadows)])
            wall = time.perf_counter() - t0
            # the main key uses heli-mj land's defaults (shadows off)
            key = "video_landing_realtime_factor" + ("_shadows" if shadows else "")
            out[key] = r["t_end"] / wall
    return out


def campaign_rates(n: int = 6, base=None, seed: int = 0, ray: bool = True) -> dict:
    """Landings per minute with 1 and 2 local workers, and Ray's extra seconds per landing
    (local Ray, 2 CPUs, against 2 local workers on the same rows; Ray start-up not counted)."""
    import shutil
    import tempfile
    from pathlib import Path

    from heli_mj.campaign import run_campaign
    from heli_mj.campaign.runners import ray_init

    out: dict = {"n": n}
    tmp = Path(tempfile.mkdtemp(prefix="heli_mj_bench_campaign_"))
    try:
        def timed(name, **kw):
            t0 = time.perf_counter()
            run_campaign(n, seed=seed, out_dir=tmp / name, base=base, progress=False, **kw)
            return time.perf_counter() - t0

        t1 = timed("w1", workers=1)
        t2 = timed("w2", workers=2)
        out["landings_per_min_1_worker"] = n / t1 * 60
        out["landings_per_min_2_workers"] = n / t2 * 60
        out["ray_overhead_s_per_landing"] = None
        if ray:
            try:
                import ray as ray_mod
            except ImportError:
                out["ray_skipped"] = "ray is not installed"
            else:
                started = not ray_mod.is_initialized()
                t0 = time.perf_counter()
                if started:
                    ray_init(ray_mod, 2, None)
                out["ray_init_s"] = time.perf_counter() - t0
                try:
                    tr = timed("ray", workers=2, backend="ray")
                finally:
                    if started:
                        ray_mod.shutdown()
                out["ray_overhead_s_per_landing"] = (tr - t2) / n
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def bench_campaign(n_realistic: int = 12) -> dict:
    """Landings per minute with 1 and 2 local workers (thesis preset, 1 ms physics step,
    250 Hz control) and Ray's extra seconds per landing; minutes per 1000 landings, for the
    thesis preset (40 landings) and the realistic one (`n_realistic` landings, no Ray)."""
    from heli_mj.missions.presets import preset

    out = campaign_rates(n=40)
    out["campaign_2_workers_speedup"] = (out["landings_per_min_2_workers"]
                                         / out["landings_per_min_1_worker"])
    out["minutes_per_1000_landings_2_workers"] = 1000 / out["landings_per_min_2_workers"]
    out["minutes_per_1000_landings_2_workers_thesis"] = out[
        "minutes_per_1000_landings_2_workers"]
    r = campaign_rates(n=n_realistic, base=preset("realistic"), ray=False)
    out["landings_per_min_1_worker_realistic"] = r["landings_per_min_1_worker"]
    out["landings_per_min_2_workers_realistic"] = r["landings_per_min_2_workers"]
    out["minutes_per_1000_landings_2_workers_realistic"] = (
        1000 / r["landings_per_min_2_workers"])
    out["campaign_load_average_1min"] = os.getloadavg()[0]
    return out


def bench_predict() -> dict:
    """Deck predictors on a sea-state 4 record through the ship link (25 Hz): the mean cost of
    `update` per message (refits included) after 120 s of warm-up, its worst call (a refit),
    and one `predict` of 131 times (13 s at 0.1 s, what a planner asks for). The main keys are
    the `ar` predictor's; `_harmonic` keys the harmonic one's."""
    from heli_mj.estimation.deck import make_predictor
    from heli_mj.sensing.ship_link import ShipLink
    from heli_mj.world.seastate import sea_state

    msgs = ShipLink(sea_state(4)).poll(300.0)
    warm = [m for m in msgs if m.t_valid < 120.0]
    timed = msgs[len(warm):]
    out = {}
    for name in ("ar", "harmonic"):
        p = make_predictor(name)
        p.update_many(warm)
        worst = 0.0
        t0 = time.perf_counter()
        for m in timed:
            t1 = time.perf_counter()
            p.update(m)
            worst = max(worst, time.perf_counter() - t1)
        mean_us = (time.perf_counter() - t0) / len(timed) * 1e6
        times = p.t_valid + np.arange(131) * 0.1
        calls = []
        for _ in range(50):
            t1 = time.perf_counter()
            p.predict(times)
            calls.append(time.perf_counter() - t1)
        suffix = "" if name == "ar" else f"_{name}"
        out[f"predictor_update_us{suffix}"] = mean_us
        out[f"predictor_update_max_ms{suffix}"] = worst * 1e3
        out[f"predictor_predict_ms{suffix}"] = float(np.median(calls)) * 1e3
    return out


def bench_sensing() -> dict:
    """EKF and camera-model costs on the synthetic flight (every sensor, 1 ms ticks, PX4
    defaults): the mean EKF step that fuses corrections (the updates plus the re-propagation
    over the readings' latency), the mean IMU-only step, the EKF's and the sensors' time per
    simulated second, and the median camera-model sample (`_vision_model_us`)."""
    from heli_mj.estimation.ekf import Ekf, EkfConfig
    from heli_mj.sensing.synthetic import SmoothFlight, sample_all, sensor_suite
    from heli_mj.world.deck import SinusoidDeck

    flight, deck = SmoothFlight(), SinusoidDeck(scale=0.3)
    sensors = sensor_suite(0)
    tr = flight.truth(0.0)
    ekf = Ekf(EkfConfig(), 0.0, np.concatenate([tr.position, tr.velocity, tr.euler, tr.omega]),
              deck=deck)
    update, predict, sensing = [], [], 0.0
    n, dt = 10_000, 0.001
    for k in range(1, n + 1):
        t = k * dt
        truth, ds = flight.truth(t), deck.state(t)
        t0 = time.perf_counter()
        ms = sample_all(sensors, truth, ds)
        t1 = time.perf_counter()
        ekf.step(t, ms)
        t2 = time.perf_counter()
        sensing += t1 - t0
        (update if any(m.kind != "imu" for m in ms) else predict).append(t2 - t1)
    sim_s = n * dt
    return {"ekf_update_us": float(np.mean(update)) * 1e6,
            "ekf_predict_us": float(np.mean(predict)) * 1e6,
            "ekf_ms_per_sim_s": (sum(update) + sum(predict)) / sim_s * 1e3,
            "sensors_ms_per_sim_s": sensing / sim_s * 1e3,
            "vision_model_us": _vision_model_us()}


def _vision_model_us(n: int = 2000) -> float:
    """Median camera-model sample (projection, pixel noise, IPPE pose solve refined by
    Levenberg-Marquardt, covariance) on the synthetic flight at t = 1 s."""
    from heli_mj.sensing.synthetic import SmoothFlight
    from heli_mj.sensing.vision import TagCamera
    from heli_mj.world.deck import SinusoidDeck

    cam = TagCamera()
    tr, ds = SmoothFlight().truth(1.0), SinusoidDeck(scale=0.3).state(1.0)
    calls = []
    for _ in range(n):
        t0 = time.perf_counter()
        cam._measure(1.0, tr.position, tr.R, ds)
        calls.append(time.perf_counter() - t0)
    return float(np.median(calls)) * 1e6


def bench_vision(frames: int = 40) -> dict:
    """The tag camera's two modes at one hover pose, 2 m over the pad (the deck tilted):
    `vision_model_us`, the median `model` sample; `vision_render_ms`, the median `render`
    sample (640 x 480 offscreen image, 4x multisampling, read back, gray, read noise, AprilTag
    detection and pose, covariance) and its parts `vision_render_image_ms` (image to gray)
    and `vision_render_detect_ms` (detector)."""
    from heli_mj.model.dynamics import rotation
    from heli_mj.sensing.vision import VisionConfig
    from heli_mj.sensing.vision_render import RenderedTagCamera
    from heli_mj.sim.scene import Scene
    from heli_mj.world.deck import SinusoidDeck

    cfg = VisionConfig()
    ds = SinusoidDeck(scale=0.3).state(1.0)
    R = rotation(np.radians([2.0, -1.5, 30.0]))
    p = ds.position + np.array([0.05, -0.03, -2.0]) - R @ np.array(cfg.camera.position_body)
    cam = RenderedTagCamera(cfg, Scene(), seed=0)
    try:
        whole, image, detect = [], [], []
        for _ in range(frames):
            t0 = time.perf_counter()
            m = cam._measure(1.0, p, R, ds)
            whole.append(time.perf_counter() - t0)
            if m is None:
                raise RuntimeError("bench_vision: the rendered camera lost the tag")
            t0 = time.perf_counter()
            gray = cam.render(p, R, ds)
            image.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            cam.detect(gray)
            detect.append(time.perf_counter() - t0)
    finally:
        cam.close()
    return {"vision_render_ms": float(np.median(whole)) * 1e3,
            "vision_render_image_ms": float(np.median(image)) * 1e3,
            "vision_render_detect_ms": float(np.median(detect)) * 1e3,
            "vision_model_us": _vision_model_us()}


def _proc_cpu() -> dict[int, tuple[int, float, bool]]:
    """pid -> (parent pid, CPU seconds used, is a Ray worker), from /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                st = f.read()
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read()
        except OSError:
            continue
        fields = st[st.rfind(")") + 2:].split()
        worker = cmd.startswith(b"ray::") and b"Agent" not in cmd
        out[int(d)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick, worker)
    return out


def _machine_busy_s() -> float:
    """CPU seconds the whole machine has been busy (all cores, /proc/stat)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:9]]
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def bench_ray_nodes(n: int = 40, seed: int = 0) -> dict:
    """`ray_2_nodes_speedup`: the same n landings on a Ray cluster of 1 node of 1 CPU, then of
    2 nodes of 1 CPU (a second `ray start` joins the head), on this machine
    (`heli_mj.campaign.local_cluster`, its lean test configuration), campaign wall times.
    One driver stays connected through the timed campaigns of a cluster, after one
    untimed campaign: its workers are started, have imported heli_mj and built a landing's
    caches (cluster and worker start-up not counted). `ray_2_nodes_speedup_cold`: the same
    campaigns each as its own Ray job, as `heli-mj campaign --backend ray --ray-address`
    flies them, each starting its workers (~1.5 s that a second node does not shorten).
    `ray_nodes_local_2_workers_s`: the same rows on the local process pool of 2 workers, in
    the same session. During the timed warm 2-node campaign: `ray_2_nodes_ray_cpu_s`, the CPU
    seconds of Ray's own processes (GCS, raylets, agents, autoscaler, dashboard process, the
    `ray start` processes; workers not counted), `ray_2_nodes_driver_cpu_s` (this process, the
    campaign's driver) and `ray_2_nodes_others_cpu_s`, what the rest of the machine used
    (another user's load: a figure taken with more than a few tenths of a second of it is
    disturbed); `ray_1_node_*` the same for the warm 1-node campaign.
    Where it can, this section re-runs itself in a network namespace that has only loopback,
    so that the cluster's traffic stays on 127.0.0.1."""
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    try:
        import ray
    except ImportError:
        return {"ray_2_nodes_speedup": None, "ray_skipped": "ray is not installed"}
    from heli_mj.campaign import run_campaign
    from heli_mj.campaign.local_cluster import LocalRayCluster, loopback_only

    if not os.environ.get("HELI_MJ_BENCH_LOOPBACK"):
        cmd = loopback_only([sys.executable, __file__, "--sections", "ray"])
        if cmd is not None:
            r = subprocess.run(cmd, env=dict(os.environ, HELI_MJ_BENCH_LOOPBACK="1"),
                               capture_output=True, text=True, check=False)
            if r.returncode == 0:
                out = json.loads(r.stdout)
                out["ray_nodes_network"] = "loopback-only namespace"
                return out
            print(f"[bench] ray: in a loopback namespace failed: {r.stderr[-500:]}",
                  file=sys.stderr)

    tmp = Path(tempfile.mkdtemp(prefix="heli_mj_bench_ray_"))
    out: dict = {"ray_nodes_landings": n}
    try:
        with LocalRayCluster(nodes=1, cpus_per_node=1) as cluster:
            def timed(name, key=None, **kw):
                kw = kw or {"backend": "ray", "ray_address": cluster.address}
                roots = {p.pid for p in cluster._procs}
                p0, busy0, me0 = _proc_cpu(), _machine_busy_s(), os.times()
                t0 = time.perf_counter()
                run_campaign(n, seed=seed, out_dir=tmp / name, progress=False, **kw)
                wall = time.perf_counter() - t0
                p1, busy1, me1 = _proc_cpu(), _machine_busy_s(), os.times()
                if key:
                    ours = ray_cpu = 0.0
                    for pid, (_, cpu, worker) in p1.items():
                        used = cpu - p0.get(pid, (0, 0.0))[1]
                        ppid, mine = pid, pid in roots
                        while not mine and ppid > 1 and ppid in p1:
                            ppid = p1[ppid][0]
                            mine = ppid in roots
                        if mine:
                            ours += used
                            ray_cpu += 0.0 if worker else used
                    me = sum(me1[:4]) - sum(me0[:4])
                    out.update({f"{key}_ray_cpu_s": ray_cpu, f"{key}_driver_cpu_s": me,
                                f"{key}_others_cpu_s": busy1 - busy0 - ours - me})
                return wall

            ray.init(address=cluster.address, log_to_driver=False)
            timed("warm")
            t1 = timed("one_node", "ray_1_node")
            ray.shutdown()
            t1c = timed("one_node_cold")
            cluster.add_node()
            cluster.wait_for_nodes(2)
            ray.init(address=cluster.address, log_to_driver=False)
            timed("warm2")
            t2 = timed("two_nodes", "ray_2_nodes")
            ray.shutdown()
            t2c = timed("two_nodes_cold")
            tl = timed("local", backend="local", workers=2)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out.update({"ray_1_node_s": t1, "ray_2_nodes_s": t2, "ray_2_nodes_speedup": t1 / t2,
                "ray_1_node_cold_s": t1c, "ray_2_nodes_cold_s": t2c,
                "ray_2_nodes_speedup_cold": t1c / t2c, "ray_nodes_local_2_workers_s": tl,
                "ray_nodes_load_avg": os.getloadavg()[0]})
    return out


class _Lazy:
    """A message not yet encoded: what `McapSink` hands its outputs when the bench lets the
    output choose the encoding (JSON bytes, or the SDK's protobuf types)."""

    __slots__ = ("obj",)

    def __init__(self, obj):
        self.obj = obj

    def decode(self) -> str:  # McapSink's metadata: dumps(config).decode()
        from heli_mj.serde import dumps

        return dumps(self.obj).decode()


def _proto(topic: str, m: dict):
    """The Foxglove SDK protobuf message of a /tf, /log or /scene dict of McapSink."""
    import foxglove.messages as F

    def ts(t):
        return F.Timestamp(t["sec"], t["nsec"])

    def v3(v):
        return F.Vector3(x=v["x"], y=v["y"], z=v["z"])

    def p3(v):
        return F.Point3(x=v["x"], y=v["y"], z=v["z"])

    def q(v):
        return F.Quaternion(x=v["x"], y=v["y"], z=v["z"], w=v["w"])

    def col(c):
        return F.Color(r=c["r"], g=c["g"], b=c["b"], a=c["a"])

    def pose(p):
        return F.Pose(position=v3(p["position"]), orientation=q(p["orientation"]))

    if topic == "/tf":
        return F.FrameTransform(timestamp=ts(m["timestamp"]), parent_frame_id=m["parent_frame_id"],
                                child_frame_id=m["child_frame_id"],
                                translation=v3(m["translation"]), rotation=q(m["rotation"]))
    if topic == "/log":
        lv = F.LogLevel
        levels = [lv.Unknown, lv.Debug, lv.Info, lv.Warning, lv.Error, lv.Fatal]
        return F.Log(timestamp=ts(m["timestamp"]), level=levels[m["level"]],
                     message=m["message"], name=m["name"])
    L = F.LinePrimitiveLineType
    lt = [L.LineStrip, L.LineLoop, L.LineList]
    ents = [F.SceneEntity(
        timestamp=ts(e["timestamp"]), frame_id=e["frame_id"], id=e["id"],
        lifetime=F.Duration(e["lifetime"]["sec"], e["lifetime"]["nsec"]),
        frame_locked=e["frame_locked"],
        cubes=[F.CubePrimitive(pose=pose(c["pose"]), size=v3(c["size"]), color=col(c["color"]))
               for c in e["cubes"]],
        spheres=[F.SpherePrimitive(pose=pose(c["pose"]), size=v3(c["size"]),
                                   color=col(c["color"])) for c in e["spheres"]],
        cylinders=[F.CylinderPrimitive(pose=pose(c["pose"]), size=v3(c["size"]),
                                       bottom_scale=c["bottom_scale"], top_scale=c["top_scale"],
                                       color=col(c["color"])) for c in e["cylinders"]],
        lines=[F.LinePrimitive(type=lt[ln["type"]], pose=pose(ln["pose"]),
                               thickness=ln["thickness"], scale_invariant=ln["scale_invariant"],
                               points=[p3(p) for p in ln["points"]], color=col(ln["color"]))
               for ln in e["lines"]]) for e in m["entities"]]
    return F.SceneUpdate(entities=ents)


class _SdkMcap:
    """The `live` interface of McapSink (open / publish / close) writing the MCAP through the
    Foxglove SDK's writer: JSON channels with McapSink's schemas (the same bytes), or, with
    `proto`, /tf, /scene and /log as the SDK's protobuf Foxglove types (the rest JSON: heli_mj's
    own topics have no protobuf schema). Chunks closed at every second of log time, as
    McapSink's own writer does."""

    PROTO = {"/tf": "FrameTransformChannel", "/scene": "SceneUpdateChannel",
             "/log": "LogChannel"}

    def __init__(self, path, proto: bool = False):
        self.path, self.proto = path, proto

    def open(self, topics, meta) -> None:
        import foxglove
        import foxglove.channels as C

        from heli_mj.serde import dumps

        self._ctx = foxglove.Context()
        self._w = foxglove.open_mcap(self.path, allow_overwrite=True, context=self._ctx)
        for name, data in meta.items():
            self._w.write_metadata(name, {k: str(v) for k, v in data.items()})
        self._ch = {}
        for topic, schema in topics.items():
            if self.proto and topic in self.PROTO:
                self._ch[topic] = getattr(C, self.PROTO[topic])(topic, context=self._ctx)
            else:
                self._ch[topic] = foxglove.Channel(
                    topic, message_encoding="json", context=self._ctx,
                    schema=foxglove.Schema(name=schema["title"], encoding="jsonschema",
                                           data=dumps(schema)))
        self._next_flush = 10**9

    def publish(self, topic, t_ns, data) -> None:
        from heli_mj.serde import dumps

        if t_ns >= self._next_flush:
            self._w.flush()
            self._next_flush = (t_ns // 10**9 + 1) * 10**9
        if isinstance(data, _Lazy):
            data = (_proto(topic, data.obj) if self.proto and topic in self.PROTO
                    else dumps(data.obj))
        self._ch[topic].log(data, log_time=t_ns)

    def close(self) -> None:
        self._w.close()


def _tf_write_us(n: int = 20000) -> dict:
    """CPU microseconds per /tf message written to a zstd MCAP, every step included (building
    the message, encoding, writing, compressing, finishing the file): the mcap package with
    JSON (as McapSink's writer thread does, here in one thread), the Foxglove SDK's writer
    with the same JSON, and the SDK's writer with its protobuf FrameTransform."""
    import io
    import tempfile
    from pathlib import Path

    import foxglove
    import foxglove.channels as C
    import foxglove.messages as F
    from mcap.writer import CompressionType, Writer

    from heli_mj.io.mcap.scene import stamp
    from heli_mj.io.mcap.schemas import FRAME_TRANSFORM
    from heli_mj.serde import dumps

    def msg(k):
        t_ns = k * 10_000_000
        return t_ns, {"timestamp": stamp(t_ns), "parent_frame_id": "world",
                      "child_frame_id": "helicopter",
                      "translation": {"x": 0.001 * k, "y": 0.5, "z": 2.0 - 1e-4 * k},
                      "rotation": {"x": 0.01, "y": 0.02, "z": 0.0, "w": 0.99975}}

    out = {}
    c0 = time.process_time()
    w = Writer(io.BytesIO(), chunk_size=256 * 1024, compression=CompressionType.ZSTD)
    w.start()
    cid = w.register_channel("/tf", "json", w.register_schema(
        "foxglove.FrameTransform", "jsonschema", dumps(FRAME_TRANSFORM)))
    for k in range(n):
        t_ns, m = msg(k)
        w.add_message(cid, t_ns, dumps(m), t_ns)
    w.finish()
    out["mcap_tf_json_us_per_msg"] = 1e6 * (time.process_time() - c0) / n
    with tempfile.TemporaryDirectory() as tmp:
        for proto in (False, True):
            ctx = foxglove.Context()
            c0 = time.process_time()
            wr = foxglove.open_mcap(Path(tmp) / f"{proto}.mcap", context=ctx)
            if proto:
                ch = C.FrameTransformChannel("/tf", context=ctx)
                for k in range(n):
                    t_ns = k * 10_000_000
                    ch.log(F.FrameTransform(
                        timestamp=F.Timestamp(t_ns // 10**9, t_ns % 10**9),
                        parent_frame_id="world", child_frame_id="helicopter",
                        translation=F.Vector3(x=0.001 * k, y=0.5, z=2.0 - 1e-4 * k),
                        rotation=F.Quaternion(x=0.01, y=0.02, z=0.0, w=0.99975)), log_time=t_ns)
            else:
                ch = foxglove.Channel("/tf", message_encoding="json", context=ctx,
                                      schema=foxglove.Schema(name="foxglove.FrameTransform",
                                                             encoding="jsonschema",
                                                             data=dumps(FRAME_TRANSFORM)))
                for k in range(n):
                    t_ns, m = msg(k)
                    ch.log(dumps(m), log_time=t_ns)
            wr.close()
            key = "proto" if proto else "json"
            out[f"mcap_tf_sdk_{key}_us_per_msg"] = 1e6 * (time.process_time() - c0) / n
    return out


def bench_mcap_sdk(rounds: int = 5) -> dict:
    """Today's MCAP writer (JSON, the mcap package on a writer thread) against the Foxglove
    SDK's MCAP writer, with the same JSON bytes and with protobuf Foxglove types for /tf,
    /scene and /log: the default landing's wall and CPU time (all threads) with that one sink
    (medians of `rounds`, interleaved with a landing without sinks), what the sink adds, the
    file size, the message count, and whether the same run gives the same bytes twice."""
    import tempfile
    from pathlib import Path

    from mcap.reader import make_reader

    from heli_mj.io.mcap import sink as sink_mod
    from heli_mj.io.mcap.sink import McapSink
    from heli_mj.missions.landing import LandingConfig, land

    cfg = LandingConfig()
    land(cfg)  # warm caches
    tmp = Path(tempfile.mkdtemp())

    def variant(name: str, path: Path):
        if name == "json":
            return McapSink(path), None
        if name == "sdk_json":
            return McapSink(None, live=_SdkMcap(path)), None
        return McapSink(None, live=_SdkMcap(path, proto=True)), _Lazy

    walls: dict[str, list[float]] = {k: [] for k in ("none", "json", "sdk_json", "sdk_proto")}
    cpus: dict[str, list[float]] = {k: [] for k in walls}
    sizes, counts, same = {}, {}, {}
    orig_dumps = sink_mod.dumps
    for i in range(rounds):
        for name in walls:
            path = tmp / f"{name}{i}.mcap"
            sinks, lazy = ([], None) if name == "none" else variant(name, path)
            sink_mod.dumps = lazy or orig_dumps
            try:
                t0, c0 = time.perf_counter(), time.process_time()
                land(cfg, sinks=[sinks] if sinks else [])
                walls[name].append(time.perf_counter() - t0)
                cpus[name].append(time.process_time() - c0)
            finally:
                sink_mod.dumps = orig_dumps
            if name != "none":
                sizes[name] = path.stat().st_size
                with open(path, "rb") as f:
                    counts[name] = sum(1 for _ in make_reader(f).iter_messages())
                if i == 1:
                    same[name] = path.read_bytes() == (tmp / f"{name}0.mcap").read_bytes()
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    base, base_cpu = float(np.median(walls["none"])), float(np.median(cpus["none"]))
    out = _tf_write_us()
    out.update({"mcap_landing_no_sink_wall_s": base, "mcap_landing_no_sink_cpu_s": base_cpu})
    for name in ("json", "sdk_json", "sdk_proto"):
        w, c = float(np.median(walls[name])), float(np.median(cpus[name]))
        out[f"mcap_{name}_landing_wall_s"] = w
        out[f"mcap_{name}_sink_s"] = w - base
        out[f"mcap_{name}_landing_cpu_s"] = c  # all threads (the writers' too)
        out[f"mcap_{name}_sink_cpu_s"] = c - base_cpu
        out[f"mcap_{name}_bytes"] = sizes[name]
        out[f"mcap_{name}_messages"] = counts[name]
        if name in same:
            out[f"mcap_{name}_same_bytes_twice"] = same[name]
    return out


def bench_env(rounds: int = 3) -> dict:
    """`env_steps_per_s`: the Gymnasium environment DeckLanding-v0 (thesis preset, reference
    mode, zero offsets: the default landing) stepped through a whole episode, steps (control
    ticks) per second of wall time, reset excluded; median of `rounds`, interleaved with the
    same landing through `land` (no environment), whose ticks per second (approach plan
    included) give `env_overhead` = land's rate / the environment's. `env_steps_per_s_skip5`:
    the same episode at frame_skip 5 (5 ticks a step)."""
    from heli_mj.envs.deck_landing import DeckLandingEnv
    from heli_mj.missions.landing import LandingConfig, land

    def episode(frame_skip: int) -> tuple[int, float]:
        env = DeckLandingEnv(landing=LandingConfig(), randomize=False, frame_skip=frame_skip)
        env.reset(seed=0)
        a = np.zeros(env.action_space.shape, dtype=np.float32)
        n, t0 = 0, time.perf_counter()
        while True:
            n += 1
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                return n, time.perf_counter() - t0

    episode(1)  # warm caches (trim grid, QP structure)
    rates, rates5, land_rates = [], [], []
    n = 0
    for _ in range(rounds):
        n, wall = episode(1)
        rates.append(n / wall)
        n5, wall5 = episode(5)
        rates5.append(n5 / wall5)
        t0 = time.perf_counter()
        r = land(LandingConfig())
        land_rates.append(r["t_end"] / 0.004 / (time.perf_counter() - t0))
    env_rate, land_rate = float(np.median(rates)), float(np.median(land_rates))
    return {"env_steps_per_s": env_rate, "env_steps_per_s_skip5": float(np.median(rates5)),
            "env_episode_steps": n, "env_land_ticks_per_s": land_rate,
            "env_overhead": land_rate / env_rate}


SECTIONS = {"loop": bench_loop, "qp": bench_qp, "landing": bench_landing, "floor": bench_floor,
            "profile": bench_profile, "levers": bench_levers, "render": bench_render,
            "video": bench_video_landing, "campaign": bench_campaign, "ray": bench_ray_nodes,
            "predict": bench_predict, "sensing": bench_sensing, "mcap": bench_mcap_sdk,
            "env": bench_env, "vision": bench_vision}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sections", nargs="+", choices=list(SECTIONS), default=list(SECTIONS))
    args = ap.parse_args()
    out = {}
    for name in args.sections:
        t0 = time.perf_counter()
        out.update(SECTIONS[name]())
        print(f"[bench] {name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
