"""The deck's heave seen from the helicopter: the pilot's own relative readings (laser
altimeter range, tag pose from the camera) turned into measurements of the pad's height, for
the deck predictor beside the ship data link.

A predictor fed by the ship data link alone is noise-limited (the link's heave is good to
~5 cm a sample; the ar predictor's forecasts to about a centimetre), and at touchdown a
centimetre of heave is tens of milliseconds of contact timing on a deck that rolls and pitches
at its level moment. The helicopter measures the deck relative to itself far better: the tag
pose to about a millimetre at a metre or two, the altimeter to 2.5 cm a sample at 50 Hz.

`RelativeDeckReadings.heave` gives, for each reading new since the last call, a residual
rho, measured minus predicted from the helicopter's estimate (as it was at the reading's time
of validity) and a predicted deck: how far the true pad lies below the predicted one along
the deck normal N_pf, so the pad's NED z is the predicted one minus rho N_pf,z:

- altimeter: rho = h_measured - h_predicted, the lowest skid point's clearance along N_pf from
  the range (`skid_clearance_from_range`) and from the estimated pose against the predicted
  plane (`skid_clearance`); its variance the range's;
- vision: the tag position measured in the camera frame minus the one predicted
  (`tag_in_camera`), turned to NED; rho = -N_pf . (measured - predicted); its variance the
  pose covariance's along N_pf.

A residual beyond `gate_sigma` sigmas (the prediction's heave sigma and the reading's) is not
used (a beam that missed the deck, a wrong detection). The pad height so measured carries the
estimate's own height error: a predictor fed it predicts the deck relative to the
helicopter's estimate, which is what a touchdown needs.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from heli_mj._jit import njit
from heli_mj.estimation.deck.base import _all_f64, _nan_to_num, _zero_nan
from heli_mj.model.dynamics import rotation
from heli_mj.model.geometry import skid_clearance
from heli_mj.sensing.altimeter import skid_clearance_from_range
from heli_mj.sensing.vision import R_BODY_CAM, tag_in_camera
from heli_mj.world.deck import DeckState, deck_state

HISTORY_S = 0.5  # s of estimates kept, beyond the sensors' latencies


@dataclass(frozen=True)
class HeaveMeasurement:
    """The pad's NED z measured through a relative reading at `t_valid` (m), its variance
    (m^2) and the predicted heave rate then (m/s), for moving it within a predictor's bin."""

    t_valid: float
    z: float
    var: float
    z_rate: float
    kind: str


class RelativeDeckReadings:
    """Pad heights from the pilot's altimeter and tag readings (see the module docstring).
    `altimeter_body` is the beam's origin (FRD, m); `vision` the camera's `VisionConfig`
    (None: no camera)."""

    def __init__(self, altimeter_body=(0.0, 0.0, 0.1), vision=None, gate_sigma: float = 5.0,
                 min_std: float = 0.001):
        self.altimeter_body = np.asarray(altimeter_body, dtype=float)
        self.vision = vision
        self.gate_sigma = float(gate_sigma)
        self.min_std = float(min_std)  # floor on a reading's standard deviation (model error)
        self.used = {"altimeter": 0, "vision": 0}
        self.rejected = 0
        self._last: dict[str, float] = {}  # time of validity of the last reading taken, by kind
        self._history: deque[tuple[float, np.ndarray]] = deque()  # (t, estimate), newest last

    def heave(self, t: float, x: np.ndarray, readings, deck_at,
              P: np.ndarray | None = None) -> list[HeaveMeasurement]:
        """The pad heights from the readings new since the last call. x: the pilot's 12-state
        estimate at t (kept, for later readings' times of validity); readings: the latest
        `Measurement` by kind; deck_at(t) -> (predicted `DeckState`, its heave sigma (m));
        P: the estimate's covariance (12 x 12), a function returning it (called only when a
        new reading needs it, once), or None: its position's spread along the deck normal is
        added to each height's variance (the height is measured from the estimate)."""
        hist = self._history
        hist.append((float(t), np.array(x, dtype=float)))
        while len(hist) > 1 and hist[0][0] < t - HISTORY_S:
            hist.popleft()
        out = []
        for kind in ("altimeter", "vision"):
            m = readings.get(kind)
            if m is None or self._last.get(kind) == m.t_valid:
                continue
            self._last[kind] = m.t_valid
            if kind == "vision" and self.vision is None:
                continue
            ds, sigma = deck_at(float(m.t_valid))
            xv = self._estimate_at(float(m.t_valid))
            res = (self._altimeter(m, xv, ds) if kind == "altimeter"
                   else self._vision(m, xv, ds))
            if res is None:
                continue
            rho, var = res
            if P is not None:
                if callable(P):
                    P = P()
                n = ds.normal_up
                var += float(n @ np.asarray(P)[0:3, 0:3] @ n)
            var = max(var, self.min_std**2)
            if abs(rho) > self.gate_sigma * math.sqrt(sigma**2 + var):
                self.rejected += 1
                continue
            nz = float(ds.normal_up[2])
            self.used[kind] += 1
            out.append(HeaveMeasurement(float(m.t_valid), float(ds.position[2]) - rho * nz,
                                        var * nz * nz, float(ds.velocity[2]), kind))
        return out

    def _estimate_at(self, tv: float) -> np.ndarray:
        """The estimate the pilot had at the reading's time of validity: the newest one kept
        from at or before tv, carried to tv along its velocity and rates (a latency of tens
        of milliseconds turns the camera by a few hundredths of a radian while the tag lies a
        metre or more aside: centimetres of residual otherwise)."""
        tk, xk = self._history[0]
        for tj, xj in reversed(self._history):
            if tj <= tv + 1e-9:
                tk, xk = tj, xj
                break
        h = tv - tk
        if h == 0.0:
            return xk
        x = xk.copy()
        x[0:3] += xk[3:6] * h
        x[6:9] += xk[9:12] * h  # (small steps: body rates as Euler rates)
        return x

    def _altimeter(self, m, x, ds: DeckState):
        r = float(m.value[0])
        if not math.isfinite(r):
            return None
        n = ds.normal_up
        R = rotation(np.asarray(x[6:9], dtype=float))
        h_meas = skid_clearance_from_range(r, R, n, self.altimeter_body)
        h_pred = skid_clearance(x[0:3], x[6:9], ds.position, n)
        var = float(m.covariance[0, 0]) if m.covariance is not None else 0.025**2
        return h_meas - h_pred, var

    def _vision(self, m, x, ds: DeckState):
        vc = self.vision
        R = rotation(np.asarray(x[6:9], dtype=float))
        _, t_pred = tag_in_camera(x[0:3], R, ds, vc.camera, vc.tag)
        R_nc = R @ R_BODY_CAM
        d_ned = R_nc @ (np.asarray(m.value[0:3], dtype=float) - t_pred)
        n = ds.normal_up
        rho = -float(n @ d_ned)
        if m.covariance is None:
            return None
        u = R_nc.T @ n  # N_pf in the camera frame
        var = float(u @ np.asarray(m.covariance)[0:3, 0:3] @ u)
        return rho, var


