"""Live Foxglove: a landing served through the Foxglove SDK's WebSocket server reaches a client
speaking `foxglove.sdk.v1` (advertised channels, messages on /tf and /state), as the same
bytes as the MCAP written from the same messages; realtime pacing follows simulated time;
serving changes no result; the README's command runs with a client connected."""

from __future__ import annotations

import asyncio
import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from mcap.reader import make_reader

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

from heli_mj.errors import ConfigError  # noqa: E402
from heli_mj.io import live as live_mod  # noqa: E402
from heli_mj.io.live import LiveServer, LiveSink  # noqa: E402
from heli_mj.io.mcap.sink import TOPICS  # noqa: E402
from heli_mj.missions.landing import LandingConfig, land  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SUBPROTOCOL = "foxglove.sdk.v1"


def watch(url: str, seconds: float = 60.0, idle: float = 5.0) -> dict:
    """Connect, collect the advertised channels, subscribe to all, and record every message
    (topic -> [(log_time, payload)]) and time broadcast until the server closes or `idle`
    seconds pass without a message."""

    async def main():
        async with websockets.connect(url, subprotocols=[SUBPROTOCOL],
                                      open_timeout=20) as ws:
            info, chans = None, {}
            # the server advertises channel by channel: gather until it is quiet
            while len(chans) < len(TOPICS):
                m = json.loads(await asyncio.wait_for(ws.recv(), 20))
                if m["op"] == "serverInfo":
                    info = m
                elif m["op"] == "advertise":
                    chans.update({c["id"]: c for c in m["channels"]})
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": cid, "channelId": cid} for cid in chans]}))
            msgs: dict[str, list] = {}
            times = []
            loop = asyncio.get_running_loop()
            t_end = loop.time() + seconds
            try:
                while loop.time() < t_end:
                    m = await asyncio.wait_for(ws.recv(), idle)
                    if isinstance(m, bytes) and m[0] == 1:  # MessageData
                        sub = int.from_bytes(m[1:5], "little")
                        t_ns = int.from_bytes(m[5:13], "little")
                        msgs.setdefault(chans[sub]["topic"], []).append((t_ns, m[13:]))
                    elif isinstance(m, bytes) and m[0] == 2:  # Time
                        times.append(int.from_bytes(m[1:9], "little"))
            except (TimeoutError, websockets.ConnectionClosed):
                pass
            return {"info": info, "channels": {c["topic"]: c for c in chans.values()},
                    "msgs": msgs, "times": times}

    return asyncio.run(main())


