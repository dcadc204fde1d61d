"""Bench: the full-order FMU (``export-fmu --model full``) on paper-3d and on a coarser transient
mesh of it, driven through the FMI 2 API (fmu.validation.slave, the same calls as the C host) with a
1 ms communication step on one core. Prints the real-time factor (simulated / wall time) with
``uptime``, the sub-steps, Newton iterations and factorisations (DS_DEBUG counters on stderr).

    OPENBLAS_NUM_THREADS=1 python bench/bench_fmu_full.py [--seconds 2] [--element-length 9.5 ...]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

from drillstring.fmu.export import export_fmu
from drillstring.fmu.validation.slave import open_slave, unzip

NAMES = ("omega_bit", "torque_surface", "wob", "contact_force_max", "n_contacts", "substeps")


def run(case: str, element_length: float | None, seconds: float, work: Path) -> None:
    tag = "fine" if element_length is None else f"L{element_length:g}"
    t0 = time.perf_counter()
    fmu = export_fmu(case, work / f"{tag}.fmu", 2, model="full", element_length=element_length)
    t_exp = time.perf_counter() - t0
    s = open_slave(unzip(fmu, work / tag))
    t0 = time.perf_counter()
    s.init()
    t_init = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, y = s.run(seconds, 1e-3, NAMES)
    wall = time.perf_counter() - t0
    s.free()
    up = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"{case} full order, mesh {tag}: export {t_exp:.1f} s, init {t_init:.2f} s; {seconds:g} s simulated in "
          f"{wall:.2f} s wall: real-time factor {seconds / wall:.3g} (1 ms step, one core); "
          f"sub-steps {y[-1, -1]:.0f}; omega_bit {y[-1, 0]:.4g} rad/s, contact_force_max {y[-1, 3]:.4g} N, "
          f"n_contacts {y[-1, 4]:.0f}  [uptime: {up}]", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-3d")
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--element-length", type=float, nargs="*", default=[9.5],
                    help="coarser meshes to bench besides the case's own (m)")
    a = ap.parse_args()
    os.environ.setdefault("DS_DEBUG", "1")
    with tempfile.TemporaryDirectory() as tmp:
        for L in [None, *a.element_length]:
            run(a.case, L, a.seconds, Path(tmp))


if __name__ == "__main__":
    main()
