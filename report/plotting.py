"""Matplotlib set-up shared by the reports: figures on the Agg canvas, drawn and saved cheaply.

Costs measured on the paper-3d Campbell report (bench/bench_cli.py): ``tight_layout`` draws every
figure once more to measure its labels (half the plotting time), and zlib level 6 on the PNG
another fifth. Figures here get fixed margins (``fig.subplots_adjust``, the labels fit them) and
are written with zlib level 1 (files about 30 % larger, still under 150 kB). They are
:class:`matplotlib.figure.Figure` objects on their own Agg canvas, outside pyplot's figure
manager (nothing to close, no backend to choose), and their titles sit at a fixed height
(:data:`RC`): matplotlib otherwise lays out every y tick label of every axes on each draw to
place a title above a possible top x axis, which the reports never have.

:class:`PlotWorkers` draws figures in forked processes while the caller computes: the first
worker imports matplotlib (half a second; the Campbell command never imports it in the main
process) while the caller solves, then forks the others, which inherit it. The caller hands figures over as they become possible (the static plots as soon as the static
state exists, the Campbell plots when the diagram is done); an idle worker takes the next one.
On two cores the plots then cost little more than the wall time the last ones need after the
computation, instead of the import plus every figure in series.
"""
from __future__ import annotations

import os
import struct
import sys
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


def warm_up() -> None:
    """Import matplotlib's figure and Agg canvas modules (what the workers inherit); called in the
    first worker only. Drawing a throw-away figure as well was measured not to make the first
    real figure cheaper.

    A third of matplotlib's import time is spent writing the docstrings of the ``set()`` method
    of every artist class (``matplotlib.artist.kwdoc`` inspects each setter as the class is
    created). A worker never shows a docstring, so where the artist classes are still to be
    created, ``kwdoc`` is replaced by one that returns an empty text first: the classes, their
    setters and the figures are unchanged; only those docstrings are empty, in the worker.
    """
    import sys

    if "matplotlib.lines" not in sys.modules:
        import matplotlib.artist

        if callable(getattr(matplotlib.artist, "kwdoc", None)):
            matplotlib.artist.kwdoc = lambda artist: ""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import matplotlib.lines  # noqa: F401


class PlotError(RuntimeError):
    """A figure drawn by a :class:`PlotWorkers` process failed; the message is the worker's error."""


#: Workers are forked on Linux only: macOS's system libraries (Accelerate, which numpy may use for
#: BLAS) are not safe to use in a forked child, and Windows has no fork; there the figures are
#: drawn in line.
FORK_OK = hasattr(os, "fork") and sys.platform.startswith("linux")
#: Niceness added to the workers: while the caller computes and both workers draw (three
#: processes on two cores), the caller keeps a core and the workers share the other.
WORKER_NICE = 5
_JOB = struct.Struct("<q")  # a job number on the job pipe (8 bytes: one atomic write, one read)
_REPORT_MAX = 3000  # bytes of one worker's final report (below PIPE_BUF: one atomic write)
_OPEN_FDS: set[int] = set()  # parent ends of the pipes of live PlotWorkers (closed in new workers)


