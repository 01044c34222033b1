"""The predicted-vs-actual deck panel of landing.png: the pad's heave and the deck's roll and
pitch as they were (from the `TraceSink`), against what the pilot's deck predictor said of them
one touchdown horizon before (with its +-2 sigma band), and the prediction each touchdown
attempt was chosen on (dashed, to its t_m).

`DeckPredictionRecorder` is the loop sink that keeps those predictions (it attaches itself to
the trace as `trace.deck_prediction`); `draw_deck_panel(ax, trace, recorder)` draws the panel
(`heli_mj.io.plots` shows it when the trace has a recorder with data: not on the oracle).
"""

from __future__ import annotations

import math

import numpy as np

RATE_HZ = 2.0


class DeckPredictionRecorder:
    """Loop sink: at `RATE_HZ`, the prediction for `horizon_s` ahead (heave, roll, pitch and
    their sigmas); after the run, the predictions the pilot's touchdown attempts were chosen
    on. `horizon_s` None: the landing's touchdown horizon."""

    rate_hz = RATE_HZ

    def __init__(self, trace=None, horizon_s: float | None = None):
        self.horizon_s = horizon_s
        self.t: list[float] = []  # times the predictions are for
        self.mean: list[np.ndarray] = []  # (heave up, roll, pitch)
        self.std: list[np.ndarray] = []
        self.committed: list = []  # DeckPrediction of each attempt
        self.predictor = ""
        self._feed = None
        self._pilot = None
        if trace is not None:
            trace.deck_prediction = self

    def start(self, sim) -> None:
        self._feed = getattr(sim, "deck_feed", None)
        self._pilot = getattr(sim, "pilot", None)
        if self.horizon_s is None:
            cfg = getattr(self._pilot, "cfg", None)
            self.horizon_s = float(getattr(cfg, "touchdown_s", 6.0))
        if self._feed is not None:
            self.predictor = self._feed.predictor.name

    def step(self, rec) -> None:
        feed = self._feed
        if feed is None or not feed.predictor.ready or feed.predictor.name == "oracle":
            return
        tt = rec.t + float(self.horizon_s)
        p = feed.predictor.predict(np.array([tt]))
        self.t.append(tt)
        self.mean.append(np.array([-p.position[0, 2], p.euler[0, 0], p.euler[0, 1]]))
        self.std.append(np.array([p.position_std[0, 2], p.euler_std[0, 0], p.euler_std[0, 1]]))

    def finish(self, result: dict) -> None:
        self.committed = list(getattr(self._pilot, "committed", []) or [])

    def close(self) -> None:
        pass

    def __len__(self) -> int:
        return len(self.t)


def draw_deck_panel(ax, trace, rec: DeckPredictionRecorder) -> None:
    """Heave (m, up) on the left axis, roll and pitch (deg) on the right: actual solid,
    predicted one horizon before dotted with its +-2 sigma band, each attempt's prediction
    dashed."""
    deg = 180.0 / math.pi
    t = trace.t
    heave = -trace.deck_pos[:, 2]
    eul = trace.deck_euler * deg
    ax2 = ax.twinx()
    cols = ("#8c564b", "#1f77b4", "#d62728")
    ax.plot(t, heave, color=cols[0], lw=1.5, label="heave (actual)")
    ax2.plot(t, eul[:, 0], color=cols[1], lw=1.3, label="roll (actual)")
    ax2.plot(t, eul[:, 1], color=cols[2], lw=1.3, label="pitch (actual)")
    if len(rec):
        tp = np.asarray(rec.t)
        m, s = np.asarray(rec.mean), np.asarray(rec.std)
        keep = tp <= t[-1]
        tp, m, s = tp[keep], m[keep], s[keep]
        lab = f"{rec.predictor}, {rec.horizon_s:g} s before"
        ax.plot(tp, m[:, 0], color=cols[0], ls=":", lw=1.4, label=f"heave ({lab})")
        ax.fill_between(tp, m[:, 0] - 2 * s[:, 0], m[:, 0] + 2 * s[:, 0], color=cols[0],
                        alpha=0.15, lw=0)
        for k, c in ((1, cols[1]), (2, cols[2])):
            ax2.plot(tp, m[:, k] * deg, color=c, ls=":", lw=1.2)
            ax2.fill_between(tp, (m[:, k] - 2 * s[:, k]) * deg, (m[:, k] + 2 * s[:, k]) * deg,
                             color=c, alpha=0.12, lw=0)
    for n, p in enumerate(rec.committed):
        sel = p.times <= t[-1]
        if not sel.any():
            continue
        tc = p.times[sel]
        ax.plot(tc, -p.position[sel, 2], color="k", ls="--", lw=1.0,
                label="attempts' predictions" if n == 0 else None)
        ax.axvline(tc[-1], color="k", ls=":", lw=0.8)
        for k, c in ((0, cols[1]), (1, cols[2])):
            ax2.plot(tc, p.euler[sel, k] * deg, color=c, ls="--", lw=0.9)
    ax.set_ylabel("heave up (m)")
    ax2.set_ylabel("roll, pitch (deg)")
    ax.set_xlabel("time (s)")
    # two lines: on one, the title ran over the next panel's
    ax.set_title("deck: actual (solid), predicted one touchdown horizon before\n"
                 "(dotted, band +-2 sigma), each attempt's prediction to its t_m (dashed)",
                 fontsize=10, loc="left")
    ax.grid(True, alpha=0.35)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8, ncol=3, framealpha=0.7)
