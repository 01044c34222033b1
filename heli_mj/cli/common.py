"""What every command shares, declared once: the one-line-error parser, argument types, the
JSON/human output, the helicopter parameters option, the progress bar (tqdm), the options
built from the config dataclasses' fields (`heli_mj.settings`) and the record of the files a
command writes (`OUTPUTS`, for the one line printed when a run is interrupted)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from heli_mj import progress
from heli_mj.errors import ConfigError
from heli_mj.files import writable_dir  # noqa: F401 - re-exported for the commands
from heli_mj.serde import jsonable

# anything float() reads that starts with "-" is a value, not an option: "--dt-pf -inf" is
# refused as not finite instead of as a missing argument
_NUMBER = re.compile(r"^-(\d+\.?\d*(e[-+]?\d+)?|\.\d+(e[-+]?\d+)?|inf(inity)?|nan)$", re.I)


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        self.exit(2, f"heli-mj: error: {' '.join(message.split())}\n")

    def _parse_optional(self, arg_string):
        if _NUMBER.match(arg_string):
            return None
        return super()._parse_optional(arg_string)


class Outputs:
    """The files a command writes, so that an interrupted run can say in one line which are
    closed and readable and which were removed (or never started)."""

    def __init__(self) -> None:
        self._items: list[tuple[Path, Any]] = []
        self._notes: list[Callable[[], str]] = []

    def clear(self) -> None:
        self._items.clear()
        self._notes.clear()

    def add(self, path: Path, sink: Any = None) -> None:
        """A file a sink writes (`sink.removed` names why it was removed, if it was)."""
        self._items.append((Path(path), sink))

    def add_note(self, note: Callable[[], str]) -> None:
        """A command's own words for what it leaves behind (e.g. a campaign's rows)."""
        self._notes.append(note)

    def note(self) -> str:
        parts = []
        for path, sink in self._items:
            removed = getattr(sink, "removed", None)
            if removed:
                parts.append(f"{path} removed ({removed})")
            elif path.exists():
                parts.append(f"{path} closed and readable")
            else:
                parts.append(f"{path} not written")
        for fn in self._notes:
            try:
                text = fn()
            except Exception:  # noqa: BLE001 - a note must not hide the interrupt
                text = ""
            if text:
                parts.append(text)
        return "; ".join(parts)


OUTPUTS = Outputs()


def finite(name: str, lo: float | None = None, hi: float | None = None, open_lo: bool = False):
    """argparse type: a finite float in [lo, hi] (lo excluded with open_lo)."""

    def conv(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {s!r}")
        if lo is not None and (v <= lo if open_lo else v < lo):
            raise argparse.ArgumentTypeError(
                f"{name}={s} is out of range: allowed {'>' if open_lo else '>='} {lo}"
                + (f" and <= {hi}" if hi is not None else ""))
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"{name}={s} is out of range: allowed <= {hi}")
        return v

    return conv


def int_arg(name: str, lo: int, hi: int | None = None):
    """argparse type: an integer >= lo (and <= hi), with a one-line message naming the option."""

    def conv(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {s!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(
                f"{name}={s} is out of range: allowed >= {lo}"
                + (f" and <= {hi}" if hi is not None else ""))
        return v

    return conv


def list_arg(name: str, choices: tuple | None = None, conv: Callable = str):
    """argparse type: a comma-separated list (of `choices`, converted by `conv`)."""

    def parse(s: str) -> tuple:
        items = [x.strip() for x in s.split(",") if x.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"{name} needs a comma-separated list, got {s!r}")
        try:
            vals = tuple(conv(x) for x in items)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: {s!r} is not a list of numbers") from None
        if choices is not None:
            bad = [v for v in vals if v not in choices]
            if bad:
                raise argparse.ArgumentTypeError(
                    f"{name}: {', '.join(map(str, bad))} not one of "
                    f"{', '.join(map(str, choices))}")
        return vals

    return parse


def size_arg(s: str) -> tuple[int, int]:
    """argparse type: a video size WxH, multiples of 16 (H.264 yuv420p)."""
    from heli_mj.io.scenario_file import check_video_size

    try:
        w, h = (int(v) for v in s.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WxH like 640x480, got {s!r}") from None
    try:
        check_video_size(w, h, name="--size")
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return w, h


def emit(args: argparse.Namespace, result: dict, human: str) -> None:
    """One JSON object on stdout with --json, else the human text."""
    if getattr(args, "json", False):
        print(json.dumps(jsonable(result)))
    else:
        print(human)


def params(args: argparse.Namespace, check_hover: bool = True):
    """The helicopter parameters: --params FILE.toml, else the scenario file's [helicopter]
    (--config), else Table 2.1. With `check_hover`, a helicopter that cannot hover within the
    default input limits is refused here (one line, saying by how much)."""
    from heli_mj.model.params import HeliParams

    if getattr(args, "params", None):
        p = HeliParams.from_toml(args.params)
    elif getattr(args, "config", None):
        p = scenario(args).helicopter
    else:
        p = HeliParams()
    if check_hover:
        from heli_mj.control.cascade import CascadeConfig
        from heli_mj.model.trim import check_hover as check
        from heli_mj.model.trim import trim
        from heli_mj.planning.config import MPCLimits

        lim = MPCLimits()
        check(trim(p), CascadeConfig().T_M_limits, lim.flap_rad, lim.euler_deg)
    return p


def progress_bar(label: str) -> Callable[[int, int], None] | None:
    """A tqdm progress bar on stderr as a `progress(done, total)` callback (heli_mj.progress);
    None (silent) when stderr is not a terminal."""
    return progress.callback(label)


# -- options built from config dataclass fields ----------------------------------------------
def _field(cls: type, name: str) -> dataclasses.Field:
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f
    raise ConfigError(f"{cls.__name__} has no field {name!r}")


def add_config_options(p: argparse.ArgumentParser, cls: type, names: Sequence[str],
                       prefix: str = "cfg_", unset: bool = False) -> None:
    """Add the command-line flags of `cls`'s fields `names` (declared with
    `heli_mj.settings.setting`); defaults are the dataclass's, so a run without flags is the
    config built with its defaults (`unset`: the default is None, "not given", for a preset
    to fill in). `config_overrides(args, prefix)` collects them."""
    default = cls()
    for name in names:
        f = _field(cls, name)
        meta = f.metadata
        flag = meta.get("flag")
        if not flag:
            raise ConfigError(f"{cls.__name__}.{name} has no command-line flag")
        dv = getattr(default, name)
        _FLAGS[f"{prefix}{name}"] = flag
        kw: dict[str, Any] = {"dest": f"{prefix}{name}", "help": meta.get("help", "")}
        if meta.get("choices"):
            kw["choices"] = meta["choices"]
            if isinstance(dv, int) and not isinstance(dv, bool):
                kw["type"] = int
        elif isinstance(dv, bool):
            raise ConfigError(f"{cls.__name__}.{name}: boolean options are not generated")
        elif isinstance(dv, int) and not isinstance(dv, bool):
            kw["type"] = int_arg(flag, int(meta["lo"]) if meta.get("lo") is not None else -2**63,
                                 int(meta["hi"]) if meta.get("hi") is not None else None)
        else:
            kw["type"] = finite(flag, meta.get("lo"), meta.get("hi"), meta.get("open_lo", False))
        # a flag not given leaves the field at the dataclass's default (and `given_options`
        # can tell which flags the user typed)
        kw["default"] = argparse.SUPPRESS
        if isinstance(dv, tuple):
            kw["nargs"] = len(dv)
            kw["metavar"] = ("X", "Y", "Z")[:len(dv)] if len(dv) <= 3 else None
            kw["help"] += f" (default {' '.join(f'{v:g}' for v in dv)})"
        else:
            if "choices" not in kw:
                kw["metavar"] = name.upper()
            if unset:
                kw["help"] += " (default: the preset's)"
            elif dv is not None:
                kw["help"] += f" (default {dv})"
        p.add_argument(flag, **kw)


_FLAGS: dict[str, str] = {}  # dest -> flag of the options add_config_options made


def given_options(args: argparse.Namespace) -> list[str]:
    """The flags of config options the user typed."""
    return [_FLAGS[k] for k in vars(args) if k in _FLAGS]


def refuse_stray(flags: Sequence[str], only_to: str, fix: str) -> None:
    """One line refusing options that would be ignored here: "--a, --b apply only to
    `only_to`: `fix`" (nothing when `flags` is empty)."""
    if flags:
        raise ConfigError(f"{', '.join(flags)} {'applies' if len(flags) == 1 else 'apply'} "
                          f"only to {only_to}: {fix}")


