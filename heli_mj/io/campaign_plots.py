"""Figures and tables of a campaign, from its rows (as in results.jsonl) or its summary.

- `cell_table(rows, axes)`: landings, safe and successful landings per cell of two chosen axes,
  each rate with its Wilson 95 % interval (`heli_mj.campaign.stats.wilson_interval`); the axes
  are named in `AXES` (deck amplitude, heave, tilt, the deck tilt at touchdown, sea state,
  gust, wind over deck, turbulence level, ...) or are any numeric row field as a dotted path
  (`result.v_norm`, `input.wind.params.t0`).
- `plot_cells` / `plot_envelope`: that table as a heatmap, safe rate in the colour-blind-safe
  cividis map, "safe/n" and the interval written in every cell.
- `plot_touchdown_scatter`: the four sec. 7.1 touchdown figures of every row against an axis,
  the sec. 6.1 limits drawn, safe and unsafe rows (by cause) told apart by marker shape.
- `rate_lines` / `plot_rate_lines` / `deck_envelope`: the safe rate with its Wilson interval
  against sea state, one line per deck predictor, prediction horizon, ship and way of applying
  the deck limits, over one or more campaign folders (deck_envelope.png).
- `write_rows_csv` / `write_cells_csv`: the rows and the cell table as CSV.
- `campaign_figures(out_dir)`: all of them for a campaign folder.

Figures are written in the format of the file's suffix: .png, .pdf or .svg.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heli_mj.campaign.config import ENVELOPE, META, RESULTS
from heli_mj.campaign.stats import failure_causes, wilson_interval
from heli_mj.errors import ConfigError
from heli_mj.files import atomic_output, writing
from heli_mj.serde import config_from_dict
from heli_mj.sim.touchdown_config import TouchdownConfig

FORMATS = (".png", ".pdf", ".svg")
DEFAULT_AXES = ("gust", "deck_amplitude")  # X (columns), Y (rows), as stats.envelope
SCATTER = "touchdown.png"
ROWS_CSV = "rows.csv"
CELLS_CSV = "cells.csv"
_DPI = 110


# ----------------------------------------------------------------------------------------
# axes
# ----------------------------------------------------------------------------------------
def _field(row: dict, path: str) -> Any:
    """The value at a dotted path of a row (list items by index), None where absent."""
    v: Any = row
    for part in path.split("."):
        if isinstance(v, dict):
            v = v.get(part)
        elif isinstance(v, list) and part.isdigit() and int(part) < len(v):
            v = v[int(part)]
        else:
            return None
    return v


def _deck_tilt_at_touchdown(row: dict) -> float | None:
    """Angle (deg) of the deck normal N_pf from the vertical at the row's touchdown, from its
    stored deck motion: the tilt the skids met."""
    t = _field(row, "result.t_touchdown")
    if not isinstance(t, int | float) or isinstance(t, bool):
        return None
    key = (json.dumps(row["input"]["deck"], sort_keys=True), float(t))
    if key not in _TILT_CACHE:
        from heli_mj.campaign.sampling import build_input  # loads the simulator: only here

        ds = build_input(row["input"]).deck.state(float(t))
        _TILT_CACHE[key] = math.degrees(math.acos(max(-1.0, min(1.0, -ds.normal_up[2]))))
    return _TILT_CACHE[key]


_TILT_CACHE: dict[tuple, float] = {}


def _only(model: str, path: str) -> Callable[[dict], Any]:
    return lambda r: _field(r, path) if _field(r, "input.deck.model") == model else None


@dataclass(frozen=True)
class Axis:
    """A quantity of a row to bin or plot against: `value(row)` (None where the row has none),
    `label` with its unit, `categorical` for one bin per value."""

    name: str
    label: str
    value: Callable[[dict], Any]
    categorical: bool = False


def _air(name: str, still: Any) -> Callable[[dict], Any]:
    """A field of the row's `AirConfig`; `still` for a row without one (still air)."""
    def value(r: dict) -> Any:
        land = _field(r, "input.landing")
        if not isinstance(land, dict):
            return None
        return _field(r, f"input.landing.air.{name}") if "air" in land else still
    return value


