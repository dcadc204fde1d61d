"""Sweep throughput on Dask: points per minute on 1 and 2 workers, the per-point overhead, a full
rpm x WOB map of paper-3d and the wall time of a 50 x 40 map on 100 workers extrapolated from it.

Usage: ``python bench/bench_sweep.py [--points 12] [--map 9x8] [--duration 10] [--out DIR]``.
Exports ``paper-3d`` once (FMU cache ``DIR/.fmu-cache``), then runs ``--duration`` s points (1 ms
step, speed drive, one co-simulation per point, metrics only, BLAS pinned to one thread) on a
LocalCluster of 1 and of 2 single-threaded worker processes. The cluster start and the first
imports (the workers' ``drillstring.sweep.engine`` and fmpy, the client's xarray and zarr) are one-time
costs of a process and are timed apart (``start``); everything else is in the sweep's wall time:
the store created, the FMU scattered and unzipped on the workers, the points, the CSV.

Figures:

* points per minute = points / the sweep's wall time; speed-up = rate(2) / rate(1) (target >= 1.8);
* per-point overhead = (wall time x workers - sum of the points' own run times) / points, as a
  fraction of the mean point run (target < 5 %); it holds the sweep's fixed costs (``setup``,
  ``finish``) spread over the points and the per-task cost (Dask round trip, storing the result);
  without ``setup`` and ``finish`` (the points phase only), the marginal cost of a point;
* inside a point's own run, its fixed cost (wiring, FMU instantiation and initialisation with its
  equilibrium, metrics): the run time of 1-step points, as a fraction of the point run;
* the client's CPU time per point (scheduler included: a LocalCluster's scheduler runs in the client;
  over long points it is mostly the cluster's background work, the 1-step points give the
  per-point share);
* the ``--map`` (default 9 x 8, rpm 40..200 x WOB 5..40 klbf) on 2 workers with its wall time, and
  from its worker-seconds per point the wall time of a 50 x 40 map on 100 workers.

Prints ``uptime`` with the figures (the machine may be shared: compare the ratios of one run).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from drillstring.cosim.scenario import parse_scenario  # noqa: E402
from drillstring.fmu.cache import cached_fmu  # noqa: E402
from drillstring.sweep.engine import dask_client, run_sweep  # noqa: E402
from drillstring.sweep.grid import parse_grid  # noqa: E402


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def _warm():
    import fmpy  # noqa: F401  (the worker's one-time imports)

    import drillstring.sweep.engine  # noqa: F401
    return True


def sweep(client, workers, fmu, sc, grid, out):
    """One sweep from scratch into ``out``: its figures."""
    shutil.rmtree(out, ignore_errors=True)
    cpu0 = time.process_time()
    res = run_sweep(fmu, sc, parse_grid(grid), out, client, case_name="paper-3d", progress=False)
    cpu = time.process_time() - cpu0
    ds = res.dataset
    n = int(ds["status"].size)
    t_pt = ds["wall_time"].values.ravel()
    over = (res.wall_time * workers - np.nansum(t_pt)) / n
    marginal = (res.timings["points"] * workers - np.nansum(t_pt)) / n
    return dict(n=n, wall=res.wall_time, rate=60 * n / res.wall_time, t_point=float(np.nanmean(t_pt)),
                overhead=over, marginal=marginal, failed=int((ds["status"] == 2).sum()), cpu=cpu / n, timings=res.timings, ds=ds)


def cluster(workers):
    """A LocalCluster client whose processes have made their one-time imports; its start time [s]."""
    t0 = time.perf_counter()
    cm = dask_client(workers)
    client = cm.__enter__()
    client.run(_warm)
    import xarray, zarr  # noqa: F401,E401  (the client's one-time imports)
    return cm, client, time.perf_counter() - t0


def idle_cpu(seconds=3.0):
    """CPU the idle cluster takes [fraction of a core]: this process (client and scheduler) and its
    children (nannies, workers)."""
    import psutil
    procs = [psutil.Process()] + psutil.Process().children(recursive=True)
    cpu = lambda: sum(sum(p.cpu_times()[:2]) for p in procs)
    c0 = cpu()
    time.sleep(seconds)
    return (cpu() - c0) / seconds


def report(w, s, duration):
    t = s["timings"]
    return (f"{w} worker(s): {s['n']} points in {s['wall']:.2f} s = {s['rate']:.1f} points/min "
            f"(setup {t['setup']:.2f} s, points {t['points']:.2f} s, finish {t['finish']:.2f} s); point run "
            f"{s['t_point']:.3f} s (x{duration / s['t_point']:.0f} real time); per-point overhead "
            f"{s['overhead']:.3f} s = {100 * s['overhead'] / s['t_point']:.1f} % of the run (without setup and finish "
            f"{s['marginal']:.3f} s = {100 * s['marginal'] / s['t_point']:.1f} %); client CPU "
            f"{1e3 * s['cpu']:.1f} ms/point ({s['failed']} failed)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=12, help="points of the throughput runs")
    ap.add_argument("--map", default="9x8", help="map size NRPMxNWOB (0 to skip)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time of a point [s]")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="bench-sweep-"))
    t0 = time.perf_counter()
    fmu = cached_fmu("paper-3d", out / ".fmu-cache")
    sc = parse_scenario({"name": f"bench-sweep-{a.duration:g}s", "duration": a.duration, "step": "1 ms",
                         "output": {"topics": ["bit"]}})
    one_step = parse_scenario({"name": "bench-sweep-1step", "duration": "1 ms", "step": "1 ms",
                               "output": {"topics": ["bit"]}})
    grid = [f"rpm=80:120:{a.points}"]
    print(f"paper-3d, {a.duration:g} s points at 1 ms, FMU {fmu.name} (export/cache {time.perf_counter() - t0:.1f} s)")
    print(f"| {uptime()}")
    r = {}
    for w in (1, 2):
        cm, client, start = cluster(w)
        try:
            r[w] = s = sweep(client, w, fmu, sc, grid, out / f"w{w}")
            print(f"{report(w, s, a.duration)}; cluster start and imports {start:.1f} s, apart; the idle "
                  f"cluster takes {100 * idle_cpu():.1f} % of a core | {uptime()}")
            if w == 1:  # the fixed cost inside a point's own run, and the per-task cost around it
                r["fixed"] = f = sweep(client, 1, fmu, one_step, [f"rpm=80:120:{2 * a.points}"], out / "w1-fixed")
                per_task = f["timings"]["points"] / f["n"] - f["t_point"]
                print(f"fixed cost inside a point's run (1-step points): {1e3 * f['t_point']:.1f} ms = "
                      f"{100 * f['t_point'] / s['t_point']:.1f} % of the {a.duration:g} s point run; per-task cost "
                      f"around it (Dask round trip, storing) {1e3 * per_task:.1f} ms = "
                      f"{100 * per_task / s['t_point']:.1f} %; client CPU {1e3 * f['cpu']:.1f} ms/point | {uptime()}")
            if w == 2 and a.map != "0":
                nr, nw = (int(x) for x in a.map.split("x"))
                m = sweep(client, 2, fmu, sc, [f"rpm=40:200:{nr}", f"wob=5klbf:40klbf:{nw}"], out / "map")
        finally:
            cm.__exit__(None, None, None)
    print(f"speed-up 2 vs 1 worker: {r[2]['rate'] / r[1]['rate']:.2f} (sweep wall time); point run 2 vs 1 worker "
          f"x{r[2]['t_point'] / r[1]['t_point']:.2f} (1.00 when the two workers get a core each) | {uptime()}")
    if a.map != "0":
        per = m["wall"] * 2 / m["n"]  # worker-seconds per point, every overhead included
        t100 = math.ceil(50 * 40 / 100) * per
        ds = m["ds"]
        print(f"map {nr} x {nw} on 2 workers: {m['n']} points in {m['wall']:.1f} s ({m['failed']} failed), "
              f"{per:.2f} worker-s per point (mean point run {m['t_point']:.2f} s, overhead "
              f"{100 * m['overhead'] / m['t_point']:.1f} %, client CPU {1e3 * m['cpu']:.1f} ms/point); "
              f"SSI {np.nanmin(ds['ssi']):.3g}..{np.nanmax(ds['ssi']):.3g}, whirl at {int(np.nansum(ds['whirl']))} "
              f"points | {uptime()}")
        cpu = r["fixed"]["cpu"]  # the client's CPU per point of the short points: its per-point share
        print(f"extrapolated 50 x 40 map on 100 workers: ceil(2000 / 100) x {per:.2f} s = {t100:.0f} s "
              f"({t100 / 60:.1f} min) plus the cluster start; the client then takes {2000 / t100:.1f} points/s "
              f"at {1e3 * cpu:.1f} ms CPU each ({2000 / t100 * cpu:.0%} of a core)")
        from drillstring.sweep.plots import plot_stick_slip_map
        print("map:", plot_stick_slip_map(ds, out / "map" / "stick_slip_map.png"))
    print(f"bench wall time {time.perf_counter() - t0:.0f} s | {uptime()}")


if __name__ == "__main__":
    main()
