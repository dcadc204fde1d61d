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
[--points 60:40,120:20] [--modes N] [--jobs 2] [--yardstick-rtol 1e-5] [--cache DIR]
[--runs reduced,full,full2]``. ``--cache DIR`` keeps every run's record in ``DIR`` (an ``.npz`` named by
the case, mesh, model, point, duration and parameters; a reduced run also by ``--basis``) and reuses it:
the long full-order runs do not depend on the basis, so they can run once, in the background, while the
basis changes (the names do not follow the source code: a new folder after a change of the cores);
``--runs`` restricts which runs are made (the others are read from the cache or skipped). ``--stability``
prints the linear stability of both models instead (docs/fmu-validation.md §7.1). ``--jobs 2`` runs the
points in parallel processes (one core each). ``--yardstick-rtol R`` runs the full order a second
time with the integrator tolerance ``rtol = R`` (default 1e-4) and prints it against the first:
in a chaotic regime two full-order runs differ by as much as that, the fair yardstick of a target.
"""
from __future__ import annotations

import argparse
import hashlib
import json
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

from drillstring.cosim.run_stats import (STATS, TARGETS, RunRecord, compare_statistics, record_run,  # noqa: E402
                                         run_statistics)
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
    fmu_dir, rpm, wob, duration, params, cache_file = args
    rec = record_run(fmu_dir, scenario(rpm, wob, duration), parameters=params or None)
    if cache_file is not None:
        save_record(rec, cache_file)
    return rec


def save_record(rec: RunRecord, path: Path) -> None:
    """Write ``rec`` to ``path`` (.npz)."""
    np.savez(path, t=rec.t, omega_set=rec.omega_set, wob_set=rec.wob_set, stuck=rec.stuck,
             error=np.array(rec.error), wall_time=np.array(rec.wall_time),
             **{f"y_{k}": v for k, v in rec.y.items()})


def load_record(path: Path) -> RunRecord:
    """The :class:`RunRecord` written by :func:`save_record`."""
    with np.load(path) as d:
        return RunRecord(t=d["t"], y={k[2:]: d[k] for k in d.files if k.startswith("y_")},
                         omega_set=d["omega_set"], wob_set=d["wob_set"], stuck=d["stuck"],
                         error=str(d["error"]), wall_time=float(d["wall_time"]))


def cache_name(case_name, elen, model, rpm, wob, duration, params, basis) -> str:
    """Cache file of a run; a reduced run's name also depends on ``basis`` (the mode count and the
    keywords of ``--basis``). The name does not follow the source: after a change of the reduction
    or of either core, use a new ``--cache`` folder."""
    key = json.dumps([case_name, elen, model, rpm, wob, duration, params,
                      basis if model == "reduced" else None], sort_keys=True)
    return f"{case_name}-{model}-{rpm:g}rpm-{wob:g}kN-{duration:g}s-{hashlib.sha1(key.encode()).hexdigest()[:10]}.npz"


def fmt(v) -> str:
    if isinstance(v, list):
        return " ".join(f"{x:.3f}" for x in v) or "-"
    a = abs(v)
    return f"{v:.4g}" if (a == 0 or 1e-3 <= a < 1e5) else f"{v:.3e}"


#: --stability: equilibria converged when the residual is below this fraction of |f_bias| (the
#: full-order Newton on paper-3d at 9.5 m stalls at ~1e-11 of it, 7e-8 N)
EQ_TOL = 1e-10


#: --stability: shift-invert of the full order, 4 shifts per Hz with 40 roots each (the pipe spans rolling
#: on the wall make clusters of ~100 roots below 3 Hz on paper-3d; 2 shifts per Hz with 30 roots each
#: miss part of them: every root found is listed, but the band where the list is complete is narrow)
SHIFTS_PER_HZ, K_PER_SHIFT = 4, 40
#: --stability: growth rate of the shifts [Hz], near the full order's unstable roots (0.04-0.14 Hz)
ALPHA_SHIFT = 0.05


def _roots(spec, free, md, Mdiag, T=None):
    """(alpha [Hz], f [Hz], torsional fraction, MD of the lateral peak [m]) of every root of ``spec``."""
    from drillstring.fmu.validation.stability import mode_character
    frac, mdp = mode_character(spec.X, free, md, T=T, M=Mdiag)
    return np.column_stack([spec.alpha, spec.freq, frac[:, 2], mdp])


def stability(case, points, basis_kw, modes, f_max, cache, n_show):
    """Linear stability of the reduced and the full-order transient at their own equilibrium at every
    point (``fmu/validation/stability.py``; docs/fmu-validation.md §7.1): print the least-stable roots
    of the reduced model, of the full order at its own start equilibrium and of the full order on the
    reduced model's branch (Newton from ``T q_e``: where the string has several equilibria the two
    starts may pick different ones), with the verdicts of :func:`compare_roots`. The full-order
    spectra at their own start are kept in ``cache``."""
    import time

    import scipy.sparse as sp

    from drillstring.fmu.full import full_system
    from drillstring.fmu.reduce import reduce_for_transient
    from drillstring.fmu.validation.full_order import _newton, equilibrium, reduced_system
    from drillstring.fmu.validation.reference import default_params
    from drillstring.fmu.validation.stability import compare_roots, spectrum
    from drillstring.model.pipeline import case_linear_model

    chain = case_linear_model(case)
    lm = chain.linear
    K_a = sp.csr_matrix(chain.model.matrices.K_a)
    t0 = time.perf_counter()
    rm, _ = reduce_for_transient(chain.model.case, lm, modes, static_problem=chain.problem, K_a_full=K_a, **basis_kw)
    t_red = time.perf_counter() - t0
    ts_r = reduced_system(rm)
    T = rm.info["T"]
    free = np.asarray(lm.free)
    M = lm.M.tocsr()  # on the free dofs (mode_character weighs by its diagonal)
    md = lm.mesh.md
    ts_f = full_system(chain.model.case, lm, static_problem=chain.problem, K_a_full=K_a)
    print(f"reduced basis {basis_kw or 'default'}, {modes} modes: n = {rm.n}, {rm.nc} candidates, built in {t_red:.1f} s"
          f"; full order {ts_f.n} dofs, {ts_f.nc} stops")

    def dist(x, y):
        d = x - y
        return float(np.sqrt(d @ (M @ d) / max(y @ (M @ y), 1e-300)))

    verdicts = []
    for rpm, wob in points:
        Om = rpm * np.pi / 30.0
        p = default_params(rm, omega_td_set=Om, wob_set=wob * 1e3)

        def full_roots(x):
            sp_ = spectrum(ts_f, p, x, Om, f_max=f_max, n_shifts=int(SHIFTS_PER_HZ * f_max) + 1, k=K_PER_SHIFT,
                           alpha_shift=ALPHA_SHIFT)
            return _roots(sp_, free, md, M), sp_.complete

        try:
            xr = equilibrium(ts_r, p, Om, tol=EQ_TOL, plain_iter=300)  # as the reduced core: 300 plain Newton steps first
        except RuntimeError as err:
            print(f"\n== {rpm:g} rpm / {wob:g} kN: reduced: {err}")
            verdicts.append(False)
            continue
        rr = _roots(spectrum(ts_r, p, xr, Om, f_max=f_max), free, md, M, T=T)
        f = None if cache is None else cache / f"stab-{case.name}-{lm.mesh.n_nodes}-{rpm:g}-{wob:g}-{f_max:g}.npz"
        if f is not None and f.exists():
            with np.load(f) as d:
                rf, xf = d["roots"], d["x"]
                band = tuple(d["band"]) if "band" in d.files else (-np.inf, np.inf)
        else:
            xf = equilibrium(ts_f, p, Om, tol=EQ_TOL)
            rf, band = full_roots(xf)
            if f is not None:
                np.savez(f, roots=rf, x=xf, band=np.array(band))
        xb, ok_b, res, _ = _newton(ts_f, p, Om, T @ xr, EQ_TOL, 300)
        same = ok_b and dist(xb, xf) < 1e-3
        rb, band_b = (rf, band) if same else (full_roots(xb) if ok_b else (None, None))
        print(f"\n== {rpm:g} rpm / {wob:g} kN, roots with f <= {f_max:g} Hz: reduced {rr.shape[0]}, full order "
              f"{rf.shape[0]} (complete for alpha in [{band[0]:+.3f}, {band[1]:+.3f}] Hz); "
              f"|T q_e - x_e|_M / |x_e|_M = {dist(T @ xr, xf):.3f} (own starts)"
              + ("; the same branch" if same else f"; full order from T q_e: " + (
                  f"{rb.shape[0]} roots, |T q_e - x_b|/|x_b| = {dist(T @ xr, xb):.3f}" if ok_b
                  else f"no equilibrium (residual {res:.3g} N)")))
        print(f"   {'reduced: alpha/f [Hz] tor MD':<32} {'full, own start':<32}"
              + ("" if same or rb is None else f" {'full, reduced branch':<32}"))
        for i in range(n_show):
            row = [r for r in (rr, rf) + (() if same or rb is None else (rb,))]
            cells = [f"{r[i, 0]:+.3f}/{r[i, 1]:.3f} {r[i, 2]:.2f} {r[i, 3]:.0f}" if i < r.shape[0] else "" for r in row]
            print("   " + " ".join(f"{c:<32}" for c in cells))
        ok, msg = compare_roots(rr, rf, complete=band)
        print(f"   own starts: {'ok' if ok else 'MISS'}: {msg}")
        if not same and rb is not None:
            ok2, msg2 = compare_roots(rr, rb, complete=band_b)
            print(f"   reduced branch: {'ok' if ok2 else 'MISS'}: {msg2}")
            ok = ok2
        verdicts.append(ok)
    print("\nstability: the reduced roots match the full order's at every point (on the same branch)"
          if all(verdicts) else "\nstability: MISS at some point")
    return 0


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
    ap.add_argument("--cache", default=None, help="folder keeping the run records (reused when present)")
    ap.add_argument("--runs", default="reduced,full,full2", help="runs to make (others from the cache)")
    ap.add_argument("--basis", default="default", help="reduced basis: 'default' or JSON of reduce_for_transient kw")
    ap.add_argument("--stability", action="store_true",
                    help="print the linear stability of both models at their own equilibrium instead of runs")
    ap.add_argument("--f-max", type=float, default=3.0, help="--stability: highest root frequency [Hz]")
    a = ap.parse_args(argv)
    basis_kw = {} if a.basis == "default" else json.loads(a.basis)
    make = set(a.runs.split(","))
    cache = None if a.cache is None else Path(a.cache)
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    points = [tuple(float(x) for x in p.split(":")) for p in a.points.split(",")]
    case = load_case(a.case)
    if a.element_length is not None:
        case = coarser_case(case, a.element_length)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), f"| {os.cpu_count()} cores")
    if a.stability:
        return stability(case, points, basis_kw, a.modes, a.f_max, cache, 6)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = [("reduced", "reduced", {}), ("full", "full", {})] + (
            [("full2", "full", {"rtol": a.yardstick_rtol})] if a.yardstick_rtol else [])
        elen = a.element_length
        todo, recs = [], []
        for rpm, wob in points:
            for tag, m, prm in runs:
                f = None if cache is None else cache / cache_name(case.name, elen, m, rpm, wob, a.duration, prm,
                                                                  [a.modes, basis_kw])
                if f is not None and f.exists():
                    recs.append(load_record(f))
                elif tag in make:
                    recs.append(None)
                    todo.append((len(recs) - 1, m, rpm, wob, prm, f))
                else:
                    recs.append("skipped")
        dirs = {}
        for model in sorted({t[1] for t in todo} | {"full"}):
            kw = {"n_modes": a.modes, **basis_kw} if model == "reduced" else {"model": "full"}
            fmu = export_fmu(case, tmp / f"{model}.fmu", 2, **kw)
            dirs[model] = unzip(fmu, tmp / model)
        clear = bit_clearance((tmp / "full.fmu").read_bytes())
        jobs = [(dirs[m], rpm, wob, a.duration, prm, f) for _, m, rpm, wob, prm, f in todo]
        if a.jobs > 1:
            with ProcessPoolExecutor(a.jobs) as ex:
                done = list(ex.map(one_run, jobs))
        else:
            done = [one_run(j) for j in jobs]
        for (i, *_), rec in zip(todo, done):
            recs[i] = rec
    print(f"case {case.name}{'' if a.element_length is None else f' (element length >= {a.element_length} m)'}, "
          f"{a.duration:g} s per run at 1 ms, statistics over {a.duration / 2:g}-{a.duration:g} s, "
          f"bit clearance {clear * 1e3:.2f} mm")
    all_ok = True
    for i, (rpm, wob) in enumerate(points):
        nr = 3 if a.yardstick_rtol else 2
        red, full = recs[nr * i], recs[nr * i + 1]
        full2 = recs[nr * i + 2] if a.yardstick_rtol else None
        if full2 == "skipped":
            full2 = None
        if "skipped" in (red, full):
            print(f"\n== {rpm:g} rpm / {wob:g} kN: {'reduced' if red == 'skipped' else 'full'} run not made")
            all_ok = False
            continue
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
