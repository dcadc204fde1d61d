"""report/plotting.py: figures on their own Agg canvas, and one group drawn in a forked child
whose failure reaches the caller."""
from __future__ import annotations

import os

import pytest

from drillstring.report.plotting import figure, in_background, save, style


def _draw(path):
    with style():
        fig, ax = figure((3, 2))
        ax.plot([0, 1], [0, 1])
        ax.set_title("t")
        save(fig, path)


def _fail(path):
    raise ValueError(f"cannot draw {path.name}")


def test_figure_is_saved_as_png_outside_pyplot_and_the_style_does_not_leak(tmp_path):
    import matplotlib

    before = matplotlib.rcParams["axes.titley"]
    _draw(tmp_path / "a.png")
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if "matplotlib.pyplot" in __import__("sys").modules:
        import matplotlib.pyplot as plt
        assert plt.get_fignums() == []  # nothing left in pyplot's figure manager
    assert matplotlib.rcParams["axes.titley"] == before  # style() restores the rc settings


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork: in_background runs in line")
def test_background_drawing_writes_its_file_and_returns_the_child_cpu(tmp_path):
    join = in_background(_draw, tmp_path / "b.png")
    cpu = join()
    assert (tmp_path / "b.png").is_file() and cpu >= 0.0


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork: in_background runs in line")
def test_background_failure_is_raised_by_join_with_the_child_error(tmp_path):
    join = in_background(_fail, tmp_path / "c.png")
    with pytest.raises(RuntimeError, match="ValueError: cannot draw c.png"):
        join()
