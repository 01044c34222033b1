"""Live Foxglove: a run served through the Foxglove SDK's WebSocket server while it flies.

One code path builds the messages (`heli_mj.io.mcap.sink.McapSink`); a `LiveServer` given to
it as `live` receives every message as the same bytes, on the same topics and with the same
JSON schemas as the MCAP file, and logs them on Foxglove SDK channels of its own context, so a
Foxglove client connected to `url` (Open connection > Foxglove WebSocket) sees the run as it
happens. Message times are simulated time (ns); the server also broadcasts that time (the
`time` capability), so Foxglove's clock is the simulation's.

`realtime=True` paces the run to the wall clock: before a message whose simulated time is
ahead of the wall time elapsed since the first message, the loop's thread sleeps. Sleeping
changes no result (the simulation is stepped by the same calls, only later); a run slower
than real time is not sped up, its worst lag is kept in `max_lag_s`. `wait_s` waits up to
that long, before the first message, for a client to subscribe, so nothing is missed.

Messages logged while no client is subscribed are dropped by the SDK (the scene, with the
current plan, is republished every second, so a late client still draws it).

    from heli_mj.io.live import LiveSink
    land(LandingConfig(), sinks=[LiveSink(port=8765, realtime=True)])
"""

from __future__ import annotations

import math
import threading
import time

from heli_mj import ASSETS_DIR
from heli_mj.errors import ConfigError
from heli_mj.io.mcap.sink import McapSink
from heli_mj.serde import dumps

# the Foxglove layout shipped with the package (Layouts > Import from file): 3D view following
# the helicopter, deck-relative height and speeds against the limits, inputs, events
LAYOUT = ASSETS_DIR / "foxglove" / "landing.json"
_INSTALL = "the live view needs foxglove-sdk: pip install 'heli-mj[live]'"


def _foxglove():
    try:
        import foxglove
        from foxglove.websocket import Capability
    except ImportError:
        raise ConfigError(_INSTALL) from None
    return foxglove, Capability


def _listener():
    """A Foxglove ServerListener (its other callbacks do nothing) that counts subscriptions
    and sets `subscribed` at the first one."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def __init__(self) -> None:
            self.subscribed = threading.Event()
            self.clients: set[int] = set()

        def on_subscribe(self, client, channel) -> None:
            self.clients.add(int(client.id))
            self.subscribed.set()

    return Listener()


class LiveServer:
    """A Foxglove WebSocket server for one run (`foxglove.sdk.v1` protocol).

    Options:
      port       TCP port (default 8765); 0 = any free port (`port` then tells which)
      host       address to listen on (default 127.0.0.1, this machine only)
      realtime   pace the run to the wall clock (see the module's docstring)
      wait_s     before the first message, wait up to this long for a client (0 = do not)
      linger_s   after the run, keep serving this long so clients get the last messages
      backlog    messages queued per client before the oldest are dropped (for a client
                 slower than the run; the default 16384 is about 23 s of simulated time at
                 the 100 Hz log rate, about 700 messages a second)

    The server listens from construction on (a port in use is a ConfigError before any
    flight); `close()` (or the sink's close, or leaving a `with` block) stops it.
    """

    def __init__(self, port: int = 8765, host: str = "127.0.0.1", realtime: bool = False,
                 wait_s: float = 0.0, linger_s: float = 0.5, backlog: int = 16384,
                 name: str = "heli_mj"):
        if not (isinstance(port, int) and not isinstance(port, bool) and 0 <= port <= 65535):
            raise ConfigError(f"live port={port!r} must be an integer in 0..65535 "
                              "(0 = any free port)")
        if not (isinstance(backlog, int) and not isinstance(backlog, bool) and backlog >= 1):
            raise ConfigError(f"live backlog={backlog!r} must be an integer >= 1 (messages)")
        for key, v in (("wait_s", wait_s), ("linger_s", linger_s)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"live {key}={v!r} must be a number >= 0 (seconds)")
        foxglove, Capability = _foxglove()
        self.host = host
        self.realtime = bool(realtime)
        self.wait_s = float(wait_s)
        self.linger_s = float(linger_s)
        self._listener = _listener()
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self._context,
                capabilities=[Capability.Time], server_listener=self._listener,
                message_backlog_size=backlog)
        except Exception as e:  # noqa: BLE001 - the SDK raises its own error types
            why = " ".join(str(e).split()) or type(e).__name__
            raise ConfigError(f"cannot serve live on {host}:{port} ({why}): pass another "
                              "port (0 = any free port)") from None
        self.port = int(self._server.port)
        self._channels: dict[str, object] = {}
        self._t0_wall: float | None = None
        self._t0_ns = 0
        self._t_last_ns = -1
        self.messages = 0  # messages handed to the SDK
        self.max_lag_s = 0.0  # with realtime: how far the run fell behind the wall clock
        self.waited_s = 0.0
        self._closed = False

    @property
    def url(self) -> str:
        """The address a Foxglove client connects to."""
        return f"ws://{self.host}:{self.port}"

    @property
    def clients(self) -> int:
        """How many distinct clients subscribed to a topic so far."""
        return len(self._listener.clients)

    # -- the `live` interface of McapSink --------------------------------------------------------
    def open(self, topics: dict[str, dict], meta: dict) -> None:
        """Advertise one channel per topic, with the MCAP's JSON schema; wait for a client."""
        foxglove, _ = _foxglove()
        for topic, schema in topics.items():
            self._channels[topic] = foxglove.Channel(
                topic, message_encoding="json", context=self._context,
                schema=foxglove.Schema(name=schema["title"], encoding="jsonschema",
                                       data=dumps(schema)))
        if self.wait_s > 0:
            t0 = time.perf_counter()
            if self._listener.subscribed.wait(self.wait_s):
                time.sleep(0.25)  # a client subscribes topic by topic: let the rest follow
            self.waited_s = time.perf_counter() - t0

    def publish(self, topic: str, t_ns: int, data: bytes) -> None:
        """Log one message (JSON bytes) at simulated time t_ns; paces with `realtime`."""
        if t_ns != self._t_last_ns:  # a new instant: pace, then tell clients the time
            now = time.perf_counter()
            if self._t0_wall is None:
                self._t0_wall, self._t0_ns = now, t_ns
            elif self.realtime:
                ahead = (t_ns - self._t0_ns) * 1e-9 - (now - self._t0_wall)
                if ahead > 0:
                    time.sleep(ahead)
                else:
                    self.max_lag_s = max(self.max_lag_s, -ahead)
            if t_ns > self._t_last_ns:
                self._server.broadcast_time(t_ns)
                self._t_last_ns = t_ns
        self._channels[topic].log(data, log_time=t_ns)
        self.messages += 1

    def close(self) -> None:
        """Stop serving (after `linger_s`, if a client is connected). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.linger_s > 0 and self._listener.clients:
                time.sleep(self.linger_s)
            for ch in self._channels.values():
                ch.close()
        finally:
            self._server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LiveSink(McapSink):
    """A run served live (and also written to `path` when one is given): the McapSink's
    messages, handed to `server` (a LiveServer; one is started from `server_kw` —
    port, host, realtime, wait_s, linger_s — when none is given). Closing the sink stops
    the server."""

    def __init__(self, server: LiveServer | None = None, path=None, rate_hz: float = 100.0,
                 scene_hz: float = 1.0, **server_kw):
        self.server = server if server is not None else LiveServer(**server_kw)
        try:
            super().__init__(path, rate_hz=rate_hz, scene_hz=scene_hz, live=self.server)
        except ConfigError:
            if server is None:
                self.server.close()
            raise
