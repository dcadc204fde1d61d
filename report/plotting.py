"""Matplotlib set-up shared by the reports: the Agg backend chosen once, figures saved cheaply.

Costs measured on the paper-3d Campbell report (bench/bench_cli.py): ``tight_layout`` draws every
figure once more to measure its labels (half the plotting time), and zlib level 6 on the PNG
another fifth. Figures here get fixed margins (``fig.subplots_adjust``, the labels fit them) and
are written with zlib level 1 (files about 30 % larger, still under 150 kB).
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (chosen on the first call)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` (PNG, zlib level 1) and close it."""
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 1})
    pyplot().close(fig)
    return Path(path)
