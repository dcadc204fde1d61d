"""Benchmark of the foundation chain on ``paper-3d``: mesh, assembly, quasi-static solve.

Prints dofs, contact-node count, Newton iterations and seconds per stage of the fastest whole run
(and, beside it, each stage's best of ``--repeat``); the total is that of the fastest whole run.
Target (issue 2): under 1 s in total on a 2-core machine.

    python bench/bench_static.py [--case paper-3d] [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import time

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
    best = {k: min(r["times"][k] for r in runs) for k in runs[0]["times"]}
    whole = min(runs, key=lambda r: sum(r["times"].values()))
    r = runs[-1]
    print(f"case {args.case} on {os.cpu_count()} cores")
    print(f"  nodes {r['mesh'].n_nodes}, elements {r['mesh'].n_el}, dofs {r['mesh'].n_dofs} ({r['dofs'].free.size} free)")
    print(f"  contact nodes {int(np.count_nonzero(r['state'].in_contact))}, Newton iterations {r['state'].iterations}, "
          f"residual {r['state'].residual:.2e}")
    print(f"  {'stage':<20s} {'best run':>8s}   {'best of ' + str(args.repeat):>9s}")
    for k, v in best.items():
        print(f"  {k:<20s} {whole['times'][k]:8.3f} s {v:8.3f} s")
    print(f"  {'total':<20s} {sum(whole['times'].values()):8.3f} s  (the best whole run of {args.repeat}; "
          f"target < 1 s)")

if __name__ == "__main__":
    main()
