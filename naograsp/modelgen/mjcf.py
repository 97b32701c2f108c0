"""MJCF text: exact rotations as quaternions, number formatting, mirroring to the right side,
and a small indenting XML writer (no simulator import: the model is written as text)."""

from __future__ import annotations

import numpy as np


def quat_from_R(R: np.ndarray) -> np.ndarray:
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    if w > 1e-6:
        return np.array(
            [
                w,
                (R[2, 1] - R[1, 2]) / (4 * w),
                (R[0, 2] - R[2, 0]) / (4 * w),
                (R[1, 0] - R[0, 1]) / (4 * w),
            ]
        )
    # 180-degree rotations
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    q = np.zeros(4)
    q[i + 1] = np.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) / 2.0
    q[j + 1] = (R[i, j] + R[j, i]) / (4 * q[i + 1])
    q[k + 1] = (R[i, k] + R[k, i]) / (4 * q[i + 1])
    q[0] = (R[k, j] - R[j, k]) / (4 * q[i + 1])
    return q / np.linalg.norm(q)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def fmt(v) -> str:
    return " ".join(f"{float(x):.10g}" for x in np.atleast_1d(v))


def mirror(v, side: str):
    v = np.array(v, dtype=float)
    if side == "R":
        v[1] = -v[1]
    return v


class Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.depth = 0

    def open(self, tag: str, **attrs) -> None:
        self.lines.append("  " * self.depth + f"<{tag}{self._attrs(attrs)}>")
        self.depth += 1

    def close(self, tag: str) -> None:
        self.depth -= 1
        self.lines.append("  " * self.depth + f"</{tag}>")

    def leaf(self, tag: str, **attrs) -> None:
        self.lines.append("  " * self.depth + f"<{tag}{self._attrs(attrs)}/>")

    def comment(self, text: str) -> None:
        self.lines.append("  " * self.depth + f"<!-- {text} -->")

    @staticmethod
    def _attrs(attrs) -> str:
        out = []
        for k, v in attrs.items():
            if v is None:
                continue
            k = k.rstrip("_")
            out.append(f'{k}="{v if isinstance(v, str) else fmt(v)}"')
        return (" " + " ".join(out)) if out else ""
