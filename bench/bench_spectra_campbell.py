"""Spectra of the kicked full-order FMU against the Campbell diagram (issue 11 item 5; not a timed test).

The case (default ``paper-3d``, on the coarser transient mesh ``--element-length`` 9.5 m of
:func:`drillstring.fmu.full.coarser_case`, the Campbell diagram recomputed on that mesh) turned at
``--rpm`` (default the case's), without surface and bit torque (``tob = 0``, bit friction off:
the lateral response alone). Two runs:

``dry``
    wall friction off (``mu_s = mu_d = 0`` in every section: the quasi-static state, the FMU and the
    Campbell diagram all without friction). The full-order FMU starts from its equilibrium; a
    ``--kick`` m/s initial velocity of the bit's u dof; ``--duration`` s at ``--dt`` s. The three
    largest peaks of the bit's u and v spectra (one Hann window over the record, the peak refined
    by the parabola of :func:`drillstring.cosim.spectra.find_peaks`) against the nearest branch of
    ``drillstring campbell --contact-model transient`` (the linearised transient wall law) at that
    speed, and, for contrast, of the paper's ``isotropic`` reading.
``friction``
    the case's wall friction (eq. 4). The transient-reading Campbell lists the unstable roots at
    that speed; the FMU from its equilibrium with a 1e-9 m/s kick, 1 ms outputs, over the
    ``--growth-window`` where the response grows from round-off: the dominant frequency and the
    growth rate of the bit's u and v (the window ends where a contact changes or the bit has
    moved 1e-8 m), against the roots of the unreduced transient linearisation within 10 % of the
    peak (``Im lambda``, ``Re lambda``; ``model.modes.full_order_eigs``, sparse shift-invert) and
    the unstable roots of the reduced diagram.

Prints both tables, the wall times and ``uptime``. Usage: ``python bench/bench_spectra_campbell.py
[CASE] [--element-length M] [--rpm R] [--modes N] [--duration S] [--dt S] [--kick V] [--skip-friction]``.
"""
from __future__ import annotations

import argparse
import os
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

from drillstring.cosim.spectra import find_peaks, load_campbell, welch  # noqa: E402
from drillstring.fmu.export import package_full_fmu  # noqa: E402
from drillstring.fmu.full import coarser_case, full_case  # noqa: E402
from drillstring.fmu.validation.slave import open_slave, unzip  # noqa: E402
from drillstring.model.case_load import load_case  # noqa: E402
from drillstring.model.modes import full_order_eigs  # noqa: E402
from drillstring.model.pipeline import case_linear_model  # noqa: E402
from drillstring.report.campbell_report import run_campbell  # noqa: E402


def variant(case, rpm: float, friction: bool, weakening: bool = True):
    """The case at ``rpm`` without torque; without wall friction unless ``friction``; with
    ``weakening=False`` mu_d = mu_s in every section (eq. 4 then rises to mu_s: mu(Omega R_e) is
    mu_s to 0.1 % at 0.3 m/s, so the FMU's equilibrium is the quasi-static state)."""
    loads = case.loads.model_copy(update={"tob": 0.0, "rpm": rpm})
    upd = {"loads": loads}
    if not friction:
        secs = tuple(s.model_copy(update={"mu_s": 0.0, "mu_d": 0.0}) for s in case.well.sections)
        upd["well"] = case.well.model_copy(update={"sections": secs})
    elif not weakening:
        secs = tuple(s.model_copy(update={"mu_d": s.mu_s}) for s in case.well.sections)
        upd["well"] = case.well.model_copy(update={"sections": secs})
    return case.model_copy(update=upd)


def kicked_run(case, tmp: Path, rpm: float, kick: float, duration: float, dt: float, **init):
    """Full-order FMU from its equilibrium, bit u kicked: ``(t, du, dv, n_contacts, wall_s, info)``."""
    t0 = time.perf_counter()
    fm, ts, prof = full_case(case)
    path = package_full_fmu(fm, tmp / "full.fmu", 2, profile=prof)
    s = open_slave(unzip(path, tmp / "u"))
    s.init(omega_td_set=rpm * np.pi / 30, kick_mode=int(fm.bit_dofs[0]) + 1, kick_qd=kick, mu_bs=0.0, mu_bd=0.0,
           **init)
    names = ("bit_u", "bit_v", "n_contacts")
    y0 = np.array(s.get(*names))
    t1 = time.perf_counter()
    t, y = s.run(duration, dt, names)
    wall = time.perf_counter() - t1
    s.free()
    return t, y[:, 0] - y0[0], y[:, 1] - y0[1], (y0[2], y[:, 2]), wall, {"n": fm.n, "nc": fm.nc,
                                                                      "build_s": t1 - t0}


