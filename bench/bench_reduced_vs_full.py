"""Reduced FMU against the full-order FMU (issue 11 item 3; not a timed test).

Exports the case (default ``paper-3d``) as the reduced FMU (``export-fmu``, the default model)
and as the full-order FMU (``--model full``), both on the same mesh: with ``--element-length M``
both are built on the coarser transient mesh of :func:`drillstring.fmu.full.coarser_case`, so the
table measures the reduction, not the mesh. At every operating point (``--points
RPM:WOB_kN,...``, default 60:40, 120:20, 200:10) both FMUs run ``--duration`` s (default 20) at
a 1 ms communication step from their equilibrium at that speed and WOB (the same quasi-static
state: the FMUs' ``init_equilibrium``), on the master of ``drillstring run``; the statistics of
:mod:`drillstring.cosim.run_stats` over the second half are printed side by side, with the
targets (:data:`~drillstring.cosim.run_stats.TARGETS`: bit speed, torque and SSI within 5 %, p99
contact force within 30 %, the same regime) and the wall time of each run.

Usage: ``python bench/bench_reduced_vs_full.py [CASE] [--element-length M] [--duration S]
[--points 60:40,120:20] [--modes N] [--jobs 2] [--yardstick-rtol 1e-5]``. ``--jobs 2`` runs the
points in parallel processes (one core each). ``--yardstick-rtol R`` runs the full order a second
time with the integrator tolerance ``rtol = R`` (default 1e-4) and prints it against the first:
in a chaotic regime two full-order runs differ by as much as that, the fair yardstick of a target.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from drillstring.cosim.run_stats import STATS, TARGETS, compare_statistics, record_run, run_statistics  # noqa: E402
from drillstring.cosim.scenario import parse_scenario  # noqa: E402
from drillstring.fmu.export import DEFAULT_MODES, export_fmu  # noqa: E402
from drillstring.fmu.full import coarser_case  # noqa: E402
from drillstring.fmu.validation.slave import unzip  # noqa: E402
from drillstring.model.case_load import load_case  # noqa: E402
from drillstring.sweep.engine import bit_clearance  # noqa: E402


def scenario(rpm: float, wob_kn: float, duration: float):
    return parse_scenario({"name": f"{rpm:g}rpm-{wob_kn:g}kN", "duration": duration, "step": 1e-3,
                           "drive": {"mode": "speed"}, "rpm": {"initial": f"{rpm} rpm"},
                           "wob": {"initial": f"{wob_kn} kN"}}, "bench")


def one_run(args):
    fmu_dir, rpm, wob, duration, params = args
    return record_run(fmu_dir, scenario(rpm, wob, duration), parameters=params or None)


def fmt(v) -> str:
    if isinstance(v, list):
        return " ".join(f"{x:.3f}" for x in v) or "-"
    a = abs(v)
    return f"{v:.4g}" if (a == 0 or 1e-3 <= a < 1e5) else f"{v:.3e}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default="paper-3d")
    ap.add_argument("--element-length", type=float, default=None)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--points", default="60:40,120:20,200:10")
    ap.add_argument("--modes", type=int, default=DEFAULT_MODES)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--yardstick-rtol", type=float, default=None,
                    help="also run the full order at this rtol (default rtol 1e-4) and print full against full")
    a = ap.parse_args(argv)
    points = [tuple(float(x) for x in p.split(":")) for p in a.points.split(",")]
    case = load_case(a.case)
    if a.element_length is not None:
        case = coarser_case(case, a.element_length)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), f"| {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dirs = {}
        for model in ("reduced", "full"):
            kw = {"n_modes": a.modes} if model == "reduced" else {"model": "full"}
            fmu = export_fmu(case, tmp / f"{model}.fmu", 2, **kw)
            dirs[model] = unzip(fmu, tmp / model)
        clear = bit_clearance((tmp / "full.fmu").read_bytes())
        runs = [("reduced", {}), ("full", {})] + ([("full", {"rtol": a.yardstick_rtol})] if a.yardstick_rtol else [])
        jobs = [(dirs[m], rpm, wob, a.duration, prm) for rpm, wob in points for m, prm in runs]
        if a.jobs > 1:
            with ProcessPoolExecutor(a.jobs) as ex:
                recs = list(ex.map(one_run, jobs))
        else:
            recs = [one_run(j) for j in jobs]
    print(f"case {case.name}{'' if a.element_length is None else f' (element length >= {a.element_length} m)'}, "
          f"{a.duration:g} s per run at 1 ms, statistics over {a.duration / 2:g}-{a.duration:g} s, "
          f"bit clearance {clear * 1e3:.2f} mm")
    all_ok = True
    for i, (rpm, wob) in enumerate(points):
        nr = 3 if a.yardstick_rtol else 2
        red, full = recs[nr * i], recs[nr * i + 1]
        full2 = recs[nr * i + 2] if a.yardstick_rtol else None
        print(f"\n== {rpm:g} rpm / {wob:g} kN: reduced {red.wall_time:.1f} s wall, full {full.wall_time:.1f} s wall"
              f" ({a.duration / max(red.wall_time, 1e-9):.1f}x / {a.duration / max(full.wall_time, 1e-9):.3f}x real time)")
        for name, rec in (("reduced", red), ("full", full), ("full2", full2)):
            if rec is not None and rec.error:
                print(f"   {name}: {rec.error}")
        try:
            sr, sf = (run_statistics(r, a.duration / 2, clear) for r in (red, full))
            s2 = run_statistics(full2, a.duration / 2, clear) if full2 is not None else None
        except ValueError as err:
            print(f"   no statistics: {err}")
            all_ok = False
            continue
        cmp = compare_statistics(sr, sf)
        cmp2 = compare_statistics(s2, sf) if s2 is not None else {}
        y2 = f"  {'full rtol ' + format(a.yardstick_rtol, 'g'):>14}  full vs full" if s2 is not None else ""
        print(f"   {'statistic':<20} {'unit':<6} {'reduced':>12} {'full':>12}  {'target (reduced vs full)':<28}{y2}")

        def verdict(c, name):
            if name not in c:
                return ""
            err, tol, ok = c[name]
            kind = TARGETS[name][0]
            return (("ok " if ok else "MISS ") + ("" if kind == "same" else f"{err:.3g} vs {tol:g}" + (
                " rel" if kind == "rel" else " abs" if kind == "abs" else " of mean")))

        for name, (unit, _) in STATS.items():
            if name in cmp:
                all_ok &= cmp[name][2]
            more = f"  {fmt(s2[name]):>14}  {verdict(cmp2, name)}" if s2 is not None else ""
            print(f"   {name:<20} {unit:<6} {fmt(sr[name]):>12} {fmt(sf[name]):>12}  {verdict(cmp, name):<28}{more}")
        print(f"   {'lateral_peaks_hz':<20} {'Hz':<6} {fmt(sr['lateral_peaks_hz']):>12} / {fmt(sf['lateral_peaks_hz'])}"
              + (f" / {fmt(s2['lateral_peaks_hz'])}" if s2 is not None else ""))
    print("\nall targets met" if all_ok else "\ntargets missed (MISS above)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
