"""numba's `njit` for the per-tick kernels, or a plain-Python stand-in where numba is missing
(the kernels then run as the Python they are written in, `HAVE_NUMBA` False)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def _plain_njit(*args: Any, **kwargs: Any) -> Any:
    """`numba.njit`'s signature, returning the function unchanged."""
    if args and callable(args[0]):
        return args[0]
    return lambda f: f


njit: Callable[..., Any]
try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - only where numba is not installed
    HAVE_NUMBA = False
    njit = _plain_njit

__all__ = ["HAVE_NUMBA", "njit"]
