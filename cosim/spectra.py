"""Transient spectra and their match to Campbell frequencies.

Welch power spectral densities (``scipy.signal.welch``, Hann window, 50 % overlap, linear
detrend per segment so the slow quasi-static drift does not leak into the low bins) and
spectrograms (``scipy.signal.spectrogram``) of logged signals; peaks are located with
``scipy.signal.find_peaks`` on ``log10(PSD)`` and refined to sub-bin frequency by a parabola
through the three bins around the maximum (for a Hann-windowed sinusoid the error of this
estimate is a small fraction of the bin width ``fs / nperseg``).

Peaks are labelled (:func:`label_peaks`), in this order:

1. ``fundamental`` / ``harmonic``: a set of at least :data:`MIN_SERIES` peaks at ``n f0``
   (n = 1, 2, ...) within a quarter of the resolution is a harmonic series (stick-slip, a
   periodic forcing): the member with n >= 2 is ``harmonic`` n of ``f0`` (least squares over the
   members: ``f0 = sum n f_n / sum n^2``) and is not matched to a Campbell branch; the n = 1
   member is the ``fundamental`` (it is still matched, below, as it may be a mode);
2. ``mode``: the nearest Campbell branch at the run's speed is within
   ``tol_b = min(resolution, gap_b / 2)``, ``gap_b`` the distance from that branch to its nearest
   neighbour (branches closer than 1e-6 relative are one degenerate pair): one bin of the Welch
   spectrum at most, and never so wide that the peak could belong to the neighbour; but
3. ``unresolved`` when the nearest branch is within the resolution and its neighbour is closer to
   it than the resolution (``gap_b < resolution``): two such modes make one merged peak, the
   record is too short to tell them apart (a Welch estimate resolves ``fs / nperseg``, about
   2 / record length with the default segments);
4. ``rotation``: within one bin of ``k Omega / 2 pi`` (k = 1..6; the rotary speed and its orders);
5. ``unmatched`` otherwise.

``rel_error = (f_peak - f_branch) / f_branch`` of a matched peak.

For a run whose speed varies (:func:`speed_varies`) the spectrogram is also read against the
rotary speed (the measured Campbell diagram, a waterfall): :func:`track_ramp` finds the peaks of
each spectrogram column and matches them to the branches at that column's mean speed with the
same rule (``tol`` from the spectrogram's resolution).

``campbell.json`` (written by ``drillstring campbell``) is read by :func:`load_campbell`:
``speeds_rpm`` and ``modes`` (each with ``f_hz``, ``alpha``, ``type``, ``whirl`` per speed),
``critical_speeds`` and the contact reading ``reduction.contact_model`` (``drillstring campbell
--contact-model``; :func:`require_contact_model` checks it when a comparison asks for one).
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
    (dicts with branch, order, rpm, f_hz, type), ``contact_model`` the reading of the static
    contacts it was computed with (``reduction.contact_model``: "isotropic", the paper's and the
    default of files that do not say, "tangent" or "transient"; docs/campbell.md)."""
    speeds_rpm: np.ndarray
    branches: tuple
    critical_speeds: tuple = ()
    source: str = ""
    contact_model: str = "isotropic"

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
    cm = str((data.get("reduction") or {}).get("contact_model", "isotropic"))
    return CampbellData(s, tuple(branches), tuple(data.get("critical_speeds", ())), str(p), cm)


def require_contact_model(campbell: CampbellData, contact_model: str | None) -> CampbellData:
    """``campbell`` if it was computed with ``contact_model`` (None: any).

    Raises
    ------
    CompareError
        it was computed with another reading (one line naming both and the command that makes it).
    """
    if contact_model is not None and campbell.contact_model != contact_model:
        raise CompareError(f"campbell.json: contact_model: got {campbell.contact_model!r}; expected "
                           f"{contact_model!r} (drillstring campbell CASE --contact-model {contact_model})")
    return campbell


#: Fewest peaks (fundamental included) that make a harmonic series.
MIN_SERIES = 3
#: Orders k of the rotation lines ``k Omega / 2 pi`` a peak is compared with.
ROTATION_ORDERS = tuple(range(1, 7))


@dataclass(frozen=True)
class Peak:
    """A spectral peak: ``frequency_hz``, ``psd`` (unit^2/Hz), its label (module docstring:
    ``mode``, ``fundamental``, ``harmonic``, ``unresolved``, ``rotation``, ``unmatched``), its
    Campbell match (``branch`` -1: none), the harmonic number ``harmonic`` of ``fundamental_hz``
    (0: not in a series), the rotation order ``order`` (0: none) and the tolerance used [Hz]."""
    signal: str
    frequency_hz: float
    psd: float
    branch: int = -1
    campbell_f_hz: float = float("nan")
    type: str = ""
    rel_error: float = float("nan")
    label: str = "unmatched"
    harmonic: int = 0
    fundamental_hz: float = float("nan")
    order: int = 0
    tolerance_hz: float = float("nan")
    candidates: tuple = ()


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


