"""The full-order FMU's start: the equilibrium of its transient laws at each operating point
(issue 11 item 1; not a timed test).

Exports the case (default ``paper-3d``) as the full-order FMU (``--element-length M``: on the
coarser transient mesh of :func:`drillstring.fmu.full.coarser_case`) and, at every operating
point (``--points RPM:WOB_kN,...``, default 60:40, 120:20, 200:10), instantiates it, enters and
exits initialisation with ``init_equilibrium = 1`` and prints the residual [N], the Newton
iterations and the stage that converged (from the FMU's ``logEvents`` message: plain Newton,
k_c continuation or pseudo-transient continuation), the processor time of this process during
the initialisation and its wall time, with ``uptime``. One core (BLAS pinned to one thread).

Usage: ``python bench/bench_full_equilibrium.py [CASE] [--element-length M] [--points 200:10]``.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from drillstring.fmu.export import package_full_fmu  # noqa: E402
from drillstring.fmu.full import full_case  # noqa: E402
from drillstring.fmu.validation.slave import open_slave, unzip  # noqa: E402


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default="paper-3d")
    ap.add_argument("--element-length", type=float, default=None)
    ap.add_argument("--points", default="60:40,120:20,200:10")
    a = ap.parse_args(argv)
    points = [tuple(float(x) for x in p.split(":")) for p in a.points.split(",")]
    print(uptime(), f"| {os.cpu_count()} cores")
    fm, ts, prof = full_case(a.case, element_length=a.element_length)
    print(f"{a.case}, {'case mesh' if a.element_length is None else f'{a.element_length:g} m mesh'}: "
          f"{ts.n} free dofs, {ts.nc} stops")
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        path = package_full_fmu(fm, Path(tmp) / "full.fmu", 2, profile=prof)
        print(f"{'point':>14} {'converged':>9} {'residual [N]':>12} {'iterations':>10} {'stage':>28} "
              f"{'init CPU [s]':>12} {'wall [s]':>8}")
        for i, (rpm, wob_kn) in enumerate(points):
            s = open_slave(unzip(path, Path(tmp) / f"u{i}"))
            s.fmu.setDebugLogging(True, ["logEvents", "logStatusError"])
            c0, w0 = time.process_time(), time.time()
            ok = True
            try:
                s.init(omega_td_set=rpm * np.pi / 30, wob_set=wob_kn * 1e3)
            except Exception:  # noqa: BLE001 -- the FMU's Error: its message says why
                ok = False
            cpu, wall = time.process_time() - c0, time.time() - w0
            msg = next((m for m in s.messages if "initial equilibrium" in m), "")
            s.free()
            res = re.search(r"residual ([-+0-9.e]+) N", msg)
            its = re.search(r"(\d+) Newton iterations", msg)
            stage = ("pseudo-transient continuation" if "with pseudo-transient" in msg else
                     "k_c continuation" if "with k_c continuation" in msg and ok else
                     "plain Newton" if ok else "none")
            failed += not ok
            print(f"{f'{rpm:g} rpm/{wob_kn:g} kN':>14} {str(ok):>9} {res.group(1) if res else '-':>12} "
                  f"{its.group(1) if its else '-':>10} {stage:>28} {cpu:12.2f} {wall:8.2f}", flush=True)
    print(uptime())
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
