"""The video's head-up text: time, phase, height above the deck and the sensing mode (what
the pilot flies on: perfect, or realistic with its vision mode) at the top left, the
touchdown time under them, the verdict lines (from `heli_mj.io.verdict`) at the bottom left,
view names when two views share the image. Drawn with PIL onto the rendered pixels."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

WHITE = (255, 255, 255)
YELLOW = (255, 220, 60)
GREEN = (120, 255, 120)
AMBER = (255, 180, 60)
RED = (255, 110, 90)
# colour of the verdict's first line, by `heli_mj.io.verdict.verdict_word`
VERDICT_COLORS = {"SAFE": GREEN, "SUCCESS (not safe)": AMBER, "FAILED": RED,
                  "NO TOUCHDOWN": RED, "WAVED OFF": RED}


@lru_cache(maxsize=8)
def font(size: int, bold: bool = False):
    """DejaVu Sans Mono (matplotlib ships it) at `size` px, else PIL's default font."""
    from PIL import ImageFont

    try:
        import matplotlib

        name = "DejaVuSansMono-Bold.ttf" if bold else "DejaVuSansMono.ttf"
        return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts/ttf" / name), size)
    except Exception:  # noqa: BLE001 - any readable font will do
        try:
            return ImageFont.load_default(size=size)
        except TypeError:
            return ImageFont.load_default()


def line_color(i: int, line: str) -> tuple[int, int, int]:
    """Colour of verdict line i: the verdict word by its meaning, event flags red."""
    if i == 0 and line in VERDICT_COLORS:
        return VERDICT_COLORS[line]
    return RED if line.startswith("!") else WHITE


def sensing_label(sim) -> str:
    """The HUD's sensing line for a simulation: "sensing perfect" (the pilot reads the exact
    state) or "sensing realistic, vision <mode>" (its perception's `cfg`, an
    `heli_mj.estimation.onboard.SensingConfig`)."""
    cfg = getattr(getattr(sim, "perception", None), "cfg", None)
    if cfg is None or not getattr(cfg, "realistic", False):
        return "sensing perfect"
    return f"sensing realistic, vision {cfg.vision}"


def draw_hud(raw: np.ndarray, text: dict,
             viewports: list[tuple[str, tuple[int, int, int, int]]]) -> np.ndarray:
    """A copy of the frame `raw` (H, W, 3 uint8) with the text drawn on it.

    text: t (s), phase, height (m above the deck, NaN or None to leave out), sensing (the
    `sensing_label` line, or None), touchdown (its time, or None), verdict (list of lines, or
    None). viewports: (view name, (left, top, w, h))
    per view; with more than one, each is labelled and a line divides the first from the rest.
    """
    from PIL import Image, ImageDraw

    img = Image.fromarray(raw)
    dr = ImageDraw.Draw(img)
    _, (_, _, w0, h) = viewports[0]
    fs = max(10, round(h / 26))
    regular, bold = font(fs), font(fs, bold=True)
    kw = dict(stroke_width=max(1, fs // 8), stroke_fill=(0, 0, 0))
    x, y = fs // 2, fs // 3
    step = int(fs * 1.25)
    h_txt = text.get("height")
    lines = [f"t = {text['t']:6.2f} s   {text.get('phase', '')}"]
    if h_txt is not None and math.isfinite(h_txt):
        lines.append(f"height above deck {h_txt:6.2f} m")
    if text.get("sensing"):
        lines.append(str(text["sensing"]))
    for ln in lines:
        dr.text((x, y), ln, font=regular, fill=WHITE, **kw)
        y += step
    if text.get("touchdown") is not None:
        dr.text((x, y), f"TOUCHDOWN at {text['touchdown']:.2f} s", font=bold, fill=YELLOW, **kw)
    verdict = text.get("verdict")
    if verdict:
        yb = h - step * len(verdict) - fs // 2
        for i, ln in enumerate(verdict):
            dr.text((x, yb + i * step), ln, font=bold if i == 0 else regular,
                    fill=line_color(i, ln), **kw)
    if len(viewports) > 1:
        small = font(max(9, fs * 3 // 4))
        for view, (left, top, w, _) in viewports:
            dr.text((left + w - fs // 2, top + fs // 3), view, font=small, anchor="ra",
                    fill=WHITE, **kw)
        dr.line([(w0, 0), (w0, h)], fill=(0, 0, 0), width=2)
    return np.asarray(img)
