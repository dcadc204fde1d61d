"""The transient sweep: one co-simulation per grid point, on a Dask cluster.

The client (:func:`run_sweep`) reads the FMU once, scatters its bytes to every worker
(``client.scatter(..., broadcast=True)``) and submits the points not yet in the store
(:class:`drillstring.sweep.store.PointStore`) in tasks of one or several points (:func:`batch_sizes`)
with ``retries`` (a lost worker's points run again elsewhere). A worker unzips the FMU into a temporary folder keyed by its SHA-256 token, once per
machine (:func:`worker_fmu`), and runs the point (:func:`run_point`): the scenario with the point's
set-points (:func:`point_scenario`) and FMU parameters, wired by
:func:`drillstring.cosim.system.build_system` and stepped by
:func:`drillstring.cosim.system.step_loop` into a :class:`drillstring.sweep.metrics.MetricsAccumulator`
(no log is written). A point that fails (FMU error, integrator failure, a lost worker after its
retries) is stored with its error text; the sweep goes on. Results are stored by the client as
they complete (written to Zarr in blocks, :meth:`PointStore.flush`), so an interrupted sweep keeps
every finished point.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import logging
import math
import os
import shutil
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drillstring.cosim.scenario import Scenario, parse_scenario
from drillstring.cosim.system import build_system, step_loop
from drillstring.model.errors import CaseError
from drillstring.sweep.grid import GridAxis, integer_keys
from drillstring.sweep.metrics import METRICS, MetricsAccumulator
from drillstring.sweep.store import Lock, PointStore, require

RPM = 2 * math.pi / 60
#: default whirl threshold = WHIRL_FACTOR x the radial clearance at the bit: a bit resting on the
#: wall sits at about the clearance (the soft wall law lets it in a little), whirl and impacts
#: throw it beyond that
WHIRL_FACTOR = 1.25
#: per-point bookkeeping variables stored next to :data:`METRICS`
RUN_VARS = {"t_end": ("s", "simulated time reached"), "wall_time": ("s", "wall time of the point on its worker")}


def point_scenario(sc: Scenario, values: dict) -> Scenario:
    """The scenario of one grid point: ``values`` maps scenario keys to axis values.

    ``rpm`` [rpm] and ``wob`` [N] set the set-point level: with changes in the schedule, every
    change's target becomes the value (the scenario's ramps, times and WOB off-bottom phase are
    kept); without, the initial value does. ``drive.NAME`` sets that field of the drive.
    """
    upd = {}
    for key, v in values.items():
        if key in ("rpm", "wob"):
            x = v * RPM if key == "rpm" else v
            sched = getattr(sc, key)
            if sched.changes:
                sched = sched.model_copy(update={"changes": tuple(c.model_copy(update={"to": x})
                                                                  for c in sched.changes)})
            else:
                sched = sched.model_copy(update={"initial": x})
            upd[key] = sched
        elif key.startswith("drive."):
            upd["drive"] = upd.get("drive", sc.drive).model_copy(update={key[6:]: v})
    return sc.model_copy(update=upd)


def with_duration(sc: Scenario, duration: float | None) -> Scenario:
    """``sc`` with another duration [s] (validated: a whole number of steps)."""
    if duration is None:
        return sc
    return parse_scenario({**sc.model_dump(), "duration": duration}, f"--duration ({sc.name})")


def fmu_token(data: bytes) -> str:
    """SHA-256 hex digest of the FMU file's bytes: the FMU's identity in the store and on workers."""
    return hashlib.sha256(data).hexdigest()


def worker_fmu_path(token: str) -> Path:
    """Where a worker keeps the FMU of ``token``, unzipped: ``<tmp>/drillstring-sweep/<token[:32]>/fmu``."""
    return Path(tempfile.gettempdir()) / "drillstring-sweep" / token[:32] / "fmu"


def worker_fmu(token: str, data: bytes, _again: bool = True) -> Path:
    """The FMU of ``token`` unzipped on this machine (:func:`worker_fmu_path`), extracted once for
    every point and worker of the machine: into a temporary folder renamed into place, so
    concurrent workers never see a partial copy. The points read its model description and load
    its binary from there (:class:`drillstring.fmu.fmi_unit.FmuUnit` on a directory keeps it)."""
    path = worker_fmu_path(token)
    if not (path / "modelDescription.xml").is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=".part-"))
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            z.extractall(tmp)
        try:
            os.rename(tmp, path)
        except OSError:  # another worker of this machine was first (or a stale copy is in the way)
            shutil.rmtree(tmp, ignore_errors=True)
            if not (path / "modelDescription.xml").is_file():
                if not _again:
                    raise
                shutil.rmtree(path, ignore_errors=True)  # a partial copy, e.g. of a killed older version
                return worker_fmu(token, data, False)
    return path


def bit_clearance(data: bytes) -> float:
    """Radial clearance [m] at the bit (the deepest mesh node) from the FMU's
    ``resources/profile.npz``; NaN when the FMU has none."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z, z.open("resources/profile.npz") as fh:
            with np.load(io.BytesIO(fh.read())) as p:
                return float(p["clearance"][int(np.argmax(p["md"]))])
    except (KeyError, ValueError, OSError, zipfile.BadZipFile):
        return math.nan


