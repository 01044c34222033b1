"""The run at a glance: thesis Fig. 7.1 (states and inputs against time, the plan dotted) and
Fig. 7.2 (distance and speeds relative to the deck) in one figure, drawn from a `TraceSink`,
with the deck's own motion, the contact force from first contact and the sec. 7.1 touchdown
figures against the sec. 6.1 limits. The title is `heli_mj.io.verdict.verdict_title`, the
limits the judge's `TouchdownConfig` (from the run's config unless given).

The figure is a list of `Panel`s, each one function `draw(ax, trace)` and a test `shown(trace)`
saying whether the trace has its data; `plot_run` lays the shown ones out three to a row, in
order, and adds what every time panel shares (the phases shaded and named, the touchdown
line). A new panel is a function and one line in `default_panels`.

matplotlib is used through its object API with the Agg canvas: nothing here touches pyplot's
global backend. The file's suffix (.png, .pdf, .svg) picks the format.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heli_mj.errors import ConfigError, SinkError
from heli_mj.io.trace import TraceSink
from heli_mj.io.verdict import FIGURES, verdict_title
from heli_mj.model.state import EUL, POS, RATE, VEL
from heli_mj.serde import config_from_dict
from heli_mj.sim.touchdown import TouchdownConfig

# ----------------------------------------------------------------------------------------------
# panels

# Okabe-Ito colours: told apart with any colour vision
_C3 = ("#0072B2", "#D55E00", "#009E73")
_LIMIT = "#CC79A7"
_PHASE_COLORS = ("#e8eef8", "#eef8e8", "#f8f0e6", "#f3e8f8", "#e6f6f6", "#f8f8e0")
# the pilot's phase names (thesis 6.2.3) as the figure names them: its "touchdown" phase is
# the descent to the deck, touchdown itself the moment marked by the dashed line
PHASE_NAMES = {"approach": "approach", "hover": "hover", "touchdown": "descent",
               "settle": "settle (rotor cut)", "waved_off": "waved off (holding)"}
_DEG = 180.0 / math.pi
# s_e is judged in metres and printed in cm (verdict.FIGURES)
_SCALE = {key: scale for key, _, _, scale in FIGURES}


@dataclass(frozen=True)
class Panel:
    """One axes of the figure: `draw(ax, trace)` plots into it (labels included); `shown(trace)`
    says whether the trace has the panel's data. Time panels (`timeline`) share the flight's
    time axis and get the phases and the touchdown line; `own_time` panels keep their own
    time range (a zoom) but are shaded too."""

    title: str
    draw: Callable[[object, TraceSink], None]
    shown: Callable[[TraceSink], bool] = lambda trace: True
    timeline: bool = True
    own_time: bool = False


def limits_of(trace: TraceSink) -> TouchdownConfig:
    """The judge's limits of the run (its config's `landing.judge`), else the thesis's."""
    judge = (trace.config.get("landing") or {}).get("judge") if trace.config else None
    return config_from_dict(TouchdownConfig, judge) if isinstance(judge, dict) else \
        TouchdownConfig()


def touchdown_time(trace: TraceSink) -> float | None:
    """The first skid contact: the judge's t_touchdown (the physics step), else the time of the
    trace's "touchdown" event (the control tick that reported it)."""
    v = _num(trace.result, "t_touchdown")
    return v if v is not None else trace.touchdown_t


def _num(r: dict | None, key: str) -> float | None:
    v = (r or {}).get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) \
        and math.isfinite(v) else None


def _three(ax, t, y, ref, labels, scale=1.0):
    for i in range(3):
        ax.plot(t, scale * y[:, i], color=_C3[i], lw=1.4, label=labels[i])
        if ref is not None and np.isfinite(ref[:, i]).any():
            ax.plot(t, scale * ref[:, i], color=_C3[i], lw=1.4, ls=":", alpha=0.95)
    ax.legend(loc="best", fontsize=8, ncol=3, framealpha=0.7)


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


