"""Benchmark of the Campbell chain (issue 3 item 10); prints figures, asserts nothing.

1. ``paper-3d``: load + mesh + assembly -> quasi-static state -> linearise -> modal basis and
   reduction -> 200-speed Campbell with classification and tracking; seconds per stage of the
   fastest of ``--repeat`` whole runs (the total is that run's; each stage's best beside it) and
   peak memory (peak RSS of the process, and the peak of Python/numpy allocations from
   tracemalloc in a separate traced run). Targets: < 2 s, < 500 MB (2 cores).
2. A 400-element straight pinned tube (the academic tube, no stops): 20 speeds, 12 modes.

BLAS threads: OpenBLAS's thread start-up dominates the many tiny dense problems here (seen:
the sparse ``eigsh`` of paper-3d takes 0.9 s with 2 BLAS threads, 0.08 s with one). This script
uses one BLAS thread unless ``OPENBLAS_NUM_THREADS`` is set; say which in a report.

    python bench/bench_campbell.py [--repeat 3]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported (see docstring)

import argparse  # noqa: E402
import resource  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

from drillstring.model.campbell import campbell  # noqa: E402
from drillstring.model.case_load import EXAMPLES_DIR, case_from_dict, load_case  # noqa: E402
from drillstring.model.modes import modal_basis, reduce_model  # noqa: E402
from drillstring.model.pipeline import linearize_model, mesh_case, model_from_mesh, solve_model_static  # noqa: E402


def chain(case, speeds, n_modes) -> tuple[dict, object, object]:
    t = {}
    t0 = time.perf_counter()
    model = model_from_mesh(*mesh_case(case))
    t["mesh + assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    static = solve_model_static(model)
    t["quasi-static"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    lm = linearize_model(model, static)
    t["linearise"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    basis = modal_basis(lm, n_modes)
    reduce_model(lm, basis)  # also done inside campbell; timed here as its own stage
    t["modes + reduction"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = campbell(lm, speeds, n_modes, basis=basis)
    t[f"campbell ({len(speeds)} speeds)"] = time.perf_counter() - t0
    return t, lm, r


def best_of(case, speeds, n_modes, repeat):
    """``repeat`` whole runs: (stage times of the fastest whole run, each stage's best over the
    runs, lm, result)."""
    runs = [chain(case, speeds, n_modes) for _ in range(repeat)]
    whole = min((t for t, _, _ in runs), key=lambda t: sum(t.values()))
    best = {k: min(t[k] for t, _, _ in runs) for k in whole}
    return whole, best, runs[-1][1], runs[-1][2]


def report(title, whole, best, lm, r):
    print(f"\n{title}: {lm.n} free dofs, {r.basis.n} modes, {r.speeds_rpm.size} speeds, "
          f"{r.refined_rpm.size} refined speeds, {r.ambiguous_rpm.size} ambiguous steps")
    print(f"  {'stage':28s} {'best run':>8s}   {'stage best':>10s}")
    for k, v in whole.items():
        print(f"  {k:28s} {v:8.3f} s {best[k]:8.3f} s")
    print(f"  {'total':28s} {sum(whole.values()):8.3f} s  (the fastest whole run)")


def tube_case():
    with open(EXAMPLES_DIR / "academic-1.toml", "rb") as fh:
        data = tomllib.load(fh)
    data["name"] = "tube-400"
    data["mesh"] = {"max_element_length": 11.0 / 400}
    data["contact"] = {**data.get("contact", {}), "stops": []}
    return case_from_dict(data)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}, cores={os.cpu_count()}")

    case = load_case("paper-3d")
    speeds = np.linspace(0.0, 400.0, 200)
    report("paper-3d", *best_of(case, speeds, 10, args.repeat))
    print(f"  peak RSS of the process      {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:8.1f} MB")
    tracemalloc.start()
    chain(case, speeds, 10)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f"  peak traced allocations      {peak / 2**20:8.1f} MB (Python + numpy; SuperLU not traced)")

    report("straight tube, 400 elements", *best_of(tube_case(), np.linspace(0.0, 3000.0, 20), 12, args.repeat))


if __name__ == "__main__":
    main()
