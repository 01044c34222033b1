"""`heli-mj land` (the main job) and `heli-mj sweep` (Table 7.1)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from heli_mj.cli.common import (
    OUTPUTS,
    add_config_options,
    add_preset_options,
    emit,
    finite,
    given,
    given_options,
    int_arg,
    params,
    progress_bar,
    refuse_stray,
    scenario,
    size_arg,
)
from heli_mj.errors import ConfigError, SinkError
from heli_mj.files import atomic_output, locked_folders, writable_dir

# land's own options -> [outputs] keys of a scenario file (the --no-* switches below)
_OUTPUT_OPTIONS = {"out": "folder", "video": "video_file", "mcap": "mcap_file",
                   "plot": "plot_file", "fps": "fps", "size": "size", "view": "view",
                   "shadows": "shadows", "log_rate": "log_rate_hz",
                   "wind_arrows": "wind_arrows"}


def _outputs_given(args) -> dict:
    d = given(args, _OUTPUT_OPTIONS)
    for opt in ("video", "mcap", "plot"):
        if getattr(args, f"no_{opt}", False):
            d[opt] = False
    return d


def cmd_land(args) -> int:
    deck = wind = None
    if not args.live:
        stray = [f for f, v in (("--port", args.port), ("--realtime", args.realtime or None),
                                ("--live-wait", args.live_wait)) if v is not None]
        refuse_stray(stray, "a live run", "add --live")
    o = scenario(args, outputs=_outputs_given(args)).outputs
    if args.replay:  # the row's own config, deck, gust and helicopter parameters
        ignored = given_options(args) + (["--params"] if args.params else []) + (
            ["--config"] if args.config else [])
        if ignored:
            raise ConfigError(f"--replay flies the row's own config, deck, gust and helicopter "
                              f"parameters; {', '.join(ignored)} would be ignored: drop "
                              f"{'it' if len(ignored) == 1 else 'them'} (or fly without "
                              "--replay)")
        from heli_mj.campaign.results import load_input

        inp = load_input(args.replay)
        cfg, deck, wind, heli = inp.cfg, inp.deck, inp.wind, inp.params
    else:
        sc = scenario(args)
        if sc.deck.model != "seastate":
            typed = set(given_options(args))
            refuse_stray([f for f in ("--sea-state", "--wave-heading", "--deck-seed", "--ship")
                          if f in typed], "a sea-state deck", "add --deck seastate")
        cfg = sc.landing
        deck = sc.deck.build(cfg.dt_pf)
        wind = sc.gust.build()
        heli = params(args)  # a helicopter that cannot hover: refused before any file
    out = writable_dir(Path(o.folder))
    paths = {}
    for opt, suffix, default in (("video", ".mp4", "landing.mp4"),
                                 ("mcap", ".mcap", "landing.mcap"),
                                 ("plot", ".png", "landing.png")):
        if not getattr(o, opt):
            continue
        path = getattr(o, f"{opt}_file")
        if path is not None:
            if not path.endswith(suffix):
                raise ConfigError(f"--{opt} (or [outputs] {opt}_file) {path}: the file name "
                                  f"must end in {suffix}")
            writable_dir(Path(path).resolve().parent)
        paths[opt] = Path(path) if path else out / default
    if args.live:
        from heli_mj.io.live import _foxglove

        _foxglove()  # the SDK is there (one line naming the extra otherwise)
    if len({p.resolve() for p in paths.values()}) < len(paths):
        raise ConfigError("--video, --mcap and --plot (or [outputs] video_file, mcap_file, "
                          "plot_file) must name different files")
    if "video" in paths:
        from heli_mj import _gl

        why = _gl.pyopengl_conflict()
        if why:
            raise ConfigError(f"{why}; or pass --no-video")
    # one run per output folder at a time: a second one into the same folder is refused
    with locked_folders([out / "landing", *paths.values()]):
        return _fly_and_report(args, cfg, heli, deck, wind, paths, o)


def _fly_and_report(args, cfg, heli, deck, wind, paths, o) -> int:
    from heli_mj.io.verdict import verdict_line
    from heli_mj.missions.landing import fly, plan_for_plot

    sinks = []
    trace = None
    if "video" in paths:
        from heli_mj.io.video.sink import VideoSink

        sinks.append(VideoSink(paths["video"], fps=o.fps, size=tuple(o.size), view=o.view,
                               shadows=o.shadows, reflections=o.reflections,
                               antialias=o.antialias, overlay=o.overlay, hold_s=o.hold_s,
                               crf=o.crf, preset=o.x264_preset,
                               wind_arrows=o.wind_arrows))
        OUTPUTS.add(paths["video"], sinks[-1])
    live = None
    if args.live:  # serving from now on: a port in use is refused before the flight
        import sys

        from heli_mj.io.live import LAYOUT, LiveServer

        live = LiveServer(port=8765 if args.port is None else args.port,
                          realtime=args.realtime, wait_s=args.live_wait or 0.0)
        wait = f"; waiting up to {args.live_wait:g} s for a client" if args.live_wait else ""
        print(f"heli-mj: live on {live.url} (Foxglove: Open connection > Foxglove WebSocket; "
              f"layout {LAYOUT}){wait}", file=sys.stderr, flush=True)
    if "mcap" in paths or live is not None:
        from heli_mj.io.mcap.sink import McapSink

        sinks.append(McapSink(paths.get("mcap"), rate_hz=o.log_rate_hz,
                              scene_hz=o.mcap_scene_hz, compression=o.mcap_compression,
                              live=live, wind_arrows=o.wind_arrows))
        if "mcap" in paths:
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
    finally:
        if live is not None:  # closed by its sink; here too if the run never started it
            live.close()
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
    served = "" if live is None else (
        f"\n  live: {live.url}, {live.messages} messages, {live.clients} client(s)"
        + (f", {live.max_lag_s:.2f} s behind the wall clock at worst" if args.realtime else ""))
    emit(args, r, verdict_line(r) + "".join(
        f"\n  {k}: {v}" for k, v in paths.items()) + served)
    return 0


def _f(v, scale=1.0) -> str:
    return "   -  " if v is None else f"{v * scale:6.3f}"


def _verdict(row) -> str:
    return "safe" if row["safe"] else ("success" if row["success"] else "FAIL")


def _g(d, k, s=1.0) -> str:
    return "-" if d[k] is None else f"{d[k] * s:.3f}"


def _one_table(r: dict) -> str:
    """One preset's sweep beside the thesis's Table 7.1."""
    w, tw = r["worst"], r["thesis_worst"]
    lines = ["dt_pf  verdict   v_norm  v_par   s_e(cm) alpha_e  | thesis v_norm v_par s_e alpha"]
    for row in r["rows"]:
        th = row["thesis"]
        lines.append(f"{row['dt_pf']:4.1f}   {_verdict(row):8s} {_f(row['v_norm'])}  "
                     f"{_f(row['v_par'])}  {_f(row['s_e'], 100)}  {_f(row['alpha_e_deg'])}  |  "
                     f"{th['v_norm']:.3f} {th['v_par']:.3f} {100 * th['s_e']:.2f} "
                     f"{th['alpha_e_deg']:.2f}")
    lines.append(f"worst: v_norm {_g(w, 'v_norm')} v_par {_g(w, 'v_par')} s_e "
                 f"{_g(w, 's_e', 100)} cm alpha_e {_g(w, 'alpha_e_deg')} deg   (thesis: "
                 f"{tw['v_norm']:.3f} {tw['v_par']:.3f} {100 * tw['s_e']:.2f} cm "
                 f"{tw['alpha_e_deg']:.2f} deg); all safe: {r['all_safe']}")
    return "\n".join(lines)


def _side_by_side(runs: dict[str, dict]) -> str:
    """The presets' sweeps side by side, then the thesis's own Table 7.1 figures."""
    names = list(runs)
    first = runs[names[0]]
    keys = (("v_norm", 1, 3), ("v_par", 1, 3), ("s_e", 100, 2), ("alpha_e_deg", 1, 2))

    def figures(d: dict) -> str:
        return " ".join("      -" if d[k] is None else f"{d[k] * scale:7.{nd}f}"
                        for k, scale, nd in keys)

    def block(verdict: str, d: dict) -> str:
        return f"| {verdict:8s}{figures(d)}  "

    head = " ".join(f"{h:>7s}" for h in ("v_norm", "v_par", "s_e(cm)", "alpha_e"))
    width = len(block("", first["worst"]))
    lines = ["       " + "".join(f"{'| ' + n + ' preset':{width}s}" for n in names)
             + "| the thesis (Table 7.1)",
             "dt_pf  " + f"| {'verdict':8s}{head}  " * len(names) + f"| {head}"]
    for i, row in enumerate(first["rows"]):
        lines.append(f"{row['dt_pf']:4.1f}   "
                     + "".join(block(_verdict(runs[n]["rows"][i]), runs[n]["rows"][i])
                               for n in names) + f"| {figures(row['thesis'])}")
    lines.append("worst  " + "".join(
        block(f"{sum(x['safe'] for x in runs[n]['rows'])}/{len(runs[n]['rows'])}",
              runs[n]["worst"]) for n in names) + f"| {figures(first['thesis_worst'])}")
    lines.append("v in m/s, s_e in cm, alpha_e in deg; worst: safe landings and each column's "
                 "worst; all safe: " + ", ".join(f"{n} {runs[n]['all_safe']}" for n in names))
    return "\n".join(lines)


def cmd_sweep(args) -> int:
    from heli_mj.cli.common import named_preset, scenario_of
    from heli_mj.missions.presets import SWEEP_PRESETS
    from heli_mj.missions.sweep import sweep

    named = named_preset(args)
    names = (named,) if named else SWEEP_PRESETS  # no preset named: the thesis's and realistic
    tables = {"sweep": given(args, {"workers": "workers"})}
    scs = {name: scenario_of(args, name, **tables) for name in names}  # all checked first
    bar = progress_bar("sweep")
    runs = {}
    for i, (name, sc) in enumerate(scs.items()):
        workers = sc.sweep.workers or min(2, os.cpu_count() or 1)
        prog = None if bar is None else (
            lambda done, total, i=i: bar(done + i * total, len(scs) * total))
        runs[name] = {"preset": name, **sweep(sc.landing, workers=workers, progress=prog)}
    if named:
        emit(args, runs[named], _one_table(runs[named]))
        return 0
    first = runs[names[0]]
    table = {"rows": [{"dt_pf": row["dt_pf"], **row["thesis"]} for row in first["rows"]],
             "worst": first["thesis_worst"]}
    emit(args, {"presets": runs, "thesis_table_7_1": table}, _side_by_side(runs))
    return 0


def register(add) -> None:
    """Add `land` and `sweep` through `add(name, func, help) -> subparser`."""
    from heli_mj.io.scenario_file import VIEWS
    from heli_mj.missions.landing_config import LandingConfig
    from heli_mj.missions.scenario import DeckSpec, GustSpec

    p = add("land", cmd_land, "fly one landing: video, MCAP log, plot and the verdict")
    add_config_options(p, LandingConfig, ("dt_pf", "start", "planner", "timing", "seed",
                                          "timestep", "prediction_s", "hover_height",
                                          "touchdown_s"))
    add_preset_options(p)
    add_config_options(p, DeckSpec, ("model", "scale", "sea_state", "heading_deg", "seed",
                                       "ship"),
                       prefix="deckspec_")
    add_config_options(p, GustSpec, ("kind", "amplitude", "t0"), prefix="gustspec_")
    # not given: the scenario file's [outputs], else OutputSpec's defaults
    unset = argparse.SUPPRESS
    p.add_argument("--out", default=unset, help="folder for landing.mp4/.mcap/.png (default .)")
    p.add_argument("--video", metavar="PATH.mp4", default=unset,
                   help="video file (default OUT/landing.mp4)")
    p.add_argument("--mcap", metavar="PATH.mcap", default=unset,
                   help="log file (default OUT/landing.mcap)")
    p.add_argument("--plot", metavar="PATH.png", default=unset,
                   help="plot file (default OUT/landing.png)")
    p.add_argument("--fps", type=finite("--fps", 0.0, 120.0, open_lo=True), default=unset,
                   help="video frames per second (default 30)")
    p.add_argument("--size", type=size_arg, default=unset, help="video WxH (default 640x480)")
    p.add_argument("--view", choices=VIEWS, default=unset,
                   help="camera view (default chase)")
    p.add_argument("--shadows", action="store_true", default=unset,
                   help="render shadows (2-3x slower: slower than real time at 640x480)")
    p.add_argument("--wind-arrows", action="store_true", default=unset,
                   help="draw the mean air round the spot (wind over deck, airwake) as "
                        "arrows in the video and the MCAP scene")
    p.add_argument("--log-rate", type=finite("--log-rate", 0.0, 1000.0, open_lo=True),
                   default=unset, help="MCAP message rate (Hz, default 100)")
    p.add_argument("--live", action="store_true",
                   help="serve the run to Foxglove while it flies (WebSocket, the MCAP's "
                        "topics; needs the live extra)")
    p.add_argument("--port", type=int_arg("--port", 0, 65535), default=None,
                   help="live server port on 127.0.0.1 (default 8765; 0 = any free port)")
    p.add_argument("--realtime", action="store_true",
                   help="pace a --live run to the wall clock")
    p.add_argument("--live-wait", type=finite("--live-wait", 0.0, 3600.0), default=None,
                   metavar="S", help="wait up to S seconds for a Foxglove client before "
                                     "flying (default 0)")
    p.add_argument("--no-video", action="store_true", default=unset)
    p.add_argument("--no-mcap", action="store_true", default=unset)
    p.add_argument("--no-plot", action="store_true", default=unset)
    p.add_argument("--replay", metavar="FILE:ROW", help="re-fly a campaign row exactly")
    from heli_mj.missions.presets import SWEEP_PRESETS

    p = add("sweep", cmd_sweep, "the 14 landings of Table 7.1 beside the thesis's figures, "
            "with the thesis's assumptions and realistic sensing side by side")
    add_config_options(p, LandingConfig, ("planner", "timing", "seed"))
    add_preset_options(p, default=SWEEP_PRESETS[0],
                       default_help=f"{' and '.join(SWEEP_PRESETS)} side by side")
    p.add_argument("--workers", type=int_arg("--workers", 1), default=argparse.SUPPRESS,
                   help="worker processes (default 2, or 1 on one core)")
