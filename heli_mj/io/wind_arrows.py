"""The wind-arrow field of a run in the air (`--wind-arrows`): the mean air round the landing
spot (the wind over deck reshaped by the ship's airwake, `heli_mj.sim.air.AirLoop.mean_field`;
the turbulence, a process in time at the rotor hub and the centre of gravity, is not drawn),
as arrows on a grid about the spot, for the video (`heli_mj.io.video.sink.VideoSink`) and the
MCAP scene (`heli_mj.io.mcap.sink.McapSink`). Each arrow starts at its grid point and is
`SECONDS` times its air velocity long (2 m for 10 m/s). Positions in MuJoCo's z-up world."""

from __future__ import annotations

import numpy as np

from heli_mj.sim import frames

# the grid about the spot (NED offsets, m): 5 x 5 points 2 m apart, 1 m and 3 m above the deck
_XY = np.arange(-4.0, 4.01, 2.0)
_HEIGHTS = (1.0, 3.0)
SECONDS = 0.2  # arrow length per m/s
RGBA = (0.2, 0.55, 1.0, 0.8)


def grid_points(spot_ned: np.ndarray) -> np.ndarray:
    """(50, 3) NED points of the grid about the spot."""
    spot = np.asarray(spot_ned, dtype=float)
    return np.array([spot + (x, y, -h) for h in _HEIGHTS for x in _XY for y in _XY])


def wind_arrows(sim) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(start, end)] in MuJoCo world coordinates, one per grid point with air moving there;
    none for a run without air (the thesis's still air, or no wind over deck)."""
    air = getattr(sim, "air", None)
    if air is None or air.air.wind_over_deck <= 0.0:
        return []
    pts = grid_points(air.spot)
    v = air.mean_field(pts)
    out = []
    for p, w in zip(pts, v, strict=True):
        if float(np.linalg.norm(w)) < 1e-6:
            continue
        a = frames.vec_to_mj(p)
        out.append((a, a + SECONDS * frames.vec_to_mj(w)))
    return out
