"""Settings declared once: a config dataclass field carries its help text, its allowed values
and its command-line flag. `check_settings` validates a config against them (called from the
config's `__post_init__`), and `heli_mj.cli.common` builds the shared command-line options from
the same fields, so the CLI, the Python API and scenario files cannot disagree."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from heli_mj.errors import ConfigError


def setting(default: Any = dataclasses.MISSING, help: str = "", *, flag: str | None = None,
            choices: tuple | None = None, lo: float | None = None, hi: float | None = None,
            open_lo: bool = False, default_factory: Any = dataclasses.MISSING,
            optional: bool = False) -> Any:
    """A dataclass field with its help, allowed values (`choices`, or a range lo..hi, `open_lo`
    for lo excluded) and the CLI flag that sets it (None: not on the command line); `optional`
    allows None (meaning "the default of the layer below")."""
    meta = {"help": help, "flag": flag, "choices": choices, "lo": lo, "hi": hi,
            "open_lo": open_lo, "optional": optional}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _is_switch(meta: Mapping[str, Any]) -> bool:
    """A boolean setting: `choices=(True, False)`."""
    ch = meta.get("choices") or ()
    return bool(ch) and all(isinstance(c, bool) for c in ch)


def allowed_text(meta: Mapping[str, Any]) -> str:
    if _is_switch(meta):
        return "true or false"
    if meta.get("choices"):
        return "one of " + ", ".join(map(str, meta["choices"]))
    lo, hi = meta.get("lo"), meta.get("hi")
    parts = []
    if lo is not None:
        parts.append(f"{'>' if meta.get('open_lo') else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"<= {hi:g}")
    return "a finite number " + " and ".join(parts) if parts else "a finite number"


def check_value(name: str, v: Any, meta: Mapping[str, Any]) -> None:
    """Raise ConfigError naming `name`, the bad value and what is allowed."""
    if v is None and meta.get("optional"):
        return
    if _is_switch(meta):  # 1 == True, but 1 is not a switch's value
        if not isinstance(v, bool):
            raise ConfigError(f"{name}={v!r} is not {allowed_text(meta)}")
        return
    if meta.get("choices"):
        if v not in meta["choices"]:
            raise ConfigError(f"{name}={v!r} is not {allowed_text(meta)}")
        return
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return
    vals = v if isinstance(v, tuple | list) else (v,)
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise ConfigError(f"{name}={v!r}: allowed {allowed_text(meta)}")
        if lo is not None and (x <= lo if meta.get("open_lo") else x < lo):
            raise ConfigError(f"{name}={v!r} is out of range: allowed {allowed_text(meta)}")
        if hi is not None and x > hi:
            raise ConfigError(f"{name}={v!r} is out of range: allowed {allowed_text(meta)}")


def check_settings(cfg: Any) -> None:
    """Validate every field of a config dataclass declared with `setting`."""
    for f in dataclasses.fields(cfg):
        if "help" in f.metadata:
            check_value(f"{type(cfg).__name__}.{f.name}", getattr(cfg, f.name), f.metadata)
