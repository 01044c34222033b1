"""The shipped Foxglove layout (assets/foxglove/landing.json): Foxglove's layout format (panels
by id in configById, a mosaic tree of them), installed with the package data, and referencing
only topics, frames and message paths that a realistic landing's MCAP contains (or that are
announced in PENDING and checked as soon as the MCAP has them)."""

from __future__ import annotations

import collections
import json
import re
import tomllib
import warnings
from pathlib import Path

import pytest
from mcap.reader import make_reader

from heli_mj import ASSETS_DIR
from heli_mj.io.live import LAYOUT
from heli_mj.io.mcap.sink import McapSink
from heli_mj.missions.landing import land
from heli_mj.missions.presets import preset
from heli_mj.sim.touchdown import TouchdownConfig

ROOT = Path(__file__).resolve().parent.parent
PANEL_TYPES = {"3D", "Plot", "Image", "RosOut", "StateTransitions", "RawMessages"}
# topics the layout shows that this test's landing does not log (the rendered camera's
# images: `--vision render` only): checked when the MCAP has them
PENDING = {"/camera/down"}
SCENE_SCHEMA = "foxglove.SceneUpdate"
IMAGE_SCHEMAS = {"foxglove.CompressedImage", "foxglove.RawImage"}


@pytest.fixture(scope="module")
def layout() -> dict:
    return json.loads(LAYOUT.read_text())


@pytest.fixture(scope="module")
def logged(tmp_path_factory) -> dict:
    """A short realistic landing's MCAP: topic -> (schema name, a few decoded messages)."""
    path = tmp_path_factory.mktemp("layout") / "realistic.mcap"
    land(preset("realistic", max_time=2.5), sinks=[McapSink(path)])
    schemas, msgs = {}, collections.defaultdict(list)
    with open(path, "rb") as f:
        for schema, ch, m in make_reader(f).iter_messages():
            schemas[ch.topic] = schema.name
            if ch.message_encoding == "json" and len(msgs[ch.topic]) < 50:
                msgs[ch.topic].append(json.loads(m.data))
    return {"schemas": schemas, "msgs": msgs}


def _leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}, node
    assert node["direction"] in ("row", "column")
    assert 0 < node.get("splitPercentage", 50) < 100
    return _leaves(node["first"]) + _leaves(node["second"])


def _paths(layout) -> list[tuple[str, str]]:
    """(panel id, message path) of every plotted or charted series (reference lines left out)."""
    out = []
    for pid, cfg in layout["configById"].items():
        for s in cfg.get("paths", []):
            v = s["value"]
            if not re.fullmatch(r"-?\d+(\.\d*)?", v):
                out.append((pid, v))
    return out


def _topics(layout) -> set[str]:
    """Every topic the layout names: 3D panel topics, series' topics, image and log topics."""
    cfg = layout["configById"]
    topics = {path.split(".", 1)[0] for _, path in _paths(layout)}
    for pid, c in cfg.items():
        kind = pid.split("!", 1)[0]
        if kind == "3D":
            topics |= set(c.get("topics", {}))
        if "imageTopic" in c.get("imageMode", {}):
            topics.add(c["imageMode"]["imageTopic"])
        if kind == "RosOut":
            topics.add(c["topicToRender"])
    return topics


def _resolve(msg: dict, fields: list[str]):
    for f in fields:
        assert isinstance(msg, dict) and f in msg, f"{f} not in {sorted(msg)[:12]}"
        msg = msg[f]
    return msg


def test_layout_is_foxglove_layout_data(layout):
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes",
                           "playbackConfig"}
    ids = _leaves(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"]), "every panel placed exactly once"
    for pid in ids:
        kind, _, suffix = pid.partition("!")
        assert kind in PANEL_TYPES and suffix, pid
        assert layout["configById"][pid].get("foxglovePanelTitle"), pid


def test_layout_shows_what_the_brief_names(layout):
    cfg = layout["configById"]
    three_d = [c for pid, c in cfg.items() if pid.startswith("3D!")]
    assert len(three_d) == 1
    assert three_d[0]["followTf"] == "helicopter"
    assert three_d[0]["followMode"] in ("follow-position", "follow-pose")
    assert three_d[0]["topics"]["/scene"]["visible"]  # deck, helicopter, plan, flown path
    paths = {p for _, p in _paths(layout)}
    assert {"/state.height_above_deck", "/state.v_norm", "/state.v_par", "/control.a",
            "/control.b", "/control.T_M", "/control.T_T"} <= paths
    assert any(p.startswith("/estimate_error.") for p in paths)
    # the speeds are drawn against the sec. 6.1 limits, as reference lines of their panel
    lim = TouchdownConfig()
    speeds = next(c for c in cfg.values() if any(s["value"] == "/state.v_norm"
                                                  for s in c.get("paths", [])))
    refs = {float(s["value"]) for s in speeds["paths"] if s["value"][0].isdigit()}
    assert refs == {lim.v_norm_max, lim.v_par_max}
    assert any(c.get("imageMode", {}).get("imageTopic") for pid, c in cfg.items()
               if pid.startswith("Image!"))


def test_layout_references_only_what_the_mcap_contains(layout, logged):
    schemas, msgs = logged["schemas"], logged["msgs"]
    topics = _topics(layout)
    missing = topics - set(schemas)
    assert missing <= PENDING, f"the layout names topics no landing logs: {missing - PENDING}"
    if missing:
        warnings.warn(f"layout topics not logged yet (PENDING): {sorted(missing)}",
                      stacklevel=1)
    for pid, path in _paths(layout):
        topic, _, rest = path.partition(".")
        if topic in missing:
            continue
        assert msgs[topic], f"{pid}: {topic} has no JSON message"
        try:  # the whole path, not only its top field
            _resolve(msgs[topic][-1], rest.split("."))
        except AssertionError as e:
            raise AssertionError(f"{pid}: {path} does not resolve in {topic}: {e}") from None
    three_d = next(c for pid, c in layout["configById"].items() if pid.startswith("3D!"))
    for topic in three_d["topics"]:
        if topic not in missing:
            assert schemas[topic] == SCENE_SCHEMA, topic
    for pid, c in layout["configById"].items():
        image = c.get("imageMode", {}).get("imageTopic")
        if image and image not in missing:
            assert schemas[image] in IMAGE_SCHEMAS, image
        if pid.startswith("RosOut!"):
            assert schemas[c["topicToRender"]] == "foxglove.Log"
    # the frame the 3D panel follows is a /tf child frame
    children = {m["child_frame_id"] for m in msgs["/tf"]}
    assert three_d["followTf"] in children


def test_layout_is_installed_with_the_package(layout):
    assert LAYOUT == ASSETS_DIR / "foxglove" / "landing.json" and LAYOUT.is_file()
    data_files = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "data-files"]
    assert "assets/foxglove/landing.json" in data_files["share/heli_mj/assets/foxglove"]
    assert "assets/foxglove/landing.json" in (ROOT / "README.md").read_text()
