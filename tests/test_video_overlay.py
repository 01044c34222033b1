"""The video's head-up text: drawn where it belongs, the verdict coloured by its meaning, view
labels and a divider when two views share the image; the frame itself is not modified."""

from __future__ import annotations

import numpy as np

from heli_mj.io.verdict import verdict_lines
from heli_mj.io.video.overlay import AMBER, GREEN, RED, WHITE, draw_hud, line_color

W, H = 320, 240
GREY = 90


def _frame(w=W):
    return np.full((H, w, 3), GREY, dtype=np.uint8)


def _changed(a, b):
    return np.any(a != b, axis=-1)


def _has(img, rgb, tol=12):
    return bool((np.abs(img.astype(int) - rgb).max(axis=-1) <= tol).any())


def test_flight_text_at_the_top_left_only():
    raw = _frame()
    out = draw_hud(raw, {"t": 3.25, "phase": "descent", "height": 1.5, "touchdown": None},
                   [("chase", (0, 0, W, H))])
    assert np.all(raw == GREY)  # a copy
    ch = _changed(out, raw)
    assert ch[: H // 4, : W // 2].any()
    assert not ch[H // 4:].any()  # nothing below the two lines of text
    assert _has(out, WHITE)


def test_touchdown_and_verdict_lines():
    safe = {"success": True, "safe": True, "touched_down": True, "t_touchdown": 18.81,
            "v_norm": 0.137, "v_par": 0.130, "s_e": 0.0063, "alpha_e_deg": 1.47}
    lines = verdict_lines(safe)
    assert lines[0] == "SAFE"
    out = draw_hud(_frame(), {"t": 20.0, "phase": "landed", "height": float("nan"),
                              "touchdown": 18.81, "verdict": lines},
                   [("chase", (0, 0, W, H))])
    ch = _changed(out, _frame())
    assert ch[H // 2:, : W // 2].any()  # the verdict sits at the bottom left
    assert _has(out, GREEN) and _has(out, (255, 220, 60))  # verdict green, touchdown yellow
    failed = draw_hud(_frame(), {"t": 20.0, "verdict": ["FAILED", "! crash"]},
                      [("chase", (0, 0, W, H))])
    assert _has(failed, RED) and not _has(failed, GREEN)


def test_line_colors():
    assert line_color(0, "SAFE") == GREEN
    assert line_color(0, "SUCCESS (not safe)") == AMBER
    for word in ("FAILED", "NO TOUCHDOWN", "WAVED OFF"):
        assert line_color(0, word) == RED
    assert line_color(3, "! tail_strike") == RED
    assert line_color(0, "max_error: 0.1") == WHITE  # another scenario's result


def test_two_views_are_labelled_and_divided():
    raw = _frame(2 * W)
    out = draw_hud(raw, {"t": 0.0}, [("chase", (0, 0, W, H)), ("wide", (W, 0, W, H))])
    ch = _changed(out, raw)
    assert ch[: H // 8, W - 60: W].any() and ch[: H // 8, 2 * W - 60:].any()  # labels
    assert np.all(out[H // 2, W] == 0) and np.all(out[H // 2, W // 2] == GREY)  # divider


def test_sensing_mode_is_a_line_under_the_height():
    """The sensing line (what the pilot flies on) is drawn below the height line, and
    `sensing_label` names the mode of a simulation's perception."""
    from types import SimpleNamespace

    from heli_mj.estimation.onboard import SensingConfig
    from heli_mj.io.video.overlay import sensing_label

    base = {"t": 3.25, "phase": "descent", "height": 1.5, "touchdown": None}
    vp = [("chase", (0, 0, W, H))]
    without = draw_hud(_frame(), base, vp)
    with_line = draw_hud(_frame(), dict(base, sensing="sensing realistic, vision model"), vp)
    extra = _changed(with_line, without)
    rows = np.nonzero(extra.any(axis=1))[0]
    assert rows.size and rows.min() > np.nonzero(_changed(without, _frame()).any(axis=1))[0].max()
    assert sensing_label(SimpleNamespace(perception=None)) == "sensing perfect"
    real = SimpleNamespace(perception=SimpleNamespace(cfg=SensingConfig(mode="realistic",
                                                                        vision="off")))
    assert sensing_label(real) == "sensing realistic, vision off"