def run_point(data: bytes, token: str, sc: Scenario, parameters: dict, t_from: float | None,
              whirl_threshold: float) -> dict:
    """One grid point on a worker: ``{"values": {metric: value}, "error": text}``.

    The FMU's own errors (instantiation, a failed step) end the point with NaN metrics and the
    error text; ``t_end`` and ``wall_time`` are always set.
    """
    t_wall = time.perf_counter()
    t_from = sc.start_time + sc.duration / 2 if t_from is None else sc.start_time + t_from
    values = {k: math.nan for k in METRICS}
    error, t_end, system = "", math.nan, None
    with _blas_threads().limit(limits=1):
        try:
            system = build_system(worker_fmu(token, data), sc, parameters=parameters)
            fmu = system.fmu
            law = int(fmu.parameters.get("bit_law", fmu.start_value("bit_law")))
            rop = float(fmu.parameters.get("rop", fmu.start_value("rop"))) if law == 1 else math.nan
            acc = MetricsAccumulator(system, t_from, whirl_threshold, rop)
            system.start(sc.start_time, sc.start_time + sc.duration)
            for s in step_loop(system, sc):
                t_end = s.t
                if s.failed:
                    error = s.failed
                    break
                acc.add(s)
            if not error:
                values = acc.result()
        except Exception as exc:  # an FMU that cannot be built, instantiated or initialised
            error = f"{type(exc).__name__}: {exc}"
            if system is not None:  # what the FMU logged about it
                error += "".join(f"; {m}" for st, m in system.fmu.messages if st >= 2)
        finally:
            if system is not None:
                system.terminate()
    return {"values": {**values, "t_end": t_end, "wall_time": time.perf_counter() - t_wall}, "error": error}


_BLAS = []


def _blas_threads():
    """This process's ``threadpoolctl.ThreadpoolController`` (found once: the library scan costs
    milliseconds, the limit set per point microseconds)."""
    if not _BLAS:
        from threadpoolctl import ThreadpoolController
        _BLAS.append(ThreadpoolController())
    return _BLAS[0]


#: Dask settings of the embedded LocalCluster (passed on to its worker processes): its background
#: work, no statistical profiler sampling each worker's thread every 10 ms, event-loop ticks and
#: system monitor at 1 s / 5 s instead of 20 / 500 ms; with no dashboard, an idle 2-worker cluster
#: takes 4 % of a core instead of 12 % (bench/bench_sweep.py), CPU the points get on a small machine
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                        "distributed.admin.system-monitor.interval": "5s"}


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None, processes: bool = True):
    """A ``distributed.Client``: on the cluster at ``scheduler`` (``tcp://HOST:PORT``), else on a
    ``LocalCluster`` of ``workers`` single-threaded worker processes (default: one per core)."""
    (distributed,) = require("distributed")
    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise CaseError("--scheduler", scheduler, f"the address of a running Dask scheduler ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise CaseError("--workers", n, "at least 1")
    import dask
    with dask.config.set(LOCAL_CLUSTER_CONFIG), \
            distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                     dashboard_address=":0", scheduler_kwargs={"dashboard": False},
                                     silence_logs=logging.ERROR) as cluster, \
            distributed.Client(cluster) as client:
        yield client


