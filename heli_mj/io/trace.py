"""TraceSink: the run's arrays kept in memory, decimated by simulated time, for the summary
plot, the tests and user analysis (a loop sink, not a plot). Its `rate_hz` is also what the
loop reads to hand it records: none is built for it between samples."""

from __future__ import annotations

import math

import numpy as np

from heli_mj.errors import ConfigError
from heli_mj.model.state import NU, NX, POS, VEL


class TraceSink:
    """Decimated arrays of a run, kept in memory (rate_hz, default 100 Hz, by simulated time).

    After the run: t, x (N, 12), u (N, 4), ref_pos / ref_vel / ref_euler / ref_omega (N, 3,
    NaN where the pilot gave none), deck_pos / deck_vel / deck_euler / deck_normal (N, 3),
    height (N), v_normal (closing speed along the deck normal, + towards the deck), v_parallel
    (N), contact_force (N), heli_pos_mj (N, 3), heli_quat_mj (N, 4), phase (list of N str),
    events [(t, name)], plans [(t, plan_t, plan)], result (the dict given to finish),
    touchdown_t (first "touchdown" event), config (the simulation's config dict) and deck_mean
    (3, the deck motion's mean pad position, NED; zeros for a deck without one), the origin of
    the deck's heave. With realistic sensing, `estimation` (after the run, else None): every
    tick's estimation error, truth minus estimate, from the onboard sensing (`Onboard.errors`
    and `rel_errors`): {"t": (N,), "rel_pos": (N, 3) m and "rel_vel": (N, 3) m/s of the
    helicopter relative to the pad, "att": (N, 3) rad (phi, theta, psi)}.
    """

    _VEC = ("x", "u", "ref_pos", "ref_vel", "ref_euler", "ref_omega", "deck_pos", "deck_vel",
            "deck_euler", "deck_normal", "heli_pos_mj", "heli_quat_mj")
    _SCALAR = ("t", "height", "v_normal", "v_parallel", "contact_force")

    def __init__(self, rate_hz: float = 100.0):
        if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"trace rate_hz={rate_hz!r} must be a positive number")
        self.rate_hz = float(rate_hz)
        self._rows: dict[str, list] = {k: [] for k in self._VEC + self._SCALAR}
        self.phase: list[str] = []
        self.events: list[tuple[float, str]] = []
        self.plans: list[tuple[float, np.ndarray | None, np.ndarray]] = []
        self.result: dict | None = None
        self.touchdown_t: float | None = None
        self.config: dict = {}
        self.deck_mean = np.zeros(3)
        self.estimation: dict[str, np.ndarray] | None = None
        self._perception = None
        self._k = 0
        self._cache: dict[str, np.ndarray] = {}

    # -- Sink protocol -----------------------------------------------------------------------
    def start(self, sim) -> None:
        self.config = dict(getattr(sim, "config", {}) or {})
        mean = getattr(getattr(sim, "deck", None), "mean_position", None)
        self.deck_mean = np.zeros(3) if mean is None else np.array(mean, dtype=float)
        # the onboard sensing keeps its estimation errors itself: read once at the end
        self._perception = getattr(sim, "perception", None)

    def step(self, rec) -> None:
        for ev in rec.events:
            self.events.append((rec.t, str(ev)))
            if ev == "touchdown" and self.touchdown_t is None:
                self.touchdown_t = rec.t
        if rec.plan is not None:
            pt = None if rec.plan_t is None else np.array(rec.plan_t, dtype=float)
            self.plans.append((rec.t, pt, np.array(rec.plan, dtype=float)))
        if rec.t * self.rate_hz + 1e-6 < self._k:
            return
        self._k = math.floor(rec.t * self.rate_hz + 1e-6) + 1
        self._cache.clear()
        r = self._rows
        nan3 = np.full(3, np.nan)
        ref = rec.ref
        dk = rec.deck
        n_up = dk.normal_up
        # CG velocity relative to the deck (its rigid motion at the CG), along / across N_pf
        # (the speeds of sec. 7.1, here at the CG rather than the contact point)
        v_rel = rec.x[VEL] - dk.point_velocity(rec.x[POS])
        vn = float(v_rel @ n_up)
        r["t"].append(rec.t)
        r["x"].append(np.array(rec.x, dtype=float))
        r["u"].append(np.array(rec.u, dtype=float))
        r["ref_pos"].append(nan3 if ref is None else np.array(ref.position, dtype=float))
        r["ref_vel"].append(nan3 if ref is None else np.array(ref.velocity, dtype=float))
        r["ref_euler"].append(nan3 if ref is None or ref.euler is None else
                              np.array(ref.euler, dtype=float))
        r["ref_omega"].append(nan3 if ref is None or ref.omega is None else
                              np.array(ref.omega, dtype=float))
        r["deck_pos"].append(np.array(dk.position, dtype=float))
        r["deck_vel"].append(np.array(dk.velocity, dtype=float))
        r["deck_euler"].append(np.array(dk.euler, dtype=float))
        r["deck_normal"].append(n_up)
        r["heli_pos_mj"].append(np.array(rec.heli_pos_mj, dtype=float))
        r["heli_quat_mj"].append(np.array(rec.heli_quat_mj, dtype=float))
        r["height"].append(float(rec.height_above_deck))
        r["v_normal"].append(-vn)
        r["v_parallel"].append(float(np.linalg.norm(v_rel - vn * n_up)))
        r["contact_force"].append(float(sum(rec.skid_forces.values())))
        self.phase.append(rec.phase)

    def finish(self, result: dict) -> None:
        self.result = dict(result)
        self.estimation = estimation_errors(self._perception)

    def close(self) -> None:
        pass

    # -- arrays ----------------------------------------------------------------------------------
    def __getattr__(self, name: str):
        rows = self.__dict__.get("_rows")
        if rows is None or name not in rows:
            raise AttributeError(name)
        if name not in self._cache:
            vals = rows[name]
            if name in self._SCALAR:
                self._cache[name] = np.array(vals, dtype=float)
            else:
                width = {"x": NX, "u": NU, "heli_quat_mj": 4}.get(name, 3)
                self._cache[name] = (np.array(vals, dtype=float) if vals
                                     else np.empty((0, width)))
        return self._cache[name]

    def __len__(self) -> int:
        return len(self._rows["t"])

    def as_dict(self) -> dict[str, np.ndarray]:
        out = {k: getattr(self, k) for k in self._SCALAR + self._VEC}
        out["phase"] = np.array(self.phase)
        return out


def estimation_errors(perception) -> dict[str, np.ndarray] | None:
    """The onboard sensing's estimation errors as arrays (see `TraceSink.estimation`), on the
    ticks with a deck known; None without realistic sensing or before any."""
    errors = getattr(perception, "errors", None)
    rel = dict(getattr(perception, "rel_errors", ()) or ())
    if not errors or not rel:
        return None
    rows = [(t, e, rel[t]) for t, e in errors if t in rel]
    if not rows:
        return None
    e = np.array([r[1] for r in rows], dtype=float)
    d = np.array([r[2] for r in rows], dtype=float)
    return {"t": np.array([r[0] for r in rows], dtype=float), "rel_pos": d[:, 0:3],
            "rel_vel": d[:, 3:6], "att": e[:, 6:9]}
