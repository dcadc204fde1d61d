"""Transient spectra and their match to Campbell frequencies.

Welch power spectral densities (``scipy.signal.welch``, Hann window, 50 % overlap, linear
detrend per segment so the slow quasi-static drift does not leak into the low bins) and
spectrograms (``scipy.signal.spectrogram``) of logged signals; peaks are located with
``scipy.signal.find_peaks`` on ``log10(PSD)`` and refined to sub-bin frequency by a parabola
through the three bins around the maximum (for a Hann-windowed sinusoid the error of this
estimate is a small fraction of the bin width ``fs / nperseg``).

Each peak is matched to the Campbell branch whose frequency at the run's speed is nearest;
``rel_error = (f_peak - f_branch) / f_branch``; peaks farther than ``max_rel`` from every branch
stay unmatched (branch -1).

``campbell.json`` (written by ``drillstring campbell``) is read by :func:`load_campbell`:
``speeds_rpm`` and ``modes`` (each with ``f_hz``, ``alpha``, ``type``, ``whirl`` per speed),
``critical_speeds``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal as sps


class CompareError(ValueError):
    """Bad input to the comparison (one line naming the field, value and expectation)."""


@dataclass(frozen=True)
class Branch:
    """One tracked Campbell branch: ``f_hz``, ``alpha`` (K,), ``type``, ``whirl`` (K,) lists."""
    index: int
    f_hz: np.ndarray
    alpha: np.ndarray
    type: tuple
    whirl: tuple


@dataclass(frozen=True)
class CampbellData:
    """Campbell result as read from ``campbell.json``: speeds [rpm], branches, critical speeds
    (dicts with branch, order, rpm, f_hz, type)."""
    speeds_rpm: np.ndarray
    branches: tuple
    critical_speeds: tuple = ()
    source: str = ""

    def at(self, rpm: float) -> list[dict]:
        """Branch frequencies [Hz] at ``rpm`` (linear interpolation along each branch), with the
        type and whirl of the nearest tabulated speed, sorted by frequency."""
        s = self.speeds_rpm
        if not (s[0] - 1e-9 <= rpm <= s[-1] + 1e-9):
            raise CompareError(f"rpm: got {rpm:.6g}; expected within the Campbell speeds "
                               f"{s[0]:g}..{s[-1]:g} rpm")
        j = int(np.argmin(np.abs(s - rpm)))
        out = [{"branch": b.index, "f_hz": float(np.interp(rpm, s, b.f_hz)),
                "alpha": float(np.interp(rpm, s, b.alpha)), "type": str(b.type[j]),
                "whirl": str(b.whirl[j])} for b in self.branches]
        return sorted(out, key=lambda d: d["f_hz"])


def load_campbell(path) -> CampbellData:
    """Read ``DIR/campbell.json`` (or the JSON file itself).

    Raises
    ------
    CompareError
        Missing file or keys, or arrays of the wrong length.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "campbell.json"
    if not p.is_file():
        raise CompareError(f"campbell: got {str(path)!r}; expected a folder with campbell.json")
    data = json.loads(p.read_text())
    for key in ("speeds_rpm", "modes"):
        if key not in data:
            raise CompareError(f"campbell.json: {key}: got <missing>; expected a list")
    s = np.asarray(data["speeds_rpm"], float)
    if s.ndim != 1 or len(s) < 1 or np.any(np.diff(s) <= 0):
        raise CompareError(f"campbell.json: speeds_rpm: got {len(s)} values; expected an "
                           f"increasing list")
    branches = []
    for i, m in enumerate(data["modes"]):
        f = np.asarray(m.get("f_hz", []), float)
        if f.shape != s.shape:
            raise CompareError(f"campbell.json: modes[{i}].f_hz: got {f.size} values; expected "
                               f"{s.size} (one per speed)")
        n = len(s)
        typ = m.get("type", ["?"] * n)
        whirl = m.get("whirl", ["?"] * n)
        typ = [typ] * n if isinstance(typ, str) else typ
        whirl = [whirl] * n if isinstance(whirl, str) else whirl
        branches.append(Branch(index=int(m.get("branch", i)), f_hz=f,
                               alpha=np.asarray(m.get("alpha", np.zeros(n)), float),
                               type=tuple(typ), whirl=tuple(whirl)))
    return CampbellData(s, tuple(branches), tuple(data.get("critical_speeds", ())), str(p))


@dataclass(frozen=True)
class Peak:
    """A spectral peak: ``frequency_hz``, ``psd`` (unit^2/Hz), and its Campbell match."""
    signal: str
    frequency_hz: float
    psd: float
    branch: int = -1
    campbell_f_hz: float = float("nan")
    type: str = ""
    rel_error: float = float("nan")


@dataclass(frozen=True)
class Spectrum:
    """Welch PSD of one signal: ``f`` [Hz], ``psd`` [unit^2/Hz], peaks, window [s], sample
    rate ``fs`` [Hz]."""
    signal: str
    unit: str
    f: np.ndarray
    psd: np.ndarray
    peaks: tuple
    t_start: float
    t_end: float
    fs: float


