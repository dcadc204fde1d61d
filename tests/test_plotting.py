"""report/plotting.py: figures on their own Agg canvas, and figures drawn by forked worker
processes whose failures reach the caller."""
from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from drillstring.report.plotting import FORK_OK, PlotError, PlotWorkers, figure, save, style

needs_fork = pytest.mark.skipif(not FORK_OK, reason="not Linux: PlotWorkers draws in line (plotting.FORK_OK)")


def _draw(name, out):
    with style():
        fig, ax = figure((3, 2))
        ax.plot([0, 1], [0, 1])
        ax.set_title("t")
        save(fig, out / name)


def _fail(name, out):
    raise ValueError(f"cannot draw {name}")


def _die(name, out):
    os.kill(os.getpid(), signal.SIGKILL)


def _pid_file(name, out):
    (out / name).write_text(str(os.getpid()))


def _gone(pid: int) -> bool:
    """The process ``pid`` no longer exists (neither running nor a zombie)."""
    return not os.path.exists(f"/proc/{pid}") if os.path.isdir("/proc") else True


def test_figure_is_saved_as_png_outside_pyplot_and_the_style_does_not_leak(tmp_path):
    import matplotlib

    before = matplotlib.rcParams["axes.titley"]
    _draw("a.png", tmp_path)
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if "matplotlib.pyplot" in __import__("sys").modules:
        import matplotlib.pyplot as plt
        assert plt.get_fignums() == []  # nothing left in pyplot's figure manager
    assert matplotlib.rcParams["axes.titley"] == before  # style() restores the rc settings


@pytest.mark.parametrize("n", [0, 1, 2])
def test_workers_draw_every_submitted_figure_into_the_output_folder_and_nothing_else(tmp_path, n):
    with PlotWorkers(tmp_path, n) as pw:
        for i in range(5):
            pw.submit(_draw, f"f{i}.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"f{i}.png" for i in range(5)]
    assert all((tmp_path / f"f{i}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for i in range(5))


@needs_fork
def test_two_workers_share_the_jobs_are_other_processes_and_are_all_reaped_by_join(tmp_path):
    pw = PlotWorkers(tmp_path, 2)
    for i in range(40):
        pw.submit(_pid_file, f"p{i}")
    cpu = pw.join()
    pids = {int((tmp_path / f"p{i}").read_text()) for i in range(40)}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2 and cpu >= 0.0
    assert all(_gone(pid) for pid in pids)  # no zombie: the caller reaped the first, the first the second


@needs_fork
def test_a_failing_figure_raises_plot_error_with_its_message_and_leaves_no_figure(tmp_path):
    pw = PlotWorkers(tmp_path, 2)
    pw.submit(_draw, "ok.png")
    pw.submit(_fail, "bad.png")
    with pytest.raises(PlotError, match="ValueError: cannot draw bad.png"):
        pw.join()
    assert list(tmp_path.iterdir()) == []


@needs_fork
def test_a_killed_worker_is_reported_not_a_silently_missing_figure(tmp_path):
    pw = PlotWorkers(tmp_path, 2)
    pw.submit(_die, "x.png")
    with pytest.raises(PlotError, match="ended without a report"):
        pw.join()
    assert list(tmp_path.iterdir()) == []


def test_abort_after_a_failure_of_the_caller_removes_the_figures_and_the_context_reraises(tmp_path):
    with pytest.raises(KeyError):
        with PlotWorkers(tmp_path, 2) as pw:
            pw.submit(_draw, "a.png")
            raise KeyError("the caller failed")
    assert list(tmp_path.iterdir()) == []


def test_an_inline_failure_is_raised_at_submit_as_the_same_plot_error(tmp_path):
    pw = PlotWorkers(tmp_path, 0)
    with pytest.raises(PlotError, match="drawing the figures failed: ValueError: cannot draw c.png"):
        pw.submit(_fail, "c.png")
    pw.abort()
    assert list(tmp_path.iterdir()) == []


@needs_fork
def test_abort_while_the_first_worker_still_imports_matplotlib_leaves_no_process_and_no_folder(tmp_path):
    pw = PlotWorkers(tmp_path, 2)
    pid = pw._pid
    pw.abort()
    assert _gone(pid) and list(tmp_path.iterdir()) == []


@needs_fork
def test_a_worker_draws_the_same_png_bytes_as_the_caller_with_an_unchanged_matplotlib(tmp_path):
    """The worker imports matplotlib with empty artist ``set()`` docstrings (warm_up); its PNG is
    byte for byte the one an ordinary matplotlib draws (a fresh interpreter: not yet imported)."""
    import subprocess
    import sys

    code = f"""
import sys
from pathlib import Path
from drillstring.report.plotting import PlotWorkers
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_plotting import _draw_rich
out = Path({str(tmp_path)!r})
with PlotWorkers(out / "w", 1) as pw:
    pw.submit(_draw_rich, "a.png")
assert "matplotlib" not in sys.modules
_draw_rich("a.png", out)
import matplotlib.lines
print(bool(matplotlib.lines.Line2D.set.__doc__))
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "True"  # the caller's matplotlib keeps its docstrings
    assert (tmp_path / "w" / "a.png").read_bytes() == (tmp_path / "a.png").read_bytes()


def _draw_rich(name, out):
    with style():
        fig, axs = figure((5, 4), 2, 1, sharex=True)
        axs[0].plot([0, 1, 2], [0, 1, 0], "o-", label="line")
        axs[0].annotate("peak", (1, 1), fontsize=7)
        axs[0].legend(fontsize=8)
        axs[1].fill_between([0, 1, 2], 0, [1, 2, 1], alpha=0.3)
        axs[1].set(yscale="symlog", xlabel="x [m]", ylabel="y [N]", title="t")
        save(fig, out / name)
