"""The edge tracker's ``njit(cache=True)``: ``naograsp.jit`` (one home for the package's compiled
kernels), under the names the tracker's modules use."""

from __future__ import annotations

from naograsp.jit import AVAILABLE, jit

_jit = jit

__all__ = ["AVAILABLE", "_jit"]
