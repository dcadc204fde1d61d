"""Benchmark of the drillstring FMU (issue 4 item 7; not a timed test).

Exports ``paper-3d`` (default; or the case given as first argument) with the export defaults as an
FMI 2.0 FMU and runs it at a 1 ms communication step from the reduced equilibrium at the case
speed (100 rpm, WOB 40 kN: the string lies on the wall along its length, 49 of the 53 contact
candidates touch it). That steady state is unstable (velocity-weakening wall and bit friction,
tiny structural damping): after ~3 s a self-excited whirl with stick-slip, bit bounce, contacts
opening and closing and impacts up to ~2 MN develops.

1. fmpy (FMU2Slave, a Python loop over doStep reading 3 outputs per step) over the whole run; it
   also records ``n_contacts`` and ``contact_force_max``, from which the end of the steady phase
   is found: the first step where the contact set or the largest contact force changes (1 %);
2. the plain C host (fmu/c/host/host.c, dlopen, no Python in the process):
   a. over the steady phase (the condition of item 7: string in contact along its length), median
      of ``REPEAT`` runs (the phase is deterministic, only the timing varies);
   b. over the whole run, as an ensemble of ``ENSEMBLE`` runs with rtol = 1e-4 (1 + k 1e-4): the
      whirl is chaotic and the cost of a run depends on its trajectory (±20 %), so the mean, min and
      max cost per doStep and the counters per ms of the whirl phase (whole run minus steady phase)
      are printed, with the target verdict (real-time factor >= 100) for the whole run and the whirl phase; with ``DS_DEBUG=1`` the core prints its counters (internal steps, force
      evaluations, Newton iterations, rejected steps, LU factorisations, tangent updates);
3. the same reduced equations integrated by scipy (fmu/validation/reference.py, solve_ivp Radau at the FMU's
   rtol, no Jacobian supplied: scipy builds it by finite differences, 2n + 1 rhs calls each, which the
   ratios' labels say) over ``WINDOW`` s of the steady and of the whirl phase, from the FMU's state;
4. accuracy of the FMU's integrator against a tight scipy reference (DOP853, rtol 1e-10) of the
   same equations over the same window, from the same state.

5. the operating points of issue 11 (60 rpm / 40 kN, 120 rpm / 20 kN, 200 rpm / 10 kN; each SIM_SECONDS
   from the reduced equilibrium at its own speed): C host cost per doStep (whole run and, at 60 rpm /
   40 kN, where the string stays in steady contact, the real-time factor against the 100x target;
   at the others, stick-slip and whirl, against 30x) and, from an fmpy run reading the outputs every
   step, the statistics over the second half of the run (10-20 s for 20 s): bit speed mean and
   standard deviation, stick fraction (bit below 5 % of its mean), SSI (max - min)/(2 mean), surface
   torque, WOB, contact_force_max mean / 99th percentile / max, n_contacts, largest bit_lateral,
   the bit's largest penetration into its wall, and whether the run diverged (a doStep failed, or
   the bit speed exceeded 10x the set-point: the master's guard). The CPU time of the C host
   includes the initial equilibrium (a few hundred ms on paper-3d).

6. ``--speed`` (alone): the C core of this tree against the core of another git revision
   (``--old-ref=REF``, default ``main``: fmu/c/drillstring_model.c, ds_laws.h, model_core.h of REF
   compiled into a copy of the same FMU, same resources, same flags), measured back to back in one
   run (``SPEED_REPEAT`` alternating runs of each, medians; the machine is shared: the load average
   is printed with every figure): the steady phase from the case point (string at rest on the wall,
   until the contact set changes) and ``SIM_SECONDS`` at each operating point of item 5 (stick-slip
   and whirl), wall time per doStep of the C host's stepping loop, CPU time per doStep of the whole
   process (the initial equilibrium included: what a user of ``drillstring run`` waits for) and
   the ratio old/new of both, and the CPU time per force evaluation (with its share of the LU,
   tangent updates and solves; the chaotic runs of the two cores follow different trajectories,
   whose cost differs by about +-20 %).

Usage: ``python bench/bench_fmu.py [CASE] [SIM_SECONDS] [--points | --speed [--old-ref=REF]]``
(``--points``: item 5 only).
"""
from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drillstring.fmu.build import CFLAGS  # noqa: E402
from drillstring.fmu.export import DEFAULT_MODES, package_fmu  # noqa: E402
from drillstring.fmu.reduce import reduce_case  # noqa: E402
from drillstring.fmu.validation.reference import default_params, rhs  # noqa: E402
from drillstring.fmu.validation.slave import open_slave, unzip  # noqa: E402