def default_nperseg(n: int, fs: float, resolution_hz: float | None = None) -> int:
    """Segment length: ``fs / resolution_hz`` when given, else the largest power of two that
    leaves at least 3 half-overlapping segments (n >= 2 nperseg)."""
    if resolution_hz is not None:
        return int(min(n, max(16, round(fs / resolution_hz))))
    return int(max(16, min(n, 2 ** int(np.floor(np.log2(max(n / 2, 16)))))))


def welch(x, fs: float, nperseg: int | None = None):
    """One-sided Welch PSD of ``x`` sampled at ``fs`` [Hz]; returns ``(f [Hz], psd)``."""
    x = np.asarray(x, float)
    n = nperseg or default_nperseg(len(x), fs)
    return sps.welch(x, fs=fs, window="hann", nperseg=n, noverlap=n // 2, detrend="linear",
                     scaling="density")


def spectrogram(x, fs: float, nperseg: int | None = None):
    """Spectrogram of ``x``: ``(f [Hz], t [s from the first sample], S (n_f, n_t))``.

    Default segment: the largest power of two up to a quarter of the record (with 3/4 overlap,
    about 13 columns or more): drillstring modes are a fraction of a hertz apart, so frequency
    resolution ``fs / nperseg`` matters more than time resolution here.
    """
    x = np.asarray(x, float)
    n = nperseg or max(16, min(len(x), 2 ** int(np.floor(np.log2(max(len(x) / 4, 16))))))
    return sps.spectrogram(x, fs=fs, window="hann", nperseg=n, noverlap=(3 * n) // 4,
                           detrend="linear", scaling="density")


def find_peaks(f, psd, n_peaks: int = 6, fmin: float = 0.0, fmax: float | None = None,
               prominence_decades: float = 1.0, floor_decades: float = 4.0
               ) -> list[tuple[float, float]]:
    """Dominant peaks ``(frequency [Hz], psd)``, largest first.

    A peak must stand ``prominence_decades`` above its surroundings in ``log10(psd)`` and be
    within ``floor_decades`` of the largest PSD value in [fmin, fmax]; its frequency is refined
    by a parabola through log10 PSD at the three bins around it.
    """
    f, psd = np.asarray(f, float), np.asarray(psd, float)
    if len(f) < 3:
        return []
    lp = np.log10(np.maximum(psd, np.max(psd) * 1e-30 + 1e-300))
    idx, props = sps.find_peaks(lp, prominence=prominence_decades)
    band = (f >= fmin) & (f <= (fmax if fmax is not None else f[-1]))
    if not np.any(band):
        return []
    top = np.max(lp[band])
    keep = band[idx] & (lp[idx] >= top - floor_decades)
    idx = idx[keep]
    idx = idx[np.argsort(psd[idx])[::-1]][:n_peaks]
    df = f[1] - f[0]
    out = []
    for i in idx:
        a, b, c = lp[i - 1], lp[i], lp[i + 1]
        den = a - 2 * b + c
        d = 0.5 * (a - c) / den if den != 0 else 0.0
        out.append((float(f[i] + d * df), float(psd[i])))
    return out


def match_peaks(signal: str, peaks, branches: list[dict], max_rel: float = 0.1) -> list[Peak]:
    """Match each ``(frequency, psd)`` peak to the nearest branch of ``branches`` (the output of
    :meth:`CampbellData.at`); unmatched (branch -1) beyond ``max_rel`` relative distance."""
    out = []
    for fp, pp in peaks:
        best = None
        for b in branches:
            if b["f_hz"] <= 0:
                continue
            rel = (fp - b["f_hz"]) / b["f_hz"]
            if best is None or abs(rel) < abs(best[1]):
                best = (b, rel)
        if best is not None and abs(best[1]) <= max_rel:
            b, rel = best
            out.append(Peak(signal, fp, pp, b["branch"], b["f_hz"], b["type"], float(rel)))
        else:
            out.append(Peak(signal, fp, pp))
    return out


def analyse(signals: dict, rpm: float, campbell: CampbellData | None, *, t_start: float = 0.0,
            n_peaks: int = 6, fmax: float | None = None, max_rel: float = 0.1,
            resolution_hz: float | None = None) -> list[Spectrum]:
    """Welch spectra and matched peaks of several signals.

    Parameters
    ----------
    signals : dict
        ``name -> (t [s] (uniform), x, unit)``.
    rpm : float
        Operating speed for the Campbell frequencies.
    campbell : CampbellData or None
        Without it the peaks stay unmatched.
    t_start : float
        Analyse only ``t >= t_start`` [s] (skip the start-up transient).
    """
    branches = campbell.at(rpm) if campbell is not None else []
    out = []
    for name, (t, x, unit) in signals.items():
        t, x = np.asarray(t, float), np.asarray(x, float)
        sel = t >= t_start
        t, x = t[sel], x[sel]
        if len(t) < 32 or not np.all(np.isfinite(x)) or np.ptp(x) == 0:
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        f, p = welch(x, fs, default_nperseg(len(x), fs, resolution_hz))
        pk = find_peaks(f, p, n_peaks=n_peaks, fmin=f[1], fmax=fmax)
        out.append(Spectrum(name, unit, f, p, tuple(match_peaks(name, pk, branches, max_rel)),
                            float(t[0]), float(t[-1]), fs))
    return out