def campbell_at(case, out: Path, rpm: float, n_modes: int, model: str):
    """Campbell of ``case`` at rpm - 2, rpm, rpm + 2 with ``n_modes``: (result, branches at rpm, seconds)."""
    t0 = time.perf_counter()
    r = run_campbell(case, out, speeds_rpm=[max(rpm - 2, 0.0), rpm, rpm + 2], n_modes=n_modes, plots=False,
                     contact_model=model)
    return r, load_campbell(out).at(rpm), time.perf_counter() - t0


def nearest(branches, f):
    b = min((b for b in branches if b["f_hz"] > 0), key=lambda b: abs(b["f_hz"] - f))
    return b, (f - b["f_hz"]) / b["f_hz"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", nargs="?", default="paper-3d")
    ap.add_argument("--element-length", type=float, default=9.5)
    ap.add_argument("--rpm", type=float, default=None)
    ap.add_argument("--modes", type=int, default=600)
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--dt", type=float, default=1e-2)
    ap.add_argument("--kick", type=float, default=1e-8)
    ap.add_argument("--growth-window", default="0.15:0.45")
    ap.add_argument("--skip-friction", action="store_true")
    ap.add_argument("--skip-dry", action="store_true")
    ap.add_argument("--no-weakening", action="store_true", help="friction run with mu_d = mu_s (variant())")
    a = ap.parse_args(argv)
    base = load_case(a.case)
    if a.element_length:
        base = coarser_case(base, a.element_length)
    rpm = base.loads.rpm if a.rpm is None else a.rpm
    tmp = Path(tempfile.mkdtemp(prefix="bench_spectra_"))
    print(f"case {a.case}, element length {a.element_length} m, {rpm:g} rpm, no torque; {a.modes} modes")

    if not a.skip_dry:
        dry_table(a, base, rpm, tmp)
    if not a.skip_friction:
        friction_table(a, base, rpm, tmp)
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


def dry_table(a, base, rpm, tmp):
    """The dry run and its table (module docstring)."""
    dry = variant(base, rpm, friction=False)
    r_tr, b_tr, s_tr = campbell_at(dry, tmp / "cb_tr", rpm, a.modes, "transient")
    _, b_is, s_is = campbell_at(dry, tmp / "cb_is", rpm, a.modes, "isotropic")
    top = max(b["f_hz"] for b in b_tr)
    print(f"dry Campbell: transient {s_tr:.1f} s, isotropic {s_is:.1f} s; basis top {top:.2f} Hz; "
          f"unstable ranges (transient) {len(r_tr.unstable_ranges)}")
    for b in (b for b in b_tr if b["alpha"] > 0):
        print(f"  unstable at {rpm:g} rpm (transient, dry): f {b['f_hz']:.4f} Hz, alpha {b['alpha']:+.5f} Hz "
              f"({b['type']}, {b['whirl']})")
    t, du, dv, (n0, nct), wall, info = kicked_run(dry, tmp / "dry", rpm, a.kick, a.duration, a.dt)
    print(f"dry full-order FMU: {info['n']} free dofs, {info['nc']} stops, build {info['build_s']:.1f} s, "
          f"{a.duration:g} s simulated in {wall:.1f} s; contacts {int(n0)} at the start, "
          f"{int(nct.min())}..{int(nct.max())} during the run; bit moves <= {max(abs(du).max(), abs(dv).max()):.2e} m")
    fs = 1.0 / a.dt
    res = 1.0 / a.duration
    print(f"spectrum: one Hann window, bin {res:.4f} Hz; peaks below {min(0.5 * fs, top / 1.1):.2f} Hz")
    print(f"{'signal':7s} {'peak Hz':>9s} {'transient Hz':>13s} {'type':>4s} {'whirl':>8s} {'err %':>7s} "
          f"{'isotropic Hz':>13s} {'err %':>7s}")
    worst = 0.0
    for name, x in (("bit_u", du), ("bit_v", dv)):
        f, p = welch(x, fs, nperseg=x.size)
        for fp, _ in find_peaks(f, p, n_peaks=3, fmin=2 * res, fmax=min(0.5 * fs, top / 1.1)):
            bt, et = nearest(b_tr, fp)
            bi, ei = nearest(b_is, fp)
            worst = max(worst, abs(et))
            print(f"{name:7s} {fp:9.4f} {bt['f_hz']:13.4f} {bt['type']:>4s} {bt['whirl']:>8s} {100 * et:+7.2f} "
                  f"{bi['f_hz']:13.4f} {100 * ei:+7.2f}")
    print(f"largest |error| against the transient reading: {100 * worst:.2f} % (target 2 %)")


def friction_table(a, base, rpm, tmp):
    """The run with the case's wall friction (module docstring)."""
    fr = variant(base, rpm, friction=True, weakening=not a.no_weakening)
    r_f, b_f, s_f = campbell_at(fr, tmp / "cb_fr", rpm, a.modes, "transient")
    un = sorted((b for b in b_f if b["alpha"] > 0), key=lambda b: -b["alpha"])
    print(f"\nfriction Campbell (transient): {s_f:.1f} s; {len(un)} unstable roots at {rpm:g} rpm; the largest:")
    for b in un[:6]:
        print(f"  f {b['f_hz']:9.4f} Hz  alpha {b['alpha']:+.4f} Hz ({b['type']}, {b['whirl']})")
    lo, hi = (float(x) for x in a.growth_window.split(":"))
    t, du, dv, (n0, nct), wall, info = kicked_run(fr, tmp / "fr", rpm, 1e-9, hi, 1e-3, rtol=1e-6)
    # the linear part of the growth: from lo until a contact changes or the bit has moved 1e-8 m
    big = np.flatnonzero((nct != n0) | (np.hypot(du, dv) > 1e-8))
    end = t[big[0]] if big.size else t[-1]
    sel = (t >= lo) & (t <= end)
    print(f"  friction FMU: {hi:g} s in {wall:.1f} s; contacts {int(n0)} at the start, {int(nct.min())}..{int(nct.max())} "
          f"during the run; linear window {lo:g}-{end:.3f} s (no contact change, bit within 1e-8 m)")
    lm = case_linear_model(fr, contact_model="transient").linear
    for name, x in (("bit_u", du), ("bit_v", dv)):
        xs, ts_ = x[sel], t[sel]
        f, p = welch(xs, 1000.0, nperseg=xs.size)
        pk = find_peaks(f, p, n_peaks=2, fmin=2.0 / max(ts_[-1] - ts_[0], 1e-3), fmax=500.0)
        w = 20
        env = np.array([np.abs(xs[k:k + 2 * w]).max() for k in range(0, xs.size - 2 * w, w)])
        rate = np.polyfit(ts_[w: xs.size - w: w][: env.size], np.log(env), 1)[0] / (2 * np.pi)
        print(f"  FMU {name}: |x| {abs(xs[:40]).max():.1e} -> {abs(xs).max():.1e} m, envelope growth "
              f"{rate:+.3f} Hz (Re lambda / 2 pi), bin {1.0 / (ts_[-1] - ts_[0]):.2f} Hz, peaks "
              + ", ".join(f"{fp:.2f} Hz" for fp, _ in pk))
        for fp, _ in pk[:1]:
            # the unreduced transient linearisation about the quasi-static state: the roots within
            # 10 % of the peak (shift-invert; full_order_eigs keeps the lowest Im of those it finds,
            # so the shift sits above the peak)
            lam, _X = full_order_eigs(lm, rpm * np.pi / 30, 80, sigma=2j * np.pi * 1.05 * fp)
            fl, al = lam.imag / (2 * np.pi), lam.real / (2 * np.pi)
            near = np.flatnonzero(np.abs(fl - fp) <= 0.1 * fp)
            top3 = near[np.argsort(-al[near])][:3]
            print(f"    full-order transient roots within 10 % of {fp:.2f} Hz: {near.size}, "
                  f"{int(np.sum(al[near] > 0))} unstable; the fastest " + ", ".join(
                      f"{fl[i]:.3f} Hz (alpha {al[i]:+.3f} Hz, {100 * (fp - fl[i]) / fl[i]:+.2f} %)" for i in top3))


if __name__ == "__main__":
    raise SystemExit(main())