def plans_in_force(trace: TraceSink) -> tuple[np.ndarray, np.ndarray] | None:
    """The plans the pilot flew, from the trace: each adopted plan from its adoption until the
    next one was adopted, the last one whole; None without timed plans."""
    timed = [(t, pt, pp) for t, pt, pp in trace.plans if pt is not None and len(pt)]
    if not timed:
        return None
    ts, ps = [], []
    for k, (_, pt, pp) in enumerate(timed):
        keep = pt < timed[k + 1][0] if k + 1 < len(timed) else np.ones(len(pt), bool)
        ts.append(pt[keep])
        ps.append(pp[keep])
    return np.concatenate(ts), np.concatenate(ps)


def position_panel(plan=None) -> Panel:
    """Fig. 7.1 position with its reference; `plan` (t, positions) dotted, default the plans
    recorded in the trace."""

    def draw(ax, tr):
        _three(ax, tr.t, tr.x[:, POS], tr.ref_pos, ("north", "east", "down"))
        pa = _plan_arrays(plan) if plan is not None else plans_in_force(tr)
        if pa is not None:
            for i in range(3):
                ax.plot(pa[0], pa[1][:, i], color=_C3[i], lw=1.0, ls=(0, (1, 2)), alpha=0.7)
        ax.set_ylabel("m")

    return Panel("position s (NED); dotted: reference and plan", draw)


def _velocity(ax, tr):
    _three(ax, tr.t, tr.x[:, VEL], tr.ref_vel, ("north", "east", "down"))
    ax.set_ylabel("m/s")


def _attitude(ax, tr):
    _three(ax, tr.t, tr.x[:, EUL], tr.ref_euler, ("phi", "theta", "psi"), _DEG)
    ax.set_ylabel("deg")


def _rates(ax, tr):
    _three(ax, tr.t, tr.x[:, RATE], tr.ref_omega, ("p", "q", "r"), _DEG)
    ax.set_ylabel("deg/s")


def _flapping(ax, tr):
    ax.plot(tr.t, _DEG * tr.u[:, 0], color=_C3[0], lw=1.4, label="a, longitudinal")
    ax.plot(tr.t, _DEG * tr.u[:, 1], color=_C3[1], lw=1.4, label="b, lateral")
    ax.legend(loc="best", fontsize=8, ncol=2, framealpha=0.7)
    ax.set_ylabel("deg")


def _input(i: int):
    def draw(ax, tr):
        ax.plot(tr.t, tr.u[:, i], color="#444444", lw=1.4)
        ax.set_ylabel("N")

    return draw


def _at(tr: TraceSink, t: float | None, y: np.ndarray) -> float | None:
    """y at time t, linearly between the trace's rows (None outside the trace)."""
    if t is None or len(tr) == 0 or not tr.t[0] <= t <= tr.t[-1]:
        return None
    return float(np.interp(t, tr.t, y))


def _deck(ax, tr):
    # heave up from the deck's mean (NED down is positive z), roll and pitch of Theta_pf
    heave = -(tr.deck_pos[:, 2] - tr.deck_mean[2])
    ax.plot(tr.t, heave, color=_C3[0], lw=1.4, label="heave (up, m)")
    ax.set_ylabel("heave, m")
    ax2 = ax.twinx()
    ax2.plot(tr.t, _DEG * tr.deck_euler[:, 0], color=_C3[1], lw=1.2, label="roll (deg)")
    ax2.plot(tr.t, _DEG * tr.deck_euler[:, 1], color=_C3[2], lw=1.2, ls="--",
             label="pitch (deg)")
    ax2.set_ylabel("roll, pitch, deg")
    # the deck tilt of the touchdown: angle of N_pf from the vertical
    tilt = _DEG * np.arccos(np.clip(-tr.deck_normal[:, 2], -1.0, 1.0))
    td = touchdown_time(tr)
    v = _at(tr, td, tilt)
    if v is not None:
        ax.plot([td], [_at(tr, td, heave)], "o", ms=7, mfc="white", mec="k", mew=1.5,
                zorder=6, label=f"touchdown: tilt {v:.1f} deg")
    # headroom above both curves for the legend
    for a in (ax, ax2):
        lo, hi = a.get_ylim()
        a.set_ylim(lo, hi + 0.45 * (hi - lo))
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8, ncol=3, framealpha=0.8)


