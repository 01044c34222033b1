"""The run at a glance: thesis Fig. 7.1 (states and inputs against time, the plan dotted) and
Fig. 7.2 (distance and speeds relative to the deck) in one PNG, drawn from a `TraceSink`; the
title is `heli_mj.io.verdict.verdict_title`, the limit lines the judge's `TouchdownConfig`.

matplotlib is used through its object API with the Agg canvas: nothing here touches pyplot's
global backend.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from heli_mj.errors import ConfigError, SinkError
from heli_mj.io.trace import TraceSink
from heli_mj.io.verdict import verdict_title
from heli_mj.model.state import EUL, POS, RATE, VEL
from heli_mj.sim.touchdown import TouchdownConfig

# ----------------------------------------------------------------------------------------------
# the figure

_NED = ("north", "east", "down")
_C3 = ("#1f77b4", "#2ca02c", "#d62728")
_PHASE_COLORS = ("#e8eef8", "#eef8e8", "#f8f0e6", "#f3e8f8", "#e6f6f6", "#f8f8e0")


def _phase_spans(t: np.ndarray, phase: list[str]) -> list[tuple[float, float, str]]:
    spans = []
    if len(t) == 0:
        return spans
    start, cur = t[0], phase[0]
    for ti, p in zip(t[1:], phase[1:], strict=False):
        if p != cur:
            spans.append((start, ti, cur))
            start, cur = ti, p
    spans.append((start, t[-1], cur))
    return spans


def _plan_arrays(plan) -> tuple[np.ndarray, np.ndarray] | None:
    """plan: (t, positions NED (K, 3)) or an object with .t / .positions; None if absent."""
    if plan is None:
        return None
    if isinstance(plan, tuple | list) and len(plan) == 2:
        pt, pp = plan
    else:
        pt = getattr(plan, "t", None)
        pp = getattr(plan, "positions", getattr(plan, "position", None))
    if pt is None or pp is None:
        raise ConfigError("plot_run plan must be (t, positions) with positions of shape (K, 3)")
    pt = np.asarray(pt, dtype=float)
    pp = np.asarray(pp, dtype=float).reshape(len(pt), -1)
    return pt, pp


def plot_run(trace: TraceSink, path: str | os.PathLike, plan=None, title: str | None = None,
             dpi: int = 100, limits: TouchdownConfig | None = None) -> Path:
    """One PNG: Fig. 7.1's panels (position, velocity, angles, rates, a, b, T_M, T_T against
    time, the reference/plan dotted) and Fig. 7.2's (distance normal to the deck, speeds
    normal and parallel to it, with the sec. 6.1 limits of `limits`, default the thesis's),
    the contact force, phases shaded, touchdown marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    path = Path(path)
    if not path.parent.is_dir():
        raise SinkError(f"plot folder {path.parent} does not exist")
    if len(trace) == 0:
        raise SinkError("plot_run: the trace is empty (no steps were recorded)")
    lim = limits or TouchdownConfig()
    t = trace.t
    x = trace.x
    deg = 180.0 / math.pi
    fig = Figure(figsize=(16, 12.5), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(4, 3, sharex=True)
    spans = _phase_spans(t, trace.phase)
    names = list(dict.fromkeys(p for _, _, p in spans))
    pcol = {p: _PHASE_COLORS[i % len(_PHASE_COLORS)] for i, p in enumerate(names)}
    td = trace.touchdown_t
    if td is None and trace.result and isinstance(trace.result.get("t_touchdown"), int | float):
        td = float(trace.result["t_touchdown"])

    def decorate(ax, ylabel, title_):
        for a, b, p in spans:
            ax.axvspan(a, b, color=pcol[p], zorder=0, lw=0)
        if td is not None:
            ax.axvline(td, color="k", ls="--", lw=1.1, zorder=5)
        ax.set_ylabel(ylabel)
        ax.set_title(title_, fontsize=11, loc="left")
        ax.grid(True, alpha=0.35)

    def three(ax, y, ref, labels, scale=1.0):
        for i in range(3):
            ax.plot(t, scale * y[:, i], color=_C3[i], lw=1.4, label=labels[i])
            if ref is not None and np.isfinite(ref[:, i]).any():
                ax.plot(t, scale * ref[:, i], color=_C3[i], lw=1.4, ls=":", alpha=0.95)
        ax.legend(loc="best", fontsize=8, ncol=3, framealpha=0.7)

    # Fig. 7.1
    pos_ref = trace.ref_pos
    ax = axs[0, 0]
    three(ax, x[:, POS], pos_ref, _NED)
    pa = _plan_arrays(plan)
    if pa is not None:
        pt, pp = pa
        for i in range(3):
            ax.plot(pt, pp[:, i], color=_C3[i], lw=1.0, ls=(0, (1, 2)), alpha=0.7)
    decorate(ax, "m", "position s (NED); dotted: reference and plan")
    three(axs[1, 0], x[:, VEL], trace.ref_vel, _NED)
    decorate(axs[1, 0], "m/s", "velocity v (NED)")
    three(axs[2, 0], x[:, EUL], trace.ref_euler, ("phi", "theta", "psi"), deg)
    decorate(axs[2, 0], "deg", "attitude (roll, pitch, yaw)")
    three(axs[3, 0], x[:, RATE], trace.ref_omega, ("p", "q", "r"), deg)
    decorate(axs[3, 0], "deg/s", "body rates (FRD)")
    u = trace.u
    for ax, i, lab, unit, sc in ((axs[0, 1], 0, "a, longitudinal flapping", "deg", deg),
                                 (axs[1, 1], 1, "b, lateral flapping", "deg", deg),
                                 (axs[2, 1], 2, "T_M, main-rotor thrust", "N", 1.0),
                                 (axs[3, 1], 3, "T_T, tail-rotor thrust", "N", 1.0)):
        ax.plot(t, sc * u[:, i], color="#444444", lw=1.4)
        decorate(ax, unit, lab)
    # Fig. 7.2
    ax = axs[0, 2]
    ax.plot(t, trace.height, color="#8c564b", lw=1.5)
    ax.axhline(0.0, color="k", lw=0.8)
    decorate(ax, "m", "distance normal to the deck (lowest skid)")
    ax = axs[1, 2]
    ax.plot(t, trace.v_normal, color="#9467bd", lw=1.5)
    ax.axhline(lim.v_norm_max, color="r", ls="-.", lw=1, label=f"limit {lim.v_norm_max:g} m/s")
    ax.legend(loc="best", fontsize=8, framealpha=0.7)
    decorate(ax, "m/s", "speed normal to the deck (+ closing)")
    ax = axs[2, 2]
    ax.plot(t, trace.v_parallel, color="#17becf", lw=1.5)
    ax.axhline(lim.v_par_max, color="r", ls="-.", lw=1, label=f"limit {lim.v_par_max:g} m/s")
    ax.legend(loc="best", fontsize=8, framealpha=0.7)
    decorate(ax, "m/s", "speed parallel to the deck")
    ax = axs[3, 2]
    ax.plot(t, trace.contact_force, color="#7f7f7f", lw=1.3)
    decorate(ax, "N", "skid contact normal force (sum)")
    for ax in axs[3, :]:
        ax.set_xlabel("time (s)")
    axs[0, 0].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)

    handles = [Patch(color=pcol[p], label=f"phase: {p}") for p in names]
    if td is not None:
        from matplotlib.lines import Line2D

        handles.append(Line2D([0], [0], color="k", ls="--", label=f"touchdown {td:.2f} s"))
    fig.legend(handles=handles, loc="outside upper right", ncol=len(handles), fontsize=9,
               frameon=False)
    head = title if title is not None else "heli_mj run"
    if title is None:
        cfg = dict(trace.config)
        for sub in list(cfg.values()):  # e.g. {"landing": {...dt_pf...}, "seed": 0}
            if isinstance(sub, dict):
                cfg = {**sub, **cfg}
        if trace.result and "dt_pf" in trace.result:
            cfg.setdefault("dt_pf", trace.result["dt_pf"])
        keys = [k for k in ("scenario", "planner", "dt_pf", "seed") if k in cfg
                and not isinstance(cfg[k], dict | list)]
        if keys:
            head += "  (" + ", ".join(f"{k} = {cfg[k]}" for k in keys) + ")"
    fig.suptitle(f"{head}\n{verdict_title(trace.result)}", fontsize=13, x=0.01, ha="left")
    from heli_mj.io.deck_plot_panel import add_deck_panel  # predicted vs actual deck
    add_deck_panel(fig, axs, trace)
    fig.savefig(path)
    return path