H = 1e-3
T_WIN = 6.0    # s: start of the window for scipy and the accuracy check (whirl phase)
WINDOW = 0.1   # s
ENSEMBLE = 8   # C host runs with rtol perturbed in the 4th digit (chaotic trajectories)
REPEAT = 5     # C host runs of the steady phase (median)


def c_host(exe: Path, d: Path, sim: float, *args: str) -> tuple[float, dict, list[str]]:
    """Run the C host; returns (seconds per doStep, core counters, last output row)."""
    env = dict(os.environ, DS_DEBUG="1")
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run([str(exe), str(d), str(sim), str(H), *args], capture_output=True, text=True, check=True,
                       env=env)
    words = [ln for ln in r.stderr.splitlines() if ln.startswith("steps ")][-1].split()
    per_step = float(words[words.index("per_step") + 1])
    w = [ln for ln in r.stderr.splitlines() if ln.startswith("ds: steps ")][-1].split()[1:]
    counters = {w[i]: float(w[i + 1]) for i in range(0, len(w) - 1, 2)}
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of the host process per doStep (robust to a loaded machine; wall time in per_step)
    counters["cpu_per_step"] = (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / round(sim / H)
    return per_step, counters, r.stdout.strip().splitlines()[-1].split()


def fmpy_step(d: Path, n: int) -> float:
    """Seconds per doStep of an fmpy loop over n steps from the start, reading 3 outputs per step."""
    s = open_slave(d)
    s.init()
    ta = time.perf_counter()
    for k in range(n):
        s.step(k * H, H)
        s.get("omega_bit", "torque_surface", "wob")
    tb = time.perf_counter()
    s.free()
    return (tb - ta) / max(n, 1)


POINTS = ((60.0, 40e3), (120.0, 20e3), (200.0, 10e3))  # rpm, WOB [N] (issue 11)


def build_host(tmp: Path) -> Path:
    exe = tmp / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(ROOT / "fmu/c/fmi2"), str(ROOT / "fmu/c/host/host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


def point_statistics(d: Path, rpm: float, wob: float, sim: float, clearance: float) -> dict:
    """fmpy run at (rpm, wob) from the reduced equilibrium at that speed, outputs read every step;
    statistics over the second half of the run."""
    names = ("omega_bit", "contact_force_max", "n_contacts", "bit_lateral", "torque_surface", "wob")
    s = open_slave(d)
    s.init(omega_td_set=rpm * 2 * np.pi / 60, wob_set=wob)
    ys, fail = [], None
    for k in range(round(sim / H)):
        try:
            s.step(k * H, H)
        except Exception as e:  # noqa: BLE001 (a failed doStep is a result here: the run diverged)
            fail = f"doStep failed at t = {k * H:.3f} s ({str(e)[:80]})"
            break
        ys.append(s.get(*names))
    s.free()
    y = np.array(ys)
    t = (np.arange(len(y)) + 1) * H
    late = y[t > 0.5 * sim] if t.size and t[-1] > 0.5 * sim else y[len(y) // 2:]
    w, F = late[:, 0], late[:, 1]
    set_point = rpm * 2 * np.pi / 60
    if fail is None and len(y) and np.max(np.abs(y[:, 0])) > 10 * set_point:  # the master's guard (docs/cosim.md)
        fail = f"|omega_bit| {np.max(np.abs(y[:, 0])):.3g} rad/s beyond 10x the set-point"
    return {"w_mean": w.mean(), "w_std": w.std(), "stick": float(np.mean(w < 0.05 * abs(w.mean()))),
            "ssi": (w.max() - w.min()) / (2 * abs(w.mean())), "T_mean": late[:, 4].mean(), "T_std": late[:, 4].std(),
            "wob_mean": late[:, 5].mean(), "wob_std": late[:, 5].std(), "F_mean": F.mean(),
            "F_p99": np.percentile(F, 99), "F_max": F.max(), "nc_min": late[:, 2].min(), "nc_mean": late[:, 2].mean(),
            "lat_max": late[:, 3].max(), "pen_bit": max(0.0, float(np.max(y[:, 3])) - clearance), "diverged": fail,
            "t_end": float(t[-1]) if t.size else 0.0}


def operating_points(d: Path, exe: Path, sim: float, clearance: float) -> None:
    """Item 5 of the module docstring: C host cost and fmpy statistics at the issue's points."""
    print(f"operating points ({sim:g} s each, statistics over {0.5 * sim:g}-{sim:g} s; C host 1 ms steps, one core):")
    for rpm, wob in POINTS:
        try:
            per_step, cnt, _ = c_host(exe, d, sim, f"omega_td_set={rpm * 2 * np.pi / 60!r}", f"wob_set={wob!r}")
            target = 100 if rpm == POINTS[0][0] else 30
            cpu = cnt["cpu_per_step"]
            cost = (f"{per_step * 1e6:.0f} us per doStep (wall), real-time factor {H / per_step:.1f}; CPU time "
                    f"{cpu * 1e6:.0f} us per doStep, {H / cpu:.1f}x [target >= {target}x: "
                    f"{'met' if H / cpu >= target else 'NOT met'}]")
            cost += f" ({cnt['steps'] / (sim / H):.2f} steps, {cnt['force_evals'] / (sim / H):.2f} force evaluations, " \
                    f"{cnt['lu'] / (sim / H):.3f} LU per ms)"
        except subprocess.CalledProcessError as e:
            cost = f"C host failed (exit {e.returncode})"
        st = point_statistics(d, rpm, wob, sim, clearance)
        print(f"  {rpm:5.0f} rpm / {wob / 1e3:4.0f} kN: {cost}; uptime {os.getloadavg()[0]:.2f}")
        print(f"      bit speed {st['w_mean']:.3f} +- {st['w_std']:.3f} rad/s, stick fraction {st['stick']:.3f}, SSI "
              f"{st['ssi']:.2f}; torque {st['T_mean']:.0f} +- {st['T_std']:.0f} N m; WOB {st['wob_mean'] / 1e3:.1f} +- "
              f"{st['wob_std'] / 1e3:.1f} kN; contact force mean {st['F_mean'] / 1e3:.1f} kN, p99 {st['F_p99'] / 1e3:.1f} "
              f"kN, max {st['F_max'] / 1e3:.1f} kN; contacts {st['nc_min']:.0f}..{st['nc_mean']:.0f} (min..mean); bit "
              f"lateral max {st['lat_max'] * 1e3:.2f} mm (into its wall by up to {st['pen_bit'] * 1e3:.3f} mm); "
              f"diverged: {st['diverged'] or 'no'}")


SPEED_REPEAT = 3
OLD_CORE_FILES = ("drillstring_model.c", "ds_laws.h", "model_core.h")


def old_core_fmu(d: Path, tmp: Path, ref: str) -> Path:
    """A copy of the unzipped FMU ``d`` whose binary is compiled from the core files of git ``ref``
    (OLD_CORE_FILES from fmu/c at ``ref``; the FMI layer, generated headers and resources of ``d``)."""
    old = tmp / "old-core"
    shutil.copytree(d, old)
    for name in OLD_CORE_FILES:
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:fmu/c/{name}"], capture_output=True,
                              check=True).stdout
        (old / "sources" / name).write_bytes(text)
    src = old / "sources"
    subprocess.run(["gcc", *CFLAGS, "-I", ".", *sorted(p.name for p in src.glob("*.c")), "-o",
                    str(old / "binaries" / "linux64" / "drillstring.so"), "-lm"], cwd=src, check=True)
    return old


def steady_phase(d: Path, limit: float = 3.0) -> float:
    """Seconds from the case point until the contact set or the largest contact force (1 %) changes."""
    s = open_slave(d)
    s.init()
    _, rec = s.run(limit, H, ("n_contacts", "contact_force_max"))
    s.free()
    changed = (rec[:, 0] != rec[0, 0]) | (np.abs(rec[:, 1] - rec[0, 1]) > 0.01 * rec[0, 1])
    return (int(np.argmax(changed)) if changed.any() else len(rec)) * H


def speed_against(d: Path, exe: Path, sim: float, ref: str, tmp: Path) -> None:
    """Item 6 of the module docstring."""
    old = old_core_fmu(d, tmp, ref)
    quiet = steady_phase(d)
    print(f"speed: core of this tree (new) against the core of {ref} (old), C host, 1 ms steps, one core, "
          f"medians of {SPEED_REPEAT} alternating runs; wall = stepping loop, CPU = whole process (initial "
          f"equilibrium included)")
    runs = [("steady contact, case point", quiet, ())] + [
        (f"{rpm:.0f} rpm / {wob / 1e3:.0f} kN", sim, (f"omega_td_set={rpm * 2 * np.pi / 60!r}", f"wob_set={wob!r}"))
        for rpm, wob in POINTS]
    for label, t_end, args in runs:
        res = {"old": [], "new": []}
        for _ in range(SPEED_REPEAT):
            for key, fmu_dir in (("old", old), ("new", d)):
                per_step, cnt, _ = c_host(exe, fmu_dir, t_end, *args)
                res[key].append((per_step, cnt["cpu_per_step"], cnt))
        med = {k: (float(np.median([r[0] for r in v])), float(np.median([r[1] for r in v]))) for k, v in res.items()}
        cn, co = res["new"][0][2], res["old"][0][2]
        # the trajectories of stick-slip and whirl are chaotic: the two cores follow different ones
        # (round-off), whose cost differs by +-20 % (ensemble spread): hence also the CPU time per
        # force evaluation (with its share of LU, tangent updates and solves)
        pe = {k: med[k][1] * (t_end / H) / c["force_evals"] for k, c in (("old", co), ("new", cn))}
        print(f"  {label} ({t_end:g} s): old {med['old'][0] * 1e6:.0f} us/doStep wall ({H / med['old'][0]:.2f}x "
              f"real time), {med['old'][1] * 1e6:.0f} us CPU; new {med['new'][0] * 1e6:.0f} us wall "
              f"({H / med['new'][0]:.2f}x real time), {med['new'][1] * 1e6:.0f} us CPU; old/new = "
              f"{med['old'][0] / med['new'][0]:.2f} (wall), {med['old'][1] / med['new'][1]:.2f} (CPU); new: "
              f"{cn['force_evals'] / (t_end / H):.2f} force evaluations, {cn['lu'] / (t_end / H):.3f} LU per ms, "
              f"{cn.get('frozen', 0):.0f} candidates frozen at the end; CPU per force evaluation old "
              f"{pe['old'] * 1e6:.0f} us, new {pe['new'] * 1e6:.0f} us, old/new {pe['old'] / pe['new']:.2f}; "
              f"load {os.getloadavg()[0]:.2f}")


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    case = args[0] if args else "paper-3d"
    sim = float(args[1]) if len(args) > 1 else 20.0
    print(f"cores: {os.cpu_count()}; BLAS threads {os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; "
          f"load {os.getloadavg()}")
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
    if "--speed" in sys.argv:
        ref = next((a.split("=", 1)[1] for a in sys.argv if a.startswith("--old-ref=")), "main")
        speed_against(d, build_host(tmp), sim, ref, tmp)
        return
    if "--points" in sys.argv:
        operating_points(d, build_host(tmp), sim, float(profile["hole_radius"][-1] - profile["contact_radius"][-1]))
        return

    # 1. fmpy over the whole run (timed, 3 outputs read per step); a second, untimed run records
    #    the contact outputs, from which the end of the steady phase is found
    n_all = round(sim / H)
    py_step = fmpy_step(d, n_all)
    s = open_slave(d)
    s.init()
    _, rec = s.run(sim, H, ("n_contacts", "contact_force_max"))
    s.free()
    changed = (rec[:, 0] != rec[0, 0]) | (np.abs(rec[:, 1] - rec[0, 1]) > 0.01 * rec[0, 1])
    n_q = int(np.argmax(changed)) if changed.any() else n_all
    py_q = fmpy_step(d, n_q)  # fmpy over the steady phase alone
    quiet = n_q * H
    print(f"fmpy   : {py_q * 1e6:9.1f} us per doStep over the steady phase (3 outputs read per step), real-time factor "
          f"{H / py_q:.0f}; {py_step * 1e6:.1f} us over the whole run ({H / py_step:.0f}x); "
          f"steady phase (contact set of the start: {int(rec[0, 0])} candidates in contact, largest force "
          f"{rec[0, 1] / 1e3:.1f} kN, unchanged) until t = {quiet:.3f} s; whirl after: largest contact force "
          f"{rec[n_q:, 1].max() / 1e6 if n_q < n_all else 0.0:.2f} MN, fewest contacts {int(rec[n_q:, 0].min()) if n_q < n_all else 0}")

    # 2. C host: steady phase (item 7's condition), then the whole run as an ensemble
    exe = tmp / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(ROOT / "fmu/c/fmi2"), str(ROOT / "fmu/c/host/host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
    q_runs = [c_host(exe, d, quiet) for _ in range(REPEAT)]
    q_step = float(np.median([r[0] for r in q_runs]))
    qcnt = q_runs[0][1]
    print(f"C host : string on the wall along its length (first {quiet:.3f} s, median of {REPEAT} runs): "
          f"{q_step * 1e6:.1f} us per doStep, real-time factor {H / q_step:.0f}  [target >= 100: "
          f"{'met' if H / q_step >= 100 else 'NOT met'}]; per ms {qcnt['steps'] / n_q:.2f} internal steps, "
          f"{qcnt['force_evals'] / n_q:.2f} force evaluations; kernels: "
          f"{'AVX2 clone' if qcnt.get('simd', 0) else 'x86-64 baseline clone'}")
    ens = [c_host(exe, d, sim, f"rtol={1e-4 * (1 + k * 1e-4)!r}") for k in range(ENSEMBLE)]
    e_us = np.array([e[0] for e in ens]) * 1e6
    e_ss = (e_us * n_all - q_step * 1e6 * n_q) / (n_all - n_q)
    verdict = lambda rtf: "met" if rtf >= 100 else "NOT met"  # noqa: E731
    print(f"         whole {sim:g} s run, ensemble of {ENSEMBLE} (rtol 1e-4 perturbed in the 4th digit): {e_us.mean():.1f} us "
          f"per doStep (min {e_us.min():.1f}, max {e_us.max():.1f}), real-time factor {1e3 / e_us.mean():.0f} "
          f"[target >= 100: {verdict(1e3 / e_us.mean())} on the mean, {verdict(1e3 / e_us.max())} by the slowest run "
          f"({1e3 / e_us.max():.0f}x)]; whirl phase "
          f"{e_ss.mean():.1f} us ({1e3 / e_ss.mean():.0f}x, min {1e3 / e_ss.max():.0f}x, max {1e3 / e_ss.min():.0f}x) "
          f"[target >= 100: {verdict(1e3 / e_ss.mean())} on the mean]")
    e_ac = {k: np.mean([(e[1][k] - qcnt.get(k, 0.0)) for e in ens]) / (n_all - n_q) for k in ens[0][1]}
    print(f"         per 1 ms of whirl: {e_ac['steps']:.2f} internal steps, {e_ac['force_evals']:.2f} "
          f"force evaluations, {e_ac['lu']:.3f} LU, {e_ac['tangent_updates']:.2f} rank-3 tangent updates, "
          f"{e_ac['rejected']:.3f} rejected steps, {e_ac['failed']:.3f} failed Newton, {e_ac['rebuilds']:.4f} rebuilds; "
          f"final row of run 1: omega_bit {float(ens[0][2][1]):.3f} rad/s, ssi {float(ens[0][2][9]):.2f}")
    a_step = e_ss.mean() * 1e-6
    c_step = e_us.mean() * 1e-6

    # 3. scipy over WINDOW s of the steady phase (from the FMU's state at its middle)
    f = rhs(rm, default_params(rm))
    names = [f"q_{i + 1}" for i in range(rm.n)] + [f"qd_{i + 1}" for i in range(rm.n)] + ["omega_surface"]
    t_q = round(0.5 * quiet / H) * H
    s = open_slave(d)
    s.init()
    s.run(t_q, H, ("omega_bit",))
    y0 = s.get(*names)
    rtol = float(s.get("rtol")[0])
    s.free()
    tc = time.perf_counter()
    rad = solve_ivp(f, (t_q, t_q + WINDOW), y0, method="Radau", rtol=rtol, atol=rtol * 1e-4)
    sp_q = (time.perf_counter() - tc) / (WINDOW / H)
    print(f"scipy  : {sp_q * 1e6:9.1f} us per 1 ms of the steady phase (Radau, rtol {rtol:g}, no Jacobian supplied: "
          f"scipy's finite differences, {rad.njev} Jacobians costing {rad.njev * (2 * rm.n + 1)} rhs calls besides "
          f"the {rad.nfev} counted; {WINDOW:g} s from t = {t_q:g} s, status {rad.status}); scipy (FD Jacobian) / C host = "
          f"{sp_q / q_step:.0f}x, fmpy / C host = {py_q / q_step:.1f}x")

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
    print(f"scipy  : {sp_step * 1e6:9.1f} us per 1 ms of simulated time (Radau, rtol {rtol:g}, no Jacobian supplied: "
          f"finite differences, {rad.njev} Jacobians; {WINDOW:g} s of whirl from t = {T_WIN:g} s, status {rad.status}), "
          f"real-time factor {H / sp_step:7.3f}")
    print(f"ratios : scipy Radau with finite-difference Jacobian / C host (whirl phase) = {sp_step / a_step:.0f}x, "
          f"fmpy / C host (whole run) = {py_step / c_step:.1f}x")
    if ref.status == 0:
        P_t = rm.P_bit[3]
        w_ref = ref.y[-1] + P_t @ ref.y[rm.n: 2 * rm.n]
        eq = np.abs(yf[:, : rm.n].T - ref.y[: rm.n]).max() / np.abs(ref.y[: rm.n]).max()
        ew = np.abs(yf[:, -1] - w_ref).max()
        print(f"accuracy: FMU (rtol {rtol:g}) against DOP853 (rtol 1e-10) on the same reduced equations over "
              f"{WINDOW:g} s of whirl: max |q - q_ref| / max |q_ref| = {eq:.1e}, "
              f"max |omega_bit - ref| = {ew:.2e} rad/s (bit speed range {np.ptp(w_ref):.2f} rad/s)")
    operating_points(d, exe, sim, float(profile["hole_radius"][-1] - profile["contact_radius"][-1]))


if __name__ == "__main__":
    main()
