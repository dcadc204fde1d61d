"""Benchmark of the drillstring FMU (issue 4 item 7; not a timed test).

Exports ``paper-3d`` (default; or the case given as first argument) with the export defaults as an
FMI 2.0 FMU and runs it at a 1 ms communication step from the reduced equilibrium at the case
speed (100 rpm, WOB 40 kN: the string lies on the wall along its length, 49 of the 53 contact
candidates touch it; stick-slip with bit bounce and hard impacts along the string develops after
~4 s):

1. in the plain C host (fmu/c/host/host.c, dlopen, no Python in the process): the whole run, and
   its first ``QUIET`` seconds alone, so that the cost of the stick-slip phase follows by
   difference; with ``DS_DEBUG=1`` the core prints its counters (internal steps, force
   evaluations, Newton iterations, rejected steps, LU factorisations, tangent updates);
   The motion is chaotic: the cost of one run depends on its trajectory (single 20 s runs of
   the same binary differ by up to ±40 % when rtol is changed in the 4th digit), so the C host
   also runs an ensemble of ``ENSEMBLE`` runs with rtol = 1e-4 (1 + k 1e-4) and prints the mean,
   min and max cost per doStep and the ensemble's counters per ms in the stick-slip phase (each
   export has a slightly different reduced basis, so compare two cores on the same export);
2. in fmpy (FMU2Slave, a Python loop over doStep reading 3 outputs per step);
3. the same reduced equations integrated by scipy (fmu/reference.py, solve_ivp Radau at the FMU's
   rtol) over ``WINDOW`` s of the stick-slip phase, from the FMU's state;
4. accuracy of the FMU's integrator against a tight scipy reference (DOP853, rtol 1e-10) of the
   same equations over the same window, from the same state.

Usage: ``python bench/bench_fmu.py [CASE] [SIM_SECONDS]``.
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

from fmu.export import DEFAULT_MODES, package_fmu  # noqa: E402
from fmu.reduce import reduce_case  # noqa: E402
from fmu.reference import default_params, rhs  # noqa: E402
from fmu.slave import open_slave, unzip  # noqa: E402

H = 1e-3
QUIET = 4.0    # s: before stick-slip sets in (paper-3d at its case speed)
T_WIN = 6.0    # s: start of the window for scipy and the accuracy check (stick-slip phase)
WINDOW = 0.1   # s
ENSEMBLE = 8   # C host runs with rtol perturbed in the 4th digit (chaotic trajectories)


def c_host(exe: Path, d: Path, sim: float, *args: str) -> tuple[float, dict, list[str]]:
    """Run the C host; returns (seconds per doStep, core counters, last output row)."""
    env = dict(os.environ, DS_DEBUG="1")
    r = subprocess.run([str(exe), str(d), str(sim), str(H), *args], capture_output=True, text=True, check=True,
                       env=env)
    words = [ln for ln in r.stderr.splitlines() if ln.startswith("steps ")][-1].split()
    per_step = float(words[words.index("per_step") + 1])
    w = [ln for ln in r.stderr.splitlines() if ln.startswith("ds: steps ")][-1].split()[1:]
    counters = {w[i]: float(w[i + 1]) for i in range(0, len(w) - 1, 2)}
    return per_step, counters, r.stdout.strip().splitlines()[-1].split()


def main() -> None:
    case = sys.argv[1] if len(sys.argv) > 1 else "paper-3d"
    sim = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    print(f"cores: {os.cpu_count()}")
    tmp = Path(tempfile.mkdtemp())
    t0 = time.perf_counter()
    rm, profile = reduce_case(case, n_modes=DEFAULT_MODES)
    t1 = time.perf_counter()
    fmu = package_fmu(rm, tmp / f"{case}.fmu", 2, profile=profile)
    t2 = time.perf_counter()
    d = unzip(fmu, tmp / case)
    contact_nodes = int(np.sum(np.hypot(rm.c_static[:, 0], rm.c_static[:, 1]) >= rm.j0 * (1 - 1e-6)))
    print(f"case {case}: n = {rm.n} reduced coordinates ({DEFAULT_MODES} modes), {rm.nc} contact candidates "
          f"({contact_nodes} on the wall at the static state); reduce {t1 - t0:.2f} s, build+zip {t2 - t1:.2f} s")

    # 1. C host: whole run and its quiet start
    exe = tmp / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(ROOT / "fmu/c/fmi2"), str(ROOT / "fmu/c/host/host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
    c_step, cnt, last = c_host(exe, d, sim)
    q_step, qcnt, _ = c_host(exe, d, QUIET)
    n_all, n_q = round(sim / H), round(QUIET / H)
    a_step = (c_step * n_all - q_step * n_q) / (n_all - n_q)
    print(f"C host : {c_step * 1e6:9.1f} us per doStep over {sim:g} s, real-time factor {H / c_step:7.1f}"
          f"   [first {QUIET:g} s (contacts, no stick-slip): {q_step * 1e6:.1f} us, {H / q_step:.0f}x; "
          f"after (stick-slip, impacts): {a_step * 1e6:.1f} us, {H / a_step:.0f}x]")
    print(f"         final omega_bit {float(last[1]):.3f} rad/s, ssi {float(last[9]):.2f}; kernels: "
          f"{'AVX2 clone' if cnt.get('simd', 0) else 'x86-64 baseline clone'}")
    ens = [c_host(exe, d, sim, f"rtol={1e-4 * (1 + k * 1e-4)!r}") for k in range(ENSEMBLE)]
    e_us = np.array([e[0] for e in ens]) * 1e6
    e_fe = np.mean([e[1]["force_evals"] for e in ens]) / n_all
    e_ss = (e_us * n_all - q_step * 1e6 * n_q) / (n_all - n_q)
    print(f"         ensemble of {ENSEMBLE} runs (rtol 1e-4 perturbed in the 4th digit): {e_us.mean():.1f} us per doStep "
          f"(min {e_us.min():.1f}, max {e_us.max():.1f}), real-time factor {1e3 / e_us.mean():.0f}; stick-slip phase "
          f"{e_ss.mean():.1f} us ({1e3 / e_ss.mean():.0f}x); {e_fe:.2f} force evaluations per ms")
    e_ac = {k: np.mean([(e[1][k] - qcnt.get(k, 0.0)) for e in ens]) / (n_all - n_q) for k in cnt}
    print(f"         ensemble, per 1 ms in stick-slip: {e_ac['steps']:.2f} internal steps, {e_ac['force_evals']:.2f} "
          f"force evaluations, {e_ac['lu']:.3f} LU, {e_ac['tangent_updates']:.2f} rank-3 tangent updates, "
          f"{e_ac['rejected']:.3f} rejected steps, {e_ac['failed']:.3f} failed Newton, {e_ac['rebuilds']:.4f} rebuilds")
    ac = {k: (cnt[k] - qcnt.get(k, 0.0)) / (n_all - n_q) for k in cnt}
    print(f"         per 1 ms over the run: {cnt['steps'] / n_all:.2f} internal steps, "
          f"{cnt['force_evals'] / n_all:.2f} force evaluations, {cnt['newton'] / n_all:.2f} Newton iterations, "
          f"{cnt['lu'] / n_all:.3f} LU, {cnt['tangent_updates'] / n_all:.2f} rank-3 tangent updates, "
          f"{cnt['rejected'] / n_all:.3f} rejected steps, {cnt['rebuilds'] / n_all:.4f} tangent rebuilds")
    print(f"         per 1 ms in stick-slip   : {ac['steps']:.2f} internal steps, {ac['force_evals']:.2f} force "
          f"evaluations, {ac['newton']:.2f} Newton iterations, {ac['lu']:.3f} LU, "
          f"{ac['tangent_updates']:.2f} rank-3 tangent updates, {ac['rejected']:.3f} rejected steps")

    # 2. fmpy over the same run
    s = open_slave(d)
    s.init()
    ta = time.perf_counter()
    for k in range(n_all):
        s.step(k * H, H)
        s.get("omega_bit", "torque_surface", "wob")
    tb = time.perf_counter()
    s.free()
    py_step = (tb - ta) / n_all
    print(f"fmpy   : {py_step * 1e6:9.1f} us per doStep (3 outputs read per step), real-time factor {H / py_step:7.1f}")

    # 3./4. from the FMU's state at T_WIN: FMU, scipy Radau at the same rtol, scipy DOP853 reference
    s = open_slave(d)
    s.init()
    s.run(T_WIN, H, ("omega_bit",))
    names = [f"q_{i + 1}" for i in range(rm.n)] + [f"qd_{i + 1}" for i in range(rm.n)] + ["omega_surface"]
    y0 = s.get(*names)
    rtol = float(s.get("rtol")[0])
    t_eval = T_WIN + np.arange(1, round(WINDOW / H) + 1) * H
    _, yf = s.run(T_WIN + WINDOW, H, tuple(names[: rm.n]) + ("omega_bit",), t0=T_WIN)
    s.free()
    f = rhs(rm, default_params(rm))
    tc = time.perf_counter()
    rad = solve_ivp(f, (T_WIN, T_WIN + WINDOW), y0, method="Radau", rtol=rtol, atol=rtol * 1e-4, t_eval=t_eval)
    td = time.perf_counter()
    ref = solve_ivp(f, (T_WIN, T_WIN + WINDOW), y0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    sp_step = (td - tc) / (WINDOW / H)
    print(f"scipy  : {sp_step * 1e6:9.1f} us per 1 ms of simulated time (Radau, rtol {rtol:g}, {WINDOW:g} s of "
          f"stick-slip from t = {T_WIN:g} s, status {rad.status}), real-time factor {H / sp_step:7.3f}")
    print(f"ratios : scipy / C host (stick-slip phase) = {sp_step / a_step:.0f}x, fmpy / C host = {py_step / c_step:.1f}x;"
          f" target C host >= 100x real time: {'met' if H / c_step >= 100 else 'NOT met'} over the run")
    if ref.status == 0:
        P_t = rm.P_bit[3]
        w_ref = ref.y[-1] + P_t @ ref.y[rm.n: 2 * rm.n]
        eq = np.abs(yf[:, : rm.n].T - ref.y[: rm.n]).max() / np.abs(ref.y[: rm.n]).max()
        ew = np.abs(yf[:, -1] - w_ref).max()
        print(f"accuracy: FMU (rtol {rtol:g}) against DOP853 (rtol 1e-10) on the same reduced equations over "
              f"{WINDOW:g} s of stick-slip: max |q - q_ref| / max |q_ref| = {eq:.1e}, "
              f"max |omega_bit - ref| = {ew:.2e} rad/s (bit speed range {np.ptp(w_ref):.2f} rad/s)")


if __name__ == "__main__":
    main()