@dataclass(frozen=True)
class SweepResult:
    """Outcome of a sweep: the store ``path``, the points ``computed`` now (indices), how many
    ``failed`` now, how many were already ``stored``, whether it was ``interrupted``, wall time [s]
    and its parts ``timings`` [s]: ``setup`` (store opened or created, FMU scattered), ``points``
    (first task submitted to the last point stored and flushed), ``finish`` (CSV, dataset)."""
    path: Path
    computed: tuple = ()
    failed: int = 0
    stored: int = 0
    interrupted: bool = False
    wall_time: float = 0.0
    dataset: object = field(default=None, repr=False)
    timings: dict = field(default_factory=dict)


def grid_points(axes: tuple[GridAxis, ...], index: tuple[int, ...]):
    """``(scenario values, fmu parameters)`` of the point at ``index``."""
    sv, fv = {}, {}
    for a, i in zip(axes, index):
        (sv if a.kind == "scenario" else fv)[a.key] = a.values[i]
    ints = integer_keys()
    return sv, {k: (int(v) if k in ints else v) for k, v in fv.items()}


def run_sweep(fmu_path, scenario: Scenario, axes: tuple[GridAxis, ...], out_dir, client, *,
              case_name: str = "", parameters: dict | None = None, t_from: float | None = None,
              whirl_threshold: float | None = None, campbell: dict | None = None, retries: int = 2,
              progress: bool = True, stop=None, batch: int | None = None) -> SweepResult:
    """Run (or resume) a transient sweep into ``out_dir/sweep.zarr`` and ``out_dir/sweep.csv``.

    Parameters
    ----------
    fmu_path : the drillstring FMU; scenario : the base scenario (its duration as run);
    axes : the grid (:func:`drillstring.sweep.grid.parse_grid`); client : a ``distributed.Client``;
    parameters : fixed FMU parameters (the grid's over them); t_from : start of the metrics window
    [s] after the scenario start (default: half the run); whirl_threshold : [m] (default: the
    radial clearance at the bit x :data:`WHIRL_FACTOR`, NaN if the FMU does not say); campbell : critical
    speeds at the case depth (``{"orders": [...], "critical": [{"order", "rpm", "type"}]}``) kept as an attribute;
    retries : Dask retries of a point whose worker was lost; stop : ``stop(n_stored_now) -> bool``
    checked after each stored point (ends the sweep early, as Ctrl-C does); batch : points per
    Dask task (default: guided, :func:`batch_sizes`); a point's result does not depend on it.
    """
    import json

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = Path(fmu_path).read_bytes()
    token = fmu_token(data)
    thr = WHIRL_FACTOR * bit_clearance(data) if whirl_threshold is None else float(whirl_threshold)
    params = dict(parameters or {})
    coords = {a.key: (a.values, a.unit) for a in axes}
    variables = {k: (u, d, ()) for k, (u, d) in {**METRICS, **RUN_VARS}.items()}
    identity = {"case": case_name, "scenario": scenario.model_dump(mode="json"), "fmu_token": token,
                "grid": {a.key: list(a.values) for a in axes}, "parameters": params, "t_from": t_from,
                "whirl_threshold": thr if math.isfinite(thr) else None}
    attrs = {"case": case_name, "scenario": scenario.name, "fmu_token": token, "fmu": Path(fmu_path).name,
             "package_version": _version(), "duration_s": scenario.duration, "step_s": scenario.step,
             "grid": " ".join(a.spec for a in axes), "whirl_threshold_m": thr if math.isfinite(thr) else "none",
             "campbell": json.dumps(campbell or {})}
    with Lock(out):
        store = PointStore(out / "sweep.zarr", coords, variables, attrs, identity)
        pending = store.pending()
        stored0 = int(np.count_nonzero(store.status))
        tasks = {}
        if pending:
            data_f = client.scatter(data, broadcast=True)
            for idx in pending:
                sv, fv = grid_points(axes, idx)
                tasks[idx] = (run_point, data_f, token, point_scenario(scenario, sv), {**params, **fv}, t_from, thr)
        t1 = time.perf_counter()
        computed, n_failed, interrupted = drive(client, store, tasks, retries=retries, progress=progress, stop=stop,
                                                batch=batch)
        t2 = time.perf_counter()
        store.write_csv(out / "sweep.csv")
        ds = store.dataset()
    t3 = time.perf_counter()
    return SweepResult(out / "sweep.zarr", tuple(computed), n_failed, stored0, interrupted, t3 - t0, ds,
                       {"setup": t1 - t0, "points": t2 - t1, "finish": t3 - t2})