def _has_deck(tr):
    return len(tr) > 0 and bool(np.isfinite(tr.deck_pos).all())


def _height(ax, tr):
    ax.plot(tr.t, tr.height, color="#8c564b", lw=1.5)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("m")


def _speed_panel(series: str, metric: str, limit_field: str):
    """v_normal / v_parallel of the CG against time; at touchdown, the judge's figure (at the
    contact point, sec. 7.1) as a marker beside a short bar at its sec. 6.1 limit."""

    def draw(ax, tr, limits=None):
        lim = limits or limits_of(tr)
        color = "#9467bd" if metric == "v_norm" else "#17becf"
        ax.plot(tr.t, getattr(tr, series), color=color, lw=1.5, label="CG, relative to the deck")
        td = touchdown_time(tr)
        value = _num(tr.result, metric)
        if td is not None:
            limit = getattr(lim, limit_field)
            span = tr.t[-1] - tr.t[0] if len(tr) > 1 else 1.0
            ax.hlines(limit, td - 0.04 * span, td + 0.04 * span, color=_LIMIT, lw=2.5,
                      label=f"limit {limit:g} m/s")
            if value is not None:
                mark = "o" if abs(value) < limit else "X"
                ax.plot([td], [value], mark, ms=8, mfc="white" if mark == "o" else "k",
                        mec="k", mew=1.5, zorder=6,
                        label=f"touchdown {metric} {value:.3f} m/s (contact point)")
        ax.legend(loc="best", fontsize=8, framealpha=0.8)
        ax.set_ylabel("m/s")

    return draw


def _force(ax, tr):
    r = tr.result or {}
    t_fc = _num(r, "t_first_contact")
    ax.plot(tr.t, tr.contact_force, color="#555555", lw=1.3, marker=".", ms=3,
            label=f"sum over skids ({tr.rate_hz:g} Hz trace)")
    peak = _num(r, "max_normal_force")
    if t_fc is not None:
        ax.axvline(t_fc, color="k", ls=":", lw=1.0)
        ax.set_xlim(max(tr.t[0], t_fc - 0.3), tr.t[-1] if tr.t[-1] > t_fc else t_fc + 1.0)
        if peak is not None:
            ax.plot([t_fc], [peak], "v", ms=8, mfc="k", mec="k", zorder=6,
                    label=f"peak {peak:.0f} N (judge, every physics step)")
        settled, ratio = _num(r, "settled_normal_force"), _num(r, "settled_force_ratio")
        if settled is not None and ratio:
            ax.axhline(settled / ratio, color=_C3[0], ls="--", lw=1.0,
                       label=f"m g = {settled / ratio:.0f} N (settled: {100 * ratio:.0f} %)")
        ax.set_title(f"skid contact normal force from first contact ({t_fc:.3f} s)",
                     fontsize=11, loc="left")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    ax.set_ylabel("N")


def _has_result_figures(tr):
    return any(_num(tr.result, key) is not None for key, *_ in FIGURES)


