"""Scenario files: every setting of a landing, a sweep or a campaign written down in one TOML
file, under one schema read off the config dataclasses themselves (a field a config gains is a
key here, with no edit; a nested config dataclass is a sub-table, e.g. `[landing.mpc.limits]`).

    preset = "thesis"   the named configuration the file starts from (`missions.presets`)
    [landing]     LandingConfig, its nested configs as sub-tables   (land, sweep, campaign)
    [deck]        DeckSpec: the deck's motion                       (land)
    [gust]        GustSpec: a gust during the landing               (land)
    [helicopter]  HeliParams: Table 2.1                             (land, campaign)
    [outputs]     OutputSpec: video, MCAP and plot of a landing     (land)
    [sweep]       SweepSpec: how the Table 7.1 sweep runs           (sweep)
    [campaign]    CampaignRun (n, workers, out, backend) and CampaignConfig (its base
                  landing and helicopter are [landing] and [helicopter])   (campaign)

Precedence: defaults < preset < file < the command-line options given (`load(...,
overrides=...)`). The whole file is checked whichever command reads it: an unknown key is
refused naming its table and the allowed keys, a value of the wrong kind or outside its
setting's allowed values naming the file, line, table and key. Output paths in a file are
relative to the working directory, as on the command line. `dump` writes a complete, commented
file (help text, allowed values) that `load` reads back to the same scenario.

Plain data: importing this imports no mujoco.
"""

from __future__ import annotations

import ast
import dataclasses
import datetime
import functools
import inspect
import io
import json
import math
import re
import textwrap
import tokenize
import tomllib
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heli_mj.campaign.config import BACKENDS, CampaignConfig
from heli_mj.control.cascade import cascade_for
from heli_mj.errors import ConfigError, HeliMjError
from heli_mj.files import read_small_file
from heli_mj.missions.hover_config import HoverConfig
from heli_mj.missions.landing_config import LandingConfig
from heli_mj.missions.presets import DEFAULT_PRESET, PRESETS, preset, preset_cascade
from heli_mj.missions.scenario import DeckSpec, GustSpec
from heli_mj.model.params import HeliParams
from heli_mj.settings import allowed_text, check_settings, check_value, setting

MAX_BYTES = 1 << 20  # a scenario file holds a few hundred settings
VIEWS = ("chase", "wide", "both")
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow")
# H.264 yuv420p wants even sizes; 16 keeps the encoder's macroblocks whole
VIDEO_W, VIDEO_H = (64, 1920), (64, 1088)


def check_video_size(w: Any, h: Any, name: str = "size") -> None:
    """Raise ConfigError unless (w, h) is a video size: multiples of 16 within 64..1920 x
    64..1088."""
    ok = all(isinstance(v, int) and not isinstance(v, bool) for v in (w, h))
    if not ok or w % 16 or h % 16 or not (VIDEO_W[0] <= w <= VIDEO_W[1]
                                          and VIDEO_H[0] <= h <= VIDEO_H[1]):
        raise ConfigError(f"{name} {w}x{h}: width and height must be multiples of 16, "
                          f"{VIDEO_W[0]}..{VIDEO_W[1]} x {VIDEO_H[0]}..{VIDEO_H[1]}")