AXES: dict[str, Axis] = {a.name: a for a in (
    Axis("deck_amplitude", "deck amplitude sqrt(2) RMS |s_pf - mean| (m)",
         lambda r: _field(r, "features.deck_amplitude_m")),
    Axis("deck_heave", "deck heave sqrt(2) RMS (m)", lambda r: _field(r, "features.deck_heave_m")),
    Axis("deck_tilt", "deck tilt amplitude, sqrt(2) RMS over 300 s (deg)",
         lambda r: _field(r, "features.deck_tilt_deg")),
    Axis("deck_tilt_td", "deck tilt at touchdown (deg)", _deck_tilt_at_touchdown),
    Axis("deck_model", "deck model", lambda r: _field(r, "input.deck.model"), True),
    Axis("deck_scale", "eq. 6.1 amplitude multiplier",
         _only("sinusoid", "input.deck.params.scale")),
    Axis("sea_state", "WMO sea state", lambda r: _field(r, "input.deck.sea_state"), True),
    Axis("wave_heading", "wave heading from the bow (deg)",
         _only("seastate", "input.deck.params.heading_deg")),
    Axis("dt_pf", "deck phase dt_pf (s)", lambda r: _field(r, "input.landing.dt_pf")),
    Axis("gust", "gust amplitude (m/s)", lambda r: _field(r, "features.gust_amplitude")),
    Axis("gust_kind", "gust kind", lambda r: _field(r, "input.wind.params.kind"), True),
    Axis("gust_time", "gust onset t0 (s)", lambda r: _field(r, "input.wind.params.t0")),
    Axis("wind_over_deck", "wind over deck (m/s)", _air("wind_over_deck", 0.0)),
    Axis("turbulence", "turbulence level", _air("turbulence", "none"), True),
    Axis("predictor", "deck predictor",
         lambda r: _field(r, "input.landing.prediction.predictor") or "oracle", True),
    Axis("prediction", "deck prediction horizon (s)",
         lambda r: _field(r, "input.landing.prediction_s"), True),
    Axis("ship", "ship", lambda r: _ship_of(r), True),
    Axis("deck_limits", "deck limits", lambda r: _deck_limits_of(r), True),
)}


def _deck_limits_of(row: dict) -> str:
    """How the row's landing applied the deck limits: "rms" (over the measured window),
    "moment" (at the touchdown moment; also rows flown before the RMS limits) or "none" (the
    nominal decision: no limits)."""
    pred = _field(row, "input.landing.prediction") or {}
    predictor = pred.get("predictor", "oracle")
    decision = pred.get("decision", "auto")
    if not (decision == "uncertain" or (decision == "auto" and predictor != "oracle")):
        return "none"
    mode = pred.get("deck_limits", "moment")
    if mode == "auto":
        return "rms" if _field(row, "input.deck.model") == "seastate" else "moment"
    return mode


def _ship_of(row: dict) -> str | None:
    """The sea-state deck's ship by its waterline length (seastate.SHIPS), None otherwise."""
    length = _field(row, "input.deck.params.length")
    if _field(row, "input.deck.model") != "seastate" or not _numeric(length):
        return None
    from heli_mj.world.seastate import SHIPS, SeaStateDeck

    for name, hull in SHIPS.items():
        if math.isclose(float(length), hull.get("length", SeaStateDeck.length)):
            return name
    return f"{float(length):g} m"


