"""MCAP topics of realistic sensing: every sensor reading as it arrived, the estimate with its
spreads, and the estimation error (`schemas` SENSOR_*, ESTIMATE, ESTIMATE_ERROR).

`SensingTopics.start(perception)` taps an `heli_mj.estimation.onboard.Onboard` (its `taps`):
after each tick's perception it gets that tick's arrived readings and ship-link messages, the
observation the pilot was handed and the true state. Each reading goes out on its sensor's
topic at its own rate, logged at its arrival time, with its time of validity in `t`; the
estimate and its error are logged at the sink's rate. Readings in the thesis's frames (NED,
body FRD, Euler ZYX), SI units, rad.
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj.io.mcap import schemas as fs
from heli_mj.io.mcap.scene import ned, vec
from heli_mj.serde import dumps

SENSOR_TOPICS = {
    "imu": ("/sensors/imu", fs.SENSOR_IMU),
    "gnss": ("/sensors/gnss", fs.SENSOR_GNSS),
    "rtk": ("/sensors/rtk", fs.SENSOR_RTK),
    "heading": ("/sensors/heading", fs.SENSOR_HEADING),
    "altimeter": ("/sensors/altimeter", fs.SENSOR_ALTIMETER),
    "skids": ("/sensors/skids", fs.SENSOR_SKIDS),
    "vision": ("/sensors/tag", fs.SENSOR_TAG),
    "ship": ("/sensors/ship", fs.SENSOR_SHIP),
}
TOPICS = {topic: schema for topic, schema in SENSOR_TOPICS.values()}
TOPICS.update({"/estimate": fs.ESTIMATE, "/estimate_error": fs.ESTIMATE_ERROR})


def _xyz(v) -> dict:
    return vec(v)


def _euler(e) -> dict:
    return {"phi": float(e[0]), "theta": float(e[1]), "psi": float(e[2])}


def _rates(w) -> dict:
    return {"p": float(w[0]), "q": float(w[1]), "r": float(w[2])}


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def reading_message(m, skid_names=("skid_left", "skid_right")) -> dict:
    """The JSON message of one `Measurement` (by its kind)."""
    v = m.value
    msg = {"t": float(m.t_valid), "t_arrival": float(m.t_arrival)}
    k = m.kind
    if k == "imu":  # the most frequent reading: its six floats converted in one call
        g0, g1, g2, a0, a1, a2 = v.tolist()
        msg["gyro"] = {"x": g0, "y": g1, "z": g2}
        msg["accel"] = {"x": a0, "y": a1, "z": a2}
    elif k == "gnss":
        msg.update(position=ned(v[0:3]), velocity=ned(v[3:6]))
    elif k == "rtk":
        msg.update(baseline=ned(v))
    elif k == "heading":
        msg.update(psi=float(v[0]))
    elif k == "altimeter":
        msg.update(range=float(v[0]))
    elif k == "skids":
        loaded = [bool(b) for b in v]
        msg.update(loaded=dict(zip(skid_names, loaded, strict=True)), any=any(loaded))
    elif k == "vision":
        sig = (np.sqrt(np.diag(m.covariance)[0:3]) if m.covariance is not None
               else np.full(3, math.nan))
        msg.update(position=_xyz(v[0:3]), rotation=_xyz(v[3:6]), sigma_position=_xyz(sig))
    return msg


def ship_message(s) -> dict:
    """The JSON message of one `ShipLinkMessage`."""
    return {"t": float(s.t_valid), "t_arrival": float(s.t_arrival), "position": ned(s.position),
            "euler": _euler(s.euler), "velocity": ned(s.velocity), "omega": _rates(s.omega)}


def estimate_message(t: float, obs, estimate) -> dict:
    """The JSON message of the observation's estimate, its 1-sigma spreads and the biases."""
    x = obs.x
    sd = np.sqrt(np.maximum(np.diag(obs.P), 0.0))
    return {"t": t, "s": ned(x[0:3]), "v": ned(x[3:6]), "euler": _euler(x[6:9]),
            "omega": _rates(x[9:12]),
            "sigma": {"s": ned(sd[0:3]), "v": ned(sd[3:6]), "euler": _euler(sd[6:9]),
                      "omega": _rates(sd[9:12])},
            "gyro_bias": _xyz(estimate.gyro_bias), "accel_bias": _xyz(estimate.accel_bias)}


def error_message(t: float, obs, x_true: np.ndarray) -> dict:
    """The JSON message of the estimation error (estimate minus truth) and its NEES over
    (s, v, Theta) with the 12-state covariance."""
    e = np.asarray(obs.x, dtype=float) - np.asarray(x_true, dtype=float)
    e[6:9] = _wrap(e[6:9])
    try:
        nees = float(e[0:9] @ np.linalg.solve(obs.P[0:9, 0:9], e[0:9]))
    except np.linalg.LinAlgError:
        nees = math.nan
    return {"t": t, "s": ned(e[0:3]), "v": ned(e[3:6]), "euler": _euler(e[6:9]),
            "omega": _rates(e[9:12]), "nees": nees}


class SensingTopics:
    """Writes the sensing topics through `put(topic, t_ns, data)`, the estimate and its error
    at `rate_hz` (by simulated time)."""

    def __init__(self, put, rate_hz: float, ns):
        self._put, self.rate_hz, self._ns = put, float(rate_hz), ns
        self._k = 0
        self._onboard = None
        self._skids = ("skid_left", "skid_right")

    def start(self, onboard) -> None:
        """Tap `onboard` (an Onboard: `taps`, `estimate`, `skids.config.names`)."""
        self._onboard = onboard
        sk = getattr(onboard, "skids", None)
        if sk is not None:
            self._skids = tuple(sk.config.names)
        onboard.taps.append(self.on_tick)

    def stop(self) -> None:
        ob = self._onboard
        if ob is not None and self.on_tick in ob.taps:
            ob.taps.remove(self.on_tick)
        self._onboard = None

    def on_tick(self, t: float, ms, ship, obs, x_true) -> None:
        put, ns = self._put, self._ns
        for m in ms:
            topic = SENSOR_TOPICS.get(m.kind)
            if topic is not None:
                put(topic[0], ns(m.t_arrival), dumps(reading_message(m, self._skids)))
        for s in ship:
            put("/sensors/ship", ns(s.t_arrival), dumps(ship_message(s)))
        if t * self.rate_hz + 1e-6 < self._k:
            return
        self._k = math.floor(t * self.rate_hz + 1e-6) + 1
        t_ns = ns(t)
        put("/estimate", t_ns, dumps(estimate_message(t, obs, self._onboard.estimate)))
        put("/estimate_error", t_ns, dumps(error_message(t, obs, x_true)))