class PlotWorkers:
    """Processes that draw figures into ``out`` while the caller goes on computing.

    ``submit(fn, *args)`` queues ``fn(*args, out)`` (``fn`` a module-level function, ``args``
    picklable): the arguments are pickled to a file in a private folder of ``out`` and the next
    idle worker draws. The figures are written into that folder; :meth:`join` waits for every
    worker, moves the figures into ``out`` and returns the workers' CPU seconds, or raises
    :class:`PlotError` with the first worker's one-line error (a figure that failed, a worker that
    died); no figure of a failed run is left in ``out``. :meth:`abort` (the caller failed) stops
    the workers, waits for them and removes what they drew. Use it as a context manager: ``with
    PlotWorkers(out) as pw: ... pw.submit(...) ...`` joins on success and aborts on an exception.

    ``n`` workers (niceness +:data:`WORKER_NICE`): the first is forked at construction, imports
    matplotlib (:func:`warm_up`),
    then forks the ``n - 1`` others (which inherit the imported matplotlib) and
    reaps them before it exits; the caller reaps the first, so no process outlives :meth:`join`.
    Warnings filters (errors in the tests) are inherited. ``n = 0``, a system other than Linux
    (:data:`FORK_OK`) or a fork that fails draws in line at ``submit``. A worker writes nothing to stdout or stderr: its
    error reaches the caller through a pipe.
    """

    def __init__(self, out: str | Path, n: int = 2):
        import tempfile

        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.dir = Path(tempfile.mkdtemp(prefix=".plots-", dir=self.out))
        self._jobs = 0
        self._pid: int | None = None
        self._done = False
        if n < 1 or not FORK_OK:
            return
        job_r, job_w = os.pipe()
        rep_r, rep_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        try:
            with warnings.catch_warnings():
                # Python >= 3.12 warns on fork() in a process with threads (a BLAS thread pool):
                # the workers draw figures only, and OpenBLAS resets its pool in its fork handlers
                warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
                pid = os.fork()
        except OSError:
            for fd in (job_r, job_w, rep_r, rep_w):
                os.close(fd)
            return
        if pid == 0:
            _first_worker(n, job_r, job_w, rep_r, rep_w, self.dir)  # never returns
        os.close(job_r)
        os.close(rep_w)
        self._pid, self._n, self._job_w, self._rep_r = pid, n, job_w, rep_r
        _OPEN_FDS.update((job_w, rep_r))

    def submit(self, fn: Callable[..., object], *args) -> None:
        """Draw ``fn(*args, folder)`` in a worker (in line without workers: a failure raises
        :class:`PlotError` here)."""
        if self._done:
            raise RuntimeError("PlotWorkers.submit after join or abort")
        if self._pid is None:
            try:
                fn(*args, self.dir)
            except Exception as err:  # as a worker would report it
                raise PlotError(f"drawing the figures failed: {type(err).__name__}: {err}") from err
            return
        import pickle

        path = self.dir / f"job-{self._jobs}.pickle"
        path.write_bytes(pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL))
        try:
            os.write(self._job_w, _JOB.pack(self._jobs))
        except BrokenPipeError:  # no worker left to read it: join reports the workers' end
            pass
        self._jobs += 1

    def join(self) -> float:
        """Wait for the workers; move the figures into ``out``; return the workers' CPU seconds
        (user + system). Raises :class:`PlotError` (nothing moved) if a figure failed."""
        import shutil

        try:
            cpu, error = self._wait()
            if error:
                raise PlotError(error)
            for f in sorted(self.dir.iterdir()):
                if not f.name.startswith("job-"):
                    os.replace(f, self.out / f.name)
            return cpu
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)

    def abort(self) -> None:
        """The caller failed: stop the workers, wait for them (their errors are dropped) and remove
        what they drew. The first worker is terminated (it may still be importing matplotlib); the
        others find the queued jobs gone and skip them, after the figure they may be drawing."""
        import shutil
        import signal

        shutil.rmtree(self.dir, ignore_errors=True)
        if self._pid is not None and not self._done:
            os.kill(self._pid, signal.SIGTERM)  # not reaped yet: the pid is still ours
        try:
            self._wait()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> "PlotWorkers":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._done:
            return
        if exc_type is None:
            self.join()
        else:
            self.abort()

    def _wait(self) -> tuple[float, str]:
        """Close the job pipe (the workers end after the queued jobs), read the reports, reap the
        first worker. Returns (CPU seconds, first error or '')."""
        self._done = True
        if self._pid is None:
            return 0.0, ""
        _OPEN_FDS.difference_update((self._job_w, self._rep_r))
        os.close(self._job_w)
        try:
            with os.fdopen(self._rep_r, "rb") as fh:
                reports = fh.read().decode(errors="replace").split("\0")
        finally:
            os.waitpid(self._pid, 0)  # the first worker reaps the others before it exits
        reports = [r for r in reports if r]
        cpu, errors = 0.0, []
        for r in reports:
            state, seconds, message = r.split(" ", 2)
            cpu += float(seconds)
            if state != "ok":
                errors.append(message)
        if not errors and len(reports) < self._n:
            errors.append(f"{self._n - len(reports)} of {self._n} plot worker processes ended without a report "
                          "(killed?); figures are missing")
        return cpu, (f"drawing the figures failed: {errors[0]}" if errors else "")


def _first_worker(n: int, job_r: int, job_w: int, rep_r: int, rep_w: int, folder: Path) -> None:
    """The first worker: import matplotlib, fork ``n - 1`` more workers, serve jobs,
    reap the others; leaves through ``os._exit`` only."""
    code = 1
    try:
        os.close(job_w)
        os.close(rep_r)
        for fd in _OPEN_FDS:  # pipes of other live PlotWorkers of the caller: not ours to hold open
            try:
                os.close(fd)
            except OSError:
                pass
        try:  # the caller's computation is the critical path: it goes first on a busy core
            os.nice(WORKER_NICE)
        except OSError:
            pass
        error = ""
        try:
            warm_up()
        except BaseException as err:  # noqa: BLE001 - reported to the caller
            error = f"{type(err).__name__}: {err}"
        children = []
        for _ in range(n - 1):
            try:
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
                    pid = os.fork()
            except OSError:  # fewer workers: this one serves the whole queue
                _report(rep_w, "ok", "", cpu=0.0)  # stands for the worker that could not start
                continue
            if pid == 0:
                code = _serve(job_r, rep_w, folder, error)
                os._exit(code)
            children.append(pid)
        code = _serve(job_r, rep_w, folder, error)
        os.close(rep_w)
        for pid in children:
            os.waitpid(pid, 0)
    finally:
        os._exit(code)


def _serve(job_r: int, rep_w: int, folder: Path, error: str) -> int:
    """Draw queued jobs until the job pipe closes; then write one report ``'ok'|'error' CPU
    message`` and return the exit code. After an error the remaining jobs are skipped."""
    import pickle

    try:
        while True:
            head = os.read(job_r, _JOB.size)
            if not head:
                break
            if error:
                continue
            try:
                path = folder / f"job-{_JOB.unpack(head)[0]}.pickle"
                fn, args = pickle.loads(path.read_bytes())
                fn(*args, folder)
            except BaseException as err:  # noqa: BLE001 - reported to the caller
                error = f"{type(err).__name__}: {err}".replace("\0", " ")
    except BaseException as err:  # noqa: BLE001 - e.g. KeyboardInterrupt while waiting
        error = error or f"{type(err).__name__}: {err}"
    _report(rep_w, "error" if error else "ok", error)
    return 1 if error else 0


def _report(rep_w: int, state: str, message: str, cpu: float | None = None) -> None:
    """One report on the report pipe: ``state CPU message`` and a NUL (one atomic write)."""
    import resource

    if cpu is None:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        cpu = usage.ru_utime + usage.ru_stime
    text = f"{state} {cpu:.6f} {message}"
    os.write(rep_w, text.encode()[:_REPORT_MAX] + b"\0")
