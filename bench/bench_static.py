"""Benchmark of the foundation chain on ``paper-3d``: mesh, assembly, quasi-static solve.

Prints dofs, contact-node count, Newton iterations and the seconds of each stage of the best
whole run (the run with the smallest total, out of ``--repeat``; not a sum of per-stage bests).
Target (issue 2): under 1 s in total on a 2-core machine. BLAS is pinned to one thread.

    python bench/bench_static.py [--case paper-3d] [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

from drillstring.model.case_load import load_case
from drillstring.model.pipeline import mesh_case, model_from_mesh, solve_model_static


def run_once(name: str) -> dict:
    """One whole run of the chain through ``model.pipeline``, timed stage by stage [s]."""
    t = {}
    t0 = time.perf_counter()
    case = load_case(name)
    t["load case"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, traj, mesh = mesh_case(case)
    t["mesh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    model = model_from_mesh(case, traj, mesh)
    t["assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    state = solve_model_static(model, friction=True)
    t["quasi-static solve"] = time.perf_counter() - t0
    return {"times": t, "mesh": mesh, "state": state, "dofs": model.dofs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-3d")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    runs = [run_once(args.case) for _ in range(args.repeat)]
    r = min(runs, key=lambda run: sum(run["times"].values()))
    best = r["times"]
    print(f"case {args.case} on {os.cpu_count()} cores; uptime: {os.popen('uptime').read().strip()}")
    print(f"  nodes {r['mesh'].n_nodes}, elements {r['mesh'].n_el}, dofs {r['mesh'].n_dofs} ({r['dofs'].free.size} free)")
    print(f"  contact nodes {int(np.count_nonzero(r['state'].in_contact))}, Newton iterations {r['state'].iterations}, "
          f"residual {r['state'].residual:.2e}")
    print(f"  {'stage':<20s} {'best run':>8s}   {'best of ' + str(args.repeat):>9s}")
    for k, v in best.items():
        print(f"  {k:<20s} {v:8.3f} s")
    print(f"  {'total':<20s} {sum(best.values()):8.3f} s  (best whole run of {len(runs)}; target < 1 s)")


if __name__ == "__main__":
    main()
