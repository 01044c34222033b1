"""The MCAP's topics are documented: every channel of a landing's log has a JSON schema that
names its frame and units, every message validates against it, and every topic is a row of
the README's "MCAP topics" table with its schema and frame (the table is read, so a new topic
is a new row)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parent.parent
# a unit in parentheses ("(m/s)", "(deg; limit 10)", "(-)" for a pure number) or in the text
UNIT = re.compile(r"\((?:[^()]*\b)?(?:m|m/s|m/s\^2|rad|rad/s|deg|s|N|Hz)\b[^()]*\)|\(-\)|"
                  r"\b(?:m/s|rad/s|deg|metres|N)\b")


def readme_topics() -> dict[str, dict[str, str]]:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"^## MCAP topics\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert m, "README has no section 'MCAP topics'"
    rows = {}
    for line in m.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].startswith("`/"):
            rows[cells[0].strip("`")] = dict(zip(("schema", "frame", "units", "rate"),
                                                 cells[1:], strict=True))
    return rows


@pytest.fixture(scope="module")
def landing_log(tmp_path_factory):
    """A realistic landing's MCAP (the preset with the most topics), written by the CLI."""
    out = tmp_path_factory.mktemp("mcapdocs")
    r = subprocess.run([sys.executable, "-m", "heli_mj.cli.main", "land", "--preset",
                        "realistic", "--no-video", "--no-plot", "--json", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    channels: dict[str, tuple] = {}
    msgs: dict[str, list] = {}
    with open(out / "landing.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for ch in summary.channels.values():
            sc = summary.schemas[ch.schema_id]
            channels[ch.topic] = (sc.name, sc.encoding, sc.data, ch.message_encoding)
        for _, channel, message in reader.iter_messages():
            msgs.setdefault(channel.topic, []).append((message.log_time, message.data))
    return channels, msgs, json.loads(r.stdout)


def _leaf_descriptions(schema: dict, path: str = "") -> list[tuple[str, str]]:
    """(path, description) of every numeric field of a schema."""
    out = []
    for k, sub in schema.get("properties", {}).items():
        p = f"{path}.{k}" if path else k
        kinds = sub.get("type")
        kinds = kinds if isinstance(kinds, list) else [kinds]
        if "number" in kinds:
            out.append((p, sub.get("description", "")))
        if "properties" in sub:
            out += [(q, d or sub.get("description", "")) for q, d in _leaf_descriptions(sub, p)]
    return out


def test_every_channel_has_a_documented_schema(landing_log):
    channels, msgs, _ = landing_log
    assert {"/tf", "/scene", "/state", "/deck", "/touchdown"} <= set(channels)
    for topic, (name, encoding, data, msg_encoding) in channels.items():
        assert name and data, f"{topic}: empty schema"
        if encoding != "jsonschema":  # e.g. Foxglove's protobuf types: their own documentation
            continue
        assert msg_encoding == "json", topic
        schema = json.loads(data)
        assert schema.get("title") == name and schema.get("properties"), topic
        desc = schema.get("description", "")
        assert len(desc) > 20, f"{topic}: no description"
        if not name.startswith("foxglove."):  # heli_mj's own: every number says its unit
            for path, d in _leaf_descriptions(schema):
                assert UNIT.search(d), f"{topic} {path}: no unit in {d!r}"


def test_every_message_validates_against_its_schema(landing_log):
    channels, msgs, _ = landing_log
    for topic, items in msgs.items():
        if channels[topic][1] != "jsonschema":
            continue
        schema = json.loads(channels[topic][2])
        validator = jsonschema.Draft202012Validator(schema)
        for _, data in items[:: max(1, len(items) // 50)] + items[-1:]:
            errors = list(validator.iter_errors(json.loads(data)))
            assert not errors, f"{topic}: {errors[0].message}"


def test_touchdown_schema_is_the_result_and_says_s_e_is_metres(landing_log):
    channels, msgs, result = landing_log
    schema = json.loads(channels["/touchdown"][2])
    (_, data), = msgs["/touchdown"]
    msg = json.loads(data)
    assert msg == {k: v for k, v in result.items() if not k.endswith("wall_s")}
    assert set(schema["required"]) <= set(msg)
    undocumented = set(msg) - set(schema["properties"])
    assert not undocumented, f"/touchdown keys without a schema entry: {undocumented}"
    assert "METRES" in schema["properties"]["s_e"]["description"]
    assert "m/s" in schema["properties"]["v_norm"]["description"]


def test_every_topic_is_in_the_readme_table(landing_log):
    channels, msgs, result = landing_log
    rows = readme_topics()
    missing = sorted(set(channels) - set(rows))
    assert not missing, f"MCAP topics not in the README table: {missing}"
    duration = result["t_end"]
    for topic, (name, encoding, data, _) in channels.items():
        row = rows[topic]
        assert row["schema"] == name, topic
        desc = json.loads(data)["description"] if encoding == "jsonschema" else row["frame"]
        if "NED" in row["frame"]:
            assert "NED" in desc, topic
        if "z-up" in row["frame"]:
            assert "z-up" in desc, topic
        if row["rate"].startswith("log rate"):  # 100 Hz by default, per message
            per_tick = 2 if "2 per tick" in row["rate"] else 1
            n = len(msgs.get(topic, []))
            assert n <= per_tick * (100 * duration + 2), topic
            if "while" not in row["rate"]:
                assert n >= per_tick * (100 * duration - 2), (topic, n)
    assert len(msgs["/touchdown"]) == 1