def read_mcap(path) -> dict[str, list]:
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages():
            out.setdefault(ch.topic, []).append((m.log_time, m.data))
    return out


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A 2 s landing served live (waiting for the client) and written to an MCAP at once."""
    path = tmp_path_factory.mktemp("live") / "live.mcap"
    sink = LiveSink(port=0, wait_s=60, path=path)
    box: dict = {}

    def fly():
        try:
            box["result"] = land(LandingConfig(max_time=2.0), sinks=[sink])
        except BaseException as e:  # noqa: BLE001 - re-raised in the test's thread
            box["error"] = e

    th = threading.Thread(target=fly)
    th.start()
    try:
        seen = watch(sink.server.url)
    finally:
        th.join(120)
    if "error" in box:
        raise box["error"]
    return {"seen": seen, "sink": sink, "mcap": read_mcap(path), "result": box["result"]}


def test_client_gets_the_mcaps_channels_and_schemas(served):
    seen = served["seen"]
    assert seen["info"]["op"] == "serverInfo" and "time" in seen["info"]["capabilities"]
    chans = seen["channels"]
    assert set(chans) == set(TOPICS)
    for topic, ch in chans.items():
        assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema", topic
        assert ch["schemaName"] == TOPICS[topic]["title"], topic
        assert json.loads(ch["schema"]) == TOPICS[topic], topic


def test_client_receives_tf_and_state_as_the_mcap_bytes(served):
    live, mcap = served["seen"]["msgs"], served["mcap"]
    for topic in ("/tf", "/state"):
        got = live.get(topic, [])
        assert len(got) >= 0.9 * len(mcap[topic]) > 100, topic  # all but a first moment
        written = set(mcap[topic])
        assert all(m in written for m in got), topic  # same log time, same bytes
    state = json.loads(live["/state"][-1][1])
    assert {"s", "v", "euler", "omega", "height_above_deck", "v_norm", "v_par"} <= set(state)
    assert live["/touchdown"] == mcap["/touchdown"]  # the result, after the run
    frames = {json.loads(d)["child_frame_id"] for _, d in live["/tf"]}
    assert frames == {"helicopter", "deck"}


def test_scene_republishes_the_plan_for_late_clients(served):
    """Every 1 Hz republish of the scene after the first plan holds the latest plan."""
    latest, republished = None, 0
    for _, data in served["mcap"]["/scene"]:
        ents = {e["id"]: e for e in json.loads(data)["entities"]}
        if "sea" not in ents:  # a newly adopted plan (or the predicted deck path alone)
            if "plan" in ents:
                latest = ents["plan"]["lines"][0]["points"]
        elif latest is not None:
            assert ents["plan"]["lines"][0]["points"] == latest
            republished += 1
    assert latest is not None and republished >= 1


def test_server_broadcasts_simulated_time(served):
    times = served["seen"]["times"]
    assert len(times) > 100 and times == sorted(times)
    t_state = [t for t, _ in served["mcap"]["/state"]]
    assert times[-1] <= t_state[-1] + 10**7 and times[-1] >= 1.9e9  # 2 s of simulated time
    assert served["sink"].server.clients == 1


def test_serving_changes_no_result(served):
    alone = land(LandingConfig(max_time=2.0))
    r = served["result"]
    assert {k: v for k, v in r.items() if "wall" not in k} == \
        {k: v for k, v in alone.items() if "wall" not in k}


def test_realtime_sleeps_the_simulated_time(monkeypatch):
    """With a clock that only sleeping advances, pacing sleeps exactly the simulated span."""
    clock = {"t": 100.0, "slept": 0.0}

    def sleep(s):
        assert s > 0
        clock["t"] += s
        clock["slept"] += s

    monkeypatch.setattr(live_mod.time, "perf_counter", lambda: clock["t"])
    monkeypatch.setattr(live_mod.time, "sleep", sleep)
    srv = LiveServer(port=0, realtime=True, linger_s=0)
    try:
        srv.open({"/state": TOPICS["/state"]}, {})
        for k in range(50):
            for _ in range(2):  # two messages of one instant: one pause
                srv.publish("/state", 3_000_000_000 + k * 20_000_000, b"{}")
    finally:
        srv.close()
    assert clock["slept"] == pytest.approx(49 * 0.02)
    assert srv.max_lag_s == 0.0 and srv.messages == 100


def test_realtime_reports_lag_when_slower_than_real_time(monkeypatch):
    clock = {"t": 0.0}
    monkeypatch.setattr(live_mod.time, "perf_counter", lambda: clock["t"])
    srv = LiveServer(port=0, realtime=True, linger_s=0)
    try:
        srv.open({"/state": TOPICS["/state"]}, {})
        for k in range(5):
            clock["t"] += 0.03  # 30 ms of computing per 10 ms of simulated time
            srv.publish("/state", k * 10_000_000, b"{}")
    finally:
        srv.close()
    assert srv.max_lag_s == pytest.approx(4 * 0.02)


def test_bad_options_are_one_line_errors():
    for kw, what in (({"port": -1}, "port"), ({"port": 70000}, "port"), ({"port": 1.5}, "port"),
                     ({"wait_s": -1}, "wait_s"), ({"linger_s": float("nan")}, "linger_s"),
                     ({"backlog": 0}, "backlog")):
        with pytest.raises(ConfigError, match=what):
            LiveServer(**kw)
    with LiveServer(port=0) as a:
        with pytest.raises(ConfigError, match=f"{a.port}.*in use.*another port"):
            LiveServer(port=a.port)


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "heli_mj.cli.main", *args], text=True,
                          capture_output=True, timeout=120, **kw)


def test_live_options_need_live(tmp_path, capsys):
    from heli_mj.cli.main import main

    for extra in (["--realtime"], ["--port", "9000"], ["--live-wait", "3"]):
        rc = main(["land", "--no-video", "--no-plot", "--no-mcap", "--out", str(tmp_path),
                   *extra])
        err = capsys.readouterr().err
        assert rc == 2, extra
        assert err.count("\n") == 1 and "add --live" in err and extra[0] in err, err
    assert not list(tmp_path.iterdir())


def test_missing_sdk_names_the_extra(tmp_path, capsys, monkeypatch):
    from heli_mj.cli.main import main

    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove raises ImportError
    with pytest.raises(ConfigError, match=r"pip install 'heli-mj\[live\]'"):
        LiveServer(port=0)
    rc = main(["land", "--live", "--no-video", "--no-plot", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "heli-mj[live]" in err, err
    assert not list(tmp_path.iterdir())


def readme_command() -> list[str]:
    """The command of the README's "Live Foxglove" section."""
    text = (ROOT / "README.md").read_text()
    sec = text.split("## Live Foxglove", 1)[1].split("\n## ", 1)[0]
    cmds = re.findall(r"^(heli-mj land --live[^\n#]*)", sec, flags=re.M)
    assert cmds, "the Live Foxglove section shows no heli-mj land --live command"
    return cmds[0].split()[1:]


def test_readme_command_serves_a_landing(tmp_path):
    """The README's command as written, on a free port and into a temporary folder; a client
    watches the whole (real-time paced) landing."""
    argv = readme_command()
    assert "--realtime" in argv and "--live-wait" in argv
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "heli_mj.cli.main", *argv, "--port", "0", "--out", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        line = proc.stderr.readline()
        m = re.search(r"live on (ws://127\.0\.0\.1:\d+)", line)
        assert m, line + proc.stderr.read()
        seen = watch(m.group(1), seconds=110)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert re.search(r"live: ws://127\.0\.0\.1:\d+, \d+ messages, 1 client", out), out
    assert out.startswith("SAFE") or out.startswith("SUCCESS"), out
    for topic in ("/tf", "/state", "/control", "/touchdown"):
        assert seen["msgs"].get(topic), topic
    # the MCAP written beside holds the same /touchdown message
    assert read_mcap(tmp_path / "landing.mcap")["/touchdown"] == seen["msgs"]["/touchdown"]
