"""MCAP logs that open in Foxglove: a 3D view (/tf, /scene) and plots of every signal; the
same messages served live (`heli_mj.io.live.LiveServer`, passed as `live`).

World frame "world" is MuJoCo's z-up world (x north, y west, z up); child frames "helicopter"
and "deck" are the two free bodies. Numeric topics are in the thesis's frames (NED, FRD, Euler
ZYX, SI units, rad). log_time = publish_time = simulated time in ns. With realistic sensing
(`sim.perception` an `heli_mj.estimation.onboard.Onboard`) the log also has every sensor's
readings on /sensors/* (logged when they arrived), /estimate and /estimate_error
(`heli_mj.io.mcap.sensing`).

Messages are serialized in the simulation's thread and handed to a writer thread through a
deque; only that thread touches the mcap Writer, so a Ctrl-C landing anywhere in the loop can
not leave a half-written record, and close() (or interpreter exit) still finishes the file.
Schemas come from `schemas`, scene primitives from `scene`, the JSON from `heli_mj.serde.dumps`
(NaN and infinities become null).

Live: every message built here is handed, as the same bytes and on the same topic and schema,
to the optional `live` server (anything with `open(topics, meta)`, `publish(topic, t_ns,
data)` and `close()`); with `path=None` the run is only served, not written.

The same run gives the same bytes: chunks are closed at whole seconds of log time (so a killed
run loses at most the last second; `heli_mj.io.mcap.recover` re-indexes what is left) and no
wall-clock figure is logged. A failed write (disk full) fails `close()` with a SinkError and
the unreadable file is removed.
"""

from __future__ import annotations

import collections
import math
import os
import threading
from pathlib import Path

import numpy as np

from heli_mj import __version__
from heli_mj.errors import ConfigError, SinkError
from heli_mj.io.mcap import camera as fcam
from heli_mj.io.mcap import deck_prediction as dp
from heli_mj.io.mcap import schemas as fs
from heli_mj.io.mcap import sensing
from heli_mj.io.mcap.scene import (
    DECK,
    HELI,
    WORLD,
    arrow,
    body_primitives,
    entity,
    line_strip,
    ned,
    stamp,
    vec,
)
from heli_mj.io.wind_arrows import RGBA as WIND_RGBA
from heli_mj.io.wind_arrows import wind_arrows
from heli_mj.model.state import POS, VEL
from heli_mj.serde import dumps
from heli_mj.sim import frames

TOPICS = {
    "/tf": fs.TF,
    "/scene": fs.SCENE,
    "/state": fs.STATE,
    "/reference": fs.REFERENCE,
    "/control": fs.CONTROL,
    "/deck": fs.DECK,
    "/contacts": fs.CONTACTS,
    "/touchdown": fs.TOUCHDOWN,
    dp.TOPIC: dp.SCHEMA,
    "/log": fs.LOG_TOPIC,
}
LOG_INFO, LOG_WARNING = 2, 3
FLUSH_NS = 1_000_000_000  # a chunk per second of log time at least (SIGKILL loses <= 1 s)