def spectrogram(x, fs: float, nperseg: int | None = None, noverlap: int | None = None):
    """Spectrogram of ``x``: ``(f [Hz], t [s from the first sample], S (n_f, n_t))``.

    Default segment: the largest power of two up to a quarter of the record (with 3/4 overlap,
    about 13 columns or more): drillstring modes are a fraction of a hertz apart, so frequency
    resolution ``fs / nperseg`` matters more than time resolution here.
    """
    x = np.asarray(x, float)
    n = nperseg or max(16, min(len(x), 2 ** int(np.floor(np.log2(max(len(x) / 4, 16))))))
    return sps.spectrogram(x, fs=fs, window="hann", nperseg=n, noverlap=(3 * n) // 4 if noverlap is None else noverlap,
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


def harmonic_series(freqs, resolution: float) -> tuple[float, dict]:
    """The harmonic series among ``freqs`` [Hz]: ``(f0, {index: n})`` for the peak taken as
    fundamental that explains the most peaks as ``n f0`` within ``resolution / 4`` (ties: the
    lower f0), refined by least squares. A fundamental must be at least two bins
    (``2 resolution``) so its harmonics are resolved. ``(nan, {})`` when fewer than
    :data:`MIN_SERIES` peaks fit.

    The tolerance: a Hann-windowed peak refined by the parabola is within a small fraction of a
    bin of the true frequency, so a quarter bin keeps the members and makes a chance member
    (probability ``resolution / (2 f0)`` per unrelated peak) unlikely."""
    freqs = np.asarray(freqs, float)
    tol = 0.25 * resolution
    best = (0, np.inf, {})
    for f0 in sorted(f for f in freqs if f >= 2 * resolution):
        n = np.rint(freqs / f0)
        ok = (n >= 1) & (np.abs(freqs - n * f0) <= tol)
        members = {i: int(n[i]) for i in np.flatnonzero(ok)}
        if len(set(members.values())) < len(members):  # two peaks on one harmonic: keep neither
            continue
        if len(members) > best[0] or (len(members) == best[0] and f0 < best[1]):
            best = (len(members), f0, members)
    count, f0, members = best
    if count < MIN_SERIES or 1 not in members.values():
        return float("nan"), {}
    idx = np.array(list(members))
    nn = np.array([members[i] for i in idx], float)
    f0 = float(np.sum(nn * freqs[idx]) / np.sum(nn * nn))
    return f0, members


def _groups(branches: list[dict]) -> list[dict]:
    """Branches with f > 0 merged where degenerate (|df| <= 1e-6 f), each with its ``gap`` [Hz]
    to the nearest other group."""
    bs = sorted((b for b in branches if b["f_hz"] > 0), key=lambda b: b["f_hz"])
    groups = []
    for b in bs:
        if groups and b["f_hz"] - groups[-1]["f_hz"] <= 1e-6 * b["f_hz"]:
            groups[-1]["members"].append(b)
        else:
            groups.append({**b, "members": [b]})
    for i, g in enumerate(groups):
        left = g["f_hz"] - groups[i - 1]["f_hz"] if i > 0 else np.inf
        right = groups[i + 1]["f_hz"] - g["f_hz"] if i + 1 < len(groups) else np.inf
        g["gap"] = min(left, right)
    return groups


def match_branch(fp: float, groups: list[dict], resolution: float):
    """``(label, group, tol)`` of one frequency against branch groups (module docstring 2-3):
    label ``mode``, ``unresolved`` or None (nothing within the resolution)."""
    if not groups:
        return None, None, resolution
    g = min(groups, key=lambda g: abs(fp - g["f_hz"]))
    d = abs(fp - g["f_hz"])
    tol = min(resolution, 0.5 * g["gap"])
    if d <= resolution and g["gap"] < resolution:  # two branches inside one bin: one merged peak
        return "unresolved", g, tol
    if d <= tol:
        return "mode", g, tol
    return None, g, tol


def label_peaks(signal: str, peaks, branches: list[dict], resolution: float, rpm: float | None = None) -> list[Peak]:
    """Label each ``(frequency [Hz], psd)`` peak (module docstring) against ``branches`` (the
    output of :meth:`CampbellData.at`) with the spectrum's frequency ``resolution`` [Hz] at the
    operating speed ``rpm`` (for the rotation lines; None: not compared)."""
    freqs = [fp for fp, _ in peaks]
    f0, series = harmonic_series(freqs, resolution)
    groups = _groups(branches)
    out = []
    for i, (fp, pp) in enumerate(peaks):
        n = series.get(i, 0)
        common = dict(harmonic=n, fundamental_hz=f0 if n else float("nan"))
        label, g, tol = match_branch(fp, groups, resolution)
        if n >= 2:
            out.append(Peak(signal, fp, pp, label="harmonic", tolerance_hz=resolution, **common))
            continue
        if label == "mode":
            rel = (fp - g["f_hz"]) / g["f_hz"]
            out.append(Peak(signal, fp, pp, g["branch"], g["f_hz"], g["type"], float(rel),
                            label="fundamental" if n == 1 else "mode", tolerance_hz=tol,
                            candidates=tuple(m["branch"] for m in g["members"]), **common))
            continue
        if label == "unresolved":
            near = [h for h in groups if abs(h["f_hz"] - fp) <= resolution]
            out.append(Peak(signal, fp, pp, label="fundamental" if n == 1 else "unresolved", tolerance_hz=tol,
                            candidates=tuple(m["branch"] for h in near for m in h["members"]), **common))
            continue
        k = 0
        if rpm is not None and rpm > 0:
            f_rot = rpm / 60.0
            kk = int(round(fp / f_rot))
            if kk in ROTATION_ORDERS and abs(fp - kk * f_rot) <= resolution:
                k = kk
        out.append(Peak(signal, fp, pp, label="fundamental" if n == 1 else ("rotation" if k else "unmatched"),
                        order=k, tolerance_hz=resolution, **common))
    return out


def speed_varies(rpm_t, resolution_rpm: float = 5.0) -> bool:
    """True when the speed ``rpm_t`` [rpm] spans more than ``max(resolution_rpm, 10 %)`` of its
    median: the run is a ramp, and a waterfall against speed says more than one spectrum."""
    r = np.asarray(rpm_t, float)
    if r.size < 2:
        return False
    lo, hi = np.percentile(r, [2, 98])
    return bool(hi - lo > max(resolution_rpm, 0.1 * abs(np.median(r))))


@dataclass(frozen=True, eq=False)
class RampTrack:
    """Peaks of a spectrogram tracked along a speed ramp: column times ``t`` [s] (K,), their mean
    speeds ``rpm`` (K,), the spectrogram ``f`` [Hz] (n_f,) and ``S`` (n_f, K), its resolution
    [Hz], and ``points``: one dict per (column, peak) with ``t``, ``rpm``, ``f_hz``, ``label``,
    ``branch``, ``campbell_f_hz``, ``type``."""
    t: np.ndarray
    rpm: np.ndarray
    f: np.ndarray
    S: np.ndarray
    resolution_hz: float
    points: tuple


def track_ramp(t, x, rpm_t, campbell: "CampbellData | None", fmax: float | None = None,
               n_peaks: int = 4) -> RampTrack:
    """Spectrogram of ``x (t)`` against the rotary speed, peaks per column matched to the
    branches at the column's mean speed (:func:`match_branch`; speeds outside the Campbell
    range: unmatched). Segments of the largest power of two up to an eighth of the record with
    7/8 overlap (a column every 1/64 of the record or so: the speed moves little between them)."""
    t, x, rpm_t = np.asarray(t, float), np.asarray(x, float), np.asarray(rpm_t, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    nseg = max(16, min(len(x), 2 ** int(np.floor(np.log2(max(len(x) / 8, 16))))))
    f, tc, S = spectrogram(x, fs, nperseg=nseg, noverlap=(7 * nseg) // 8)
    n = int(round(fs / (f[1] - f[0])))
    res = float(f[1] - f[0])
    tc = tc + t[0]
    rpm_c = np.array([np.mean(rpm_t[(t >= tk - n / (2 * fs)) & (t <= tk + n / (2 * fs))]) for tk in tc])
    points = []
    for j in range(len(tc)):
        pk = find_peaks(f, S[:, j], n_peaks=n_peaks, fmin=f[1], fmax=fmax)
        groups = []
        if campbell is not None and campbell.speeds_rpm[0] <= rpm_c[j] <= campbell.speeds_rpm[-1]:
            groups = _groups(campbell.at(float(rpm_c[j])))
        for fp, _ in pk:
            label, g, _tol = match_branch(fp, groups, res)
            hit = label == "mode"
            points.append(dict(t=float(tc[j]), rpm=float(rpm_c[j]), f_hz=fp, label=label or "unmatched",
                               branch=g["branch"] if hit else -1, campbell_f_hz=g["f_hz"] if hit else None,
                               type=g["type"] if hit else ""))
    return RampTrack(tc, rpm_c, f, S, res, tuple(points))


def analyse(signals: dict, rpm: float, campbell: CampbellData | None, *, t_start: float = 0.0,
            n_peaks: int = 6, fmax: float | None = None,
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
        out.append(Spectrum(name, unit, f, p, tuple(label_peaks(name, pk, branches, float(f[1] - f[0]), rpm)),
                            float(t[0]), float(t[-1]), fs))
    return out
