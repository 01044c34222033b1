"""`heli-mj land` (the main job) and `heli-mj sweep` (Table 7.1)."""

from __future__ import annotations

import os
from pathlib import Path

from heli_mj.cli.common import (
    OUTPUTS,
    add_config_options,
    add_preset_options,
    config_overrides,
    emit,
    finite,
    given_options,
    int_arg,
    landing_config,
    params,
    progress_bar,
    size_arg,
)
from heli_mj.errors import ConfigError, SinkError
from heli_mj.files import atomic_output, locked_folders, writable_dir


def _landing_config(args):
    return landing_config(args)


def cmd_land(args) -> int:
    from heli_mj.missions.scenario import DeckSpec, GustSpec

    deck = wind = None
    if args.replay:  # the row's own config, deck, gust and helicopter parameters
        ignored = given_options(args) + (["--params"] if args.params else [])
        if ignored:
            raise ConfigError(f"--replay flies the row's own config, deck, gust and helicopter "
                              f"parameters; {', '.join(ignored)} would be ignored: drop "
                              f"{'it' if len(ignored) == 1 else 'them'} (or fly without "
                              "--replay)")
        from heli_mj.campaign.results import load_input

        inp = load_input(args.replay)
        cfg, deck, wind, heli = inp.cfg, inp.deck, inp.wind, inp.params
    else:
        cfg = _landing_config(args)
        deck = DeckSpec(**config_overrides(args, "deckspec_")).build(cfg.dt_pf)
        wind = GustSpec(**config_overrides(args, "gustspec_")).build()
        heli = params(args)  # a helicopter that cannot hover: refused before any file
    out = writable_dir(Path(args.out))
    paths = {}
    for opt, suffix, default in (("video", ".mp4", "landing.mp4"),
                                 ("mcap", ".mcap", "landing.mcap"),
                                 ("plot", ".png", "landing.png")):
        if getattr(args, f"no_{opt}"):
            continue
        path = getattr(args, opt)
        if path is not None:
            if not path.endswith(suffix):
                raise ConfigError(f"--{opt} {path}: the file name must end in {suffix}")
            writable_dir(Path(path).resolve().parent)
        paths[opt] = Path(path) if path else out / default
    if len({p.resolve() for p in paths.values()}) < len(paths):
        raise ConfigError("--video, --mcap and --plot must name different files")
    if "video" in paths:
        from heli_mj import _gl

        why = _gl.pyopengl_conflict()
        if why:
            raise ConfigError(f"{why}; or pass --no-video")
    # one run per output folder at a time: a second one into the same folder is refused
    with locked_folders([out / "landing", *paths.values()]):
        return _fly_and_report(args, cfg, heli, deck, wind, paths)


def _fly_and_report(args, cfg, heli, deck, wind, paths) -> int:
    from heli_mj.io.verdict import verdict_line
    from heli_mj.missions.landing import fly, plan_for_plot

    sinks = []
    trace = None
    if "video" in paths:
        from heli_mj.io.video.sink import VideoSink

        sinks.append(VideoSink(paths["video"], fps=args.fps, size=args.size, view=args.view,
                               shadows=args.shadows))
        OUTPUTS.add(paths["video"], sinks[-1])
    if "mcap" in paths:
        from heli_mj.io.mcap.sink import McapSink

        sinks.append(McapSink(paths["mcap"], rate_hz=args.log_rate))
        OUTPUTS.add(paths["mcap"], sinks[-1])
    if "plot" in paths:
        from heli_mj.io.trace import TraceSink

        trace = TraceSink()
        sinks.append(trace)
        from heli_mj.io.deck_plot_panel import DeckPredictionRecorder
        sinks.append(DeckPredictionRecorder(trace))  # the plot's predicted-vs-actual deck
        OUTPUTS.add(paths["plot"])
    try:
        r, pilot = fly(cfg, heli, deck=deck, sinks=sinks, wind=wind)
    except SinkError as e:
        if e.result is not None and "plot" in paths:  # the run ended, its outputs did not
            e.files.append(paths["plot"])  # (not drawn either)
        raise
    if trace is not None:
        from heli_mj.io.plots import plot_run

        try:
            with atomic_output(paths["plot"]) as tmp:
                plot_run(trace, tmp, plan=plan_for_plot(pilot))
        except OSError as e:
            raise SinkError(f"writing plot {paths['plot']} failed: {e.strerror or e}",
                            result=r, files=[paths["plot"]]) from None
    # the JSON result is the MCAP's /touchdown message plus the wall-clock figures; file
    # paths go to the human text
    emit(args, r, verdict_line(r) + "".join(
        f"\n  {k}: {v}" for k, v in paths.items()))
    return 0