class _WriterThread(threading.Thread):
    """Owns the mcap Writer: drains (channel, t_ns, bytes) records, finishes the file.

    A chunk is closed and written out at every whole second of log time (besides the writer's
    own chunk_size), so a killed run loses at most the last second, and the chunk boundaries,
    like the rest of the bytes, depend only on the run. A write that fails (disk full) is kept
    in `error` and later records are dropped; nothing is printed from this thread."""

    def __init__(self, path: Path, compression: str, chunk_size: int, meta: dict,
                 channels: dict[str, dict]):
        super().__init__(name="heli_mj-mcap", daemon=False)
        from mcap.writer import CompressionType, Writer

        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[compression]
        self.path = path
        try:
            self.file = open(path, "wb")  # noqa: SIM115 - closed by the thread
        except OSError as e:
            raise SinkError(f"cannot write MCAP log {path}: {e.strerror}") from None
        self.queue: collections.deque = collections.deque()
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.messages = 0
        self._next_flush_ns = FLUSH_NS
        try:
            self.writer = Writer(self.file, chunk_size=chunk_size, compression=comp)
            self.writer.start(profile="", library=f"heli_mj {__version__}")
            self.channel_ids: dict[str, int] = {}
            for topic, schema in channels.items():
                sid = self.writer.register_schema(
                    name=schema["title"], encoding="jsonschema", data=dumps(schema)
                )
                self.channel_ids[topic] = self.writer.register_channel(
                    topic=topic, message_encoding="json", schema_id=sid
                )
            for name, data in meta.items():
                self.writer.add_metadata(name=name, data=data)
            self.file.flush()
        except OSError as e:
            self.file.close()
            raise SinkError(f"cannot write MCAP log {path}: {e.strerror}") from None

    def _drain(self) -> None:
        q, w = self.queue, self.writer
        if self.error is not None:
            q.clear()
            return
        while q:
            cid, t_ns, data = q.popleft()
            if t_ns >= self._next_flush_ns:  # a new second of log time: close the chunk
                w.flush()
                self._next_flush_ns = (t_ns // FLUSH_NS + 1) * FLUSH_NS
            w.add_message(channel_id=cid, log_time=t_ns, data=data, publish_time=t_ns)
            self.messages += 1
        self.file.flush()

    def run(self) -> None:
        main = threading.main_thread()
        try:
            while not self.stop.is_set() and main.is_alive():
                self.stop.wait(0.1)
                self._drain()
            self._drain()
            self.writer.finish()
        except BaseException as e:  # noqa: BLE001 - reported by McapSink.close()
            self.error = e
            self.queue.clear()
        finally:
            try:
                self.file.close()
            except BaseException as e:  # noqa: BLE001 - e.g. the last flush on a full disk
                if self.error is None:
                    self.error = e


class McapSink:
    """Log a run to an MCAP file for Foxglove, and/or serve it live.

    Options:
      path          output file (.mcap; its folder must exist); None: no file (needs `live`)
      rate_hz       log rate of the numeric topics and /tf (default 100 Hz, decimated by t)
      scene_hz      how often the static scene, the flown path and the current plan are
                    republished on /scene (so that seeking anywhere, or a live client that
                    connects late, shows them); 0 = only at the start
      compression   "zstd" (default), "lz4" or "none"; chunk_size in bytes
      live          a live server (`heli_mj.io.live.LiveServer`) that gets every message too
      wind_arrows   draw the mean air round the spot as arrows in the scene (entity "wind",
                    `heli_mj.io.wind_arrows`; nothing in a run without wind over deck)
    """

    def __init__(
        self,
        path: str | os.PathLike | None,
        rate_hz: float = 100.0,
        scene_hz: float = 1.0,
        compression: str = "zstd",
        chunk_size: int = 256 * 1024,
        live=None,
        wind_arrows: bool = False,
    ):
        if path is None and live is None:
            raise ConfigError("McapSink needs a file path, a live server, or both")
        self.path = None if path is None else Path(path)
        self._live = live
        if self.path is not None and not self.path.parent.is_dir():
            raise ConfigError(f"MCAP folder {self.path.parent} does not exist")
        if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"MCAP rate_hz={rate_hz!r} must be a positive number")
        if not (isinstance(scene_hz, int | float) and math.isfinite(scene_hz) and scene_hz >= 0):
            raise ConfigError(f"MCAP scene_hz={scene_hz!r} must be a number >= 0")
        if compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"MCAP compression={compression!r} must be zstd, lz4 or none")
        self.rate_hz = float(rate_hz)
        self.scene_hz = float(scene_hz)
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.wind_arrows = bool(wind_arrows)
        self._thread: _WriterThread | None = None
        self._k = 0
        self._k_scene = 0
        self._t_last = 0.0
        self._phase = None
        self._finished = False
        self.removed: str | None = None  # why the file was removed (a failed write), if it was
        self._trail: list[np.ndarray] = []
        self._t_trail = -math.inf
        self._plan_mj: np.ndarray | None = None  # the current plan, MuJoCo world points
        self._sensing: sensing.SensingTopics | None = None

    # -- Sink protocol -----------------------------------------------------------------------
    def start(self, sim) -> None:
        import mujoco

        self._sim = sim
        cfg = dict(sim.config)
        meta = {
            "heli_mj": {
                "version": __version__,
                "seed": "" if cfg.get("seed") is None else str(cfg.get("seed")),
                "config": dumps(cfg).decode(),
                "mujoco": mujoco.__version__,
                "timestep": repr(float(sim.scene.model.opt.timestep)),
                "world_frame": "MuJoCo z-up (x north, y west, z up); topics in NED/FRD",
            }
        }
        self._camera = fcam.rendered_camera(sim)  # its images on /camera/down
        self._camera_t = None
        topics = TOPICS if self._camera is None else {**TOPICS, fcam.TOPIC: fcam.COMPRESSED_IMAGE}
        # realistic sensing: the sensors' readings, the estimate and its error (its taps)
        onboard = getattr(sim, "perception", None)
        if not hasattr(onboard, "taps"):
            onboard = None
        if onboard is not None:
            topics = dict(topics, **sensing.TOPICS)
        if self._live is not None:
            self._live.open(topics, meta)
        if self.path is not None:
            self._thread = _WriterThread(self.path, self.compression, self.chunk_size, meta,
                                         topics)
            self._cid = self._thread.channel_ids
        if onboard is not None:
            self._sensing = sensing.SensingTopics(self._put, self.rate_hz, self._ns)
            self._sensing.start(onboard)
        sc = sim.scene
        self._geom_names = [sc.model.geom(g).name for g in sc.heli_geoms]
        self._static = [
            (WORLD, "sea", body_primitives(sc.model, 0)),
            (DECK, "deck", body_primitives(sc.model, sc.deck_body)),
            (HELI, "helicopter", body_primitives(sc.model, sc.heli_body)),
        ]
        if self.wind_arrows:
            arrows = [arrow(a, b, WIND_RGBA) for a, b in wind_arrows(sim)]
            if arrows:
                self._static.append((WORLD, "wind", {"arrows": arrows}))
        self._dp = dp.DeckPredictionLog(sim)
        if self._thread is not None:
            self._thread.start()
        t_ns = self._ns(sim.t)
        self._log(t_ns, LOG_INFO, f"run started (heli_mj {__version__}, seed {cfg.get('seed')})")
        self._publish_scene(t_ns)

    def step(self, rec) -> None:
        t = rec.t
        self._t_last = t
        cam = self._camera
        if cam is not None and cam.last_image_t is not None and cam.last_image_t != self._camera_t:
            self._camera_t = cam.last_image_t
            t_img = self._ns(cam.last_image_t)
            self._put(fcam.TOPIC, t_img, fcam.image_message(t_img, cam.last_image))
        if rec.events or rec.plan is not None or rec.phase != self._phase:
            t_ns = self._ns(t)
            if rec.phase != self._phase:
                if self._phase is not None:
                    self._log(t_ns, LOG_INFO, f"phase {self._phase} -> {rec.phase}")
                self._phase = rec.phase
            for ev in rec.events:
                self._log(t_ns, LOG_INFO, str(ev))
            if rec.plan is not None:
                self._publish_plan(t_ns, rec.plan)
        if t * self.rate_hz + 1e-6 < self._k:
            return
        self._k = math.floor(t * self.rate_hz + 1e-6) + 1
        self._tick(rec)

    def finish(self, result: dict) -> None:
        t_ns = self._ns(self._t_last)
        # wall-clock figures (keys ending in "wall_s") stay out of the log: the same run gives
        # the same bytes
        self._put("/touchdown", t_ns, dumps(
            {k: v for k, v in result.items() if not str(k).endswith("wall_s")}))
        reason = getattr(self._sim, "stop_reason", "") or "duration reached"
        self._log(t_ns, LOG_INFO, f"run finished at t = {self._t_last:.3f} s ({reason})")
        self._finished = True

    def close(self) -> None:
        if self._sensing is not None:
            self._sensing.stop()
            self._sensing = None
        th, live = self._thread, self._live
        if th is None and live is None:
            return
        if not self._finished:
            self._log(self._ns(self._t_last), LOG_WARNING,
                      f"run interrupted at t = {self._t_last:.3f} s (no result)")
        self._thread = self._live = None
        try:
            if live is not None:
                live.close()
        finally:
            if th is not None:
                th.stop.set()
                th.join()
        if th is None:
            return
        if th.error is not None:
            e = th.error
            why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
            try:  # half a log is unreadable: leave nothing rather than a broken file
                self.path.unlink(missing_ok=True)
                self.removed = f"writing it failed: {why}"
                gone = "; the unreadable file was removed"
            except OSError:
                gone = ""
            raise SinkError(f"writing MCAP log {self.path} failed: {why}{gone}",
                            files=[self.path]) from None

    # -- messages ------------------------------------------------------------------------------
    @staticmethod
    def _ns(t: float) -> int:
        return max(0, int(round(t * 1e9)))

    def _put(self, topic: str, t_ns: int, data: bytes) -> None:
        th = self._thread
        if th is not None and th.error is None:  # after a failed write nothing more is queued
            th.queue.append((self._cid[topic], t_ns, data))
        if self._live is not None:
            self._live.publish(topic, t_ns, data)

    def _log(self, t_ns: int, level: int, message: str) -> None:
        self._put("/log", t_ns, dumps({
            "timestamp": stamp(t_ns), "level": level, "message": message, "name": "heli_mj",
            "file": "", "line": 0,
        }))

    def _tick(self, rec) -> None:
        t = rec.t
        t_ns = self._ns(t)
        st = stamp(t_ns)
        x = rec.x.tolist()
        dk = rec.deck
        # CG velocity relative to the deck's rigid motion at the CG, along / across N_pf: the
        # speeds of sec. 7.1 (limits of sec. 6.1) followed through the flight
        v_rel = rec.x[VEL] - dk.point_velocity(rec.x[POS])
        vn = float(v_rel @ dk.normal_up)
        put = self._put
        put("/tf", t_ns, dumps({
            "timestamp": st, "parent_frame_id": WORLD, "child_frame_id": HELI,
            "translation": vec(rec.heli_pos_mj),
            "rotation": frames.quat_wxyz_to_xyzw(rec.heli_quat_mj),
        }))
        put("/tf", t_ns, dumps({
            "timestamp": st, "parent_frame_id": WORLD, "child_frame_id": DECK,
            "translation": vec(rec.deck_pos_mj),
            "rotation": frames.quat_wxyz_to_xyzw(rec.deck_quat_mj),
        }))
        put("/state", t_ns, dumps({
            "t": t,
            "s": {"n": x[0], "e": x[1], "d": x[2]},
            "v": {"n": x[3], "e": x[4], "d": x[5]},
            "euler": {"phi": x[6], "theta": x[7], "psi": x[8]},
            "omega": {"p": x[9], "q": x[10], "r": x[11]},
            "height_above_deck": float(rec.height_above_deck),
            "v_norm": -vn,
            "v_par": float(np.linalg.norm(v_rel - vn * dk.normal_up)),
            "wind": ned(rec.wind_ned),
            "phase": rec.phase,
        }))
        ref = rec.ref
        if ref is not None:
            msg = {"t": t, "s": ned(ref.position), "v": ned(ref.velocity),
                   "a": ned(ref.acceleration)}
            if ref.euler is not None:
                e = ref.euler
                msg["euler"] = {"phi": float(e[0]), "theta": float(e[1]), "psi": float(e[2])}
            if ref.omega is not None:
                w = ref.omega
                msg["omega"] = {"p": float(w[0]), "q": float(w[1]), "r": float(w[2])}
            put("/reference", t_ns, dumps(msg))
        u = rec.u.tolist()
        put("/control", t_ns, dumps({"t": t, "a": u[0], "b": u[1], "T_M": u[2], "T_T": u[3]}))
        e, er = dk.euler, dk.euler_rate
        put("/deck", t_ns, dumps({
            "t": t, "s": ned(dk.position),
            "euler": {"phi": float(e[0]), "theta": float(e[1]), "psi": float(e[2])},
            "v": ned(dk.velocity),
            "euler_rate": {"phi": float(er[0]), "theta": float(er[1]), "psi": float(er[2])},
            "normal_up": ned(dk.normal_up),
        }))
        if self._dp.due(t):
            for topic, data in self._dp.messages(t, t_ns):
                put(topic, t_ns, data)
        forces = {n: 0.0 for n in self._geom_names}
        for n, f in rec.skid_forces.items():
            forces[n] = float(f)
        total = float(sum(forces.values()))
        put("/contacts", t_ns, dumps({"t": t, "force": forces, "total": total,
                                      "in_contact": bool(rec.skid_forces)}))
        # the flown path, sampled at 10 Hz, republished with the scene
        if t - self._t_trail >= 0.1 - 1e-9:
            self._t_trail = t
            self._trail.append(np.array(rec.heli_pos_mj, dtype=float))
        if self.scene_hz > 0 and t * self.scene_hz + 1e-6 >= self._k_scene:
            self._k_scene = math.floor(t * self.scene_hz + 1e-6) + 1
            self._publish_scene(t_ns)

    def _publish_scene(self, t_ns: int) -> None:
        ents = [entity(t_ns, frame, eid, True, **prims) for frame, eid, prims in self._static]
        if len(self._trail) >= 2:
            pts = np.array(self._trail[-2000:])
            ents.append(entity(t_ns, WORLD, "path", False,
                                lines=[line_strip(pts, (0.9, 0.2, 0.1, 0.9), 2.0)]))
        if self._plan_mj is not None:  # the current plan too: a seek or a late client shows it
            ents.append(self._plan_entity(t_ns))
        self._put("/scene", t_ns, dumps({"deletions": [], "entities": ents}))

    def _plan_entity(self, t_ns: int) -> dict:
        return entity(t_ns, WORLD, "plan", False,
                      lines=[line_strip(self._plan_mj, (0.1, 0.8, 1.0, 1.0), 3.0)])

    def _publish_plan(self, t_ns: int, plan_ned: np.ndarray) -> None:
        self._plan_mj = frames.vec_to_mj(np.asarray(plan_ned, dtype=float).reshape(-1, 3))
        self._put("/scene", t_ns, dumps({"deletions": [], "entities": [self._plan_entity(t_ns)]}))
