"""Touchdown judge (thesis sec. 6.1 success criteria, sec. 7.1 error parameters).

A block observer of the simulation loop: `observe_block(sim, block)` runs after every control
tick with the sensors of each of its physics steps (`heli_mj.sim.loop.TickBlock`; row j
describes the state before step j), so contact is resolved at every physics step although
the controller runs at the tick. Per step it reads, computed in C (assets/scene.xml): the
contact count and contact-frame normal forces of each helicopter collision geom against the
deck, the skid corners' heights above the deck plane, the footprint centre in deck axes and
the helicopter's attitude relative to the deck; the quantities of the watch are computed over
the tick's steps at once. At the first-contact and touchdown steps the loop replays the tick
up to that step (`sim.replay_to`), so contact points and velocities are measured exactly as
in a per-step loop. Before the first contact, a tick that provably cannot reach the deck
(`needs_steps`: clearance against a closing-speed bound) runs as one `mj_step(nstep)` and is
not read step by step. Everything is reported in the thesis's frames (NED, FRD).

Definitions (the thesis had no contact physics: its touchdown was the first crossing of the
deck plane, sec. 7.1):

- first contact: the first step with any helicopter-deck contact. The pilot's
  `on_touchdown(t)` is called then and the settle clock starts.
- touchdown: the first step with a skid ("skid_left"/"skid_right") contact. If a non-skid geom
  (tail boom, tail rotor) touched the deck first or in the same step, the landing is a crash.
- v_norm, v_par (sec. 7.1): velocity of the helicopter's material point at the contact point
  relative to the deck's material point there, split along / across the deck normal N_pf.
  v_norm is the closing speed (> 0 when approaching). With several contacts in the touchdown
  step the deepest one is used (the first material point to reach the deck).
- v_norm_cg, v_par_cg: the point-mass view of the thesis: CG velocity relative to the deck
  point under the CG (the CG projected along N_pf onto the deck plane).
- s_e (sec. 7.1): distance, in the deck plane, from the pad target (deck body origin plus
  `target_offset` in deck axes) to the CG projected along N_pf onto the deck plane.
- alpha_e (sec. 7.1): angle between -k_B (body up) and N_pf.
- crossing (sec. 6.1, "cannot cross the boundary"): before the first contact, the lowest skid
  point is more than `crossing_tolerance` below the (infinite) deck plane, which can only happen
  outside the deck box or by tunnelling. It is a crash.
- bounce: after the first contact, no contact at all for more than `bounce_min_airtime`
  (counted once per airborne spell).
- tail strike: a tail geom touches the deck at any time.
- tip-over: after the first contact, the line from the CG along -N_pf (gravity on the deck)
  leaves the skids' footprint rectangle (half length x half track, shrunk by `tipover_margin`)
  at skid-bottom depth in body axes: the static tip-over condition, past which gravity turns
  the helicopter over the lower skid instead of back onto both. For this skid frame it is a
  tilt off N_pf of atan(0.22/0.315) = 34.9 deg in roll and atan(0.35/0.315) = 48 deg in pitch
  (a nose-up touchdown steep enough to strike the tail is not by itself a tip-over).
- slide: the skids' footprint centre (midway between the skid bottoms, straight below the CG),
  in deck coordinates and projected onto the deck plane, is found more than `slide_threshold`
  from where it was at touchdown on a step with contact (max over the watch). Deck-relative, so
  riding a moving deck is no slide; rocking onto one skid moves it only 0.22 (1 - cos tilt) m,
  where the CG would move 0.315 sin(tilt) m.
- normal force: the sum of the contact-frame normal forces of all helicopter-deck contacts;
  `settled_normal_force` is its mean over the last `settle_window` of the settle time (m g on
  a still deck with rotors off).
- load factor: the peak normal force after the first contact over the weight m g
  (`max_load_factor_g`, in g).
- gear deflection: the compliant gear's largest skid compression after the first contact
  (`max_gear_deflection_m`, m; 0 for the rigid gear, whose skids do not move).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from heli_mj._jit import njit
from heli_mj.errors import ConfigError
from heli_mj.model.dynamics import rotation
from heli_mj.model.state import EUL, POS, VEL
from heli_mj.sim import _kernels
from heli_mj.sim.scene import SKID_GEOMS, TAIL_GEOMS
from heli_mj.sim.touchdown_config import METRICS, TouchdownConfig

__all__ = ["METRICS", "TouchdownConfig", "TouchdownJudge", "TouchdownListener"]

# farthest collision point from the helicopter's CG (tail rotor disc edge, ~1.1 m) and from
# the deck's origin (deck box corner, ~3.5 m), rounded up: the lever arms of the speed bound
_HELI_REACH = 1.5  # m
_DECK_REACH = 5.0  # m


@dataclass(frozen=True)
class _Columns:
    """Sensordata column indices (slices where possible) of the judge's sensors."""

    found: Any
    normal: Any
    corner_z: Any
    footprint_xy: Any
    quat: Any
    gear: Any

    def __init__(self, s) -> None:
        for name, ix in (("found", s.found_ix), ("normal", s.normal_ix),
                         ("corner_z", s.corner_z_ix), ("footprint_xy", s.footprint_xy_ix),
                         ("quat", s.quat_ix), ("gear", s.gear_ix)):
            object.__setattr__(self, name, ix)


