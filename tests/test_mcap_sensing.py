"""The MCAP log of a realistic landing: every sensor's topic at its own rate with its times of
validity and arrival, the estimate with its spreads and the estimation error, readable by
mcap's reader; the thesis preset's log has none of them."""

from __future__ import annotations

import collections
import json

import numpy as np
import pytest
from mcap.reader import make_reader

from heli_mj.io import McapSink
from heli_mj.io.mcap.sensing import TOPICS
from heli_mj.missions.landing import fly_sim
from heli_mj.missions.presets import preset

SCHEMA_NAMES = {
    "/sensors/imu": "heli_mj.sensors.Imu", "/sensors/gnss": "heli_mj.sensors.Gnss",
    "/sensors/rtk": "heli_mj.sensors.Rtk", "/sensors/heading": "heli_mj.sensors.Heading",
    "/sensors/altimeter": "heli_mj.sensors.Altimeter", "/sensors/skids": "heli_mj.sensors.Skids",
    "/sensors/tag": "heli_mj.sensors.Tag", "/sensors/ship": "heli_mj.sensors.Ship",
    "/estimate": "heli_mj.Estimate", "/estimate_error": "heli_mj.EstimateError",
}


def _read(path):
    msgs, schemas = collections.defaultdict(list), {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            schemas[channel.topic] = json.loads(schema.data)
            assert schema.name == SCHEMA_NAMES.get(channel.topic, schema.name)
            msgs[channel.topic].append((message.log_time, json.loads(message.data)))
    return msgs, schemas


@pytest.fixture(scope="module")
def realistic_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "real.mcap"
    cfg = preset("realistic")
    r, _, sim = fly_sim(cfg, sinks=[McapSink(path)], keep_history=True)
    return _read(path), r, sim, cfg


def test_every_sensing_topic_is_logged_with_its_schema(realistic_log):
    (msgs, schemas), r, _, _ = realistic_log
    assert set(SCHEMA_NAMES) == set(TOPICS)
    for topic in SCHEMA_NAMES:
        assert msgs[topic], topic
        desc = json.dumps(schemas[topic])
        assert "(s)" in desc  # units in the field descriptions
    for topic in ("/sensors/gnss", "/sensors/rtk", "/sensors/ship", "/estimate"):
        assert "NED" in json.dumps(schemas[topic]), topic
    assert "FRD" in json.dumps(schemas["/sensors/imu"])
    assert "camera frame" in json.dumps(schemas["/sensors/tag"])


def test_each_sensor_at_its_own_rate_and_latency(realistic_log):
    """The readings' times of validity step at 1 / rate (median spacing within 10 %, and no
    more than 10 % of the samples missing where the sensor has no outages) and arrive their
    latency later (the message's log time)."""
    (msgs, _), r, sim, cfg = realistic_log
    s = cfg.sensing
    t_end = r["t_end"]
    expected = {"/sensors/imu": (s.imu.rate_hz, s.imu.latency_s, True),
                "/sensors/gnss": (s.gnss.rate_hz, s.gnss.latency_s, True),
                "/sensors/rtk": (s.rtk.rate_hz, s.rtk.latency_s, False),  # outages
                "/sensors/heading": (s.heading.rate_hz, s.heading.latency_s, True),
                "/sensors/altimeter": (s.altimeter.rate_hz, s.altimeter.latency_s, True),
                "/sensors/skids": (s.skids.rate_hz, s.skids.latency_s, True),
                "/sensors/tag": (s.camera.rate_hz, s.camera.latency_s, False),  # in view only
                "/sensors/ship": (sim.perception.ship_link.config.rate_hz,
                                  sim.perception.ship_link.config.latency_s, True)}
    for topic, (rate, latency, complete) in expected.items():
        t = np.array([m["t"] for _, m in msgs[topic]])
        arrival = np.array([ns * 1e-9 for ns, _ in msgs[topic]])
        assert np.all(np.diff(t) > 0), topic
        measured = 1.0 / float(np.median(np.diff(t)))
        assert measured == pytest.approx(rate, rel=0.10), (topic, measured)
        if complete:
            assert len(t) >= 0.9 * rate * (t_end - latency) - 1, (topic, len(t))
        np.testing.assert_allclose(arrival - t, latency, atol=1e-6, err_msg=topic)
        np.testing.assert_allclose([m["t_arrival"] for _, m in msgs[topic]], arrival,
                                   atol=1e-9, err_msg=topic)


def test_readings_are_what_the_filter_was_fed(realistic_log):
    (msgs, _), r, sim, _ = realistic_log
    imu = msgs["/sensors/imu"]
    # at rest on its skids at the end the accelerometer reads about -g along body z
    assert imu[-1][1]["accel"]["z"] == pytest.approx(-9.81, abs=0.5)
    skids = [m["any"] for _, m in msgs["/sensors/skids"]]
    assert not skids[0] and skids[-1]
    t_loaded = next(m["t"] for _, m in msgs["/sensors/skids"] if m["any"])
    # the pilot learns of it at the next tick (4 ms)
    assert t_loaded <= sim.perception.t_weight_on_skids < t_loaded + 0.0041
    assert set(msgs["/sensors/skids"][-1][1]["loaded"]) == {"skid_left", "skid_right"}
    tag = msgs["/sensors/tag"][-1][1]
    assert 0.0 < tag["position"]["z"] < 10.0  # in front of the camera


def test_estimate_and_error_topics_match_the_filter(realistic_log):
    (msgs, _), r, sim, _ = realistic_log
    est = msgs["/estimate"]
    err = msgs["/estimate_error"]
    assert len(est) == len(err) and len(est) == pytest.approx(100 * r["t_end"], rel=0.02)
    hist = {round(t, 6): (e, x) for t, e, x in sim.perception.history}
    for (_, m), (_, me) in list(zip(est, err, strict=True))[::50]:
        e, x = hist[round(m["t"], 6)]
        assert m["s"]["d"] == e.x[2] and m["euler"]["theta"] == e.x[7]
        assert m["sigma"]["s"]["n"] == pytest.approx(np.sqrt(e.P[0, 0]))
        assert me["s"]["n"] == pytest.approx(e.x[0] - x[0], abs=1e-12)
        assert me["nees"] >= 0.0
    sig = [m["sigma"]["s"]["d"] for _, m in est]
    assert 0.0 < min(sig) and max(sig) < 0.1


def test_thesis_log_has_no_sensing_topics(tmp_path):
    path = tmp_path / "thesis.mcap"
    cfg = preset("thesis", max_time=1.0)
    fly_sim(cfg, sinks=[McapSink(path)])
    msgs, _ = _read(path)
    assert msgs["/state"] and not set(msgs) & set(TOPICS)


def test_same_seed_same_sensing_log(tmp_path):
    """Two realistic runs of the same seed write the same bytes (sensor topics included)."""
    cfg = preset("realistic", max_time=1.5)
    paths = [tmp_path / "a.mcap", tmp_path / "b.mcap"]
    for p in paths:
        fly_sim(cfg, sinks=[McapSink(p)])
    a, b = (p.read_bytes() for p in paths)
    assert a == b and b"/sensors/imu" in a
