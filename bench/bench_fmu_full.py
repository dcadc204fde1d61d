"""Bench: the full-order FMU (``export-fmu --model full``) on paper-3d and on coarser transient
meshes of it, in steady rotation in contact (60 rpm, 40 kN by default: the start is the
equilibrium of the transient laws), driven by the plain C host (fmu/c/host/host.c: FMI 2, dlopen,
no Python in the process) with a 1 ms communication step on one core.

Prints per mesh: free dofs, stops, the real-time factor on the wall clock and on the processor
time of doStep (the machine is shared: the wall clock counts the time the process waited for a
core), internal steps per simulated second, Newton iterations and factorisations per step, the
processor time of one residual evaluation and of one solve (the core's DS_DEBUG counters), with
``uptime``; and the lowest frequencies of each mesh's Campbell diagram at the run speed against the
case mesh's (the coarser mesh's frequencies are its own: compare spectra with its diagram).

    OPENBLAS_NUM_THREADS=1 python bench/bench_fmu_full.py [--seconds 3] [--rpm 60] [--wob 40]
        [--element-length 9.5 ...] [--no-campbell]
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from drillstring.fmu.export import package_full_fmu
from drillstring.fmu.full import coarser_case, full_case

ROOT = Path(__file__).resolve().parents[1]


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def _host(tmp: Path) -> Path:
    exe = tmp / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(ROOT / "fmu/c/fmi2"), str(ROOT / "fmu/c/host/host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


def _num(pattern: str, text: str) -> list[float]:
    m = re.search(pattern, text)
    if not m:
        raise RuntimeError(f"host output: no match for {pattern!r} in\n{text}")
    return [float(g) for g in m.groups()]


def run(exe: Path, case: str, element_length: float | None, seconds: float, rpm: float, wob_kn: float,
        tmp: Path) -> None:
    tag = "case mesh" if element_length is None else f"--element-length {element_length:g}"
    fm, ts, prof = full_case(case, element_length=element_length)
    d = tmp / f"u{element_length}"
    zipfile.ZipFile(package_full_fmu(fm, tmp / f"{element_length}.fmu", 2, profile=prof)).extractall(d)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run([str(exe), str(d), repr(seconds), "0.001", f"omega_td_set={rpm * np.pi / 30!r}",
                        f"wob_set={wob_kn * 1e3!r}"], capture_output=True, text=True, env={**os.environ, "DS_DEBUG": "1"})
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"host failed ({p.returncode}): {p.stderr}")
    err = p.stderr
    n_do, wall, _, rtf = _num(r"steps (\d+) wall ([\d.e+-]+) s per_step ([\d.e+-]+) s realtime_factor ([\d.e+-]+)", err)
    steps, fev, newton, rej, failed, fac = _num(r"ds\(full\): steps (\S+) force_evals (\S+) newton (\S+) rejected (\S+) "
                                              r"failed (\S+) factorisations (\S+)", err)
    t_init, t_step, t_res, t_solve, t_fac = _num(r"ds\(full\) cpu: init (\S+) s doStep (\S+) s residual (\S+) s solve "
                                                 r"(\S+) s factor (\S+) s", err)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    last = p.stdout.strip().splitlines()[-1].split()
    print(f"{case}, {tag}: {fm.n} free dofs, {fm.nc} stops; {rpm:g} rpm, {wob_kn:g} kN, {seconds:g} s simulated "
          f"(1 ms step, C host, one core)\n"
          f"  wall {wall:.2f} s: real-time factor {rtf:.3g}; processor time of doStep {t_step:.2f} s: real-time factor "
          f"{seconds / t_step:.3g} [target >= 1: {'met' if seconds / t_step >= 1 else 'NOT met'} on processor time, "
          f"{'met' if rtf >= 1 else 'NOT met'} on the wall clock]; process total {cpu:.2f} s (init {t_init:.2f} s: "
          f"equilibrium)\n"
          f"  {steps / seconds:.0f} internal steps per simulated s, {newton / steps:.2f} Newton iterations and "
          f"{fac / steps:.4f} factorisations per step, {rej:.0f} rejected, {failed:.0f} failed Newton; "
          f"{fev / steps:.2f} force evaluations per step\n"
          f"  processor time per step {t_step / steps * 1e6:.0f} us: residual {t_res / newton * 1e6:.0f} us per evaluation "
          f"({100 * t_res / t_step:.0f} %), solve {t_solve / newton * 1e6:.0f} us ({100 * t_solve / t_step:.0f} %), "
          f"factorisation {t_fac / max(fac, 1) * 1e3:.2f} ms each ({100 * t_fac / t_step:.1f} %), rest "
          f"{100 * (t_step - t_res - t_solve - t_fac) / t_step:.0f} % (error norms, predictor, rollback copy, outputs)\n"
          f"  final: omega_bit {float(last[1]):.6g} rad/s, wob {float(last[5]):.6g} N, contact_force_max "
          f"{float(last[8]):.6g} N  [uptime: {_uptime()}]", flush=True)


def campbell_table(case: str, lengths, rpm: float, n_modes: int = 24, n_show: int = 10) -> None:
    """Lowest ``n_show`` frequencies at ``rpm`` of each mesh's Campbell diagram (``n_modes`` basis,
    speeds 0, rpm, 120, 200 rpm) against the case mesh's, and each mesh's unstable speed ranges."""
    from drillstring.model.campbell import campbell
    from drillstring.model.case_load import load_case
    from drillstring.model.pipeline import case_linear_model
    base = load_case(case)
    rows = {}
    for L in [None, *lengths]:
        c = base if L is None else coarser_case(base, L)
        speeds = sorted({0.0, float(rpm), 120.0, 200.0})
        cr = campbell(case_linear_model(c).linear, speeds, n_modes)
        k = speeds.index(float(rpm))
        o = np.argsort(cr.f_hz[:, k])[:n_show]
        rows[L] = (cr.f_hz[o, k], cr.type[o, k], cr.unstable_ranges)
    f0 = rows[None][0]
    for L, (f, ty, un) in rows.items():
        rel = "" if L is None else "  rel. to case mesh: " + " ".join(f"{(a - b) / b:+.1%}" for a, b in zip(f, f0))
        tag = "case mesh" if L is None else f"--element-length {L:g}"
        print(f"Campbell at {rpm:g} rpm, {tag}: " + " ".join(f"{a:.4g}{t}" for a, t in zip(f, ty)) + f" Hz{rel}; "
              f"unstable (speeds 0, {rpm:g}, 120, 200 rpm): " + (", ".join(f"branch {u.branch} {u.from_rpm:.0f}-{u.to_rpm:.0f} rpm" for u in un) or "none")
              + f"  [uptime: {_uptime()}]", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-3d")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rpm", type=float, default=60.0)
    ap.add_argument("--wob", type=float, default=40.0, help="weight on bit set-point [kN]")
    ap.add_argument("--element-length", type=float, nargs="*", default=[9.5],
                    help="coarser meshes to bench besides the case's own (m)")
    ap.add_argument("--no-campbell", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        exe = _host(Path(tmp))
        for L in [None, *a.element_length]:
            run(exe, a.case, L, a.seconds, a.rpm, a.wob, Path(tmp))
    if not a.no_campbell:
        campbell_table(a.case, a.element_length, a.rpm)


if __name__ == "__main__":
    main()
