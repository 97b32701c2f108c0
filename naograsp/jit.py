"""``numba.njit(cache=True)`` for the package's compiled kernels (the edge tracker's,
``perception/edges``, and the servo's small algebra, ``control/compiled.py``): the cache next to
the module, or numba's fallbacks; without a writable cache location, compiled per process with
one warning; without numba, the plain functions."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; a stripped install still runs
    numba = None

AVAILABLE = numba is not None
"""numba is importable."""


_NO_CACHE_WARNED: list[bool] = []  # (the warning below, once per process)


def jit(fn: Callable[..., Any]) -> Any:
    """``numba.njit(cache=True)`` of ``fn``; without a writable cache location (numba raises at
    decoration), compiled per process instead."""
    if numba is None:  # pragma: no cover
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        if not _NO_CACHE_WARNED:
            _NO_CACHE_WARNED.append(True)
            warnings.warn(
                "naograsp: no writable numba cache (the package directory and the user cache "
                "are read-only): the compiled kernels compile in every process (~30 s); "
                "set NUMBA_CACHE_DIR to a writable directory",
                RuntimeWarning,
                stacklevel=2,
            )
        return numba.njit(cache=False, nogil=True)(fn)
