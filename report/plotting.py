"""Matplotlib set-up shared by the reports: figures on the Agg canvas, drawn and saved cheaply.

Costs measured on the paper-3d Campbell report (bench/bench_cli.py): ``tight_layout`` draws every
figure once more to measure its labels (half the plotting time), and zlib level 6 on the PNG
another fifth. Figures here get fixed margins (``fig.subplots_adjust``, the labels fit them) and
are written with zlib level 1 (files about 30 % larger, still under 150 kB). They are
:class:`matplotlib.figure.Figure` objects on their own Agg canvas, outside pyplot's figure
manager (nothing to close, no backend to choose), and their titles sit at a fixed height
(:data:`RC`): matplotlib otherwise lays out every y tick label of every axes on each draw to
place a title above a possible top x axis, which the reports never have.

:func:`in_background` draws one group of figures in a forked process while the caller goes on
(the Campbell report draws its static plots beside the eigen-solves and its own plots: on two
cores the plots then cost the wall time of the longer group, not of the sum).
"""
from __future__ import annotations

import os
import warnings
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Callable

#: rc settings of the report figures: the title 1.0 axes heights up (its automatic placement
#: measures all tick labels; these figures have no x axis at the top).
RC = {"axes.titley": 1.0}


@lru_cache(maxsize=1)
def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (chosen on the first call)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@contextmanager
def style():
    """Context in which report figures are built: :data:`RC` over the current rc settings."""
    import matplotlib

    with matplotlib.rc_context(RC):
        yield


def figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **subplots_kw):
    """``(fig, axes)`` as ``pyplot.subplots`` returns them, on an Agg canvas of their own.

    Call it inside :func:`style`; ``subplots_kw`` go to :meth:`matplotlib.figure.Figure.subplots`
    (``sharex``, ``squeeze``, ...).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **subplots_kw)


def save(fig, path: Path, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` (PNG, zlib level 1)."""
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 1})
    if fig.canvas.manager is not None:  # a pyplot figure: release it from pyplot's figure manager
        pyplot().close(fig)
    return Path(path)


def in_background(fn: Callable[..., object], *args) -> Callable[[], float]:
    """Run ``fn(*args)`` in a forked child process and return ``join``.

    ``join()`` waits for the child and returns its CPU seconds (user + system); it raises
    ``RuntimeError`` with the child's one-line error if ``fn`` raised (warnings the caller treats
    as errors are errors in the child too: the filters are inherited). Where ``os.fork`` does not
    exist or fails, ``fn`` runs here, at once, and ``join`` returns 0. ``fn`` must not need
    anything from the caller after the fork; what it returns is dropped (it writes files).
    Import matplotlib before the call so that parent and child do not both import it.
    """
    if not hasattr(os, "fork"):
        fn(*args)
        return lambda: 0.0
    r, w = os.pipe()
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns on fork() in a process with threads (a BLAS thread pool): the
            # child draws figures only, and OpenBLAS resets its pool in its own fork handlers
            warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
            pid = os.fork()
    except OSError:
        os.close(r)
        os.close(w)
        fn(*args)
        return lambda: 0.0
    if pid == 0:  # the child: run, report a failure through the pipe, never return to the caller
        code = 0
        try:
            os.close(r)
            fn(*args)
        except BaseException as err:  # noqa: BLE001 - everything is reported to the parent
            os.write(w, f"{type(err).__name__}: {err}".encode()[:4000])
            code = 1
        finally:
            os._exit(code)
    os.close(w)

    def join() -> float:
        with os.fdopen(r, "rb") as fh:
            message = fh.read().decode(errors="replace")
        _, status, usage = os.wait4(pid, 0)
        if status != 0:
            raise RuntimeError(f"drawing in the child process {pid} failed: {message or f'status {status}'}")
        return usage.ru_utime + usage.ru_stime

    return join