def add_preset_options(p: argparse.ArgumentParser, default: str | None = None,
                       default_help: str | None = None) -> None:
    """`--config FILE.toml` (a scenario file), `--preset`, the sensing switches `--sensing`,
    `--vision`, the air and actuator switches and the gear's `--gear`, `--deck-friction`
    (which override the preset's); `landing_config(args)` builds the
    LandingConfig from them. `default`: the preset flown when neither `--preset` nor the file
    names one (None: `presets.CLI_DEFAULT_PRESET`); `default_help` says so in other words."""
    from heli_mj.estimation.onboard import SensingConfig
    from heli_mj.missions.presets import CLI_DEFAULT_PRESET, PRESETS
    from heli_mj.sim.gear_config import GearConfig

    default = default or CLI_DEFAULT_PRESET
    p.add_argument("--config", metavar="FILE.toml",
                   help="scenario file: every setting of the run (`heli-mj config --defaults` "
                        "prints them all); the options given here override it")
    p.add_argument("--preset", choices=PRESETS, default=None,
                   help=f"named configuration: the thesis's assumptions, realistic sensing, "
                        f"or realistic sensing in realistic air through realistic actuators "
                        f"(default: the scenario file's, else {default_help or default})")
    p.set_defaults(default_preset=default)
    add_config_options(p, SensingConfig, ("mode", "vision"), prefix="sense_", unset=True)
    add_config_options(p, GearConfig, ("mode", "deck_friction", "deck_lock"), prefix="gear_",
                       unset=True)
    from heli_mj.missions.landing_config import DeckPredictionConfig

    add_config_options(p, DeckPredictionConfig, ("predictor",), prefix="pred_", unset=True)
    add_air_options(p)


