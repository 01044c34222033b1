"""Helicopter parameters of thesis Table 2.1, validated once at construction."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from heli_mj import HeliMjError
from heli_mj.files import read_small_file

MAX_TOML_BYTES = 1 << 20  # a parameter file holds a few numbers


def _short(v: object, n: int = 40) -> str:
    """repr(v) cut to n characters, for one-line messages."""
    try:
        r = repr(v)
    except ValueError:  # an integer too long to print
        r = f"<{type(v).__name__}>"
    return r if len(r) <= n else r[: n - 3] + "..."


def _f(default: float, unit: str, source: str, positive: bool = False):
    return field(default=default, metadata={"unit": unit, "source": source, "positive": positive})


@dataclass(frozen=True)
class HeliParams:
    """Table 2.1 (positions in body FRD, metres, relative to the centre of gravity)."""

    g: float = _f(9.81, "m/s^2", "Table 2.1", positive=True)
    m: float = _f(8.2, "kg", "Table 2.1", positive=True)
    Ixx: float = _f(0.18, "kg m^2", "Table 2.1", positive=True)
    Iyy: float = _f(0.34, "kg m^2", "Table 2.1", positive=True)
    Izz: float = _f(0.28, "kg m^2", "Table 2.1", positive=True)
    K_beta: float = _f(52.0, "N m/rad", "Table 2.1 (hinge stiffness)")
    C_M: float = _f(0.004452, "m N^-0.5", "Table 2.1 (Q_M = C_M|T_M|^1.5 + D_M)")
    D_M: float = _f(0.6304, "N m", "Table 2.1")
    x_m: float = _f(0.0, "m", "Table 2.1")
    y_m: float = _f(0.0, "m", "Table 2.1")
    z_m: float = _f(-0.235, "m", "Table 2.1")
    x_t: float = _f(-0.91, "m", "Table 2.1")
    y_t: float = _f(0.0, "m", "Table 2.1")
    z_t: float = _f(-0.08, "m", "Table 2.1")
    C_D: float = _f(0.47, "-", "sec. 2.2.1, sphere drag coefficient")
    rho: float = _f(1.22, "kg/m^3", "sec. 2.2.1, air density")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise HeliMjError(f"parameter {f.name}={_short(v)} is not a number")
            try:
                finite = math.isfinite(float(v))
            except OverflowError:  # an integer beyond any float
                finite = False
            if not finite:
                raise HeliMjError(f"parameter {f.name}={_short(v)} must be a finite number")
            if f.metadata["positive"] and v <= 0:
                raise HeliMjError(
                    f"parameter {f.name}={_short(v)} must be > 0 ({f.metadata['unit']})"
                )
        if self.C_D < 0 or self.rho < 0 or self.C_M < 0:
            raise HeliMjError("parameters C_D, rho and C_M must be >= 0")

    # -- derived quantities -------------------------------------------------
    @property
    def inertia(self) -> np.ndarray:
        return np.diag([self.Ixx, self.Iyy, self.Izz])

    @property
    def p_main(self) -> np.ndarray:
        """Main-rotor hub position, body FRD (Table 2.1)."""
        return np.array([self.x_m, self.y_m, self.z_m])

    @property
    def p_tail(self) -> np.ndarray:
        """Tail-rotor hub position, body FRD (Table 2.1)."""
        return np.array([self.x_t, self.y_t, self.z_t])

    @property
    def drag_area(self) -> float:
        """A = pi z_M^2 (sec. 2.2.1: the helicopter as a sphere of radius |z_M|)."""
        return math.pi * self.z_m**2

    @classmethod
    def from_toml(cls, path: str | Path) -> HeliParams:
        """Parameters from a TOML file: keys as the fields here, at the top level or all under
        a `[helicopter]` table (not both: keys outside the table would be ignored)."""
        path = Path(path)
        if path.exists() and not path.is_dir() and not path.is_file():
            raise HeliMjError(f"parameter file {path} is not a regular file")
        if path.is_file() and path.stat().st_size > MAX_TOML_BYTES:
            raise HeliMjError(f"parameter file {path} is larger than {MAX_TOML_BYTES} bytes; "
                              "it holds a few numbers (Table 2.1)")
        raw = read_small_file(path, "parameter file", HeliMjError)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise HeliMjError(f"parameter file {path} is not UTF-8 text (byte {e.start} of "
                              f"{len(raw)}); write it as TOML, e.g. m = 8.2") from None
        try:
            data = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, ValueError) as e:  # ValueError: a 5000-digit integer
            msg = " ".join(str(e).split())
            raise HeliMjError(f"parameter file {path} is not valid TOML: {msg}") from None
        if "helicopter" in data:
            table = data["helicopter"]
            if not isinstance(table, dict):
                raise HeliMjError(f"parameter file {path}: helicopter = {table!r} must be a "
                                  "table ([helicopter] followed by its keys)")
            others = sorted(k for k in data if k != "helicopter")
            if others:
                raise HeliMjError(
                    f"parameter file {path}: {', '.join(map(repr, others))} outside the "
                    "[helicopter] table would be ignored; put every parameter under "
                    "[helicopter] or none")
            data = table
        return cls.from_dict(data)

    @classmethod
    def from_dict(cls, data: dict) -> HeliParams:
        names = {f.name for f in dataclasses.fields(cls)}
        for k in data:
            if k not in names:
                raise HeliMjError(
                    f"unknown parameter {_short(k)}; allowed: {', '.join(sorted(names))}"
                )
        return cls(**data)

    def describe(self) -> list[tuple[str, float, str, str]]:
        return [
            (f.name, getattr(self, f.name), f.metadata["unit"], f.metadata["source"])
            for f in dataclasses.fields(self)
        ]
