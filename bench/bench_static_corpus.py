"""Benchmark of the static solve on the 27-well corpus (tests/corpus.py) at production mesh density.

Per well: nodes, Newton iterations, seconds of the solve (model build apart), converged or the
one-line reason; then how many converged, the total, and paper-3d's static solve (target < 1 s).
BLAS is pinned to one thread. ``--coarse`` uses the CI mesh of tests/test_static_corpus.py.

    python bench/bench_static_corpus.py [--coarse] [--only NAME ...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from corpus import case_dict, corpus  # noqa: E402
from drillstring.model.case_load import case_from_dict  # noqa: E402
from drillstring.model.pipeline import build_model, solve_model_static  # noqa: E402
from drillstring.model.static import ConvergenceError  # noqa: E402


def solve_timed(model) -> tuple[float, object]:
    t0 = time.perf_counter()
    try:
        state = solve_model_static(model)
    except ConvergenceError as exc:
        return time.perf_counter() - t0, exc
    return time.perf_counter() - t0, state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="the CI mesh instead of the production one")
    ap.add_argument("--only", nargs="*", help="well names to run")
    args = ap.parse_args()
    print(f"uptime: {os.popen('uptime').read().strip()}")
    print(f"{'well':<14s} {'MD [m]':>7s} {'nodes':>6s} {'Newton':>6s} {'solve [s]':>9s}  result")
    n_ok, total, rows = 0, 0.0, []
    for spec in corpus():
        if args.only and spec.name not in args.only:
            continue
        model = build_model(case_from_dict(case_dict(spec, coarse=args.coarse)))
        sec, out = solve_timed(model)
        total += sec
        ok = not isinstance(out, Exception)
        n_ok += ok
        its = out.iterations if ok else "-"
        print(f"{spec.name:<14s} {spec.md:7.0f} {model.mesh.n_nodes:6d} {its!s:>6s} {sec:9.2f}  "
              f"{'converged' if ok else str(out)}", flush=True)
        rows.append(sec)
    print(f"converged {n_ok} of {len(rows)}; total solve {total:.1f} s")
    model = build_model("paper-3d")
    best = min(solve_timed(model)[0] for _ in range(3))
    print(f"paper-3d static solve: best of 3 {best:.3f} s (target < 1 s); uptime: {os.popen('uptime').read().strip()}")


if __name__ == "__main__":
    main()
