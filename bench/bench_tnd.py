"""Benchmark of torque and drag on ``paper-3d``: the broomstick sweep with both models.

50 bit depths (BHA top to 2000 m) x 5 operations x 3 friction factors (0.2, 0.3, 0.4).
Targets (issue 10 item 6): soft string under 1 s, FE under 60 s on 2 cores. Prints seconds,
solves, Newton iterations, converged warm starts and ``uptime`` (load) before and after, and the
states with no equilibrium (FE buckling diagnosis: sliding or slacking off at high friction puts
the upper string into compression above its helical buckling load), which are NaN in the result.
BLAS pinned to one thread.

    python bench/bench_tnd.py [--depths 50] [--fe-depths 50] [--warm-iter 0] [--jobs 2] [--repeat 3] [--no-fe]
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import time

import numpy as np
from threadpoolctl import threadpool_limits

from drillstring.model.case_load import load_case
from drillstring.model.survey import build_trajectory
from drillstring.model.tnd import OPERATIONS, bha_length, fe_sweep, soft_sweep


def cpu_seconds() -> float:
    """CPU time of this process and its finished children [s] (a figure that a loaded machine
    does not inflate, unlike the wall time)."""
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + c.ru_utime + c.ru_stime


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-3d")
    ap.add_argument("--depths", type=int, default=50)
    ap.add_argument("--fe-depths", type=int, default=None, help="FE depths (default: --depths)")
    ap.add_argument("--warm-iter", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2, help="FE processes (2 cores)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-fe", action="store_true")
    args = ap.parse_args()
    case = load_case(args.case)
    traj = build_trajectory(case)
    friction = (0.2, 0.3, 0.4)
    depths = np.linspace(bha_length(case), case.string_length, args.depths)
    print(f"case {args.case} on {os.cpu_count()} cores; {uptime()}")
    with threadpool_limits(1):
        times, cpu = [], []
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), cpu_seconds()
            soft = soft_sweep(case, depths, OPERATIONS, friction, trajectory=traj)
            times.append(time.perf_counter() - t0)
            cpu.append(cpu_seconds() - c0)
        print(f"soft string: {depths.size} depths x {len(OPERATIONS)} operations x {len(friction)} friction: "
              f"best {min(times):.3f} s wall, {min(cpu):.3f} s CPU of {args.repeat} (target < 1 s); {uptime()}")
        if args.no_fe:
            return
        n_fe = args.fe_depths or args.depths
        d_fe = np.linspace(bha_length(case), case.string_length, n_fe)
        t0, c0 = time.perf_counter(), cpu_seconds()
        fe = fe_sweep(case, d_fe, OPERATIONS, friction, trajectory=traj, warm_iter=args.warm_iter, jobs=args.jobs,
                      buckled="record")
        dt, dc = time.perf_counter() - t0, cpu_seconds() - c0
        i = fe.info
        print(f"FE: {n_fe} depths x {len(OPERATIONS)} x {len(friction)}: {dt:.1f} s wall, {dc:.1f} s CPU "
              f"({dc / i['solves'] * 1e3:.0f} ms CPU per solve; 50 depths on 2 cores, CPU-bound: "
              f"{dc * 50 / n_fe / 2:.0f} s), {i['solves']} solves, "
              f"{i['newton_iterations']} Newton iterations of the reported solves, "
              f"{i['warm_starts_converged']} warm starts converged (warm_iter {args.warm_iter}), {args.jobs} processes; "
              f"{dt / i['solves'] * 1e3:.0f} ms per solve; scaled to 50 depths: {dt * 50 / n_fe:.0f} s "
              f"(target < 60 s); {i['newton_iterations'] / i['solves']:.1f} Newton iterations per state; {uptime()}")
        fails = i["no_equilibrium"]
        print(f"no equilibrium (buckling diagnosis, NaN in the result): {len(fails)} states")
        for op in OPERATIONS:
            for mu in friction:
                ds = sorted(d for d, o, m, _ in fails if o == op and m == mu)
                if ds:
                    print(f"  {op} friction {mu}: {len(ds)} depths, {ds[0]:.0f}-{ds[-1]:.0f} m")
        if fails:
            print(f"  e.g. {fails[0][3]}")
        k = np.searchsorted(depths, d_fe[-1])
        rel = np.abs(fe.hook_load[:, :, -1] - soft.hook_load[:, :, min(k, depths.size - 1)]) / np.abs(
            soft.hook_load[:, :, min(k, depths.size - 1)])
        dif = (fe.hook_load[:, :, -1] - soft.hook_load[:, :, min(k, depths.size - 1)]) / 1e3
        print(f"FE - soft string hook load at {d_fe[-1]:.6g} m [kN] (relative) per operation (rows) and "
              "friction 0.2, 0.3, 0.4 (columns):")
        for op, row, rrow in zip(OPERATIONS, dif, rel):
            print(f"  {op:10s} " + " ".join(f"{x:8.2f} ({y:6.2%})" for x, y in zip(row, rrow)))


if __name__ == "__main__":
    main()
