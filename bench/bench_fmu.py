"""Benchmark of the drillstring FMU (issue 4 item 7; not a timed test).

Exports ``paper-3d`` (default; or the case given as first argument) as an FMI 2.0 FMU, then runs
``SIM`` seconds of simulated time at a 1 ms communication step:

1. in the plain C host (fmu/c/host/host.c, dlopen, no Python in the process),
2. in fmpy (FMU2Slave, Python loop over doStep),
3. the same reduced equations integrated by scipy (fmu/reference.py, solve_ivp Radau) for a
   shorter span (scipy is slow), and prints the cost per doStep, the real-time factors and the
   ratios. Usage: ``python bench/bench_fmu.py [CASE] [SIM_SECONDS]``.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmu.export import package_fmu  # noqa: E402
from fmu.reduce import reduce_case  # noqa: E402
from fmu.reference import default_params, rhs  # noqa: E402
from fmu.slave import open_slave, unzip  # noqa: E402


def main() -> None:
    case = sys.argv[1] if len(sys.argv) > 1 else "paper-3d"
    sim = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    h = 1e-3
    print(f"cores: {os.cpu_count()}")
    tmp = Path(tempfile.mkdtemp())
    t0 = time.perf_counter()
    rm, profile = reduce_case(case)
    t1 = time.perf_counter()
    fmu = package_fmu(rm, tmp / f"{case}.fmu", 2, profile=profile)
    t2 = time.perf_counter()
    d = unzip(fmu, tmp / case)
    contact_nodes = int(np.sum(rm.c_static[:, 0] ** 2 + rm.c_static[:, 1] ** 2 > rm.j0**2))
    print(f"case {case}: n = {rm.n} modes, {rm.nc} contact candidates ({contact_nodes} in contact at the "
          f"static state); reduce {t1 - t0:.2f} s, build+zip {t2 - t1:.2f} s")

    # 1. C host
    exe = tmp / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(ROOT / "fmu/c/fmi2"), str(ROOT / "fmu/c/host/host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
    r = subprocess.run([str(exe), str(d), str(sim), str(h)], capture_output=True, text=True, check=True)
    words = [ln for ln in r.stderr.splitlines() if ln.startswith("steps ")][-1].split()
    c_step = float(words[words.index("per_step") + 1])
    last = r.stdout.strip().splitlines()[-1].split()
    print(f"C host : {c_step * 1e6:9.1f} us per doStep, real-time factor {h / c_step:8.1f} "
          f"(final omega_bit {float(last[1]):.3f} rad/s, contact_force_max {float(last[8]):.0f} N)")

    # 2. fmpy
    s = open_slave(d)
    s.init()
    n = int(round(sim / h))
    ta = time.perf_counter()
    for k in range(n):
        s.step(k * h, h)
        s.get("omega_bit", "torque_surface", "wob")
    tb = time.perf_counter()
    s.free()
    py_step = (tb - ta) / n
    print(f"fmpy   : {py_step * 1e6:9.1f} us per doStep, real-time factor {h / py_step:8.1f}")

    # 3. scipy on the same reduced equations (from q = 0, like init_equilibrium = 0)
    span = min(sim, 0.2)
    p = default_params(rm)
    y0 = np.zeros(2 * rm.n + 1)
    y0[-1] = rm.Omega0
    tc = time.perf_counter()
    sol = solve_ivp(rhs(rm, p), (0.0, span), y0, method="Radau", rtol=1e-4, atol=1e-8, t_eval=np.arange(1, int(span / h) + 1) * h)
    td = time.perf_counter()
    sp_step = (td - tc) / (span / h)
    print(f"scipy  : {sp_step * 1e6:9.1f} us per 1 ms of simulated time (Radau, rtol 1e-4, {span:g} s, "
          f"status {sol.status}), real-time factor {h / sp_step:8.3f}")
    print(f"ratios : scipy / C host = {sp_step / c_step:.0f}x, fmpy / C host = {py_step / c_step:.1f}x; "
          f"target C host >= 100x real time: {'met' if h / c_step >= 100 else 'NOT met'}")


if __name__ == "__main__":
    main()
