"""``drillstring compare RUN.mcap --campbell DIR --out DIR2``: transient spectra vs Campbell.

Reads a run log, takes the Welch spectra (up to ``--fmax``, default 1.5 times the highest
Campbell frequency at the run's speed) of the bit speed, WOB, bit lateral displacement,
surface torque and the lateral displacement at every profile node, finds their dominant peaks
and matches them to the Campbell frequencies at the run's speed (the median surface speed over
the analysed window). Writes:

``DIR2/compare.json``
    ``run``, ``campbell`` (paths), ``rpm`` (operating speed), ``window_s`` [t_start, t_end],
    ``sample_rate_hz``, ``resolution_hz`` (Welch bin width), ``branches_at_rpm`` (each:
    ``branch``, ``f_hz``, ``alpha``, ``type``, ``whirl``), ``peaks`` (each: ``signal``,
    ``frequency_hz``, ``psd``, ``branch`` (-1: unmatched), ``campbell_f_hz``, ``type``,
    ``rel_error``), ``signals`` (name -> unit).
``DIR2/compare.png``
    Spectrogram of the most energetic lateral signal (or the bit speed) with the Campbell
    branches at the instantaneous speed drawn over it, and the Welch spectra with the branch
    frequencies at the run's speed.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drillstring.cosim.mcap_read import RunLog, read_log
from drillstring.model.units import RAD_PER_S_PER_RPM
from drillstring.cosim.spectra import CampbellData, CompareError, Spectrum, analyse, load_campbell, spectrogram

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


def comparison_dict(spectra: list[Spectrum], rpm: float, campbell: CampbellData | None,
                    run: str = "") -> dict:
    """The content of ``compare.json`` (see module docstring)."""
    peaks = [dict(signal=p.signal, frequency_hz=p.frequency_hz, psd=p.psd, branch=p.branch,
                  campbell_f_hz=None if math.isnan(p.campbell_f_hz) else p.campbell_f_hz,
                  type=p.type, rel_error=None if math.isnan(p.rel_error) else p.rel_error)
             for sp in spectra for p in sp.peaks]
    first = spectra[0] if spectra else None
    return {
        "run": run, "campbell": campbell.source if campbell else None, "rpm": rpm,
        "window_s": [first.t_start, first.t_end] if first else None,
        "sample_rate_hz": first.fs if first else None,
        "resolution_hz": float(first.f[1] - first.f[0]) if first else None,
        "branches_at_rpm": campbell.at(rpm) if campbell else [],
        "peaks": peaks,
        "signals": {sp.signal: sp.unit for sp in spectra},
    }


def plot_overlay(path, signals: dict, spectra: list[Spectrum], campbell: CampbellData | None,
                 rpm_t, t_start: float = 0.0, fmax: float | None = None) -> str:
    """Write the spectrogram + Campbell overlay PNG; returns the signal shown."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    lat = [sp for sp in spectra if sp.signal.startswith("lateral@") or sp.signal == "bit.lateral"]
    pool = lat or spectra
    main = max(pool, key=lambda sp: float(np.max(sp.psd))) if pool else None
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [3, 2]})
    if main is not None:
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
            colours = {"F": "tab:red", "T": "tab:orange", "L": "tab:cyan"}
            for b in campbell.branches:
                fb = np.interp(rr, campbell.speeds_rpm, b.f_hz)
                ax1.plot(tt, fb, "--", lw=0.8, color=colours.get(b.type[0], "w"))
        ax1.set(xlabel="time [s]", ylabel="frequency [Hz]",
                title=f"spectrogram of {main.signal} [dB {unit}^2/Hz]; Campbell branches dashed")
    for sp in spectra:
        keep = sp.f <= (fmax or sp.f[-1])
        ax2.semilogy(sp.f[keep], sp.psd[keep] / np.max(sp.psd[keep]), lw=0.8, label=sp.signal)
    if campbell is not None and spectra:
        rpm = float(np.median(rpm_t[1]))
        for b in campbell.at(rpm):
            if b["f_hz"] <= (fmax or spectra[0].f[-1]):
                ax2.axvline(b["f_hz"], color="k", lw=0.5, ls=":")
    ax2.set(xlabel="frequency [Hz]", ylabel="PSD / max", title="Welch spectra; Campbell dotted")
    if len(spectra) <= 8:
        ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return main.signal if main else ""


@dataclass(frozen=True, eq=False)
class Analysis:
    """Spectra of a run matched to a Campbell result: ``spectra``, the operating speed ``rpm``, the
    band ``fmax`` [Hz] and the window start ``t_start`` [s]."""
    spectra: list
    rpm: float
    fmax: float | None
    t_start: float


def analyse_run(signals: dict, surface_t, surface_omega, campbell: CampbellData | None, t_start: float = 0.0,
                fmax: float | None = None, n_peaks: int = 6, max_rel: float = 0.1) -> Analysis:
    """Welch spectra of ``signals`` (``name -> (t, x, unit)``) from ``t_start`` matched to ``campbell`` at the
    run's speed (median of ``surface_omega`` [rad/s] over the window). Default band: up to 1.5 times
    the highest Campbell frequency at that speed. The one analysis of both ``drillstring compare``
    and ``drillstring run --campbell``."""
    rpm = signals_rpm(surface_t, surface_omega, t_start)
    if fmax is None and campbell is not None:  # default band: up to 1.5 x the highest branch
        fmax = 1.5 * max((b["f_hz"] for b in campbell.at(rpm)), default=0.0) or None
    spectra = analyse(signals, rpm, campbell, t_start=t_start, n_peaks=n_peaks, fmax=fmax, max_rel=max_rel)
    return Analysis(spectra=spectra, rpm=rpm, fmax=fmax, t_start=t_start)


def write_comparison(out_dir, run: str, signals: dict, surface_t, surface_omega, analysis: Analysis,
                     campbell: CampbellData | None) -> dict:
    """Write ``compare.json`` and ``compare.png`` of an :class:`Analysis`; returns the JSON content."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = comparison_dict(analysis.spectra, analysis.rpm, campbell, run)
    plot_overlay(out / "compare.png", signals, analysis.spectra, campbell,
                 (np.asarray(surface_t), np.asarray(surface_omega) / RAD_PER_S_PER_RPM), analysis.t_start, analysis.fmax)
    (out / "compare.json").write_text(json.dumps(result, indent=1))
    return result


def compare(run_path, campbell_dir, out_dir, t_start: float = 0.0, fmax: float | None = None,
            n_peaks: int = 6, max_rel: float = 0.1) -> dict:
    """Compare a run log with a Campbell result; writes compare.json and compare.png.

    Returns
    -------
    dict
        The content of ``compare.json``.
    """
    log = read_log(run_path)
    campbell = load_campbell(campbell_dir) if campbell_dir is not None else None
    sig = signals_from_log(log)
    s = log.series["/surface"]
    analysis = analyse_run(sig, s["sim_time"], s["omega"], campbell, t_start, fmax, n_peaks, max_rel)
    return write_comparison(out_dir, str(run_path), sig, s["sim_time"], s["omega"], analysis, campbell)