def _numeric(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _leaves(d: Any, prefix: str) -> list[str]:
    if isinstance(d, dict):
        return [p for k, v in d.items() for p in _leaves(v, f"{prefix}.{k}")]
    return [prefix] if _numeric(d) or isinstance(d, bool) else []


def axis(name: str, rows: Sequence[dict] = ()) -> Axis:
    """The axis `name`: one of `AXES`, or a dotted row field (features.*, result.*, input.*)
    holding a number, a flag or a name in at least one of `rows`."""
    if name in AXES:
        return AXES[name]
    head = name.split(".", 1)[0]
    if head in ("features", "result", "input", "timing") and "." in name:
        vals = [_field(r, name) for r in rows]
        if not rows or any(_numeric(v) or isinstance(v, bool | str) for v in vals):
            categorical = any(isinstance(v, bool | str) for v in vals)
            return Axis(name, name, lambda r: _field(r, name), categorical)
    fields = sorted({p for r in rows[:1] for top in ("features", "result")
                     for p in _leaves(r.get(top, {}), top)})
    raise ConfigError(f"unknown axis {name!r}; allowed: {', '.join(AXES)}"
                      + (f", {', '.join(fields)}" if fields else "")
                      + " or any numeric input.* field (e.g. input.wind.params.t0)")


def parse_axes(spec: str | Sequence[str], rows: Sequence[dict] = ()) -> tuple[Axis, Axis]:
    """X,Y (a string or a pair) as two axes; one line naming the allowed ones otherwise."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    if len(names) != 2 or not all(names):
        raise ConfigError(f"axes {spec!r} must be two names X,Y; allowed: {', '.join(AXES)} "
                          "or a dotted row field (e.g. result.v_norm)")
    return axis(names[0], rows), axis(names[1], rows)


# ----------------------------------------------------------------------------------------
# the cell table
# ----------------------------------------------------------------------------------------
def _nice_edges(vals: np.ndarray, bins: int) -> np.ndarray:
    from matplotlib.ticker import MaxNLocator

    lo, hi = float(vals.min()), float(vals.max())
    if hi <= lo:
        return np.array([lo - 0.5, hi + 0.5]) if lo == hi else np.array([lo, hi])
    ticks = MaxNLocator(nbins=bins, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    first = int(np.searchsorted(ticks, lo, "right")) - 1
    last = int(np.searchsorted(ticks, hi, "left"))
    return ticks[max(first, 0):last + 1]


def _edges(ax: Axis, vals: np.ndarray, bins: int, max_gust: float | None) -> np.ndarray:
    # the two axes of the summary's envelope (stats.envelope) keep its bins, so the default
    # table is that envelope
    if ax.name == "deck_amplitude":
        top = float(np.ceil(vals.max() * 4) / 4)
        return np.linspace(0.0, top if top > 0 else 1.0, bins + 1)
    if ax.name == "gust":
        hi = max(max_gust or 0.0, float(vals.max(initial=0.0)))
        return np.linspace(0.0, hi if hi > 0 else 1.0, bins + 1)
    return _nice_edges(vals, bins)


def _bins(ax: Axis, vals: list, bins: int, max_gust: float | None) -> tuple[list, np.ndarray]:
    """(bins as dicts lo/hi/label, bin index per value (-1: no value))."""
    have = [v is not None and (isinstance(v, bool | str) or _numeric(v)) for v in vals]
    present = [v for v, h in zip(vals, have, strict=True) if h]
    idx = np.full(len(vals), -1)
    if not present:
        return [], idx
    ints = all(_numeric(v) and float(v).is_integer() for v in present)
    if ax.categorical or not all(_numeric(v) for v in present) or (
            ints and len(set(present)) <= 8 and ax.name not in ("deck_amplitude", "gust")):
        cats = sorted(set(present), key=lambda v: (isinstance(v, str), v))
        where = {c: k for k, c in enumerate(cats)}
        for i, (v, h) in enumerate(zip(vals, have, strict=True)):
            if h:
                idx[i] = where[v]
        return [{"lo": c, "hi": c, "label": str(c)} for c in cats], idx
    x = np.array([float(v) if h else np.nan for v, h in zip(vals, have, strict=True)])
    edges = np.array([float(f"{e:.12g}") for e in _edges(ax, x[np.isfinite(x)], bins, max_gust)])
    n = len(edges) - 1
    ok = np.isfinite(x)
    idx[ok] = np.clip(np.searchsorted(edges, x[ok], "right") - 1, 0, n - 1)
    return [{"lo": float(a), "hi": float(b), "label": f"{a:g}-{b:g}"}
            for a, b in zip(edges[:-1], edges[1:], strict=True)], idx


def cell_table(rows: Sequence[dict], axes: str | Sequence[str] = DEFAULT_AXES,
               bins: int | Sequence[int] = 5, max_gust: float | None = None) -> dict:
    """Landings (`count`), safe and successful landings per cell of axes X (columns) and Y
    (rows), with Wilson 95 % intervals of both rates. Numeric axes get about `bins` (one number,
    or one per axis) bins of
    round width (deck amplitude and gust: exactly `bins`, as in the summary's envelope, the
    gust axis up to `max_gust`); categorical axes, flags and integers with at most 8 values get
    one bin per value. Rows without a value on either axis are counted in `left_out`."""
    pair = tuple(bins) if isinstance(bins, tuple | list) else (bins, bins)
    if len(pair) != 2 or any(isinstance(b, bool) or not isinstance(b, int | np.integer)
                             or not 1 <= b <= 50 for b in pair):
        raise ConfigError(f"bins={bins!r} must be an integer in 1..50 or a pair of them (X, Y)")
    ax_x, ax_y = parse_axes(axes, rows)
    bx, ix = _bins(ax_x, [ax_x.value(r) for r in rows], int(pair[0]), max_gust)
    by, iy = _bins(ax_y, [ax_y.value(r) for r in rows], int(pair[1]), max_gust)
    for ax, b in ((ax_x, bx), (ax_y, by)):
        if rows and not b:
            raise ConfigError(f"axis {ax.name!r}: none of the {len(rows)} rows has a value "
                              f"for it (e.g. sea_state exists only on seastate decks)")
    count = np.zeros((len(by), len(bx)), dtype=int)
    safe = np.zeros_like(count)
    success = np.zeros_like(count)
    ok = (ix >= 0) & (iy >= 0)
    for r, i, j in zip((r for r, k in zip(rows, ok, strict=True) if k), iy[ok], ix[ok],
                       strict=True):
        count[i, j] += 1
        safe[i, j] += bool(r["result"].get("safe"))
        success[i, j] += bool(r["result"].get("success"))

    def wilson(k):
        return [[list(wilson_interval(int(k[a, b]), int(count[a, b])))
                 for b in range(len(bx))] for a in range(len(by))]

    return {"axes": [ax_x.name, ax_y.name], "labels": [ax_x.label, ax_y.label],
            "x_bins": bx, "y_bins": by, "count": count.tolist(), "safe": safe.tolist(),
            "success": success.tolist(), "safe_wilson95": wilson(safe),
            "success_wilson95": wilson(success), "n": int(ok.sum()),
            "left_out": int(len(rows) - ok.sum())}


def envelope_table(env: dict) -> dict:
    """A summary's "envelope" (`stats.envelope`: deck amplitude rows x gust columns) as a
    `cell_table` of the default axes (without success counts, which it does not keep)."""
    count, safe = np.asarray(env["count"], dtype=int), np.asarray(env["safe"], dtype=int)
    de, ge = env["deck_amplitude_edges_m"], env["gust_amplitude_edges_m_s"]

    def bins_of(e):
        return [{"lo": float(a), "hi": float(b), "label": f"{a:g}-{b:g}"}
                for a, b in zip(e[:-1], e[1:], strict=True)]

    return {"axes": list(DEFAULT_AXES),
            "labels": [AXES["gust"].label, AXES["deck_amplitude"].label],
            "x_bins": bins_of(ge), "y_bins": bins_of(de), "count": count.tolist(),
            "safe": safe.tolist(),
            "safe_wilson95": [[list(wilson_interval(int(safe[a, b]), int(count[a, b])))
                               for b in range(count.shape[1])] for a in range(count.shape[0])],
            "n": int(count.sum()), "left_out": 0}


# ----------------------------------------------------------------------------------------
# figures
# ----------------------------------------------------------------------------------------
def _figure_path(path: str | Path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ConfigError(f"figure file {str(path)!r}: the suffix {path.suffix or '(none)'!r} "
                          f"is not one of {', '.join(FORMATS)}")
    return path


def _new_figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=_DPI, format=path.suffix.lstrip(".").lower())
    return path


def plot_cells(table: dict, path: str | Path, title: str = "") -> Path:
    """The safe rate of each cell of `table` (`cell_table` or `envelope_table`) in cividis,
    with "safe/n" and the Wilson 95 % interval (%) in the cell; empty cells grey."""
    path = _figure_path(path)
    return _save(cells_figure(table, title), path)


def cells_figure(table: dict, title: str = ""):
    """The matplotlib Figure `plot_cells` saves."""
    import matplotlib

    bx, by = table["x_bins"], table["y_bins"]
    count = np.asarray(table["count"], dtype=int).reshape(len(by), len(bx))
    nsafe = np.asarray(table["safe"], dtype=int).reshape(count.shape)
    rate = np.where(count > 0, nsafe / np.maximum(count, 1), np.nan)
    fig = _new_figure((max(6.5, 1.25 * len(bx) + 3.2), max(4.8, 0.85 * len(by) + 2.4)))
    ax = fig.subplots()
    cmap = matplotlib.colormaps["cividis"].with_extremes(bad="0.88")
    mesh = ax.pcolormesh(np.arange(len(bx) + 1), np.arange(len(by) + 1),
                         np.ma.masked_invalid(rate), cmap=cmap, vmin=0.0, vmax=1.0,
                         edgecolors="white", linewidth=1.0)
    for a in range(len(by)):
        for b in range(len(bx)):
            if not count[a, b]:
                ax.text(b + 0.5, a + 0.5, "-", ha="center", va="center", fontsize=9,
                        color="0.35")
                continue
            lo, hi = table["safe_wilson95"][a][b]
            ink = "white" if rate[a, b] < 0.55 else "black"  # cividis: dark blue to yellow
            ax.text(b + 0.5, a + 0.5, f"{nsafe[a, b]}/{count[a, b]}\n"
                    f"[{100 * lo:.0f}, {100 * hi:.0f}] %", ha="center", va="center",
                    fontsize=8.5, color=ink, linespacing=1.25)

    def ticks(set_ticks, bins):
        if bins and bins[0]["lo"] != bins[0]["hi"]:  # numeric: the edges at the cell borders
            edges = [bins[0]["lo"]] + [b["hi"] for b in bins]
            set_ticks(np.arange(len(bins) + 1), [f"{e:.3g}" for e in edges])
        else:
            set_ticks(np.arange(len(bins)) + 0.5, [b["label"] for b in bins])

    ticks(ax.set_xticks, bx)
    ticks(ax.set_yticks, by)
    ax.set_xlabel(table["labels"][0])
    ax.set_ylabel(table["labels"][1])
    left = f"; {table['left_out']} rows without a value left out" if table.get("left_out") else ""
    ax.set_title((title or f"safe landings / landings (N = {table['n']})")
                 + f"\nWilson 95 % interval of the safe rate in each cell{left}", fontsize=10)
    fig.colorbar(mesh, ax=ax, label="safe rate")
    return fig


def plot_envelope(env: dict, path: str | Path, title: str = "") -> Path:
    """Heatmap of the safe rate over deck amplitude x gust amplitude (the summary's
    "envelope": bin edges "deck_amplitude_edges_m" and "gust_amplitude_edges_m_s", per-bin
    tables "count" and "safe", deck rows x gust columns), 'safe/n' and its Wilson 95 % interval
    in each cell. The format follows the suffix (.png, .pdf, .svg)."""
    return plot_cells(envelope_table(env), path, title)


# the marker of a row (shape first, so the classes are told apart without colour) by its
# first failure cause; Okabe-Ito colours
_CLASSES = (
    ("safe", dict(marker="o", mfc="none", mec="#0072B2", color="#0072B2")),
    ("a figure over its limit", dict(marker="X", mfc="#D55E00", mec="k", color="#D55E00")),
    ("slide", dict(marker="^", mfc="#E69F00", mec="k", color="#E69F00")),
    ("bounce", dict(marker="s", mfc="#CC79A7", mec="k", color="#CC79A7")),
    ("crash, tail strike or tip-over", dict(marker="D", mfc="k", mec="k", color="k")),
    ("other", dict(marker="P", mfc="#56B4E9", mec="k", color="#56B4E9")),
)
_METRIC_CAUSES = ("v_norm", "v_par", "s_e", "alpha_e")


def row_class(row: dict) -> str:
    """'safe' or the kind of failure that makes a touched-down row unsafe (markers of the
    scatter)."""
    causes = failure_causes(row)
    if not causes:
        return "safe"
    if {"crash", "tail_strike", "tipped_over"} & set(causes):
        return "crash, tail strike or tip-over"
    if set(_METRIC_CAUSES) & set(causes):
        return "a figure over its limit"
    for c in ("slide", "bounce"):
        if c in causes:
            return c
    return "other"


def limits_of(rows: Sequence[dict]) -> TouchdownConfig:
    """The judge's limits of the campaign (its base landing's `judge`), else the thesis's."""
    judge = _field(rows[0], "input.landing.judge") if rows else None
    return config_from_dict(TouchdownConfig, judge) if isinstance(judge, dict) else \
        TouchdownConfig()


