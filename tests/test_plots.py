"""TraceSink arrays and the Fig. 7.1 / 7.2 summary PNG."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from _sink_helpers import Recorder, make_sim
from PIL import Image

from heli_mj import HeliMjError
from heli_mj.io.plots import plot_run
from heli_mj.io.trace import TraceSink
from heli_mj.sim.loop import run_with_sinks

DURATION = 2.0


@pytest.fixture(scope="module")
def traced():
    tr = TraceSink(rate_hz=100.0)
    rec = Recorder()
    sim, judge, make_result = make_sim([tr, rec], plan=True)
    result = run_with_sinks(sim, DURATION, make_result)
    return tr, rec, judge, result


def test_trace_is_decimated_by_simulated_time(traced):
    tr, rec, _, _ = traced
    assert abs(len(tr) - DURATION * tr.rate_hz) <= 1
    np.testing.assert_allclose(np.diff(tr.t), 0.01, atol=1e-9)
    assert tr.x.shape == (len(tr), 12) and tr.u.shape == (len(tr), 4)
    # every kept row is the step's own record
    t_all = np.array(rec.t)
    idx = np.searchsorted(t_all, tr.t - 1e-12)
    np.testing.assert_array_equal(tr.x, np.array(rec.x)[idx])
    assert tr.phase[0] == "hover" and tr.phase[-1] == "drop"


def test_trace_keeps_events_plans_and_result(traced):
    tr, _, judge, result = traced
    assert tr.touchdown_t == pytest.approx(judge.t)
    assert ("touchdown" in [e for _, e in tr.events])
    assert len(tr.plans) == 1 and tr.plans[0][2].shape == (21, 3)
    assert tr.result == result
    # before the drop the rotors hold the trim; after it they are off
    assert np.all(tr.u[tr.t < 0.79, 2] > 70) and np.all(tr.u[tr.t > 0.81] == 0)
    # deck-relative speeds: the helicopter closes on the deck at touchdown
    i = np.searchsorted(tr.t, judge.t)
    assert tr.v_normal[i - 1] > 2.0 and tr.height[i - 1] < 0.1


def test_plot_run_writes_a_png(traced, tmp_path):
    tr, _, _, _ = traced
    out = plot_run(tr, tmp_path / "run.png", plan=(tr.plans[0][1], tr.plans[0][2]))
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 900 and img.shape[1] > 1200
    assert img.std() > 20  # not blank
    assert out.stat().st_size > 50_000


def test_plot_run_errors_are_one_line(tmp_path):
    with pytest.raises(HeliMjError, match="empty"):
        plot_run(TraceSink(), tmp_path / "x.png")
    with pytest.raises(HeliMjError, match="does not exist"):
        plot_run(TraceSink(), tmp_path / "missing" / "x.png")
    with pytest.raises(HeliMjError):
        TraceSink(rate_hz=0)


# -- the landing figure: panels, deck motion, limits at touchdown, phase names ----------------
@pytest.fixture(scope="module")
def landing():
    """The default landing (thesis deck eq. 6.1, dt_pf = 0), traced at 100 Hz."""
    from heli_mj.missions.landing import LandingConfig, fly, plan_for_plot

    tr = TraceSink()
    r, pilot = fly(LandingConfig(), sinks=[tr])
    return tr, r, plan_for_plot(pilot)


def _axes_by_title(fig):
    return {ax.get_title(loc="left"): ax for ax in fig.axes if ax.get_title(loc="left")}


def test_landing_figure_panels_and_deck_motion(landing, tmp_path):
    from heli_mj.io.plots import default_panels, run_figure

    tr, r, plan = landing
    fig = run_figure(tr, plan)
    titles = _axes_by_title(fig)
    shown = [p.title for p in default_panels(plan) if p.shown(tr)]
    # every default panel with its data is shown (the oracle's landing has no deck prediction
    # panel; the force panel retitles itself)
    assert "deck: actual and predicted" not in shown
    assert len([t for t in titles if not t.startswith("skid contact")]) == len(shown) - 1
    deck = titles["deck motion at the pad (heave from its mean; roll, pitch)"]
    heave = deck.get_lines()[0]
    np.testing.assert_allclose(heave.get_ydata(), -(tr.deck_pos[:, 2] - tr.deck_mean[2]))
    np.testing.assert_array_equal(tr.deck_mean, np.zeros(3))  # eq. 6.1's mean pad position
    twin = [ax for ax in fig.axes if ax is not deck and ax.bbox.bounds == deck.bbox.bounds]
    roll, pitch = twin[0].get_lines()
    np.testing.assert_allclose(roll.get_ydata(), np.degrees(tr.deck_euler[:, 0]))
    np.testing.assert_allclose(pitch.get_ydata(), np.degrees(tr.deck_euler[:, 1]))
    # the tilt the skids met is named at touchdown
    tilt_td = np.degrees(np.arccos(-np.interp(r["t_touchdown"], tr.t, tr.deck_normal[:, 2])))
    labels = deck.get_legend_handles_labels()[1]
    assert f"touchdown: tilt {tilt_td:.1f} deg" in labels
    out = plot_run(tr, tmp_path / "landing.png", plan=plan)
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[1] == 1600 and img.shape[0] > 1200 and img.std() > 20


def test_limits_are_marked_only_at_touchdown(landing):
    from matplotlib.collections import LineCollection

    from heli_mj.io.plots import run_figure

    tr, r, plan = landing
    fig = run_figure(tr, plan)
    titles = _axes_by_title(fig)
    span = tr.t[-1] - tr.t[0]
    td = r["t_touchdown"]
    for title, key, limit in (("speed normal to the deck (+ closing)", "v_norm", 0.47),
                              ("speed parallel to the deck", "v_par", 0.4)):
        ax = titles[title]
        # no line at the limit across the flight ...
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata(), dtype=float)
            assert not (len(y) == 2 and np.allclose(y, limit)), title
        # ... a short bar at the limit around touchdown, and the judge's figure there
        bars = [c for c in ax.collections if isinstance(c, LineCollection)]
        (seg,) = bars[0].get_segments()
        assert np.allclose(seg[:, 1], limit) and seg[0, 0] < td < seg[1, 0]
        assert seg[1, 0] - seg[0, 0] <= 0.1 * span
        marks = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 1]
        assert marks[0].get_xdata()[0] == td and marks[0].get_ydata()[0] == r[key]
    bars = titles["touchdown figures against the limits (sec. 7.1 / 6.1)"].patches
    np.testing.assert_allclose([b.get_width() for b in bars],
                               [r["v_norm"] / 0.47, r["v_par"] / 0.4, r["s_e"] / 0.2,
                                r["alpha_e_deg"] / 10.0])


def test_contact_force_and_phase_names(landing):
    from heli_mj.io.plots import run_figure

    tr, r, plan = landing
    fig = run_figure(tr, plan)
    (force,) = [ax for ax in fig.axes if ax.get_title(loc="left").startswith("skid contact")]
    assert f"({r['t_first_contact']:.3f} s)" in force.get_title(loc="left")
    assert force.get_xlim()[0] == pytest.approx(r["t_first_contact"] - 0.3)
    labels = force.get_legend_handles_labels()[1]
    assert f"peak {r['max_normal_force']:.0f} N (judge, every physics step)" in labels
    # the judge's 1 ms peak is above anything the 100 Hz trace saw
    assert r["max_normal_force"] >= tr.contact_force.max()
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:4] == ["phase: approach", "phase: hover", "phase: descent",
                          "phase: settle (rotor cut)"]
    assert legend[4] == f"touchdown {r['t_touchdown']:.2f} s"
    assert set(tr.phase) == {"approach", "hover", "touchdown", "settle"}


def test_a_panel_is_a_function_shown_only_with_its_data(traced, tmp_path):
    from heli_mj.io.plots import Panel, default_panels, run_figure

    tr, _, _, _ = traced
    seen = []

    def mine(ax, trace):
        seen.append(trace)
        ax.plot(trace.t, trace.height)

    panels = [*default_panels(), Panel("mine", mine),
              Panel("estimation error", mine, shown=lambda trace: hasattr(trace, "x_est"))]
    fig = run_figure(tr, panels=panels)
    titles = _axes_by_title(fig)
    assert "mine" in titles and "estimation error" not in titles and seen == [tr]
    n_shown = sum(p.shown(tr) for p in default_panels())
    assert len(titles) == n_shown + 1
    # a run without the judge's figures has no touchdown-figure panel
    bare = copy.copy(tr)
    bare.result = None
    titles = _axes_by_title(run_figure(bare))
    assert "touchdown figures against the limits (sec. 7.1 / 6.1)" not in titles
    assert len(titles) == n_shown - 1
    one = run_figure(tr, panels=[Panel("mine", mine)])
    assert len([a for a in one.axes if a.get_visible()]) == 1
    for suffix, magic in ((".pdf", b"%PDF"), (".svg", b"<?xml")):
        out = plot_run(tr, tmp_path / f"run{suffix}", panels=[Panel("mine", mine)])
        assert out.read_bytes()[:5].startswith(magic)
    with pytest.raises(HeliMjError, match="none of the panels"):
        run_figure(tr, panels=[Panel("never", mine, shown=lambda trace: False)])


def test_trace_keeps_the_deck_mean_the_heave_is_measured_from():
    class Deck:
        mean_position = (-20.0, 0.0, 0.5)  # e.g. a sea-state pad aft of the ship's centre

    class Sim:
        config = {"seed": 1}
        deck = Deck()

    tr = TraceSink()
    tr.start(Sim())
    np.testing.assert_array_equal(tr.deck_mean, [-20.0, 0.0, 0.5])
    assert tr.config == {"seed": 1}
    bare = TraceSink()
    bare.start(object())  # a deck without a mean: heave from the origin
    np.testing.assert_array_equal(bare.deck_mean, np.zeros(3))