@dataclass(frozen=True)
class OutputSpec:
    """What `heli-mj land` writes: the video, the MCAP log and the plot."""

    folder: str = setting(".", "folder for landing.mp4, landing.mcap and landing.png")
    video: bool = setting(True, "write the video")
    mcap: bool = setting(True, "write the MCAP log")
    plot: bool = setting(True, "write the plot")
    video_file: str | None = setting(None, "video file (.mp4; unset: FOLDER/landing.mp4)",
                                     optional=True)
    mcap_file: str | None = setting(None, "MCAP log file (.mcap; unset: FOLDER/landing.mcap)",
                                    optional=True)
    plot_file: str | None = setting(None, "plot file (.png; unset: FOLDER/landing.png)",
                                    optional=True)
    fps: float = setting(30.0, "video frames per second", lo=0.0, hi=120.0, open_lo=True)
    size: tuple[int, int] = setting((640, 480), "video width and height, pixels (multiples "
                                    "of 16)", lo=VIDEO_W[0], hi=VIDEO_W[1])
    view: str = setting("chase", "camera: chase, wide, or both side by side", choices=VIEWS)
    shadows: bool = setting(False, "render shadows (2-3x slower)")
    reflections: bool = setting(False, "render the sea's reflections (about 2x slower)")
    antialias: bool = setting(False, "4x multisampling (about 1.6x slower on a CPU renderer)")
    overlay: bool = setting(True, "video overlay: time, phase, height above the deck, verdict")
    wind_arrows: bool = setting(False, "draw the mean air round the spot (wind over deck and "
                                "airwake) as arrows in the video and the MCAP scene")
    hold_s: float = setting(1.5, "the video holds its last frame with the verdict this long, s",
                            lo=0.0, hi=60.0)
    crf: int = setting(23, "H.264 quality (lower is better, larger files)", lo=0, hi=51)
    x264_preset: str = setting("veryfast", "H.264 encoder speed", choices=X264_PRESETS)
    log_rate_hz: float = setting(100.0, "MCAP message rate, Hz", lo=0.0, hi=1000.0,
                                 open_lo=True)
    mcap_scene_hz: float = setting(1.0, "MCAP: the 3D scene and the flown path republished at "
                                   "this rate, Hz (0: only at the start)", lo=0.0, hi=100.0)
    mcap_compression: str = setting("zstd", "MCAP chunk compression",
                                    choices=("zstd", "lz4", "none"))

    def __post_init__(self) -> None:
        check_settings(self)
        if not isinstance(self.size, tuple | list) or len(self.size) != 2:
            raise ConfigError(f"OutputSpec.size={self.size!r}: needs two integers (width, "
                              "height)")
        check_video_size(*self.size, name="OutputSpec.size")


@dataclass(frozen=True)
class SweepSpec:
    """How the Table 7.1 sweep runs."""

    workers: int | None = setting(None, "worker processes (unset: 2, or 1 on one core)",
                                  lo=1, hi=1024, optional=True)

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class CampaignRun:
    """How a campaign runs (what it flies is `CampaignConfig`)."""

    n: int = setting(100, "landings", lo=1, hi=1_000_000)
    workers: int | None = setting(None, "worker processes / local Ray CPUs (unset: all "
                                  "cores)", lo=1, hi=1024, optional=True)
    out: str = setting("campaign", "output folder; an existing campaign there is resumed")
    backend: str = setting("local", "run the landings in local processes or on Ray",
                           choices=BACKENDS)
    ray_address: str | None = setting(None, "Ray cluster to connect to (unset: $RAY_ADDRESS, "
                                      "else a local Ray)", optional=True)
    progress: bool = setting(True, "a progress bar on stderr (when it is a terminal)")

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class Table:
    """A top-level table of a scenario file: the dataclass(es) whose fields are its keys."""

    name: str
    classes: tuple[type, ...]
    used_by: tuple[str, ...]
    title: str
    exclude: Mapping[str, str] = dataclasses.field(default_factory=dict)  # key -> why not here


TABLES = (
    Table("landing", (LandingConfig,), ("land", "sweep", "campaign"),
          "the landing (thesis 6.2.3, 7.1); nested configs are sub-tables"),
    Table("deck", (DeckSpec,), ("land",), "the deck's motion"),
    Table("gust", (GustSpec,), ("land",), "a gust during the landing (thesis 5.3)"),
    Table("helicopter", (HeliParams,), ("land", "campaign"),
          "helicopter parameters (Table 2.1; FRD body axes, metres from the CG)"),
    Table("outputs", (OutputSpec,), ("land",), "the files a landing writes"),
    Table("sweep", (SweepSpec,), ("sweep",), "the 14 landings of Table 7.1"),
    Table("hover", (HoverConfig,), ("hover",),
          "station keeping over the pad (`heli-mj hover`); its air and actuators default to "
          "the preset's",
          exclude={"cascade": "the hover's cascade follows its actuators: the thesis's with "
                              "ideal ones, the redesigned one with realistic ones (and the "
                              "preset's thrust observer)"}),
    Table("campaign", (CampaignRun, CampaignConfig), ("campaign",),
          "Monte-Carlo landings: how they run and every randomization range",
          exclude={"base": "the campaign's landing is [landing]",
                   "params": "the campaign's helicopter is [helicopter]"}),
)
TABLE = {t.name: t for t in TABLES}