# (result key, label, unit, scale to the unit, TouchdownConfig limit field), Table 7.1's units
_METRICS = (("v_norm", "v_norm", "m/s", 1.0, "v_norm_max"),
            ("v_par", "v_par", "m/s", 1.0, "v_par_max"),
            ("s_e", "s_e", "cm", 100.0, "s_e_max"),
            ("alpha_e_deg", "alpha_e", "deg", 1.0, "alpha_max_deg"))


def plot_touchdown_scatter(rows: Sequence[dict], path: str | Path, x: str = "deck_tilt",
                           title: str = "") -> Path:
    """v_norm, v_par, s_e and alpha_e at touchdown of every touched-down row against axis `x`,
    each with its sec. 6.1 limit (the campaign judge's) as a line; safe rows hollow circles,
    unsafe ones a filled marker per kind of failure (shape and colour)."""
    path = _figure_path(path)
    return _save(scatter_figure(rows, x, title), path)


def scatter_figure(rows: Sequence[dict], x: str = "deck_tilt", title: str = ""):
    """The matplotlib Figure `plot_touchdown_scatter` saves."""
    ax_x = axis(x, rows)
    lim = limits_of(rows)
    touched = [r for r in rows if r["result"].get("touched_down")]
    xs = [ax_x.value(r) for r in touched]
    keep = [k for k, v in enumerate(xs) if _numeric(v) or isinstance(v, bool | str)]
    cats = None
    if any(not _numeric(xs[k]) for k in keep) or ax_x.categorical:
        cats = sorted({xs[k] for k in keep}, key=lambda v: (isinstance(v, str), v))
    fig = _new_figure((12.0, 8.0))
    axs = fig.subplots(2, 2).ravel()
    classes = [row_class(touched[k]) for k in keep]
    # a little horizontal spread for categorical axes, from the row index (deterministic)
    xv = np.array([cats.index(xs[k]) + 0.25 * ((touched[k]["index"] * 0.618) % 1 - 0.5)
                   if cats is not None else float(xs[k]) for k in keep])
    counts = {c: classes.count(c) for c, _ in _CLASSES}
    for ax, (key, label, unit, scale, field) in zip(axs, _METRICS, strict=True):
        y = np.array([abs(float(touched[k]["result"].get(key) or np.nan)) * scale
                      for k in keep])
        limit = getattr(lim, field) * scale
        for cls, style in _CLASSES:
            m = np.array([c == cls for c in classes], dtype=bool)
            if m.any():
                ax.plot(xv[m], y[m], ls="none", ms=6.5 if cls == "safe" else 7, mew=1.0,
                        alpha=0.85, label=f"{cls} ({counts[cls]})", **style)
        ax.axhline(limit, color="k", ls="--", lw=1.4, label="sec. 6.1 limit")
        ax.annotate(f"limit {limit:g} {unit}", (1.0, limit), xycoords=("axes fraction", "data"),
                    xytext=(-4, 3), textcoords="offset points", ha="right", va="bottom",
                    fontsize=8.5)
        ax.axhspan(limit, max(limit * 1.2, np.nanmax(y, initial=0.0) * 1.05) + 1e-9,
                   color="0.9", zorder=0)
        top = max(limit * 1.2, np.nanmax(y, initial=0.0) * 1.08)
        ax.set_ylim(0.0, top)
        ax.set_ylabel(f"{label} at touchdown ({unit})")
        ax.set_xlabel(ax_x.label)
        if cats is not None:
            ax.set_xticks(range(len(cats)), [str(c) for c in cats])
        ax.grid(True, alpha=0.35)
        ax.set_title(f"{label} against its sec. 6.1 limit", fontsize=10, loc="left")
    axs[0].legend(loc="upper left", fontsize=8, framealpha=0.9)
    missing = len(rows) - len(touched)
    nox = len(touched) - len(keep)
    notes = [f"{missing} rows without touchdown"] if missing else []
    if nox:
        notes.append(f"{nox} without {ax_x.name}")
    fig.suptitle((title or f"touchdown figures of {len(keep)} landings")
                 + (f" ({', '.join(notes)} not shown)" if notes else ""), fontsize=11)
    return fig


