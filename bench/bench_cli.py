"""Time to answer of the command line (issue 13 item 6); prints figures, asserts nothing.

1. ``drillstring --help`` and ``drillstring campbell paper-3d --out DIR`` end to end, each in a fresh
   interpreter (wall and CPU seconds of the child: what the user waits for);
2. the split of ``campbell paper-3d`` in one process: imports (the CLI and the stage modules),
   case load, model (mesh + assembly), static, linearise (+ basis), Campbell, writing, plots;
   once as the command runs (every figure drawn by two forked worker processes,
   :class:`drillstring.report.plotting.PlotWorkers`: "plots" is then this process's hand-over
   and its wait for the last figure after writing, and the workers' CPU seconds, matplotlib's
   import included, are printed apart) and once with every figure drawn in line;
3. a 200-element straight tube (academic-1 with ``max_element_length = 0.055 m``): case load +
   mesh + assembly, best of ``--repeat``.

Targets: campbell paper-3d under 3 s end to end with the plots; the tube's load + mesh + assembly
under 0.1 s. One BLAS thread (OPENBLAS_NUM_THREADS=1 unless set). The machine's load average is
printed with the figures: on a shared machine the wall times follow it, the CPU times less so.

    python bench/bench_cli.py [--repeat 3] [--out /tmp/bench-cli]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402


def child(args: list[str]) -> tuple[float, float]:
    """(wall, CPU user + system) seconds of ``python -m drillstring.cli ARGS`` in a fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "drillstring.cli", *args], check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def load_avg() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="/tmp/bench-cli")
    a = ap.parse_args()

    print(f"[{load_avg()}]")
    for label, cmd in (("drillstring --help", ["--help"]),
                       ("drillstring campbell paper-3d (plots)", ["campbell", "paper-3d", "--out", a.out])):
        runs = [child(cmd) for _ in range(a.repeat)]
        wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
        print(f"{label:40s} wall {wall:6.2f} s  cpu {cpu:6.2f} s  (best of {a.repeat}) [{load_avg()}]")

    t0, c0 = time.perf_counter(), time.process_time()
    import drillstring.cli.main  # noqa: F401
    t_cli, c_cli = time.perf_counter() - t0, time.process_time() - c0
    from drillstring.report import campbell_report

    t_stage, c_stage = time.perf_counter() - t0 - t_cli, time.process_time() - c0 - c_cli
    for parallel in (True, False):  # figures drawn by two worker processes, or in line
        timings: dict = {}
        campbell_report.run_campbell("paper-3d", a.out, timings=timings, parallel_plots=parallel)
        stages = [k for k in ("load", "model", "static", "linearize", "campbell", "write", "plots") if k in timings]
        child_cpu = timings.get("plot_workers_cpu", 0.0)
        how = "figures drawn by 2 worker processes" if parallel else "all figures in this process"
        for kind, first, suffix in (("wall", (t_cli, t_stage), ""), ("cpu", (c_cli, c_stage), "_cpu")):
            vals = {k: timings[k + suffix] for k in stages}
            extra = f", plot workers {child_cpu:.3f}" if kind == "cpu" and parallel else ""
            print(f"campbell paper-3d split ({how}), {kind} [s]: imports cli {first[0]:.3f}, stage modules "
                  f"{first[1]:.3f}, " + ", ".join(f"{k} {v:.3f}" for k, v in vals.items()) + extra
                  + f", total {sum(first) + sum(vals.values()) + (child_cpu if kind == 'cpu' else 0.0):.3f} "
                  f"[{load_avg()}]")
        t_cli = t_stage = c_cli = c_stage = 0.0  # imported once

    from drillstring.model.case_load import EXAMPLES_DIR, case_from_dict
    from drillstring.model.pipeline import build_model

    import tomllib

    data = tomllib.loads((EXAMPLES_DIR / "academic-1.toml").read_text())
    data["mesh"]["max_element_length"] = 0.055  # 11 m tube: 200 elements
    best = {}
    for _ in range(a.repeat):  # CPU seconds of this process (the machine may be shared)
        t0 = time.process_time()
        case = case_from_dict(data, EXAMPLES_DIR)
        t1 = time.process_time()
        model = build_model(case)
        t2 = time.process_time()
        for k, v in (("case", t1 - t0), ("mesh+assembly", t2 - t1), ("total", t2 - t0)):
            best[k] = min(best.get(k, 1e9), v)
    print(f"tube with {model.mesh.n_nodes - 1} elements (CPU): case load {best['case']:.4f} s, mesh + assembly "
          f"{best['mesh+assembly']:.4f} s, total {best['total']:.4f} s (best of {a.repeat}; target 0.1 s) "
          f"[{load_avg()}]")


if __name__ == "__main__":
    main()
