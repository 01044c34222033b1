"""numba's `njit` for the per-tick kernels, or a plain-Python stand-in where numba is missing
(the kernels then run as the Python they are written in, `HAVE_NUMBA` False); and
`inv_stack`, np.linalg.inv without its wrapper's per-call cost."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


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

try:  # np.linalg.inv's ufunc and its error callback, as np.linalg.inv uses them
    from numpy.linalg import _umath_linalg
    from numpy.linalg._linalg import _raise_linalgerror_singular  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - another numpy layout
    _umath_linalg = None  # type: ignore[assignment]


def inv_stack(a):
    """np.linalg.inv(a) of a float64 (..., M, M) array (the caller's to ensure): the ufunc
    np.linalg.inv calls, with its signature and under its error state (a singular matrix
    raises LinAlgError), without the wrapper's checks and conversions, which are no-ops for
    such an array (the result's bits are the ufunc's either way)."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.inv(a)
    with np.errstate(call=_raise_linalgerror_singular, invalid="call", over="ignore",
                     divide="ignore", under="ignore"):
        return _umath_linalg.inv(a, signature="d->d")


__all__ = ["HAVE_NUMBA", "inv_stack", "njit"]