# ----------------------------------------------------------------------------------------
# CSV
# ----------------------------------------------------------------------------------------
# (column, value of a row): the row's input, features and verdict, flat, SI units unless named
ROW_COLUMNS: tuple[tuple[str, Callable[[dict], Any]], ...] = (
    ("index", lambda r: r["index"]),
    ("deck_model", AXES["deck_model"].value),
    ("sea_state", AXES["sea_state"].value),
    ("deck_scale", AXES["deck_scale"].value),
    ("wave_heading_deg", AXES["wave_heading"].value),
    ("dt_pf_s", AXES["dt_pf"].value),
    ("deck_amplitude_m", AXES["deck_amplitude"].value),
    ("deck_heave_m", AXES["deck_heave"].value),
    ("deck_tilt_deg", AXES["deck_tilt"].value),
    ("deck_tilt_td_deg", AXES["deck_tilt_td"].value),
    ("gust_kind", AXES["gust_kind"].value),
    ("gust_amplitude_m_s", AXES["gust"].value),
    ("gust_t0_s", AXES["gust_time"].value),
    ("gust_t_d_s", lambda r: _field(r, "input.wind.params.t_d")),
    ("start_n_m", lambda r: _field(r, "input.landing.start.0")),
    ("start_e_m", lambda r: _field(r, "input.landing.start.1")),
    ("start_d_m", lambda r: _field(r, "input.landing.start.2")),
    ("touched_down", lambda r: r["result"].get("touched_down")),
    ("success", lambda r: r["result"].get("success")),
    ("safe", lambda r: r["result"].get("safe")),
    ("failure_causes", lambda r: ";".join(failure_causes(r))),
    ("t_touchdown_s", lambda r: r["result"].get("t_touchdown")),
    ("v_norm_m_s", lambda r: r["result"].get("v_norm")),
    ("v_par_m_s", lambda r: r["result"].get("v_par")),
    ("s_e_m", lambda r: r["result"].get("s_e")),
    ("alpha_e_deg", lambda r: r["result"].get("alpha_e_deg")),
    ("v_norm_cg_m_s", lambda r: r["result"].get("v_norm_cg")),
    ("v_par_cg_m_s", lambda r: r["result"].get("v_par_cg")),
    ("bounces", lambda r: r["result"].get("bounces")),
    ("slide_distance_m", lambda r: r["result"].get("slide_distance")),
    ("max_normal_force_n", lambda r: r["result"].get("max_normal_force")),
    ("error", lambda r: r["result"].get("error")),
)
CELL_COLUMNS = ("x_axis", "x_lo", "x_hi", "y_axis", "y_lo", "y_hi", "n", "safe", "safe_rate",
                "safe_wilson95_lo", "safe_wilson95_hi", "success", "success_rate",
                "success_wilson95_lo", "success_wilson95_hi")


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)  # round-trips exactly
    return v