@dataclass(frozen=True)
class Scenario:
    """A resolved scenario: every table's config, defaults < preset < file < overrides.
    `campaign.base` is `landing` and `campaign.params` is `helicopter`."""

    preset: str
    landing: LandingConfig
    deck: DeckSpec
    gust: GustSpec
    helicopter: HeliParams
    outputs: OutputSpec
    sweep: SweepSpec
    campaign: CampaignConfig
    campaign_run: CampaignRun
    hover: HoverConfig = dataclasses.field(default_factory=HoverConfig)
    # the file it was read from, and the tables it sets to non-default values
    source: str | None = dataclasses.field(default=None, compare=False)
    file_tables: tuple[str, ...] = dataclasses.field(default=(), compare=False)

    def unused_tables(self, command: str) -> list[str]:
        """The file's tables that `command` does not read."""
        return [t for t in self.file_tables if command not in TABLE[t].used_by]


# -- reading ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Where:
    """Where a value came from: the file (for its line) or the command line, and its table."""

    source: str  # file path, or "command line"
    text: str | None
    path: tuple[str, ...]

    def sub(self, key: str) -> _Where:
        return _Where(self.source, self.text, (*self.path, key))

    @property
    def table(self) -> str:
        return f"[{'.'.join(self.path)}]"

    def at(self, key: str | None = None) -> str:
        """'FILE:LINE: [table]' (the line when it can be found)."""
        line = _line_of(self.text, self.path, key) if self.text is not None else None
        return f"{self.source}{f':{line}' if line else ''}: {self.table}"

    def error(self, key: str | None, msg: str) -> ConfigError:
        return ConfigError(f"{self.at(key)} {msg}")


_HEADER = re.compile(r"^\[\s*([^\[\]]+?)\s*\]")
_KEY = re.compile(r"^([A-Za-z0-9_\-.\"' ]+?)\s*=")


def _split_key(s: str) -> tuple[str, ...]:
    return tuple(p.strip().strip("\"'") for p in s.split("."))


def _line_of(text: str, path: tuple[str, ...], key: str | None) -> int | None:
    """The line of `key` in table `path` (a table's header when key is None), or None where
    the file's layout is beyond this simple scan (inline tables)."""
    want = (*path, key) if key is not None else tuple(path)
    header: tuple[str, ...] = ()
    for i, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if s.startswith("[["):
            header = ("[[",)
            continue
        m = _HEADER.match(s)
        if m:
            header = _split_key(m.group(1))
            if header == want:
                return i
            continue
        k = _KEY.match(s)
        if k:
            full = header + _split_key(k.group(1))
            if full[:len(want)] == want:
                return i
    return None


def read_toml(path: str | Path) -> tuple[dict, str]:
    """The parsed file and its text; a missing, oversized, binary or invalid file is one
    ConfigError naming it."""
    path = Path(path)
    if path.is_file() and path.stat().st_size > MAX_BYTES:
        raise ConfigError(f"scenario file {path} is larger than {MAX_BYTES} bytes")
    raw = read_small_file(path, "scenario file", ConfigError)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"scenario file {path} is not UTF-8 text (byte {e.start})") from None
    try:
        return tomllib.loads(text), text
    except (tomllib.TOMLDecodeError, ValueError) as e:  # ValueError: a 5000-digit integer
        raise ConfigError(f"scenario file {path} is not valid TOML: "
                          f"{' '.join(str(e).split())}") from None


def _init_fields(cls: type) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls) if f.init}


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - a forward reference only a type checker resolves
        return {}


def _dataclass_of(cls: type, f: dataclasses.Field) -> type | None:
    """The config dataclass a field holds (also for `X | None` fields whose default is None)."""
    if f.default_factory is not dataclasses.MISSING or f.default is not dataclasses.MISSING:
        default = (f.default_factory() if f.default_factory is not dataclasses.MISSING
                   else f.default)
        if dataclasses.is_dataclass(default):
            return type(default)
    hint = _hints(cls).get(f.name)
    for a in (*typing.get_args(hint), hint):
        if isinstance(a, type) and dataclasses.is_dataclass(a):
            return a
    return None