def cmd_sweep(args) -> int:
    from heli_mj.missions.sweep import sweep

    base = landing_config(args)
    r = sweep(base, workers=args.workers, progress=progress_bar("sweep"))
    w, tw = r["worst"], r["thesis_worst"]
    lines = ["dt_pf  verdict   v_norm  v_par   s_e(cm) alpha_e  | thesis v_norm v_par s_e alpha"]
    for row in r["rows"]:
        th = row["thesis"]
        verdict = "safe" if row["safe"] else ("success" if row["success"] else "FAIL")

        def f(v, scale=1.0):
            return "   -  " if v is None else f"{v * scale:6.3f}"

        lines.append(f"{row['dt_pf']:4.1f}   {verdict:8s} {f(row['v_norm'])}  {f(row['v_par'])} "
                     f" {f(row['s_e'], 100)}  {f(row['alpha_e_deg'])}  |  {th['v_norm']:.3f} "
                     f"{th['v_par']:.3f} {100 * th['s_e']:.2f} {th['alpha_e_deg']:.2f}")

    def g(d, k, s=1.0):
        return "-" if d[k] is None else f"{d[k] * s:.3f}"

    lines.append(f"worst: v_norm {g(w, 'v_norm')} v_par {g(w, 'v_par')} s_e "
                 f"{g(w, 's_e', 100)} cm alpha_e {g(w, 'alpha_e_deg')} deg   (thesis: "
                 f"{tw['v_norm']:.3f} {tw['v_par']:.3f} {100 * tw['s_e']:.2f} cm "
                 f"{tw['alpha_e_deg']:.2f} deg); all safe: {r['all_safe']}")
    emit(args, r, "\n".join(lines))
    return 0


def register(add) -> None:
    """Add `land` and `sweep` through `add(name, func, help) -> subparser`."""
    from heli_mj.missions.landing_config import LandingConfig
    from heli_mj.missions.scenario import DeckSpec, GustSpec

    p = add("land", cmd_land, "fly one landing: video, MCAP log, plot and the verdict")
    add_config_options(p, LandingConfig, ("dt_pf", "start", "planner", "timing", "seed",
                                          "timestep", "prediction_s", "hover_height",
                                          "touchdown_s"))
    add_preset_options(p)
    add_config_options(p, DeckSpec, ("model", "scale", "sea_state", "heading_deg", "seed"),
                       prefix="deckspec_")
    add_config_options(p, GustSpec, ("kind", "amplitude", "t0"), prefix="gustspec_")
    p.add_argument("--out", default=".", help="folder for landing.mp4/.mcap/.png")
    p.add_argument("--video", metavar="PATH.mp4", help="video file (default OUT/landing.mp4)")
    p.add_argument("--mcap", metavar="PATH.mcap", help="log file (default OUT/landing.mcap)")
    p.add_argument("--plot", metavar="PATH.png", help="plot file (default OUT/landing.png)")
    p.add_argument("--fps", type=finite("--fps", 0.0, 120.0, open_lo=True), default=30.0)
    p.add_argument("--size", type=size_arg, default=(640, 480),
                   help="video WxH (default 640x480)")
    p.add_argument("--view", choices=["chase", "wide", "both"], default="chase")
    p.add_argument("--shadows", action="store_true",
                   help="render shadows (2-3x slower: slower than real time at 640x480)")
    p.add_argument("--log-rate", type=finite("--log-rate", 0.0, 1000.0, open_lo=True),
                   default=100.0, help="MCAP message rate (Hz)")
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--no-mcap", action="store_true")
    p.add_argument("--no-plot", action="store_true")
    p.add_argument("--replay", metavar="FILE:ROW", help="re-fly a campaign row exactly")
    p = add("sweep", cmd_sweep, "the 14 landings of Table 7.1")
    add_config_options(p, LandingConfig, ("planner", "timing"))
    add_preset_options(p)
    p.add_argument("--workers", type=int_arg("--workers", 1),
                   default=min(2, os.cpu_count() or 1))
