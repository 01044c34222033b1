"""/deck_prediction in the MCAP log: what the pilot's deck predictor expects of the landing pad.

Each message (at `RATE_HZ`) carries the prediction made from the measurements received by then:
the pad's predicted position, Euler angles and heave rate at `HORIZONS_S` ahead with their
standard deviations, and the prediction error of the message one horizon back now that its
time has come (truth minus what was predicted, for the pad's heave, roll and pitch). The
predicted pad path over the next `PATH_S` seconds is drawn in /scene as a line (entity
"deck_prediction"), so Foxglove's 3D panel shows where the pilot thinks the deck is going.
Nothing is logged while the predictor warms up, or for a run without a deck feed.
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj.io.mcap import schemas as fs
from heli_mj.io.mcap.scene import WORLD, entity, line_strip
from heli_mj.serde import dumps
from heli_mj.sim import frames

RATE_HZ = 2.0
HORIZONS_S = (1.0, 2.0, 3.0, 5.0, 8.0)
PATH_S = 10.0
PATH_STEP_S = 0.1

_SERIES = fs._arr(fs.NUM)
SCHEMA = fs._obj("heli_mj.DeckPrediction", {
    "t": fs._num("time of the prediction (s)"),
    "t_valid": fs._num("time of validity of the newest measurement it used (s)"),
    "predictor": fs.STR,
    "horizons_s": _SERIES,
    "s": fs._obj(None, {"n": _SERIES, "e": _SERIES, "d": _SERIES},
                 desc="predicted pad position NED (m) at t + horizons"),
    "euler": fs._obj(None, {"phi": _SERIES, "theta": _SERIES, "psi": _SERIES},
                     desc="predicted deck Euler angles (rad)"),
    "heave_rate": _SERIES,
    "sigma": fs._obj(None, {k: _SERIES for k in ("n", "e", "d", "phi", "theta", "psi",
                                                 "heave_rate")},
                     desc="standard deviations of the above"),
    "error": fs._obj(None, {
        "horizon_s": fs._num("how long before the prediction was made (s)"),
        "d": fs._num("pad down position, truth minus prediction (m)"),
        "phi": fs._num("deck roll, truth minus prediction (rad)"),
        "theta": fs._num("deck pitch, truth minus prediction (rad)")},
        desc="truth minus the prediction made one horizon ago for now (m, rad)"),
}, desc="The pilot's deck prediction (the deck predictor fed the ship data link): the pad's "
        "position NED (m), the deck's Euler ZYX angles (rad) and heave rate (m/s, up) at "
        "t + horizons_s (s), their standard deviations, and the error of an earlier prediction")
SCHEMA["required"] = [k for k in SCHEMA["required"] if k != "error"]  # once one is due
TOPIC = "/deck_prediction"
ERROR_HORIZON_S = 3.0


class DeckPredictionLog:
    """Builds the /deck_prediction messages and the /scene line of a run's deck feed
    (`sim.deck_feed`); `due(t)` says when the next one is due."""

    def __init__(self, sim):
        self.feed = getattr(sim, "deck_feed", None)
        self.deck = getattr(sim, "deck", None)
        self._k = 0
        self._past: dict[int, np.ndarray] = {}  # tick index -> predicted (d, phi, theta)

    def due(self, t: float) -> bool:
        return self.feed is not None and t * RATE_HZ + 1e-6 >= self._k

    def messages(self, t: float, t_ns: int) -> list[tuple[str, bytes]]:
        """[(topic, payload)] for time t: /deck_prediction and the /scene line."""
        self._k = math.floor(t * RATE_HZ + 1e-6) + 1
        pred_obj = self.feed.predictor if self.feed is not None else None
        if pred_obj is None or not pred_obj.ready:
            return []
        h = np.asarray(HORIZONS_S)
        path_t = t + np.arange(0.0, PATH_S + 1e-9, PATH_STEP_S)
        pred = pred_obj.predict(np.concatenate([t + h, path_t, [t + ERROR_HORIZON_S]]))
        n = len(h)
        pos, eul = pred.position[:n], pred.euler[:n]
        ps, es = pred.position_std[:n], pred.euler_std[:n]
        msg = {
            "t": t, "t_valid": float(pred.t_valid), "predictor": pred_obj.name,
            "horizons_s": h.tolist(),
            "s": {"n": pos[:, 0].tolist(), "e": pos[:, 1].tolist(), "d": pos[:, 2].tolist()},
            "euler": {"phi": eul[:, 0].tolist(), "theta": eul[:, 1].tolist(),
                      "psi": eul[:, 2].tolist()},
            "heave_rate": (-pred.velocity[:n, 2]).tolist(),
            "sigma": {"n": ps[:, 0].tolist(), "e": ps[:, 1].tolist(), "d": ps[:, 2].tolist(),
                      "phi": es[:, 0].tolist(), "theta": es[:, 1].tolist(),
                      "psi": es[:, 2].tolist(), "heave_rate": pred.velocity_std[:n, 2].tolist()},
        }
        # the error of the prediction made ERROR_HORIZON_S ago for now (ticks of 1 / RATE_HZ)
        k_now = int(round(t * RATE_HZ))
        k_then = k_now - int(round(ERROR_HORIZON_S * RATE_HZ))
        self._past[k_now] = np.array([pred.position[-1, 2], pred.euler[-1, 0],
                                      pred.euler[-1, 1]])
        then = self._past.pop(k_then, None)
        for k in [k for k in self._past if k < k_then]:
            del self._past[k]
        if then is not None and self.deck is not None:
            ds = self.deck.state(t)
            msg["error"] = {"horizon_s": ERROR_HORIZON_S,
                            "d": float(ds.position[2] - then[0]),
                            "phi": float(ds.euler[0] - then[1]),
                            "theta": float(ds.euler[1] - then[2])}
        out = [(TOPIC, dumps(msg))]
        path = frames.vec_to_mj(pred.position[n:-1])
        ent = entity(t_ns, WORLD, "deck_prediction", False,
                     lines=[line_strip(path, (1.0, 0.85, 0.1, 1.0), 2.0)])
        out.append(("/scene", dumps({"deletions": [], "entities": [ent]})))
        return out