def _touchdown_figures(ax, tr, limits=None):
    """The four sec. 7.1 figures as fractions of their sec. 6.1 limits (1 = the limit)."""
    lim = limits or limits_of(tr)
    limit = {"v_norm": lim.v_norm_max, "v_par": lim.v_par_max, "s_e": lim.s_e_max,
             "alpha_e_deg": lim.alpha_max_deg}
    y = np.arange(len(FIGURES))[::-1]
    top = 1.0
    for yi, (key, label, unit, scale) in zip(y, FIGURES, strict=True):
        v = _num(tr.result, key)
        if v is None:
            ax.text(0.02, yi, f"{label}: -", va="center", fontsize=9)
            continue
        frac = abs(v) / limit[key]
        top = max(top, frac)
        over = frac >= 1.0
        ax.barh(yi, frac, height=0.55, color="0.55" if over else "0.8", ec="k",
                hatch="//" if over else None)
        ax.text(frac + 0.02, yi, f"{scale * v:.3g} / {scale * limit[key]:g} {unit}"
                + ("  OVER" if over else ""), va="center", fontsize=9)
    ax.axvline(1.0, color=_LIMIT, lw=2.5)
    ax.set_yticks(y, [label for _, label, _, _ in FIGURES])
    ax.set_xlim(0.0, 1.45 * top)
    ax.set_xlabel("touchdown figure / its limit (1 = sec. 6.1 limit)")
    ax.grid(True, axis="x", alpha=0.35)


def default_panels(plan=None, limits: TouchdownConfig | None = None) -> list[Panel]:
    """The panels of `plot_run`, in reading order (three to a row)."""

    def speed(series, metric, field):
        draw = _speed_panel(series, metric, field)
        return lambda ax, tr: draw(ax, tr, limits)

    return [
        position_panel(plan),
        Panel("velocity v (NED)", _velocity),
        Panel("deck motion at the pad (heave from its mean; roll, pitch)", _deck, _has_deck),
        Panel("attitude (roll, pitch, yaw)", _attitude),
        Panel("body rates (FRD)", _rates),
        Panel("distance normal to the deck (lowest skid)", _height),
        Panel("flapping angles a, b", _flapping),
        Panel("T_M, main-rotor thrust", _input(2)),
        Panel("speed normal to the deck (+ closing)", speed("v_normal", "v_norm", "v_norm_max")),
        Panel("T_T, tail-rotor thrust", _input(3)),
        Panel("skid contact normal force (sum)", _force, own_time=True),
        Panel("speed parallel to the deck", speed("v_parallel", "v_par", "v_par_max")),
        Panel("touchdown figures against the limits (sec. 7.1 / 6.1)",
              lambda ax, tr: _touchdown_figures(ax, tr, limits), _has_result_figures,
              timeline=False),
        Panel("deck: actual and predicted", _deck_prediction, _has_deck_prediction),
        Panel("estimation error, relative to the pad", _estimation,
              lambda tr: getattr(tr, "estimation", None) is not None),
    ]


def _estimation(ax, tr) -> None:
    """The onboard estimate's error: the helicopter's position (cm, solid) and velocity (cm/s,
    dashed) relative to the pad per axis, the attitude error's norm (deg, right axis), and the
    RMS over the last 2 s before touchdown (what `land --json` reports as `estimation`)."""
    est = tr.estimation
    t = est["t"]
    for j, name in enumerate(("north", "east", "down")):
        ax.plot(t, 100.0 * est["rel_pos"][:, j], color=_C3[j], lw=1.0, label=f"pos {name}")
        ax.plot(t, 100.0 * est["rel_vel"][:, j], color=_C3[j], lw=0.7, ls="--", alpha=0.8,
                label=f"vel {name}")
    ax.set_ylabel("cm, cm/s")
    ax2 = ax.twinx()
    ax2.plot(t, _DEG * np.linalg.norm(est["att"], axis=1), color="0.35", lw=0.8,
             label="attitude |err|")
    ax2.set_ylabel("attitude error, deg")
    ax2.set_ylim(bottom=0.0)
    summary = (tr.result or {}).get("estimation") or {}
    title = None
    if summary.get("rel_pos_rms_m") is not None:
        title = (f"last 2 s rms: pos {100 * summary['rel_pos_rms_m']:.1f} cm, vel "
                 f"{100 * summary['rel_vel_rms_m_s']:.1f} cm/s, att "
                 f"{summary['att_rms_deg']:.2f} deg")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=6, ncol=4, loc="upper right", title=title,
              title_fontsize=6)