def add_air_options(p: argparse.ArgumentParser) -> None:
    """The air and actuator switches (`AirConfig`, `ActuatorsConfig`), over the preset's."""
    from heli_mj.model.actuators import ActuatorsConfig
    from heli_mj.world.air_config import AirConfig

    add_config_options(p, AirConfig, ("turbulence", "wind_over_deck", "wind_direction",
                                      "ground_effect", "rotor_inflow"), prefix="air_",
                       unset=True)
    add_config_options(p, ActuatorsConfig, ("mode",), prefix="act_", unset=True)


def scenario(args: argparse.Namespace, **tables: dict):
    """The run's `heli_mj.io.scenario_file.Scenario`: defaults < preset < `--config` file <
    the options given (the config flags of `add_config_options`, the sensing switches, and the
    command's own options passed as `tables`, shaped like the file: e.g.
    `outputs={"fps": 60.0}`). The preset is `--preset`, else the file's, else the command's
    default (`add_preset_options`). Read once per command (kept on `args`); a note on stderr
    names the file's tables this command does not use."""
    sc = getattr(args, "_scenario", None)
    if sc is None:
        sc = scenario_of(args, None, **tables)
        args._scenario = sc
    return sc


def named_preset(args: argparse.Namespace) -> str | None:
    """The preset `--preset` or the `--config` file names (None: neither does, the command's
    default applies)."""
    if getattr(args, "preset", None):
        return args.preset
    if getattr(args, "config", None):
        from heli_mj.io.scenario_file import read_toml

        name = read_toml(args.config)[0].get("preset")
        return name if isinstance(name, str) else None  # a bad one: refused by `load`
    return None


def scenario_of(args: argparse.Namespace, preset_name: str | None, **tables: dict):
    """`scenario(args, **tables)` on preset `preset_name` (None: `--preset`, else the file's,
    else the command's default), read anew (`heli-mj sweep` flies two presets)."""
    import sys

    from heli_mj.io.scenario_file import load
    from heli_mj.missions.presets import CLI_DEFAULT_PRESET

    landing = config_overrides(args)
    for prefix, name in _NESTED_SWITCHES:
        d = given_overrides(args, prefix)
        if d:
            landing[name] = d
    over = {"landing": landing, "deck": config_overrides(args, "deckspec_"),
            "gust": config_overrides(args, "gustspec_")}
    for name, d in tables.items():
        over[name] = {**over.get(name, {}), **d}
    sc = load(getattr(args, "config", None),
              preset_name=preset_name or getattr(args, "preset", None),
              default_preset=getattr(args, "default_preset", None) or CLI_DEFAULT_PRESET,
              overrides={k: v for k, v in over.items() if v})
    cmd = getattr(args, "cmd", None)
    unused = sc.unused_tables(cmd) if cmd else []
    if unused and not getattr(args, "_noted", False):
        print(f"heli-mj: note: {cmd} does not use {', '.join(f'[{t}]' for t in unused)} of "
              f"{sc.source}", file=sys.stderr)
        args._noted = True
    return sc


def given(args: argparse.Namespace, mapping: dict[str, str]) -> dict:
    """{field: value} of the command's own options that were given (`mapping`: argparse dest
    -> scenario field; options declared with `default=argparse.SUPPRESS`)."""
    return {field: tuple(v) if isinstance(v, list) else v
            for dest, field in mapping.items() if (v := getattr(args, dest, None)) is not None}


def landing_config(args: argparse.Namespace, **extra):
    """The LandingConfig of `--config`, `--preset`, the sensing switches and the LandingConfig
    flags (`extra`: fields set on top)."""
    cfg = scenario(args).landing
    return dataclasses.replace(cfg, **extra) if extra else cfg


# the switches over a preset's nested configs (`add_config_options(..., unset=True)`): flag
# prefix -> LandingConfig field
_NESTED_SWITCHES = (("sense_", "sensing"), ("air_", "air"), ("act_", "actuators"),
                    ("gear_", "gear"), ("pred_", "prediction"))


def given_overrides(args: argparse.Namespace, prefix: str) -> dict:
    """`config_overrides(args, prefix)` of options declared with `unset=True`: only those
    given (None: not given, the preset's value stands)."""
    return {k: v for k, v in config_overrides(args, prefix).items() if v is not None}


def config_overrides(args: argparse.Namespace, prefix: str = "cfg_") -> dict:
    """The config fields set through `add_config_options(..., prefix)` flags, as keyword
    arguments."""
    out = {}
    for k, v in vars(args).items():
        if k.startswith(prefix) and k in _FLAGS:
            out[k[len(prefix):]] = tuple(v) if isinstance(v, list) else v
    return out