def _default(cls: type, f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def _kinds(default: Any, ann: str) -> set[str]:
    """What a TOML value for a field may be: from its default, else its annotation."""
    if isinstance(default, bool):
        return {"bool"}
    if isinstance(default, int | np.integer):
        return {"int"}
    if isinstance(default, float | np.floating):
        return {"float", "list"} if "tuple" in ann else {"float"}
    if isinstance(default, str):
        return {"str"}
    if isinstance(default, tuple | list):
        return {"list"} | ({"float"} if "float |" in ann else set())
    if isinstance(default, dict):
        return {"dict"}
    out = set()
    ann = re.sub(r"\[.*\]", "", ann)  # tuple[float, ...]: a list, whatever its items
    for word, kind in (("bool", "bool"), ("int", "int"), ("float", "float"), ("str", "str"),
                       ("tuple", "list"), ("list", "list"), ("dict", "dict")):
        if re.search(rf"\b{word}\b", ann):
            out.add(kind)
    if "float" in out:
        out.discard("int")  # an int is a number
    return out or {"any"}


_KIND_TEXT = {"bool": "true or false", "int": "an integer", "float": "a number",
              "str": "a string", "list": "a list", "dict": "a table", "any": "a value"}


def _kind_text(kinds: set[str]) -> str:
    return " or ".join(_KIND_TEXT[k] for k in sorted(kinds))


def _short(v: Any, n: int = 40) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _convert_list(v: list | tuple, default: Any, where: _Where, key: str) -> tuple:
    """A TOML array as the field's tuple: numbers as floats where the default's are floats,
    nested arrays as nested tuples."""
    proto = default[0] if isinstance(default, tuple | list) and default else None
    out = []
    for x in v:
        if isinstance(x, list | tuple):
            out.append(_convert_list(x, proto, where, key))
        elif isinstance(x, dict):
            raise where.error(key, f"{key}={_short(v)}: a list of values, not of tables")
        elif isinstance(proto, float | np.floating):
            if not _number(x):
                raise where.error(key, f"{key}={_short(v)}: expected a list of numbers")
            out.append(float(x))
        elif isinstance(proto, str) and not isinstance(x, str):
            raise where.error(key, f"{key}={_short(v)}: expected a list of strings")
        else:
            out.append(x)
    return tuple(out)


def _flat(v: Any):
    if isinstance(v, tuple | list):
        for x in v:
            yield from _flat(x)
    else:
        yield v


def _convert(v: Any, f: dataclasses.Field, default: Any, where: _Where) -> Any:
    key = f.name
    if isinstance(v, datetime.date | datetime.time):
        raise where.error(key, f"{key}={v}: dates and times are not settings")
    kinds = _kinds(default, str(f.type))
    if v is None:  # never from TOML; an override from Python resetting an optional value
        if default is None or "None" in str(f.type) or f.metadata.get("optional"):
            return None
        raise where.error(key, f"{key}=None: expected {_kind_text(kinds)}")
    if isinstance(v, bool):
        ok = "bool" in kinds or "any" in kinds
    elif isinstance(v, int):
        ok = bool(kinds & {"int", "float", "any"})
        if ok and "float" in kinds:
            v = float(v)
    elif isinstance(v, float):
        ok = bool(kinds & {"float", "any"})
    elif isinstance(v, str):
        ok = bool(kinds & {"str", "any"})
    elif isinstance(v, list | tuple):  # a tuple: an override from Python or the CLI
        ok = bool(kinds & {"list", "any"})
        if ok:
            v = _convert_list(v, default, where, key)
    elif isinstance(v, dict):
        ok = bool(kinds & {"dict", "any"})
    else:
        ok = False
    if not ok:
        raise where.error(key, f"{key}={_short(v)}: expected {_kind_text(kinds)}")
    for x in _flat(v):
        if isinstance(x, float) and not math.isfinite(x):
            raise where.error(key, f"{key}={_short(v)}: must be finite")
    if "help" in f.metadata:  # declared with heli_mj.settings.setting: its allowed values
        try:
            check_value(key, v, f.metadata)
        except ConfigError as e:
            raise where.error(key, str(e)) from None
    return v


def _allowed_keys(table: Table | None, cls: type | None) -> str:
    if table is not None:
        names = [n for c in table.classes for n in _init_fields(c) if n not in table.exclude]
    else:
        names = list(_init_fields(cls))
    return ", ".join(names)


def _check(cls: type, d: Any, where: _Where, table: Table | None = None,
           reference: Any = None) -> dict:
    """`d` (a TOML table) checked against `cls`'s fields (or the classes of a top-level
    `table`) and converted to their kinds: nested dicts for nested configs."""
    if not isinstance(d, dict):
        raise ConfigError(f"{where.at()} must be a table of settings, got {_short(d)}")
    classes = table.classes if table is not None else (cls,)
    fields: dict[str, tuple[type, dataclasses.Field]] = {}
    for c in classes:
        for name, f in _init_fields(c).items():
            fields.setdefault(name, (c, f))
    out: dict = {}
    for key, v in d.items():
        if table is not None and key in table.exclude:
            raise where.error(key, f"{key}: not a key here ({table.exclude[key]})")
        if key not in fields:
            raise where.error(key, f"unknown key {key!r}; allowed: "
                                   f"{_allowed_keys(table, cls)}")
        c, f = fields[key]
        default = getattr(reference, key) if reference is not None and \
            isinstance(reference, c) else _default(c, f)
        sub = _dataclass_of(c, f)
        if sub is not None:
            if not isinstance(v, dict):
                raise where.error(key, f"{key} is a table of settings: write "
                                       f"[{'.'.join((*where.path, key))}] and its keys")
            out[key] = _check(sub, v, where.sub(key),
                              reference=default if dataclasses.is_dataclass(default) else None)
        else:
            out[key] = _convert(v, f, default, where)
    return out


def _apply(obj: Any, d: dict, where: _Where) -> Any:
    """`obj` with the (checked) values of `d`; nested configs rebuilt the same way. A config
    that refuses the combination (its own checks) is named with the table."""
    if not d:
        return obj
    kw = {}
    for key, v in d.items():
        cur = getattr(obj, key)
        if isinstance(v, dict) and (dataclasses.is_dataclass(cur) or cur is None):
            f = _init_fields(type(obj))[key]
            sub = _dataclass_of(type(obj), f)
            if sub is not None:
                kw[key] = _apply(cur if cur is not None else sub(), v, where.sub(key))
                continue
        kw[key] = v
    try:
        return dataclasses.replace(obj, **kw)
    except (HeliMjError, ValueError, TypeError) as e:
        raise ConfigError(f"{where.at(next(iter(kw)) if len(kw) == 1 else None)}: "
                          f"{' '.join(str(e).split())}") from None


def _part(d: dict, cls: type) -> dict:
    names = _init_fields(cls)
    return {k: v for k, v in d.items() if k in names}


def check_file(raw: dict, where_source: str = "scenario", text: str | None = None) -> dict:
    """The whole parsed file checked against every table (whichever command reads it) and
    converted (lists to tuples, integers to floats where a number is meant)."""
    out: dict = {}
    for key, v in raw.items():
        if key == "preset":
            if v not in PRESETS:
                line = _line_of(text, (), "preset") if text is not None else None
                raise ConfigError(f"{where_source}{f':{line}' if line else ''}: preset={v!r} "
                                  f"is not one of {', '.join(PRESETS)}")
            out[key] = v
        elif key in TABLE:
            out[key] = _check(None, v, _Where(where_source, text, (key,)), table=TABLE[key])
        else:
            line = _line_of(text, (), key) if text is not None else None
            raise ConfigError(
                f"{where_source}{f':{line}' if line else ''}: unknown table or key {key!r}; "
                f"allowed: preset, {', '.join(f'[{t.name}]' for t in TABLES)}")
    return out


def load(path: str | Path | None = None, *, preset_name: str | None = None,
         overrides: Mapping[str, Any] | None = None,
         default_preset: str = DEFAULT_PRESET) -> Scenario:
    """The scenario of file `path` (None: no file) on top of `preset_name` (None: the file's
    `preset`, else `default_preset`), with `overrides` (a dict shaped like the file, e.g.
    {"landing": {"dt_pf": 2.0}, "deck": {"model": "seastate"}}: the command-line options
    given) on top of the file."""
    raw, text = read_toml(path) if path is not None else ({}, None)
    src = str(path) if path is not None else "scenario"
    file = check_file(raw, src, text)
    cli = check_file(dict(overrides or {}), "command line")
    name = preset_name or file.get("preset") or default_preset
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is not one of {', '.join(PRESETS)}")

    def layered(obj: Any, table: str) -> Any:
        for layer, source, txt in ((file, src, text), (cli, "command line", None)):
            d = layer.get(table, {})
            obj = _apply(obj, _part(d, type(obj)), _Where(source, txt, (table,)))
        return obj

    landing = layered(preset(name), "landing")
    # the cascade follows the actuators unless one was given, as in `presets.preset`
    if not any("cascade" in layer.get("landing", {}) for layer in (file, cli)):
        landing = dataclasses.replace(landing, cascade=preset_cascade(name, landing.actuators))
    heli = layered(HeliParams(), "helicopter")
    sc = Scenario(
        preset=name, landing=landing, deck=layered(DeckSpec(), "deck"),
        gust=layered(GustSpec(), "gust"), helicopter=heli,
        outputs=layered(OutputSpec(), "outputs"), sweep=layered(SweepSpec(), "sweep"),
        campaign=layered(CampaignConfig(base=landing, params=heli), "campaign"),
        campaign_run=layered(CampaignRun(), "campaign"),
        hover=layered(_preset_hover(name), "hover"),
        source=None if path is None else str(path))
    given = tuple(t.name for t in TABLES if file.get(t.name) and _differs(sc, t))
    return dataclasses.replace(sc, file_tables=given)


def _preset_hover(name: str) -> HoverConfig:
    """A station keeping in the air and through the actuators of preset `name` (and with the
    thrust observer of its cascade, if it has one: realistic_air's)."""
    cfg = preset(name)
    f = cfg.cascade.thrust_observer_hz
    cascade = (dataclasses.replace(cascade_for(cfg.actuators.realistic), thrust_observer_hz=f,
                                   thrust_observer_limit=cfg.cascade.thrust_observer_limit)
               if f > 0.0 else None)
    return HoverConfig(air=cfg.air, actuators=cfg.actuators, cascade=cascade)


def _table_objects(sc: Scenario, table: Table) -> list[Any]:
    if table.name == "campaign":
        return [sc.campaign_run, sc.campaign]
    return [getattr(sc, table.name)]


def _differs(sc: Scenario, table: Table) -> bool:
    if table.name == "landing":
        return sc.landing != preset(sc.preset)
    defaults = [c() for c in table.classes]
    if table.name == "hover":
        defaults = [_preset_hover(sc.preset)]
    objs = _table_objects(sc, table)
    if table.name == "campaign":
        defaults[1] = CampaignConfig(base=sc.landing, params=sc.helicopter)
    return objs != defaults


# -- writing ------------------------------------------------------------------------------------
@functools.cache
def _source_comments(cls: type) -> dict[str, str]:
    """The comments written beside or above each field in the class's source (the help of
    fields not declared with `setting`); {} when the source is not available."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            src = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        comments: dict[int, str] = {}
        try:
            for tok in tokenize.generate_tokens(io.StringIO(src).readline):
                if tok.type == tokenize.COMMENT:
                    comments[tok.start[0]] = tok.string.lstrip("#").strip()
        except (tokenize.TokenError, SyntaxError):
            continue
        lines = src.splitlines()
        body = ast.parse(src).body[0]
        for node in getattr(body, "body", []):
            if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
                continue
            text = [comments[i] for i in range(node.lineno, (node.end_lineno or node.lineno)
                                               + 1) if i in comments]
            if not text:  # the comment block right above the field
                i = node.lineno - 1
                above = []
                while i >= 1 and i in comments and lines[i - 1].strip().startswith("#"):
                    above.insert(0, comments[i])
                    i -= 1
                text = above
            if text:
                out[node.target.id] = " ".join(text)
    return out


def field_help(cls: type, f: dataclasses.Field) -> str:
    """A field's help: its `setting` help, its unit and source (HeliParams), or the comment
    written beside it in the source."""
    m = f.metadata
    if m.get("help"):
        return m["help"]
    if "unit" in m:
        return "; ".join(x for x in (m["unit"], m.get("source", "")) if x)
    return _source_comments(cls).get(f.name, "")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def toml_value(v: Any) -> str:
    """A value as TOML text (tuples as arrays, dicts as inline tables)."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, tuple | list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(str(k))} = {toml_value(x)}"
                               for k, x in v.items()) + "}"
    raise ConfigError(f"{v!r} has no TOML form")