def _has_deck_prediction(trace: TraceSink) -> bool:
    rec = getattr(trace, "deck_prediction", None)
    return rec is not None and (len(rec) > 0 or bool(rec.committed)) and len(trace) > 0


def _deck_prediction(ax, trace: TraceSink) -> None:
    from heli_mj.io.deck_plot_panel import draw_deck_panel  # predicted vs actual deck

    draw_deck_panel(ax, trace, trace.deck_prediction)


# ----------------------------------------------------------------------------------------------
# the figure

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


def _heading(trace: TraceSink, title: str | None) -> str:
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
    return f"{head}\n{verdict_title(trace.result)}"


def plot_run(trace: TraceSink, path: str | os.PathLike, plan=None, title: str | None = None,
             dpi: int = 100, limits: TouchdownConfig | None = None,
             panels: list[Panel] | None = None) -> Path:
    """One figure of `panels` (default `default_panels(plan, limits)`: Fig. 7.1's states and
    inputs, the plan dotted; Fig. 7.2's distance and speeds relative to the deck; the deck's
    heave, roll and pitch; the contact force from first contact; the touchdown figures against
    the judge's limits, `limits` or the run's own), phases shaded and named, touchdown marked.
    Panels whose data the trace lacks are left out. The suffix of `path` picks the format."""
    path = Path(path)
    if not path.parent.is_dir():
        raise SinkError(f"plot folder {path.parent} does not exist")
    fig = run_figure(trace, plan, title, dpi, limits, panels)
    fig.savefig(path)
    return path


def run_figure(trace: TraceSink, plan=None, title: str | None = None, dpi: int = 100,
               limits: TouchdownConfig | None = None, panels: list[Panel] | None = None):
    """The matplotlib Figure `plot_run` saves (its axes in the order of the shown panels)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if len(trace) == 0:
        raise SinkError("plot_run: the trace is empty (no steps were recorded)")
    panels = default_panels(plan, limits) if panels is None else list(panels)
    shown = [p for p in panels if p.shown(trace)]
    if not shown:
        raise SinkError("plot_run: the trace has the data of none of the panels")
    t = trace.t
    ncols = 3
    nrows = math.ceil(len(shown) / ncols)
    fig = Figure(figsize=(16, 0.6 + 3.0 * nrows), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(nrows, ncols, squeeze=False).ravel()
    spans = _phase_spans(t, trace.phase)
    names = list(dict.fromkeys(p for _, _, p in spans))
    pcol = {p: _PHASE_COLORS[i % len(_PHASE_COLORS)] for i, p in enumerate(names)}
    td = touchdown_time(trace)
    t_end = t[-1] if t[-1] > t[0] else t[0] + 1.0
    first_time = None
    for ax, panel in zip(axs, shown, strict=False):
        if panel.timeline and not panel.own_time:
            if first_time is None:
                first_time = ax
            else:
                ax.sharex(first_time)
        ax.set_title(panel.title, fontsize=11, loc="left")
        panel.draw(ax, trace)
        if panel.timeline:
            for a, b, p in spans:
                ax.axvspan(a, b, color=pcol[p], zorder=0, lw=0)
            if td is not None:
                ax.axvline(td, color="k", ls="--", lw=1.1, zorder=5)
            ax.grid(True, alpha=0.35)
            ax.set_xlabel("time (s)")
    for ax in axs[len(shown):]:
        ax.set_visible(False)
    if first_time is not None:
        first_time.set_xlim(t[0], t_end)

    handles = [Patch(color=pcol[p], label=f"phase: {PHASE_NAMES.get(p, p)}") for p in names]
    if td is not None:
        handles.append(Line2D([0], [0], color="k", ls="--", label=f"touchdown {td:.2f} s"))
    fig.legend(handles=handles, loc="outside upper right", ncol=len(handles), fontsize=9,
               frameon=False)
    fig.suptitle(_heading(trace, title), fontsize=13, x=0.01, ha="left")
    return fig
