"""Which implementation of the tracker's hot path runs (``TrackerConfig.backend``), and the
compiled kernels, imported on first use: importing numba costs ~0.3 s, which a process that
never tracks (a virtual-thumb trial, a report) should not pay."""

from __future__ import annotations

from types import ModuleType

from naograsp.perception.edges.config import TrackerConfig

# The module once imported (an import statement per call is not free, and the tracker asks
# several times a frame).
_KERNELS: list[ModuleType] = []


def kernels() -> ModuleType:
    """``naograsp.perception.edges.compiled`` (imported on the first call)."""
    if not _KERNELS:
        from naograsp.perception.edges import compiled

        _KERNELS.append(compiled)
    return _KERNELS[0]


def fused_kernels() -> ModuleType:
    """``naograsp.perception.edges.compiled_attempt``, the fused attempt (imported on the first
    call)."""
    if len(_KERNELS) < 2:
        kernels()
        from naograsp.perception.edges import compiled_attempt

        _KERNELS.append(compiled_attempt)
    return _KERNELS[1]


def use_compiled(cfg: TrackerConfig) -> bool:
    """``cfg`` asks for the compiled kernels and numba is installed."""
    return cfg.backend == "numba" and kernels().AVAILABLE