def write_rows_csv(rows: Sequence[dict], path: str | Path) -> Path:
    """One line per row (`ROW_COLUMNS`); empty where a row has no such value."""
    path = Path(path)
    with writing(path, "rows CSV"), atomic_output(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([c for c, _ in ROW_COLUMNS])
        for r in sorted(rows, key=lambda r: r["index"]):
            w.writerow([_cell(fn(r)) for _, fn in ROW_COLUMNS])
    return path


def write_cells_csv(table: dict, path: str | Path) -> Path:
    """One line per cell of a `cell_table` (`CELL_COLUMNS`; a categorical bin has lo = hi =
    its value; rates empty for an empty cell)."""
    path = Path(path)
    succ = table.get("success")
    with writing(path, "cells CSV"), atomic_output(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CELL_COLUMNS)
        for a, yb in enumerate(table["y_bins"]):
            for b, xb in enumerate(table["x_bins"]):
                n = table["count"][a][b]
                k = table["safe"][a][b]
                row = [table["axes"][0], xb["lo"], xb["hi"], table["axes"][1], yb["lo"],
                       yb["hi"], n, k, k / n if n else None, *table["safe_wilson95"][a][b]]
                if succ is not None:
                    s = succ[a][b]
                    row += [s, s / n if n else None, *table["success_wilson95"][a][b]]
                else:
                    row += [None] * 4
                w.writerow([_cell(v) for v in row])
    return path


# ----------------------------------------------------------------------------------------
# safe rate against sea state and prediction horizon
# ----------------------------------------------------------------------------------------
DECK_ENVELOPE = "deck_envelope.png"
DECK_SERIES = ("predictor", "prediction", "ship", "deck_limits")


def rate_lines(rows: Sequence[dict], x: str = "sea_state",
               series: Sequence[str] = DECK_SERIES) -> dict:
    """Safe landings per value of the categorical axis `x`, one series per combination of the
    `series` axes' values (rows without an `x` value are left out): {"x", "x_label",
    "series": [{"label", "x", "n", "safe", "rate", "wilson95"}]}, each rate with its Wilson
    95 % interval; a series label names only the axes whose values differ between series."""
    ax = axis(x, rows)
    sax = [axis(name, rows) for name in series]
    groups: dict[tuple, dict[Any, list[int]]] = {}
    for r in rows:
        xv = ax.value(r)
        if xv is None:
            continue
        key = tuple(a.value(r) for a in sax)
        cell = groups.setdefault(key, {}).setdefault(xv, [0, 0])
        cell[0] += 1
        cell[1] += bool(_field(r, "result.safe"))
    varying = [i for i in range(len(sax)) if len({k[i] for k in groups}) > 1]
    out = []
    for key in sorted(groups, key=lambda k: tuple(str(v) for v in k)):
        xs = sorted(groups[key], key=lambda v: (str(type(v)), v))
        n = [groups[key][v][0] for v in xs]
        k = [groups[key][v][1] for v in xs]
        parts = [f"{sax[i].name} {key[i]:g} s" if sax[i].name == "prediction"
                 and _numeric(key[i]) else _limits_label(key[i]) if sax[i].name == "deck_limits"
                 else str(key[i]) for i in (varying or range(len(sax)))]
        out.append({"label": ", ".join(parts), "x": xs, "n": n, "safe": k,
                    "rate": [kk / nn for kk, nn in zip(k, n, strict=True)],
                    "wilson95": [list(wilson_interval(kk, nn)) for kk, nn in
                                 zip(k, n, strict=True)]})
    return {"x": ax.name, "x_label": ax.label, "series": out}


def _limits_label(mode: str) -> str:
    return {"rms": "RMS deck limits", "moment": "deck limits at the moment",
            "none": "no deck limits"}.get(mode, f"{mode} deck limits")


def plot_rate_lines(table: dict, path: str | Path, title: str = "") -> Path:
    """`rate_lines`'s table as safe rate (%) against its axis, one line per series with
    Wilson 95 % error bars, "safe/n" written at every point."""
    path = _figure_path(path)
    fig = _new_figure((7.0, 4.2))
    axp = fig.add_subplot(1, 1, 1)
    series = table["series"]
    cats = sorted({v for s in series for v in s["x"]}, key=lambda v: (str(type(v)), v))
    pos = {v: i for i, v in enumerate(cats)}
    width = 0.5 / max(1, len(series))
    for j, s in enumerate(series):
        off = (j - (len(series) - 1) / 2) * width
        xs = np.array([pos[v] for v in s["x"]], dtype=float) + off
        rate = 100 * np.asarray(s["rate"])
        # (clipped: a rate of 1 and its interval's upper end differ by rounding)
        lo = np.maximum(rate - 100 * np.asarray([w[0] for w in s["wilson95"]]), 0.0)
        hi = np.maximum(100 * np.asarray([w[1] for w in s["wilson95"]]) - rate, 0.0)
        line = axp.errorbar(xs, rate, yerr=[lo, hi], marker="o", capsize=4, label=s["label"])
        # below the points, one row per series in its colour: beside them, neighbouring
        # series' labels ran into each other
        for xx, rr, k, n in zip(xs, rate, s["safe"], s["n"], strict=True):
            axp.annotate(f"{k}/{n}", (xx, rr), textcoords="offset points",
                         xytext=(0, -14 - 9 * j), ha="center", fontsize=7,
                         color=line.lines[0].get_color())
    axp.set_xticks(range(len(cats)), [str(c) for c in cats])
    axp.set_xlabel(table["x_label"])
    axp.set_ylabel("safe landings (%), Wilson 95 %")
    axp.set_ylim(0, 105)
    axp.grid(True, alpha=0.3)
    if series:
        axp.legend(fontsize=8, loc="best")
    axp.set_title(title or "safe rate")
    return _save(fig, path)


def deck_envelope(dirs: Sequence[str | Path], path: str | Path, x: str = "sea_state",
                  n: int | None = None) -> Path:
    """The safe rate against sea state (`x`) of the campaigns in `dirs`, one line per deck
    predictor, prediction horizon, ship and way of applying the deck limits among them (rows
    with index < n)."""
    from heli_mj.campaign.results import load_rows

    rows = [r for d in dirs for r in load_rows(Path(d) / RESULTS)
            if n is None or r["index"] < n]
    table = rate_lines(rows, x)
    if not table["series"]:
        raise ConfigError(f"no rows with a {x} in {', '.join(map(str, dirs))}")
    total = sum(sum(s["n"]) for s in table["series"])
    with writing(path, "deck envelope figure"), atomic_output(_figure_path(path)) as tmp:
        plot_rate_lines(table, tmp, f"safe landings against {table['x_label']} (N = {total})")
    return _figure_path(path)


# ----------------------------------------------------------------------------------------
# a campaign folder
# ----------------------------------------------------------------------------------------
def _slug(name: str) -> str:
    return name.replace(".", "-")


def campaign_figures(out_dir: str | Path, axes: str | Sequence[str] = DEFAULT_AXES,
                     bins: int | Sequence[int] = 5, scatter_x: str = "deck_tilt",
                     fmt: str = ".png",
                     envelope: str | Path | None = None, scatter: str | Path | None = None,
                     rows_csv: str | Path | None = None, cells_csv: str | Path | None = None,
                     n: int | None = None, draw_envelope: bool = True,
                     compare: Sequence[str | Path] = (),
                     deck_envelope_path: str | Path | None = None) -> dict[str, str]:
    """Write the figures and tables of the campaign in `out_dir` (rows with index < n): the
    cell heatmap of `axes` (default out_dir/envelope.FMT, envelope_X_Y.FMT for other axes), the
    touchdown scatter against `scatter_x` (touchdown.FMT), rows.csv and the cell table
    (cells.csv, cells_X_Y.csv), and for sea-state rows the safe rate against sea state, one
    line per deck predictor, prediction horizon and ship of this campaign and the `compare`
    folders (deck_envelope.FMT). Returns {what: path}. Axes and file names are checked before
    anything is written. Without `draw_envelope` the cell figure is not drawn (a campaign's
    runner draws envelope.png itself) and not returned."""
    from heli_mj.campaign.results import load_rows

    out = Path(out_dir)
    fmt = fmt if fmt.startswith(".") else f".{fmt}"
    if fmt.lower() not in FORMATS:
        raise ConfigError(f"figure format {fmt.lstrip('.')!r} is not one of "
                          f"{', '.join(f.lstrip('.') for f in FORMATS)}")
    rows = [r for r in load_rows(out / RESULTS) if n is None or r["index"] < n]
    if not rows:
        raise ConfigError(f"{out / RESULTS} holds no rows to draw")
    ax_x, ax_y = parse_axes(axes, rows)
    axis(scatter_x, rows)
    default = (ax_x.name, ax_y.name) == DEFAULT_AXES
    tag = "" if default else f"_{_slug(ax_x.name)}_{_slug(ax_y.name)}"
    stem = Path(ENVELOPE).stem
    paths = {
        "envelope": _figure_path(envelope or out / f"{stem}{tag}{fmt}"),
        "scatter": _figure_path(scatter or out / f"{Path(SCATTER).stem}{fmt}"),
        "rows_csv": Path(rows_csv or out / ROWS_CSV),
        "cells_csv": Path(cells_csv or out / f"{Path(CELLS_CSV).stem}{tag}.csv"),
    }
    max_gust = None
    try:
        max_gust = float(json.loads((out / META).read_text())["config"]["max_gust"])
    except (OSError, ValueError, KeyError, TypeError):
        pass  # without the header, the gust axis ends at the largest gust
    table = cell_table(rows, (ax_x.name, ax_y.name), bins, max_gust)
    title = f"safe landings / landings (N = {table['n']})"
    if draw_envelope:
        with writing(paths["envelope"], "envelope figure"), \
                atomic_output(paths["envelope"]) as tmp:
            plot_cells(table, tmp, title)
    else:
        del paths["envelope"]
    with writing(paths["scatter"], "scatter figure"), atomic_output(paths["scatter"]) as tmp:
        plot_touchdown_scatter(rows, tmp, scatter_x)
    write_rows_csv(rows, paths["rows_csv"])
    write_cells_csv(table, paths["cells_csv"])
    if compare or any(_field(r, "input.deck.sea_state") is not None for r in rows):
        paths["deck_envelope"] = deck_envelope(
            [out, *compare], deck_envelope_path or out / f"{Path(DECK_ENVELOPE).stem}{fmt}", n=n)
    return {k: str(v) for k, v in paths.items()}
