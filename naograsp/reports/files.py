"""Writing a report's files: each one atomically and only when its content changed
(``campaign.store.write_bytes_atomic``), so that ``naograsp report`` on unchanged records
rewrites nothing (their modification times say when the data last changed)."""

from __future__ import annotations

import io
from pathlib import Path

import pandas as pd

from naograsp.campaign.store import write_bytes_atomic


def write_text(path: Path, text: str) -> bool:
    """``text`` to ``path`` if it differs from what is there; whether it was written."""
    return write_bytes_atomic(path, text.encode("utf-8"), durable=False)


def write_csv(df: pd.DataFrame, path: Path) -> bool:
    """``df`` as CSV (no index) to ``path`` if it differs; whether it was written."""
    return write_text(path, df.to_csv(index=False))


def save_figure(fig, path: Path, **savefig: object) -> bool:
    """A matplotlib figure as PNG (``savefig``'s keywords) to ``path`` if the image differs;
    whether it was written. The figure is closed."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", **savefig)
    finally:
        plt.close(fig)
    return write_bytes_atomic(path, buf.getvalue(), durable=False)
