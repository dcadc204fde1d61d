"""Sweep throughput on Dask: points per minute on 1 and 2 workers, a full rpm x WOB map.

Usage: ``python bench/bench_sweep.py [--points 6] [--map 9x8] [--duration 10] [--out DIR]``.
Exports ``paper-3d`` once (FMU cache ``DIR/.fmu-cache``), then runs 10 s points (1 ms step, speed
drive, one co-simulation per point, metrics only) on a LocalCluster of 1 and of 2 single-threaded
worker processes (BLAS pinned to one thread):

* points per minute = points / wall time of the sweep (cluster start excluded, the FMU scatter
  and the worker's first FMU write included);
* per-point overhead = (wall time x workers - sum of the points' own run times) / points, also as
  a fraction of the mean point run time (target < 5 %); speed-up = rate(2) / rate(1) (target >= 1.8);
* the wall time of a ``--map`` (default 9 x 8, rpm 40..200 x WOB 5..40 klbf) on 2 workers, and from
  its mean per-point cost the extrapolated wall time of a 50 x 40 map on 100 workers.

Prints ``uptime`` with the figures (the machine is shared).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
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
    import drillstring.sweep.engine  # noqa: F401  (the worker's one-time import)
    return True


def sweep(fmu, sc, grid, out, workers):
    """Time one sweep on a fresh LocalCluster whose workers have imported the package (their
    start is reported apart: ``start``)."""
    import time
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    with dask_client(workers) as client:
        client.run(_warm)
        start = time.perf_counter() - t0
        res = run_sweep(fmu, sc, parse_grid(grid), out, client, case_name="paper-3d", progress=False)
    ds = res.dataset
    n = int(ds["status"].size)
    t_pt = ds["wall_time"].values.ravel()
    over = (res.wall_time * workers - np.nansum(t_pt)) / n
    failed = int((ds["status"] == 2).sum())
    return dict(start=start, n=n, wall=res.wall_time, rate=60 * n / res.wall_time, t_point=float(np.nanmean(t_pt)),
                overhead=over, failed=failed, ds=ds)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=6, help="points of the throughput runs")
    ap.add_argument("--map", default="9x8", help="map size NRPMxNWOB (0 to skip)")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="bench-sweep-"))
    fmu = cached_fmu("paper-3d", out / ".fmu-cache")
    sc = parse_scenario({"name": f"bench-sweep-{a.duration:g}s", "duration": a.duration, "step": "1 ms",
                         "output": {"topics": ["bit"]}})
    grid = [f"rpm=80:120:{a.points}"]
    print(f"paper-3d, {a.duration:g} s points at 1 ms, FMU {fmu.name}")
    r = {}
    for w in (1, 2):
        r[w] = s = sweep(fmu, sc, grid, out / f"w{w}", w)
        print(f"{w} worker(s) (cluster start {s['start']:.1f} s, apart): {s['n']} points in {s['wall']:.1f} s = {s['rate']:.1f} points/min; point run "
              f"{s['t_point']:.2f} s (x{a.duration / s['t_point']:.0f} real time); per-point overhead "
              f"{s['overhead']:.3f} s = {100 * s['overhead'] / s['t_point']:.1f} % ({s['failed']} failed) | {uptime()}")
    print(f"speed-up 2 vs 1 worker: {r[2]['rate'] / r[1]['rate']:.2f} | {uptime()}")
    if a.map != "0":
        nr, nw = (int(x) for x in a.map.split("x"))
        m = sweep(fmu, sc, [f"rpm=40:200:{nr}", f"wob=5klbf:40klbf:{nw}"], out / "map", 2)
        per = m["wall"] * 2 / m["n"]  # worker-seconds per point, overhead included
        t100 = np.ceil(50 * 40 / 100) * per
        ds = m["ds"]
        print(f"map {nr} x {nw} on 2 workers: {m['n']} points in {m['wall']:.1f} s ({m['failed']} failed), "
              f"{per:.2f} worker-s per point; SSI {np.nanmin(ds['ssi']):.3g}..{np.nanmax(ds['ssi']):.3g}, "
              f"whirl at {int(np.nansum(ds['whirl']))} points | {uptime()}")
        print(f"extrapolated 50 x 40 map on 100 workers: ceil(2000 / 100) x {per:.2f} s = {t100:.0f} s "
              f"({t100 / 60:.1f} min) plus the cluster start")
        from drillstring.sweep.plots import plot_stick_slip_map
        print("map:", plot_stick_slip_map(ds, out / "map" / "stick_slip_map.png"))


if __name__ == "__main__":
    main()
