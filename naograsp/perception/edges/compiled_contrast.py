"""The per-edge contrast of the moving edges (``moving_edges.EdgeContrast``), compiled: what each
site expects and what an accepted pose teaches. The same selections, counts and sums as the numpy
reference, in the same order (``np.bincount`` adds its weights in input order), so the results
are the same bits (``tests/test_edge_compiled.py``)."""

from __future__ import annotations

import numpy as np

from naograsp.perception.edges.jit import _jit


@_jit
def expected_kernel(
    edge: np.ndarray,
    edge_config: np.ndarray,
    learnt_config: np.ndarray,
    sign: np.ndarray,
    ref: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``EdgeContrast.expected``: per site, its edge's sign and magnitude where the edge's
    visibility configuration is the one they were learnt in, else 0 (unknown)."""
    n = edge.shape[0]
    out_sign = np.empty(n)
    out_ref = np.empty(n)
    for i in range(n):
        k = edge[i]
        if edge_config[k] == learnt_config[k]:
            out_sign[i] = sign[k]
            out_ref[i] = ref[k]
        else:
            out_sign[i] = 0.0
            out_ref[i] = 0.0
    return out_sign, out_ref


@_jit
def learn_kernel(
    edge: np.ndarray,
    mask: np.ndarray,
    gradient: np.ndarray,
    edge_config: np.ndarray,
    sign: np.ndarray,
    ref: np.ndarray,
    learnt_config: np.ndarray,
    reset: bool,
) -> None:
    """``EdgeContrast.learn``, in place on ``sign``, ``ref`` and ``learnt_config``: per edge, the
    count, sum and absolute sum of the gradients of the sites in ``mask``; an edge with two or
    more takes the sign of the sum where it had none and the mean magnitude; an edge whose
    configuration changed (or every edge, with ``reset``) first forgets; a hidden edge forgets."""
    n_edges = sign.shape[0]
    count = np.zeros(n_edges, dtype=np.int64)
    total = np.zeros(n_edges)
    magnitude = np.zeros(n_edges)
    for i in range(edge.shape[0]):
        if mask[i]:
            k = edge[i]
            g = gradient[i]
            count[k] += 1
            total[k] += g
            magnitude[k] += abs(g)
    for k in range(n_edges):
        if reset or edge_config[k] != learnt_config[k]:
            sign[k] = 0.0
            ref[k] = 0.0
        if count[k] >= 2:
            if sign[k] == 0.0:
                sign[k] = np.sign(total[k])
            ref[k] = magnitude[k] / count[k]
        if edge_config[k] == 0:
            sign[k] = 0.0
            ref[k] = 0.0
        learnt_config[k] = edge_config[k]
