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

from model.assembly import assemble_model, dofs_from_held
from model.case_load import load_case
from model.mesh import build_mesh
from model.pipeline import Model, solve_model_static
from model.survey import build_trajectory


def run_once(name: str) -> dict:
    t = {}
    t0 = time.perf_counter()
    case = load_case(name)
    t["load case"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    traj = build_trajectory(case)
    mesh = build_mesh(case, traj)
    t["mesh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    mats = assemble_model(mesh)
    dofs = dofs_from_held(mesh.n_nodes, case.boundary.top, case.boundary.bottom)
    t["assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    state = solve_model_static(Model(case, traj, mesh, mats, dofs), friction=True)
    t["quasi-static solve"] = time.perf_counter() - t0
    return {"times": t, "mesh": mesh, "state": state, "dofs": dofs}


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
    for k, v in best.items():
        print(f"  {k:<20s} {v:8.3f} s")
    print(f"  {'total':<20s} {sum(best.values()):8.3f} s  (best whole run of {len(runs)}; target < 1 s)")


if __name__ == "__main__":
    main()
