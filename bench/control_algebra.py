"""The model-based servo's small algebra: the compiled kernels (``control/compiled.py``, the grasp
target in ``methods/mbt/geometry.py``) against the numpy computations they replaced, on the
shapes of the default trial (head 2×2, arm 4×5, the roll task 1×5), timed interleaved.

    python bench/control_algebra.py [--rounds 5]

Prints one JSON line: per operation, the median µs per call of each implementation over the
rounds (each round 2000 calls of each, alternated), and the largest difference of their results
relative to numpy's largest entry.
"""

import argparse
import json
import statistics
import timeit

import numpy as np
import pinocchio as pin

from naograsp.control import compiled as C
from naograsp.control.features import rotation_block
from naograsp.control.linalg import pinv as numpy_pinv
from naograsp.control.linalg import skew3
from naograsp.methods.mbt import geometry as mt


def _pose_L_numpy(t: np.ndarray, tu: np.ndarray, rows: list[int]) -> np.ndarray:
    L = np.zeros((6, 6))
    L[:3, :3] = -np.eye(3)
    L[:3, 3:] = skew3(t)
    L[3:, 3:] = -rotation_block(tu)
    return L[rows]


def _nullspace_numpy(A1, P1, q1, A2, e2, mu):
    P = np.eye(A1.shape[1]) - P1 @ A1
    B = A2 @ P
    G = B @ B.T + mu**2 * np.eye(B.shape[0])
    return P @ (B.T @ np.linalg.solve(G, e2 - A2 @ q1))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    rounds = ap.parse_args().rounds
    if rounds < 1:
        ap.error("--rounds must be >= 1")
    rng = np.random.default_rng(0)
    A_arm, A_head = rng.standard_normal((4, 5)), rng.standard_normal((2, 2))
    b = rng.standard_normal(4)
    t, tu = np.array([0.02, -0.01, 0.05]), np.array([0.1, -0.2, 0.3])
    rows = [0, 1, 2, 5]
    A2, e2 = rng.standard_normal((1, 5)), rng.standard_normal(1)
    P1 = numpy_pinv(A_arm)
    q1 = P1 @ b
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.array([0.2, -0.1, 0.7]))
    up, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.2, 0.0])
    ops = {
        "pinv_4x5": (lambda: numpy_pinv(A_arm), lambda: C.pinv(A_arm)),
        "pinv_2x2": (lambda: numpy_pinv(A_head), lambda: C.pinv(A_head)),
        "pose_L": (
            lambda: _pose_L_numpy(t, tu, rows),
            lambda: C.pose_interaction_matrix(t, tu, np.array(rows)),
        ),
        "nullspace": (
            lambda: _nullspace_numpy(A_arm, P1, q1, A2, e2, 0.1),
            lambda: C.nullspace_correction(A_arm, P1, q1, A2, e2, 0.1),
        ),
        "grasp_target": (
            lambda: mt.grasp_target_reference(T, up, x, 0.3, 0.01)[0],
            lambda: mt.grasp_target(T, up, x, 0.3, 0.01)[0],
        ),
    }
    out = {}
    for name, (ref, fast) in ops.items():
        fast()  # (compiled or loaded from the cache)
        times = {"numpy": [], "compiled": []}
        for _ in range(rounds):
            for label, fn in (("numpy", ref), ("compiled", fast)):
                times[label].append(timeit.timeit(fn, number=2000) / 2000 * 1e6)
        r, f = np.asarray(ref()), np.asarray(fast())
        out[name] = {
            "numpy_us": round(statistics.median(times["numpy"]), 2),
            "compiled_us": round(statistics.median(times["compiled"]), 2),
            "max_rel_diff": float(np.abs(r - f).max() / np.abs(r).max()),
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