#: largest number of points in one task (:func:`batch_sizes`)
MAX_BATCH = 8


def batch_sizes(n: int, workers: int, batch: int | None = None) -> list[int]:
    """Sizes of the tasks ``n`` points are split into, in submission order.

    ``batch``: that many points per task (the last task holds the rest); ``None``: guided, each
    task ``ceil(remaining / (4 workers))`` points, between 1 and :data:`MAX_BATCH`: few round trips
    while much is left, single points at the end so the workers finish together.
    """
    sizes, rest = [], n
    while rest > 0:
        b = batch if batch else max(1, min(MAX_BATCH, math.ceil(rest / (4 * max(1, workers)))))
        sizes.append(min(b, rest))
        rest -= sizes[-1]
    return sizes


def run_batch(calls: list) -> list:
    """A task of several points on a worker: each ``(function, *args)`` run in turn, as its own
    point (a new FMU instance each; the worker's unzipped FMU and BLAS limits are what is reused)."""
    return [fn(*args) for fn, *args in calls]


def drive(client, store: PointStore, tasks: dict, *, retries: int = 2, progress: bool = True, stop=None,
          desc: str = "sweep", batch: int | None = 1):
    """Submit ``tasks`` (index -> ``(function, *args)``, the function returning ``{"values",
    "error"}``) with Dask ``retries``, ``batch`` points per task (:func:`batch_sizes`; ``None``:
    guided), and store each result as it completes (in the client's copy of the store, written to
    Zarr in blocks and at the end, :meth:`PointStore.flush`). A task that raised (e.g.
    ``KilledWorker`` after its retries: a point that kills its worker) is split into its points,
    each submitted again alone, so the points of a batch end as they would alone; a single point
    that raised is stored as failed with its error text. Returns ``(computed indices, n_failed,
    interrupted)``; ``stop(n)`` after each stored point or Ctrl-C ends it early (the unfinished
    tasks are cancelled; their points stay pending)."""
    (distributed,) = require("distributed")
    from tqdm import tqdm

    futures = {}  # future -> the indices of its points
    done = distributed.as_completed()

    def submit(idxs):
        calls = [tasks[i] for i in idxs]
        if len(calls) == 1:
            f = client.submit(*calls[0], retries=retries, pure=False)
        else:
            f = client.submit(run_batch, calls, retries=retries, pure=False)
        futures[f] = idxs
        done.add(f)

    order = list(tasks)
    n_workers = len(client.scheduler_info().get("workers", {})) if order and batch != 1 else 1
    pos = 0
    for b in batch_sizes(len(order), n_workers, batch):
        submit(order[pos:pos + b])
        pos += b
    computed, n_failed, interrupted = [], 0, False
    bar = tqdm(total=len(tasks), unit="point", desc=desc, disable=not progress or not tasks, mininterval=0.5)
    try:
        for f in done:
            idxs = futures.pop(f)
            if f.status == "error" and len(idxs) > 1:
                f.release()
                for i in idxs:
                    submit([i])
                continue
            if f.status == "error":
                exc = f.exception()
                results = [{"values": {}, "error": f"{type(exc).__name__}: {exc}"}]
            else:
                results = f.result()
                results = [results] if len(idxs) == 1 else results
            f.release()
            for idx, res in zip(idxs, results):
                if store.write(idx, res["values"], res["error"]):
                    computed.append(idx)
                    n_failed += bool(res["error"])
                bar.update()
                if stop is not None and stop(len(computed)):
                    interrupted = True
                    break
            if interrupted:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        store.flush()
        bar.close()
        if futures:
            client.cancel(list(futures))
    return computed, n_failed, interrupted


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("drillstring")
    except PackageNotFoundError:
        return "unknown"