class TouchdownListener(Protocol):
    """Told by the judge at the first helicopter-deck contact (e.g. the pilot cuts the
    collective)."""

    def on_touchdown(self, t: float) -> None: ...


class TouchdownJudge:
    """Observer that detects touchdown, measures the sec. 7.1 error parameters and watches
    the helicopter for `settle_time` afterwards. The referee: it reads the truth."""

    compiled_watch = True  # False: every tick of the watch through `_watch_block_reference`

    def __init__(self, scene, config: TouchdownConfig | None = None,
                 listeners: Sequence[TouchdownListener] = ()):
        self.scene = scene
        self.config = config or TouchdownConfig()
        self.listeners = tuple(listeners)
        c = self.config
        if c.settle_time <= 0 or c.bounce_min_airtime <= 0 or c.settle_window <= 0:
            raise ConfigError(
                f"judge settle_time={c.settle_time}, settle_window={c.settle_window}, "
                f"bounce_min_airtime={c.bounce_min_airtime}: all must be > 0 s")
        self._skids = frozenset(scene.skid_geoms)
        self._target = np.asarray(c.target_offset, dtype=float)
        self._mg = float(scene.params.m * scene.params.g)
        g = scene.skid_geoms[0]  # skids run along body x, symmetric about the x-z plane
        m = scene.model
        self._skid_depth = -scene.skid_bottom_z  # below the CG (m)
        self._half_length = float(m.geom_size[g][1]) - c.tipover_margin
        self._half_track = float(abs(m.geom_pos[g][1])) - c.tipover_margin
        self._cols = scene.sensors
        if self._cols is None:
            raise ConfigError(f"scene {scene.config.scene_file} lacks the touchdown judge's "
                              "sensors (contact_*, deck_skid_corner_*, deck_footprint, "
                              "deck_heli_quat; see assets/scene.xml)")
        self._ix = _Columns(self._cols)
        self._clear = self._cols.clear_z
        self._clear_margin = tuple(self._cols.clear_margin.tolist())
        self._clear_ix = np.ascontiguousarray(self._clear, dtype=np.int64)
        self._clear_margin_a = np.array(self._clear_margin)
        self._dt = scene.timestep
        self._sensordata = scene.data.sensordata  # a view made once (MjData's never moves)
        names = self._cols.geom_names
        self._skid_idx = [i for i, g in enumerate(names) if g in SKID_GEOMS]
        self._tail_idx = [i for i, g in enumerate(names) if g in TAIL_GEOMS]
        # the watch's columns and constants for its compiled common case (`_watch_compiled`)
        cols = self._cols
        self._wcols = tuple(np.ascontiguousarray(a, dtype=np.int64) for a in (
            cols.found, cols.found[self._tail_idx], cols.normal.ravel(), cols.quat,
            cols.footprint[0:2], cols.gear))
        self._wconst = np.array([self._skid_depth, self._half_length, self._half_track,
                                 c.slide_threshold, c.settle_time - c.settle_window])
        self._wout = np.empty(_W_N)
        self._wnz = np.empty(0)
        self.reset()

    def reset(self) -> None:
        self.t_first_contact: float | None = None
        self.first_contact_geom: str | None = None
        self.t_touchdown: float | None = None
        self.touchdown: dict | None = None  # measurements at touchdown
        self.crash = False
        self.crossed = False
        self.tail_strike = False
        self.tipped_over = False
        self.slide = False
        self.slide_distance = 0.0
        self.max_tilt_deg = 0.0
        self.bounces = 0
        self.max_normal_force = 0.0
        self.max_gear_deflection = 0.0
        self.normal_force = 0.0  # last step
        self.settled = False
        self._airborne = False
        self._t_last_contact: float | None = None
        self._r0_deck: np.ndarray | None = None
        self._f_sum = 0.0
        self._f_n = 0

    @property
    def touched_down(self) -> bool:
        return self.t_touchdown is not None

    # -- the observer ------------------------------------------------------------------------
    def needs_steps(self, sim, n: int) -> bool:
        """Before the first contact, a tick needs its steps one by one only if the deck can be
        reached within it: a lower bound on every collision geom's clearance (from the sensors
        of the last step taken, at most one step old) against a bound on how fast any
        helicopter point can approach any deck point (translation plus rotation at the
        bodies' extents), with a factor 2 and 1 cm to spare. After the first contact every
        step counts."""
        if self.t_first_contact is not None:
            return not (self.settled and self.config.stop_when_settled)
        ds = sim._tick_ds
        return _kernels.may_reach_deck(self._sensordata, self._clear_ix,
                                       self._clear_margin_a, sim.tick_x, ds.velocity,
                                       ds.euler_rate, _HELI_REACH, _DECK_REACH, n, self._dt)

    def may_replay(self, sim) -> bool:
        """The judge replays a tick (`sim.replay_to`) only to measure the first contact and
        the touchdown: never once it has touched down."""
        return self.t_touchdown is None

    def needs_steps_reference(self, sim, n: int) -> bool:
        """`needs_steps` before the first contact as plain Python (the readable form of the
        compiled `sim._kernels.may_reach_deck`; a test pins both)."""
        sd = self.scene.data.sensordata
        h = min(map(float.__sub__, sd[self._clear].tolist(), self._clear_margin))
        x, ds = sim.tick_x.tolist(), sim._tick_ds
        dv0, dv1, dv2 = ds.velocity.tolist()
        de0, de1, de2 = ds.euler_rate.tolist()
        speed = (abs(x[3]) + abs(x[4]) + abs(x[5]) + abs(dv0) + abs(dv1) + abs(dv2)
                 + _HELI_REACH * (abs(x[9]) + abs(x[10]) + abs(x[11]))
                 + _DECK_REACH * (abs(de0) + abs(de1) + abs(de2)))
        return h <= 2.0 * speed * (n + 1) * self._dt + 0.01

    def observe_block(self, sim, blk) -> None:
        c = self.config
        n = blk.n
        if n == 0 or self.settled and c.stop_when_settled:
            return
        sd = blk.sensordata
        ix = self._ix
        start = 0
        if self.t_first_contact is None:
            found = sd[:, ix.found]
            if not found.any():  # the common case: one reduction (and one for the crossing)
                if not self.crossed and sd[:, ix.corner_z].min() < -c.crossing_tolerance:
                    self._crossing(sim)
                return
            j = int(np.argmax(found.any(axis=1)))
            if not self.crossed and j > 0 and sd[:j, ix.corner_z].min() < -c.crossing_tolerance:
                self._crossing(sim)
            names = self._names(found[j])
            t, x, ds = sim.replay_to(j)
            try:
                self._on_first_contact(sim, t, names)
                if not names.isdisjoint(SKID_GEOMS):
                    self._on_touchdown(sim, t, x, ds, sd[j])
            finally:
                sim.restore_tick_end()
            start = j
        self._watch_block(sim, blk, start)

    def _crossing(self, sim) -> None:
        self.crossed = True  # sec. 6.1: never cross the platform boundary
        self._set_crash(sim)

    def _names(self, found_row: np.ndarray) -> frozenset:
        return frozenset(g for g, f in zip(self._cols.geom_names, found_row.tolist(),
                                           strict=True) if f > 0)

    def _watch_block(self, sim, blk, start) -> None:
        """Steps start..n-1 of a tick after the first contact, as a per-step judge would see
        them one by one (the settle stop ends the watch at its step): the compiled common case
        if it applies, else `_watch_block_reference`."""
        if not (self.compiled_watch and start == 0 and self.t_touchdown is not None
                and self._watch_compiled(blk)):
            self._watch_block_reference(sim, blk, start)

    def _watch_compiled(self, blk) -> bool:
        """The watch of a whole tick after touchdown in which nothing happens (no settle step,
        contact at every step, no new tail strike, tip-over or slide, finite sensors), in one
        compiled pass (`_watch_steps`) giving `_watch_block_reference`'s figures to the bit;
        False, with nothing changed, when the tick is not such a one."""
        c = self.config
        m = blk.n
        if not self.settled and math.ceil(
                (self.t_first_contact + c.settle_time - blk.t0) / blk.dt - 1e-6) < m:
            return False  # the settle step is in this tick
        if self._wnz.shape[0] < m:
            self._wnz = np.empty(m)
        found, tail, normal, quat, fp, gear = self._wcols
        out = self._wout
        _watch_steps(blk.sensordata, m, blk.t0, blk.dt, self.t_first_contact, found, tail,
                     normal, quat, fp, gear, self._r0_deck, self._wconst, self.tail_strike,
                     self.tipped_over, self.slide, self._wnz, out)
        o = out.tolist()  # floats: one conversion, not one per figure
        if o[_W_RARE]:
            return False
        self.normal_force = o[_W_F_LAST]
        self.max_normal_force = max(self.max_normal_force, o[_W_F_MAX])
        if len(gear):
            self.max_gear_deflection = max(self.max_gear_deflection, o[_W_GEAR])
        # tilt off N_pf from its cosine, clipped in the kernel (see `_watch`); the largest in
        # degrees (x * 180 / pi is monotone: the largest angle's is the largest in degrees)
        tilt = math.degrees(float(_max(_arccos(self._wnz[:m]))))
        self.max_tilt_deg = max(self.max_tilt_deg, tilt)
        self.slide_distance = max(self.slide_distance, o[_W_SLIDE])
        n_w = int(o[_W_N_WINDOW])
        if n_w:
            self._f_sum += o[_W_F_WINDOW]
            self._f_n += n_w
        self._t_last_contact = o[_W_T_LAST]
        self._airborne = False
        return True

    def _watch_block_reference(self, sim, blk, start) -> None:
        """`_watch_block` in numpy, every case (the readable form of the compiled common
        case; a test pins both)."""
        c = self.config
        ix = self._ix
        t0 = blk.t0 + start * blk.dt
        m = blk.n - start
        settles = False
        if not self.settled:
            # the step where the settle time is reached ends the watch (the loop stops after it)
            j = max(0, math.ceil((self.t_first_contact + c.settle_time - t0) / blk.dt - 1e-6))
            if j < m:
                m, settles = j + 1, True
        sd = blk.sensordata[start:start + m]
        t = t0 + blk.dt * np.arange(m)
        found = sd[:, ix.found] > 0
        contact = found.any(axis=1)
        if self.t_touchdown is None:  # the first skid contact after another geom's
            skid = found[:, self._skid_idx].any(axis=1)
            if skid.any():
                j = int(np.argmax(skid))
                tj, x, ds = sim.replay_to(start + j)
                try:
                    self._on_touchdown(sim, tj, x, ds, sd[j])
                finally:
                    sim.restore_tick_end()
        if not self.tail_strike and found[:, self._tail_idx].any():
            self.tail_strike = True
            sim.emit("tail_strike")
        f = sd[:, ix.normal].sum(axis=1)  # zero where no contact is reported
        self._bounces(sim, t, contact)
        self.normal_force = float(f[-1])
        self.max_normal_force = max(self.max_normal_force, float(f.max()))
        if ix.gear is not None:
            self.max_gear_deflection = max(self.max_gear_deflection,
                                           float(sd[:, ix.gear].max()))
        self._watch(sim, sd, contact)
        since = t - self.t_first_contact
        w = since >= c.settle_time - c.settle_window
        if w.any():
            self._f_sum += float(f[w].sum())
            self._f_n += int(w.sum())
        if settles:
            self.settled = True
            sim.emit("settled")
            if c.stop_when_settled:
                sim.request_stop("settled")

    def _bounces(self, sim, t: np.ndarray, contact: np.ndarray) -> None:
        """After the first contact: no contact at all for more than bounce_min_airtime is a
        bounce, counted once per airborne spell."""
        c = self.config
        if contact.all():
            self._t_last_contact = float(t[-1])
            self._airborne = False
            return
        for tj, cj in zip(t.tolist(), contact.tolist(), strict=True):
            if cj:
                self._t_last_contact = tj
                self._airborne = False
            elif not self._airborne and tj - self._t_last_contact > c.bounce_min_airtime:
                self._airborne = True
                self.bounces += 1
                sim.emit("bounce")

    def _on_first_contact(self, sim, t, names) -> None:
        self.t_first_contact = t
        deepest = min(self.scene.heli_deck_contacts(), key=lambda ct: ct[3])
        self.first_contact_geom = self.scene.model.geom(deepest[0]).name
        if not set(names) <= set(SKID_GEOMS):
            self._set_crash(sim)  # something other than a skid touched first
        for listener in self.listeners:
            listener.on_touchdown(t)

    def _set_crash(self, sim) -> None:
        if not self.crash:
            self.crash = True
            sim.emit("crash")

    def _on_touchdown(self, sim, t, x, ds, row) -> None:
        """The sec. 7.1 figures at the touchdown step (MjData as after that step, `replay_to`);
        `row` is the step's sensordata."""
        sc = self.scene
        s = x[POS]
        n = ds.normal_up  # N_pf (sec. 6.2.2)
        R_pf = ds.R
        # deepest skid contact: the first material point that reached the deck
        skid_contacts = [ct for ct in sc.heli_deck_contacts() if ct[0] in self._skids]
        g, p, _f, _d = min(skid_contacts, key=lambda ct: ct[3])
        body = int(sc.model.geom_bodyid[g])  # the skid's body (the fuselage, rigid gear)
        v_rel = sc.point_velocity_ned(body, p) - sc.point_velocity_ned(sc.deck_body, p)
        # CG projected along N_pf onto the deck plane (sec. 7.1, s_e)
        pad = ds.position + R_pf @ self._target
        s_proj = s - float(n @ (s - ds.position)) * n
        v_rel_cg = x[VEL] - ds.point_velocity(s_proj)
        d = s_proj - pad
        R_b = rotation(x[EUL])
        up_b = -R_b[:, 2]  # -k_B
        alpha = float(np.degrees(np.arccos(np.clip(up_b @ n, -1.0, 1.0))))  # alpha_e, sec. 7.1
        self.t_touchdown = t
        self._r0_deck = row[self._ix.footprint_xy].copy()  # footprint in deck axes
        self.touchdown = {
            "v_norm": 0.0 - float(v_rel @ n),
            "v_par": float(np.linalg.norm(v_rel - (v_rel @ n) * n)),
            "v_norm_cg": 0.0 - float(v_rel_cg @ n),
            "v_par_cg": float(np.linalg.norm(v_rel_cg - (v_rel_cg @ n) * n)),
            "s_e": float(np.linalg.norm(d - (d @ n) * n)),
            "alpha_e_deg": alpha,
            "contact_point": [float(v) for v in p],
            "v_rel": [float(v) for v in v_rel],
        }
        sim.emit("touchdown")

    def _watch(self, sim, sd: np.ndarray, contact: np.ndarray) -> None:
        """Tilt off the deck normal (tip-over) and deck-relative footprint travel (slide) over
        the steps of `sd`, from the attitude relative to the deck and the footprint sensor."""
        c = self.config
        w, qx, qy, qz = sd[:, self._ix.quat].T
        # N_pf in body FLU: the third row of R(q) of the helicopter relative to the deck;
        # its z component is cos(tilt), the angle between -k_B and N_pf
        nx = 2.0 * (qx * qz - w * qy)
        ny = 2.0 * (qy * qz + w * qx)
        nz = 1.0 - 2.0 * (qx * qx + qy * qy)
        # clipped to [-1, 1] (np.minimum / np.maximum: np.clip's values without its wrapper)
        tilt = np.degrees(np.arccos(np.minimum(np.maximum(nz, -1.0), 1.0)))
        self.max_tilt_deg = max(self.max_tilt_deg, float(tilt.max()))
        if not self.tipped_over:
            # N_pf in body FRD is (nx, -ny, -nz): see outside_footprint
            k = self._skid_depth / np.maximum(nz, 1e-12)
            out = ((nz <= 0.0) | (np.abs(k * nx) > self._half_length)
                   | (np.abs(k * ny) > self._half_track))
            if out.any():
                self.tipped_over = True
                sim.emit("tip_over")
        if self._r0_deck is not None and contact.any():
            r = sd[contact][:, self._ix.footprint_xy] - self._r0_deck
            dist = float(np.hypot(r[:, 0], r[:, 1]).max())
            self.slide_distance = max(self.slide_distance, dist)
            if not self.slide and dist > c.slide_threshold:
                self.slide = True
                sim.emit("slide")

    def outside_footprint(self, n_b: np.ndarray) -> bool:
        """Does the line from the CG along -N_pf (n_b: N_pf in body FRD) pass outside the skid
        footprint at skid-bottom depth?"""
        if n_b[2] >= 0.0:  # upside down or on its side
            return True
        k = self._skid_depth / -n_b[2]
        return bool(abs(k * n_b[0]) > self._half_length or abs(k * n_b[1]) > self._half_track)

    # -- verdict -------------------------------------------------------------------------------
    def result(self) -> dict:
        """Plain JSON-serialisable verdict; touchdown figures are None without a touchdown."""
        c = self.config
        td = self.touchdown or {}
        keys = ("v_norm", "v_par", "v_norm_cg", "v_par_cg", "s_e", "alpha_e_deg")
        out = {k: td.get(k) for k in keys}
        success = bool(
            self.touched_down
            and not self.crash
            and abs(td["v_norm"]) < c.v_norm_max
            and td["v_par"] < c.v_par_max
            and td["alpha_e_deg"] < c.alpha_max_deg
            and td["s_e"] < c.s_e_max
        )
        settled_f = self._f_sum / self._f_n if self._f_n else None
        return {
            "touched_down": self.touched_down,
            "t_touchdown": self.t_touchdown,
            "t_first_contact": self.t_first_contact,
            "first_contact_geom": self.first_contact_geom,
            **out,
            "contact_point": td.get("contact_point"),
            "bounces": int(self.bounces),
            "tail_strike": bool(self.tail_strike),
            "tipped_over": bool(self.tipped_over),
            "max_tilt_deg": float(self.max_tilt_deg) if self.t_first_contact is not None
            else None,
            "slide": bool(self.slide),
            "slide_distance": float(self.slide_distance) if self.touched_down else None,
            "crash": bool(self.crash),
            "crossed": bool(self.crossed),
            "max_normal_force": float(self.max_normal_force),
            "max_load_factor_g": float(self.max_normal_force / self._mg),
            "gear": self.scene.gear.mode,
            "max_gear_deflection_m": float(self.max_gear_deflection),
            "deck_friction": float(self.scene.gear.deck_friction),
            "settled": bool(self.settled),
            "settled_normal_force": None if settled_f is None else float(settled_f),
            "settled_force_ratio": None if settled_f is None else float(settled_f / self._mg),
            "success": success,
            "safe": bool(
                success
                and self.bounces == 0
                and not (self.tail_strike or self.tipped_over or self.slide or self.crash)
            ),
        }


