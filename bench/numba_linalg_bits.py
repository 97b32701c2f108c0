"""Do numba's LAPACK/BLAS calls give numpy's results bit for bit on this machine? (Whether the
control step could be compiled without changing the trial records: issue 23.)

    python bench/numba_linalg_bits.py [--cases 3000] [--seed 0]

Random matrices of 1-6 rows and columns: the thin SVD, the matrix product, the matrix-vector
product and the solve of a regularised normal matrix (``A Aᵀ + I``), each by numpy and by an
``njit`` function (numba's linear algebra needs SciPy: the test extra); prints one JSON line
with the number of cases that differ in any bit.
"""

import argparse
import json

import numba
import numpy as np


@numba.njit(cache=False)
def _svd(a):
    return np.linalg.svd(a, full_matrices=False)


@numba.njit(cache=False)
def _dot(a, b):
    return a @ b


@numba.njit(cache=False)
def _solve(a, b):
    return np.linalg.solve(a, b)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.cases < 1:
        ap.error("--cases must be >= 1")
    rng = np.random.default_rng(args.seed)
    differ = {"svd": 0, "matrix_product": 0, "matrix_vector": 0, "solve": 0}
    for _ in range(args.cases):
        m, n = (int(k) for k in rng.integers(1, 7, 2))
        A = rng.standard_normal((m, n))
        B = rng.standard_normal((n, m))
        v = rng.standard_normal(n)
        if any(
            not np.array_equal(x, y) for x, y in zip(np.linalg.svd(A, False), _svd(A), strict=True)
        ):
            differ["svd"] += 1
        differ["matrix_product"] += not np.array_equal(A @ B, _dot(A, B))
        differ["matrix_vector"] += not np.array_equal(A @ v, _dot(A, v))
        G = A @ A.T + np.eye(m)
        b = rng.standard_normal(m)
        differ["solve"] += not np.array_equal(np.linalg.solve(G, b), _solve(G, b))
    print(json.dumps({"cases": args.cases, "numba": numba.__version__, "differ": differ}))


if __name__ == "__main__":
    main()
