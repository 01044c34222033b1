#!/usr/bin/env python
"""Calibrate the tag camera's `model` mode against its `render` mode.

At each camera height over the tag (default 1, 2 and 4 m) the helicopter hovers over the pad
at `--frames` random poses: the camera's horizontal offset from the tag uniform in a disc of
radius `--offset` times the height, roll and pitch normal with `--tilt-deg` standard
deviation, yaw uniform, the deck level or tilted (`--deck-tilt-deg`, uniform in roll and
pitch). At every pose both modes measure the same truth: `render` renders the camera's image
of the scene and runs the AprilTag detector on it, `model` projects the tag's corners, adds
its corner noise (`--pixel-noise` at a tag 100 px across, growing as (100 px / size)^
`--size-exp`, the two ends of each edge correlated by `--edge-correlation`; defaults
VisionConfig's) and solves the pose. Errors: the
position error t_meas - t_true (camera frame) and the angle error, the rotation vector of
R_true^T R_meas (tag frame); reported as standard deviations (3-D: the square root of the
trace of the error covariance, and per axis), with the means, for the frames both modes
detected; the ratio model / render of each; and the detection rates.

    python tools/vision_calibration.py                   # 1 2 4 m, 200 frames each
    python tools/vision_calibration.py --frames 50 --json out.json
    python tools/vision_calibration.py --pixel-noise 0.04 0.05 0.06   # the best of three
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation


def _pose_error(value: np.ndarray, R_true: np.ndarray, t_true: np.ndarray):
    R_meas = Rotation.from_rotvec(value[3:]).as_matrix()
    return value[:3] - t_true, Rotation.from_matrix(R_true.T @ R_meas).as_rotvec()


def _stats(e: np.ndarray) -> dict:
    """3-D and per-axis standard deviations and the mean of errors e (n, 3)."""
    if len(e) < 2:
        return {"std": None, "std_axes": None, "mean": None}
    c = np.cov(e.T)
    return {"std": math.sqrt(float(np.trace(c))), "std_axes": np.sqrt(np.diag(c)).tolist(),
            "mean": e.mean(axis=0).tolist()}


def _poses(h: float, n: int, rng, offset: float, tilt_deg: float, deck_tilt_deg: float,
           cam_body: np.ndarray):
    """n random hover poses (position, R, deck) with the camera h over the tag."""
    from heli_mj.model.dynamics import rotation

    class Deck:
        def __init__(self, R):
            self.position, self.R = np.zeros(3), R

    out = []
    for _ in range(n):
        deck = Deck(rotation(np.radians([*rng.uniform(-deck_tilt_deg, deck_tilt_deg, 2), 0.0])))
        R = rotation(np.radians([rng.normal(0, tilt_deg), rng.normal(0, tilt_deg),
                                 rng.uniform(-180, 180)]))
        r, a = offset * h * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
        # the camera h over the tag (along the deck's normal), offset across it
        cam = deck.R @ np.array([r * math.cos(a), r * math.sin(a), -h])
        out.append((cam - R @ cam_body, R, deck))
    return out


def _measure_all(sensor, poses, cfg):
    """Errors (position (n, 3) m, angle (n, 3) rad; NaN rows where nothing was detected) and
    the mean time of a sample."""
    from heli_mj.sensing.vision import tag_in_camera

    ep, ea = np.full((len(poses), 3), np.nan), np.full((len(poses), 3), np.nan)
    t0 = time.perf_counter()
    for i, (p, R, deck) in enumerate(poses):
        m = sensor._measure(0.0, p, R, deck)
        if m is not None:
            R_ct, t_ct = tag_in_camera(p, R, deck, cfg.camera, cfg.tag)
            ep[i], ea[i] = _pose_error(m[0], R_ct, t_ct)
    return ep, ea, (time.perf_counter() - t0) / max(1, len(poses))


def _row(h, ep, ea, wall) -> dict:
    ok = ~np.isnan(ep[:, 0])
    return {"detected": float(ok.mean()), "position_m": _stats(ep[ok]),
            "angle_deg": _stats(np.degrees(ea[ok])), "ms_per_frame": wall * 1e3}


def calibrate(heights=(1.0, 2.0, 4.0), frames: int = 200, pixel_noises=(None,),
              offset: float = 0.1, tilt_deg: float = 3.0, deck_tilt_deg: float = 3.0,
              seed: int = 0, vision=None, size_exp: float | None = None,
              edge_correlations=(None,)) -> list[dict]:
    """Both modes at the same random hover poses (see the module docstring), the render
    once, the model at each of `pixel_noises` times `edge_correlations` (None: the
    config's): for each, per height, the error statistics of each and their ratios model /
    render, on the poses both detected. `vision`: the VisionConfig of both (default
    VisionConfig())."""
    from heli_mj.sensing.vision import TagCamera, VisionConfig
    from heli_mj.sensing.vision_render import RenderedTagCamera
    from heli_mj.sim.scene import Scene

    cfg = vision or VisionConfig()
    if size_exp is not None:
        cfg = replace(cfg, pixel_noise_size_exp=size_exp)
    rng = np.random.default_rng(seed)
    cam_body = np.asarray(cfg.camera.position_body, dtype=float)
    poses = {h: _poses(h, frames, rng, offset, tilt_deg, deck_tilt_deg, cam_body)
             for h in heights}
    render = RenderedTagCamera(cfg, Scene(), seed=seed)
    try:
        rendered = {h: _measure_all(render, poses[h], cfg) for h in heights}
    finally:
        render.close()
    results = []
    for sigma, rho in [(a, b) for a in pixel_noises for b in edge_correlations]:
        mcfg = cfg if sigma is None else replace(cfg, pixel_noise_px=float(sigma))
        if rho is not None:
            mcfg = replace(mcfg, edge_noise_correlation=float(rho))
        model = TagCamera(mcfg, seed=seed)
        out = {"pixel_noise_px": mcfg.pixel_noise_px,
               "pixel_noise_size_exp": mcfg.pixel_noise_size_exp,
               "edge_noise_correlation": mcfg.edge_noise_correlation, "frames": frames,
               "heights": []}
        for h in heights:
            rp, ra, rw = rendered[h]
            mp, ma, mw = _measure_all(model, poses[h], mcfg)
            both = ~np.isnan(rp[:, 0]) & ~np.isnan(mp[:, 0])
            row = {"height_m": h, "both_detected": int(both.sum()),
                   "render": _row(h, np.where(both[:, None], rp, np.nan),
                                  np.where(both[:, None], ra, np.nan), rw),
                   "model": _row(h, np.where(both[:, None], mp, np.nan),
                                 np.where(both[:, None], ma, np.nan), mw)}
            row["render"]["detected"] = float((~np.isnan(rp[:, 0])).mean())
            row["model"]["detected"] = float((~np.isnan(mp[:, 0])).mean())
            for q in ("position_m", "angle_deg"):
                sr, sm = row["render"][q]["std"], row["model"][q]["std"]
                row[f"{q}_ratio"] = None if not sr or sm is None else sm / sr
            out["heights"].append(row)
        results.append(out)
    return results


def worst_ratio(out: dict) -> float:
    """The largest |log| of the model / render ratios over heights and both errors, as a
    factor (1.25: all within 25 %)."""
    rs = [r[q] for r in out["heights"] for q in ("position_m_ratio", "angle_deg_ratio")]
    if any(x is None for x in rs):
        return math.inf
    return math.exp(max(abs(math.log(x)) for x in rs))


def table(out: dict) -> str:
    """The README table: standard deviations (3-D) of both modes and their ratios."""
    lines = [f"model corner noise {out['pixel_noise_px']:g} px at 100 px, size exponent "
             f"{out['pixel_noise_size_exp']:g}, edge correlation "
             f"{out['edge_noise_correlation']:g}; {out['frames']} poses a height",
             "| camera height | position std render / model (mm) | ratio | "
             "angle std render / model (deg) | ratio | detected render / model |",
             "|---|---|---|---|---|---|"]
    for r in out["heights"]:
        rp, mp = r["render"]["position_m"]["std"], r["model"]["position_m"]["std"]
        ra, ma = r["render"]["angle_deg"]["std"], r["model"]["angle_deg"]["std"]
        if rp is None or mp is None:
            lines.append(f"| {r['height_m']:g} m | - | - | - | - | "
                         f"{r['render']['detected']:.0%} / {r['model']['detected']:.0%} |")
            continue
        lines.append(f"| {r['height_m']:g} m | {rp * 1e3:.2f} / {mp * 1e3:.2f} | "
                     f"{r['position_m_ratio']:.2f} | {ra:.3f} / {ma:.3f} | "
                     f"{r['angle_deg_ratio']:.2f} | "
                     f"{r['render']['detected']:.0%} / {r['model']['detected']:.0%} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--heights", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    ap.add_argument("--frames", type=int, default=200, help="poses per height (>= 50)")
    ap.add_argument("--pixel-noise", type=float, nargs="+", default=None,
                    help="model mode's corner noise, px; several: one table each and the "
                         "best (default: VisionConfig's)")
    ap.add_argument("--size-exp", type=float, default=None,
                    help="exponent of the corner noise's growth as the tag shrinks "
                         "(default: VisionConfig's)")
    ap.add_argument("--edge-correlation", type=float, nargs="+", default=None,
                    help="correlation of an edge's end errors (default: VisionConfig's)")
    ap.add_argument("--offset", type=float, default=0.1,
                    help="horizontal offset radius, as a fraction of the height")
    ap.add_argument("--tilt-deg", type=float, default=3.0)
    ap.add_argument("--deck-tilt-deg", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    a = ap.parse_args()
    if a.frames < 50:
        ap.error(f"--frames {a.frames}: at least 50 poses a height")
    outs = calibrate(tuple(a.heights), a.frames, tuple(a.pixel_noise or (None,)), a.offset,
                     a.tilt_deg, a.deck_tilt_deg, a.seed, size_exp=a.size_exp,
                     edge_correlations=tuple(a.edge_correlation or (None,)))
    for out in outs:
        print(table(out))
        print(f"worst ratio {worst_ratio(out):.3f}\n")
    if len(outs) > 1:
        best = min(outs, key=worst_ratio)
        print(f"best: corner noise {best['pixel_noise_px']:g} px, edge correlation "
              f"{best['edge_noise_correlation']:g} (worst ratio {worst_ratio(best):.3f})")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(outs, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