# `_watch_steps`'s results
_arccos, _max = np.arccos, np.maximum.reduce  # `ndarray.max` less its Python wrapper
_W_RARE, _W_F_LAST, _W_F_MAX, _W_GEAR, _W_SLIDE, _W_F_WINDOW, _W_N_WINDOW, _W_T_LAST = range(8)
_W_N = 8
_PW_BLOCK = 128  # numpy's pairwise-summation block


@njit(cache=True)
def _pairwise_sum(a, n):
    """numpy's `add.reduce` of a[0:n] (n <= 128), in its order: eight running sums combined
    pairwise, the rest added one by one; under eight, one running sum from 0.0."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    stop = n - n % 8
    while i < stop:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def _watch_steps(sd, m, t0, dt, t_first, found, tail, normal, quat, fp, gear, r0, const,
                 tail_struck, tipped, slid, nz_out, out):
    """The judge's watch over the m steps of `sd` when nothing happens in them (see
    `TouchdownJudge._watch_compiled`), with `_watch_block_reference`'s operations in its
    order: the normal force per step (numpy's summation order), its last and peak values,
    the peak gear compression, cos(tilt) clipped to [-1, 1] (into nz_out), the peak slide
    distance, the settle window's force sum and step count, and the last step's time.
    out[_W_RARE] = 1 when something happens (a step without contact, a new tail strike,
    tip-over or slide, a non-finite sensor, more normal columns or steps than numpy sums in
    one pairwise block): the caller then takes the reference path."""
    depth, half_length, half_track, slide_threshold, w_from = (const[0], const[1], const[2],
                                                               const[3], const[4])
    out[_W_RARE] = 0.0
    nn = normal.shape[0]
    if nn > _PW_BLOCK or m > _PW_BLOCK:
        out[_W_RARE] = 1.0
        return
    frow = np.empty(nn)
    fwin = np.empty(m)
    f_max = -np.inf
    f = 0.0
    g_max = -np.inf
    slide = -np.inf
    n_w = 0
    tj = t0
    for j in range(m):
        contact = False
        for c in found:
            if sd[j, c] > 0.0:
                contact = True
        if not contact:
            out[_W_RARE] = 1.0
            return
        if not tail_struck:
            for c in tail:
                if sd[j, c] > 0.0:
                    out[_W_RARE] = 1.0
                    return
        for i in range(nn):
            v = sd[j, normal[i]]
            if not math.isfinite(v):
                out[_W_RARE] = 1.0
                return
            frow[i] = v
        f = _pairwise_sum(frow, nn)
        if f > f_max:
            f_max = f
        for c in gear:
            v = sd[j, c]
            if not math.isfinite(v):
                out[_W_RARE] = 1.0
                return
            if v > g_max:
                g_max = v
        w, qx, qy, qz = sd[j, quat[0]], sd[j, quat[1]], sd[j, quat[2]], sd[j, quat[3]]
        nx = 2.0 * (qx * qz - w * qy)
        ny = 2.0 * (qy * qz + w * qx)
        nz = 1.0 - 2.0 * (qx * qx + qy * qy)
        if not (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz)):
            out[_W_RARE] = 1.0
            return
        nz_out[j] = min(max(nz, -1.0), 1.0)
        if not tipped:
            k = depth / max(nz, 1e-12)
            if nz <= 0.0 or abs(k * nx) > half_length or abs(k * ny) > half_track:
                out[_W_RARE] = 1.0
                return
        dx = sd[j, fp[0]] - r0[0]
        dy = sd[j, fp[1]] - r0[1]
        d = math.hypot(dx, dy)
        if not math.isfinite(d) or (not slid and d > slide_threshold):
            out[_W_RARE] = 1.0
            return
        if d > slide:
            slide = d
        tj = t0 + dt * j
        if tj - t_first >= w_from:
            fwin[n_w] = f
            n_w += 1
    out[_W_F_LAST] = f
    out[_W_F_MAX] = f_max
    out[_W_GEAR] = g_max
    out[_W_SLIDE] = slide
    out[_W_F_WINDOW] = _pairwise_sum(fwin, n_w)
    out[_W_N_WINDOW] = n_w
    out[_W_T_LAST] = tj