def _list_text(default: Any, ann: str) -> str:
    """'a list of 3 numbers' from a tuple default (its length when the annotation fixes it)."""
    items = list(default) if isinstance(default, tuple | list) else []
    if items and all(isinstance(x, tuple | list) for x in items):
        what = "lists"
    elif items and all(_number(x) or isinstance(x, np.number) for x in items):
        what = "numbers"
    elif items and all(isinstance(x, str) for x in items):
        what = "strings"
    else:
        return "a list"
    m = re.fullmatch(r"tuple\[([^\[\]]*)\]", ann.strip())
    n = f"{len(m.group(1).split(','))} " if m and "..." not in m.group(1) else ""
    return f"a list of {n}{what}"


def _allowed(f: dataclasses.Field, default: Any) -> str:
    m = f.metadata
    kinds = _kinds(default, str(f.type))
    if "help" in m and (m.get("choices") or m.get("lo") is not None or m.get("hi") is not None):
        text = allowed_text(m)
        if kinds == {"int"}:
            text = text.replace("a finite number", "an integer")
        elif isinstance(default, tuple):
            text = text.replace("a finite number", _list_text(default, str(f.type)) + ", each")
    elif m.get("positive"):
        text = "a finite number > 0"
    elif kinds == {"list"}:
        text = _list_text(default, str(f.type))
    else:
        text = _kind_text(kinds)
    if m.get("optional") or default is None or "None" in str(f.type):
        text += ", or unset"
    return text