def planned_deck_state(deck, t: float) -> DeckState:
    """The deck state a plan was built on at time t: for a frozen forecast (`DeckForecast`),
    a second-order Taylor step from its nearest grid time (its states off the grid would be
    asked of the predictor as it is now, not as it was); any other deck is asked directly.
    A forecast keeps the last state asked of it (the same object for the same t: not to be
    modified)."""
    pred = getattr(deck, "prediction", None)
    if pred is None or len(pred) == 0:
        return deck.state(float(t))
    key = float(t).hex()
    memo = getattr(deck, "_taylor", None)
    if memo is not None and memo[0] == key:
        return memo[1]
    times = pred.times
    # np.clip(np.searchsorted(times, t), 1, len(times) - 1), the clip in ints
    i = min(max(int(np.searchsorted(times, t)), 1), len(times) - 1) if len(times) > 1 else 0
    if len(times) > 1 and abs(times[i - 1] - t) < abs(times[i] - t):
        i -= 1
    h = float(t) - float(times[i])
    arrays = (pred.position, pred.euler, pred.velocity, pred.euler_rate, pred.acceleration,
              pred.euler_acc)
    if _all_f64(*arrays):  # one compiled call
        r = _taylor_rows(int(i), h, *arrays)
        ds = deck_state(t=float(t), position=r[0], euler=r[1], velocity=r[2],
                        euler_rate=r[3], acceleration=r[4], euler_acc=r[5])
    else:  # the numpy form (other dtypes kept as numpy keeps them)
        acc = _zero_nan(pred.acceleration[i])  # np.nan_to_num's copy
        eacc = _zero_nan(pred.euler_acc[i])
        ds = deck_state(
            t=float(t), position=pred.position[i] + pred.velocity[i] * h + 0.5 * acc * h * h,
            euler=pred.euler[i] + pred.euler_rate[i] * h + 0.5 * eacc * h * h,
            velocity=pred.velocity[i] + acc * h, euler_rate=pred.euler_rate[i] + eacc * h,
            acceleration=acc, euler_acc=eacc)
    if hasattr(deck, "_taylor"):
        deck._taylor = (key, ds)
    return ds


@njit(cache=True)
def _taylor_rows(i, h, position, euler, velocity, euler_rate, acc, euler_acc):
    """`planned_deck_state`'s second-order step h from row i of a prediction's arrays, as
    (6, 3) rows: pose p + v h + 0.5 a h h, rate v + a h, acceleration a (a through
    `_nan_to_num`), elementwise in numpy's order."""
    out = np.empty((6, 3))
    for j in range(3):
        a = _nan_to_num(acc[i, j])
        ea = _nan_to_num(euler_acc[i, j])
        out[0, j] = position[i, j] + velocity[i, j] * h + 0.5 * a * h * h
        out[1, j] = euler[i, j] + euler_rate[i, j] * h + 0.5 * ea * h * h
        out[2, j] = velocity[i, j] + a * h
        out[3, j] = euler_rate[i, j] + ea * h
        out[4, j] = a
        out[5, j] = ea
    return out
