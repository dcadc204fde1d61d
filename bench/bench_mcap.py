"""Benchmark of the MCAP logging and of a logged co-simulation run (not a timed test).

1. MCAP writing throughput of :class:`drillstring.cosim.mcap_log.McapLog` (zstd chunks): scalar groups
   (the /bit, /surface, /hook messages) and profiles (4 arrays per message), in scalar values
   per second. Target: >= 1 million scalar values per second.
2. A 60 s simulated ``paper-3d`` run (scenario ``bench-60s``: 1 ms step, every output and the
   profiles logged at 1 kHz): wall time, the share spent in logging and in the FMU.
   Target: under 60 s on a 2-core machine.

Usage: ``python bench/bench_mcap.py [--case paper-3d] [--seconds 60] [--skip-run]``
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from drillstring.cosim.mcap_log import McapLog


def throughput(n_steps: int = 100_000, n_nodes: int = 100) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for label, profile, scalars in (("scalar groups", False, True),
                                        (f"profiles ({n_nodes} nodes)", True, False),
                                        ("both, as a run logs them", True, True)):
            path = Path(tmp) / "t.mcap"
            arr = np.linspace(0.0, 1.0, n_nodes)
            n = n_steps if not profile else n_steps // 4
            t0 = time.perf_counter()
            with McapLog(path, start_ns=0) as log:
                log.nodes(arr * 2000)
                for k in range(n):
                    t = k * 1e-3
                    if scalars:
                        log.scalars("/bit", t, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
                        log.scalars("/surface", t, (1.0, 2.0, 3.0, 4.0))
                        log.scalars("/hook", t, (1.0, 2.0, 3.0))
                    if profile:
                        log.profile(t, arr, arr, arr, arr)
                nv = log.n_values
            dt = time.perf_counter() - t0
            size = path.stat().st_size
            print(f"  {label:28s}: {nv / dt / 1e6:6.2f} M values/s  ({nv} values in {dt:.2f} s, "
                  f"file {size / 1e6:.1f} MB, {size / nv:.2f} B/value)")


def logged_run(case: str, seconds: float) -> None:
    from drillstring.cosim.run import run_cosim
    from drillstring.fmu.cache import cached_fmu
    from drillstring.cosim.scenario import load_scenario
    t0 = time.perf_counter()
    fmu = cached_fmu(case, Path("logs") / ".fmu-cache", 2)
    print(f"  FMU {fmu.name}: {time.perf_counter() - t0:.2f} s (export or cache)")
    sc = load_scenario("bench-60s")
    sc = sc.model_copy(update={"duration": float(seconds)})
    with tempfile.TemporaryDirectory() as tmp:
        res = run_cosim(fmu, sc, Path(tmp) / "bench.mcap", case_name=case, progress=False)
        size = (Path(tmp) / "bench.mcap").stat().st_size
    print(f"  {case}: {seconds:g} s simulated, {res.steps} steps at 1 ms, logged at 1 kHz")
    print(f"  wall time {res.wall_time:.2f} s (real-time factor {seconds / res.wall_time:.2f}); "
          f"FMU doStep {res.fmu_time:.2f} s ({100 * res.fmu_time / res.wall_time:.0f} %), "
          f"logging {res.log_time:.2f} s ({100 * res.log_time / res.wall_time:.0f} %), "
          f"log {size / 1e6:.1f} MB" + (f"; FAILED: {res.failed}" if res.failed else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-3d")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--skip-run", action="store_true")
    args = ap.parse_args()
    print("MCAP writing throughput (target >= 1 M scalar values/s):")
    throughput()
    if not args.skip_run:
        print("Logged co-simulation run (target < 60 s wall for 60 s simulated):")
        logged_run(args.case, args.seconds)


if __name__ == "__main__":
    main()