def _comment(text: str, width: int = 96) -> list[str]:
    return textwrap.wrap(text, width, initial_indent="# ", subsequent_indent="# ") or []


def _write_table(lines: list[str], path: tuple[str, ...], objs: list[Any], title: str,
                 exclude: Mapping[str, str]) -> None:
    lines.append("")
    lines.extend(_comment(title))
    lines.append(f"[{'.'.join(path)}]")
    subs = []
    for obj in objs:
        cls = type(obj)
        for name, f in _init_fields(cls).items():
            if name in exclude:
                continue
            v = getattr(obj, name)
            sub = _dataclass_of(cls, f)
            if sub is not None and (v is None or dataclasses.is_dataclass(v)):
                subs.append((name, sub, v, field_help(cls, f)))
                continue
            help_ = field_help(cls, f)
            help_ = help_.rstrip(".")
            lines.extend(_comment(f"{help_}{'; ' if help_ else ''}allowed: {_allowed(f, v)}"))
            lines.append(f"# {name} =" if v is None else f"{name} = {toml_value(v)}")
    for name, sub, v, help_ in subs:
        doc = (inspect.getdoc(sub) or "").split("\n\n")[0].replace("\n", " ")
        if doc.startswith(f"{sub.__name__}("):  # the signature dataclass writes, no docstring
            doc = ""
        text = ". ".join(x.rstrip(".") for x in (help_, doc) if x) or sub.__name__
        if v is None:  # an optional nested config, unset
            lines.append("")
            lines.extend(_comment(f"{text} (unset; write [{'.'.join((*path, name))}] to set "
                                  "it)"))
            continue
        _write_table(lines, (*path, name), [v], text, {})


def dump(sc: Scenario | None = None) -> str:
    """The complete scenario as commented TOML: every key of every table with its help and
    allowed values (unset optional values as commented keys); `load` reads it back to `sc`
    (default: the defaults)."""
    sc = sc or load()
    lines = [
        "# heli_mj scenario file: every setting of `heli-mj land`, `sweep` and `campaign`.",
        "# Precedence: defaults < preset < this file < the command-line options given.",
        "# A command reads the tables it uses (noted above each) and checks them all.",
        "# Frames and units are the thesis's: NED world, FRD body, SI units (angles in rad "
        "unless _deg).",
        "",
        *_comment(f"the named configuration this file starts from: {', '.join(PRESETS)} "
                  "(thesis: the thesis's assumptions; realistic: sensors and an estimator)"),
        f"preset = {toml_value(sc.preset)}",
    ]
    for t in TABLES:
        _write_table(lines, (t.name,), _table_objects(sc, t),
                     f"{t.title} (used by {', '.join(t.used_by)})", t.exclude)
    return "\n".join(lines) + "\n"
