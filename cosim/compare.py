"""``drillstring compare RUN.mcap --campbell DIR --out DIR2``: transient spectra vs Campbell.

Reads a run log, takes the Welch spectra (up to ``--fmax``, default 1.5 times the highest
Campbell frequency at the run's speed) of the bit speed, WOB, bit lateral displacement,
surface torque and the lateral displacement at every profile node over the analysed window
(default: the second half of the run, :data:`DEFAULTS`), finds their dominant peaks and labels
them (:func:`drillstring.cosim.spectra.label_peaks`: fundamental and harmonics of a periodic
motion, Campbell modes within a tolerance set by the resolution and the branch spacing,
unresolved where the record is too short, rotation orders) at the run's speed (the median surface
speed over the window). ``drillstring compare`` and ``drillstring run --campbell`` share
:func:`analyse_run` and its defaults. Writes:

``DIR2/compare.json``
    ``run``, ``campbell`` (paths), ``contact_model`` (the Campbell's reading of the static
    contacts, ``drillstring campbell --contact-model``), ``rpm`` (operating speed), ``window_s`` [t_start, t_end],
    ``sample_rate_hz``, ``resolution_hz`` (Welch bin width), ``fundamental_hz`` (of the harmonic
    series of the most energetic signal that has one, or null), ``counts`` (peaks per label),
    ``branches_at_rpm`` (each: ``branch``, ``f_hz``, ``alpha``, ``type``, ``whirl``), ``peaks``
    (each: ``signal``, ``frequency_hz``, ``psd``, ``label``, ``branch`` (-1: none),
    ``campbell_f_hz``, ``type``, ``rel_error``, ``tolerance_hz``, ``harmonic``, ``fundamental_hz``,
    ``order``, ``candidates``), ``signals`` (name -> unit), ``ramp`` (for a run whose speed varies:
    ``signal``, ``resolution_hz`` and the tracked ``points``, each ``t``, ``rpm``, ``f_hz``,
    ``label``, ``branch``, ``campbell_f_hz``, ``type``; else null).
``DIR2/compare.png``
    At constant speed: the spectrogram of the most energetic lateral signal (or the bit speed)
    against time with the Campbell frequencies at the instantaneous speed, and the Welch spectra
    with the labelled peaks. For a run whose speed varies: the spectrogram against the rotary
    speed (the measured Campbell diagram, a waterfall) with the predicted branches, the k Omega
    lines and the tracked peaks, beside the Welch spectra.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drillstring.cosim.mcap_read import RunLog, read_log
from drillstring.model.units import RAD_PER_S_PER_RPM
from drillstring.cosim.spectra import (CampbellData, CompareError, Spectrum, analyse, load_campbell,
                                      require_contact_model, spectrogram, speed_varies, track_ramp)

#: Defaults of :func:`analyse_run` (``drillstring compare`` and ``drillstring run --campbell``):
#: window from half the run (``t_start`` None) to its end, 6 peaks per signal, band up to 1.5 x the
#: highest Campbell frequency at the run's speed (``fmax`` None).
DEFAULTS = {"t_start": "half the run", "n_peaks": 6, "fmax": "1.5 x the highest branch"}


def signals_from_log(log: RunLog) -> dict:
    """Signals to analyse: ``name -> (t [s], x, unit)`` from a decoded log."""
    out = {}
    b, s = log.series["/bit"], log.series["/surface"]
    if len(b["sim_time"]):
        out["bit.omega"] = (b["sim_time"], b["omega"], "rad/s")
        out["bit.wob"] = (b["sim_time"], b["wob"], "N")
        out["bit.lateral"] = (b["sim_time"], b["lateral"], "m")
    if len(s["sim_time"]):
        out["surface.torque"] = (s["sim_time"], s["torque"], "N m")
    if log.nodes is not None and len(log.profile_time):
        for j, md in enumerate(log.nodes.md):
            out[f"lateral@{md:.1f}m"] = (log.profile_time, log.profiles["lateral"][:, j], "m")
    return out


def run_rpm(log: RunLog, t_start: float = 0.0) -> float:
    """Operating speed [rpm]: median surface speed over ``t >= t_start``."""
    s = log.series["/surface"]
    return signals_rpm(s["sim_time"], s["omega"], t_start)


def signals_rpm(t, omega, t_start: float = 0.0) -> float:
    """Median of the surface speed ``omega (t)`` [rad/s] over ``t >= t_start``, in rpm."""
    t, omega = np.asarray(t), np.asarray(omega)
    sel = t >= t_start
    if not np.any(sel):
        raise CompareError(f"from: got {t_start:g} s; expected a time before the end of the run "
                           f"({t[-1] if len(t) else 0:g} s)")
    return float(np.median(omega[sel]) / RAD_PER_S_PER_RPM)


LABELS = ("mode", "fundamental", "harmonic", "unresolved", "rotation", "unmatched")


def _num(x):
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


def comparison_dict(spectra: list[Spectrum], rpm: float, campbell: CampbellData | None,
                    run: str = "", ramp=None) -> dict:
    """The content of ``compare.json`` (see module docstring)."""
    peaks = [dict(signal=p.signal, frequency_hz=p.frequency_hz, psd=p.psd, label=p.label, branch=p.branch,
                  campbell_f_hz=_num(p.campbell_f_hz), type=p.type, rel_error=_num(p.rel_error),
                  tolerance_hz=_num(p.tolerance_hz), harmonic=p.harmonic, fundamental_hz=_num(p.fundamental_hz),
                  order=p.order, candidates=list(p.candidates))
             for sp in spectra for p in sp.peaks]
    first = spectra[0] if spectra else None
    series = [sp for sp in spectra if any(p.harmonic for p in sp.peaks)]
    top = max(series, key=lambda sp: float(np.max(sp.psd)), default=None)
    return {
        "run": run, "campbell": campbell.source if campbell else None,
        "contact_model": campbell.contact_model if campbell else None, "rpm": rpm,
        "window_s": [first.t_start, first.t_end] if first else None,
        "sample_rate_hz": first.fs if first else None,
        "resolution_hz": float(first.f[1] - first.f[0]) if first else None,
        "fundamental_hz": next((p.fundamental_hz for p in top.peaks if p.harmonic), None) if top else None,
        "counts": {lab: sum(p["label"] == lab for p in peaks) for lab in LABELS},
        "branches_at_rpm": campbell.at(rpm) if campbell else [],
        "peaks": peaks,
        "signals": {sp.signal: sp.unit for sp in spectra},
        "ramp": None if ramp is None else {"signal": ramp[0], "resolution_hz": ramp[1].resolution_hz,
                                           "points": list(ramp[1].points)},
    }


def summary_line(res: dict) -> str:
    """One line: peaks per label, the fundamental, the resolution and the speed."""
    c = res["counts"]
    f0 = f", fundamental {res['fundamental_hz']:.4g} Hz" if res.get("fundamental_hz") else ""
    return (f"{len(res['peaks'])} peaks at {res['rpm']:.1f} rpm: {c['mode']} matched to modes, "
            f"{c['fundamental'] + c['harmonic']} in a harmonic series{f0}, {c['unresolved']} unresolved "
            f"(resolution {res['resolution_hz'] or 0:.3g} Hz), {c['rotation']} at k x rotation, "
            f"{c['unmatched']} unmatched")


def _main_signal(spectra: list[Spectrum]):
    lat = [sp for sp in spectra if sp.signal.startswith("lateral@") or sp.signal == "bit.lateral"]
    pool = lat or spectra
    return max(pool, key=lambda sp: float(np.max(sp.psd))) if pool else None


def plot_overlay(path, signals: dict, spectra: list[Spectrum], campbell: CampbellData | None,
                 rpm_t, t_start: float = 0.0, fmax: float | None = None, ramp=None) -> str:
    """Write the spectrogram + Campbell overlay PNG (module docstring); returns the signal shown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"F": "tab:blue", "T": "tab:green", "L": "tab:orange"}  # as the Campbell PNGs
    main = _main_signal(spectra) if ramp is None else next((sp for sp in spectra if sp.signal == ramp[0]), None)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.5 if ramp is not None else 5),
                                   gridspec_kw={"width_ratios": [3, 2]})
    fig.subplots_adjust(left=0.06, right=0.98, top=0.9, bottom=0.11 if ramp is None else 0.2, wspace=0.22)
    if ramp is not None:
        name, tr = ramp
        fm = fmax or tr.f[-1]
        keep = tr.f <= fm
        order = np.argsort(tr.rpm)
        # each column in dB below its own maximum above two bins (the slow drift of the lowest
        # bins would whiten everything else): the ridges of every speed show
        S = tr.S[keep][:, order]
        above = tr.f[keep] >= 2 * tr.resolution_hz
        db = 10 * np.log10(S / np.maximum(S[above].max(axis=0, keepdims=True), 1e-300) + 1e-30)
        ax1.pcolormesh(tr.rpm[order], tr.f[keep], db, shading="nearest", cmap="gray_r", vmin=-30.0, vmax=0.0)
        r_lo, r_hi = float(np.min(tr.rpm)), float(np.max(tr.rpm))
        if campbell is not None:
            rr = np.linspace(max(r_lo, campbell.speeds_rpm[0]), min(r_hi, campbell.speeds_rpm[-1]), 200)
            for b in campbell.branches:
                j = int(np.argmin(np.abs(campbell.speeds_rpm - np.median(rr))))
                ax1.plot(rr, np.interp(rr, campbell.speeds_rpm, b.f_hz), "-", lw=1.0,
                         color=colours.get(str(b.type[j]), "w"))
        rr = np.linspace(r_lo, r_hi, 50)
        for k in (1, 2, 3):
            ax1.plot(rr, k * rr / 60, "--", color="k", lw=0.8)
            x_lab = min(r_hi, 60 * 0.97 * fm / k)
            ax1.annotate(f"{k}\u00d7\u03a9", (x_lab, k * x_lab / 60), xytext=(-24, 2), textcoords="offset points",
                         color="k", fontsize=8)
        pts = tr.points
        hit = [p for p in pts if p["branch"] >= 0]
        miss = [p for p in pts if p["branch"] < 0 and p["label"] != "unresolved"]
        unres = [p for p in pts if p["label"] == "unresolved"]
        ax1.plot([p["rpm"] for p in miss], [p["f_hz"] for p in miss], "o", mfc="none", mec="tab:red", ms=3.5,
                 mew=0.8, label="peak, no branch within tolerance")
        ax1.plot([p["rpm"] for p in unres], [p["f_hz"] for p in unres], "s", mfc="none", mec="tab:purple", ms=3.5,
                 mew=0.8, label="peak, unresolved (two branches within the resolution)")
        ax1.plot([p["rpm"] for p in hit], [p["f_hz"] for p in hit], "o", color="tab:red", ms=3.5,
                 label="peak matched to a branch")
        for t_, lab in (("F", "F bending"), ("T", "T torsion"), ("L", "L axial")):
            ax1.plot([], [], "-", color=colours[t_], label=f"Campbell {lab}")
        ax1.set_xlim(r_lo, r_hi)
        ax1.set_ylim(0, fm)
        fig.legend(*ax1.get_legend_handles_labels(), loc="lower left", ncol=3, fontsize=7, frameon=False,
                   bbox_to_anchor=(0.05, 0.0))
        ax1.set(xlabel="rotary speed [rpm] (surface, column mean)", ylabel="frequency [Hz]",
                title=f"waterfall of {name} against speed (PSD, dB below each column's max, 0 to -30 dB); branches, "
                      f"k\u00d7\u03a9 dashed")
        ax1.title.set_fontsize(9)
    elif main is not None:
        t, x, unit = signals[main.signal]
        sel = np.asarray(t) >= t_start
        t, x = np.asarray(t)[sel], np.asarray(x)[sel]
        fs = 1.0 / float(np.median(np.diff(t)))
        f, ts, S = spectrogram(x, fs)
        fm = fmax or f[-1]
        keep = f <= fm
        ax1.pcolormesh(ts + t[0], f[keep], 10 * np.log10(S[keep] + 1e-300), shading="auto",
                       cmap="viridis")
        ax1.set_ylim(0, fm)
        if campbell is not None:
            tt, rr = rpm_t
            rr = np.clip(rr, campbell.speeds_rpm[0], campbell.speeds_rpm[-1])
            for b in campbell.branches:
                fb = np.interp(rr, campbell.speeds_rpm, b.f_hz)
                ax1.plot(tt, fb, "--", lw=0.8, color=colours.get(b.type[0], "w"))
        ax1.set(xlabel="time [s]", ylabel="frequency [Hz]",
                title=f"spectrogram of {main.signal} [dB {unit}^2/Hz]; Campbell branches dashed")
        ax1.title.set_fontsize(9)
    markers = {"mode": ("o", "k"), "fundamental": ("*", "tab:purple"), "harmonic": ("v", "tab:purple"),
               "unresolved": ("s", "0.5"), "rotation": ("D", "tab:green"), "unmatched": ("x", "0.3")}
    show = sorted(spectra, key=lambda sp: -float(np.max(sp.psd)))[:6]
    for sp in show:
        keep = sp.f <= (fmax or sp.f[-1])
        ax2.semilogy(sp.f[keep], sp.psd[keep] / np.max(sp.psd[keep]), lw=0.8, label=sp.signal)
    seen = set()
    for sp in show:
        m = float(np.max(sp.psd[sp.f <= (fmax or sp.f[-1])]))
        for p in sp.peaks:
            mk, col = markers[p.label]
            ax2.plot(p.frequency_hz, p.psd / m, mk, color=col, ms=6, mfc="none" if mk in "os" else col,
                     label=p.label if p.label not in seen else None)
            seen.add(p.label)
    if campbell is not None and spectra:
        rpm = float(np.median(rpm_t[1]))
        for b in campbell.at(rpm):
            if b["f_hz"] <= (fmax or spectra[0].f[-1]):
                ax2.axvline(b["f_hz"], color=colours.get(b["type"], "k"), lw=0.6, ls=":")
    res = spectra[0].f[1] - spectra[0].f[0] if spectra else 0.0
    ax2.set(xlabel="frequency [Hz]", ylabel="PSD / max",
            title=f"Welch spectra (resolution {res:.3g} Hz); Campbell at the median speed dotted")
    ax2.title.set_fontsize(9)
    if ax2.get_legend_handles_labels()[0]:  # a record with no spectrum has nothing to label
        ax2.legend(fontsize=6, ncol=2, loc="lower left")
    fig.savefig(path, dpi=100, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    return main.signal if main else ""


@dataclass(frozen=True, eq=False)
class Analysis:
    """Spectra of a run matched to a Campbell result: ``spectra``, the operating speed ``rpm``, the
    band ``fmax`` [Hz], the window start ``t_start`` [s] and, for a run whose speed varies,
    ``ramp`` = (signal name, :class:`drillstring.cosim.spectra.RampTrack`) over the whole run."""
    spectra: list
    rpm: float
    fmax: float | None
    t_start: float
    ramp: tuple | None = None


def window_start(t, t_start: float | None) -> float:
    """Start of the analysed window [s]: ``t_start``, or half-way through the record ``t`` when None."""
    t = np.asarray(t, float)
    if t_start is not None:
        return float(t_start)
    return float(t[0] + 0.5 * (t[-1] - t[0])) if len(t) else 0.0


def analyse_run(signals: dict, surface_t, surface_omega, campbell: CampbellData | None,
                t_start: float | None = None, fmax: float | None = None, n_peaks: int = 6) -> Analysis:
    """Welch spectra of ``signals`` (``name -> (t, x, unit)``) over the window from ``t_start``
    (default: half the run) labelled against ``campbell`` at the run's speed (median of
    ``surface_omega`` [rad/s] over the window). Default band: up to 1.5 times the highest Campbell
    frequency at that speed. When the speed varies over the run, the most energetic lateral
    signal (or the bit speed) is also tracked along the speed over the whole run
    (:func:`drillstring.cosim.spectra.track_ramp`). The one analysis of both ``drillstring compare``
    and ``drillstring run --campbell`` (:data:`DEFAULTS`)."""
    t0 = window_start(surface_t, t_start)
    rpm = signals_rpm(surface_t, surface_omega, t0)
    if fmax is None and campbell is not None:  # default band: up to 1.5 x the highest branch
        fmax = 1.5 * max((b["f_hz"] for b in campbell.at(rpm)), default=0.0) or None
    spectra = analyse(signals, rpm, campbell, t_start=t0, n_peaks=n_peaks, fmax=fmax)
    ramp = None
    st, so = np.asarray(surface_t, float), np.asarray(surface_omega, float) / RAD_PER_S_PER_RPM
    if speed_varies(so):
        whole = analyse(signals, rpm, None, t_start=float(st[0]) if len(st) else 0.0, n_peaks=1, fmax=fmax)
        main = _main_signal(whole)
        if main is not None:
            t, x, _unit = signals[main.signal]
            t, x = np.asarray(t, float), np.asarray(x, float)
            ramp = (main.signal, track_ramp(t, x, np.interp(t, st, so), campbell, fmax=fmax))
    return Analysis(spectra=spectra, rpm=rpm, fmax=fmax, t_start=t0, ramp=ramp)


def write_comparison(out_dir, run: str, signals: dict, surface_t, surface_omega, analysis: Analysis,
                     campbell: CampbellData | None) -> dict:
    """Write ``compare.json`` and ``compare.png`` of an :class:`Analysis`; returns the JSON content."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = comparison_dict(analysis.spectra, analysis.rpm, campbell, run, analysis.ramp)
    plot_overlay(out / "compare.png", signals, analysis.spectra, campbell,
                 (np.asarray(surface_t), np.asarray(surface_omega) / RAD_PER_S_PER_RPM), analysis.t_start, analysis.fmax,
                 analysis.ramp)
    (out / "compare.json").write_text(json.dumps(result, indent=1))
    return result


def compare(run_path, campbell_dir, out_dir, t_start: float | None = None, fmax: float | None = None,
            n_peaks: int = 6, contact_model: str | None = None) -> dict:
    """Compare a run log with a Campbell result (:func:`analyse_run`, its defaults); writes
    compare.json and compare.png. ``contact_model``: the Campbell must have been computed with
    that reading of the static contacts (``drillstring campbell --contact-model``; None: any;
    :func:`drillstring.cosim.spectra.require_contact_model`).

    Returns
    -------
    dict
        The content of ``compare.json``.
    """
    log = read_log(run_path)
    campbell = load_campbell(campbell_dir) if campbell_dir is not None else None
    if campbell is not None:
        require_contact_model(campbell, contact_model)
    sig = signals_from_log(log)
    s = log.series["/surface"]
    analysis = analyse_run(sig, s["sim_time"], s["omega"], campbell, t_start, fmax, n_peaks)
    return write_comparison(out_dir, str(run_path), sig, s["sim_time"], s["omega"], analysis, campbell)
