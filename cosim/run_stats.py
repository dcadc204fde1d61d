"""Statistics of one co-simulation run, and the comparison of two models' runs (issue 11 item 3).

:func:`record_run` runs a scenario on a drillstring FMU (the same master as ``drillstring run``:
:func:`drillstring.cosim.system.build_system` and :func:`~drillstring.cosim.system.step_loop`,
no log) and keeps the FMU outputs at every communication point; :func:`run_statistics` reduces
them over the window ``t >= t_from``; :func:`compare_statistics` sets a model's statistics
against a reference's (the reduced FMU against the full-order one) with the targets of
:data:`TARGETS`.

Statistics (over the window; the names of the FMU outputs are those of docs/fmu-variables.md):

=======================  =====  =================================================================
name                     unit   meaning
=======================  =====  =================================================================
``omega_bit_mean/std``   rad/s  mean and standard deviation of the bit speed ``omega_bit``
``stick_fraction``       -      fraction of the window with the bit stuck (below 5 % of the
                                set-point, released at 10 %: :class:`~drillstring.cosim.sink.EventDetector`)
``ssi``                  -      stick-slip index ``(max - min) / (2 mean)`` of ``omega_bit``
``torque_mean/std``      N m    surface torque ``torque_surface``
``wob_mean/std``         N      weight on bit ``wob``
``hook_load_mean/std``   N      hook load ``hook_load``
``contact_force_mean``   N      mean over time of the largest wall contact force ``contact_force_max``
``contact_force_p99``    N      its 99th percentile over time
``contact_force_max``    N      its maximum
``n_contacts_mean``      -      mean number of nodes in wall contact ``n_contacts``
``lateral_max``          m      largest lateral (radial) bit displacement ``bit_lateral``
``lateral_peaks_hz``     Hz     the dominant peaks (largest first, up to 3) of the Welch spectrum
                                of ``bit_lateral`` (:func:`drillstring.cosim.spectra.find_peaks`)
``stick_slip``           -      regime: 1 when the bit sticks in the window (``stick_fraction > 0``)
``whirl``                -      regime: 1 when ``lateral_max`` exceeds the whirl threshold (1.25 x
                                the radial clearance at the bit, as the operating maps)
=======================  =====  =================================================================

The regimes are those of the operating maps (``drillstring sweep``, sweep/metrics.py), so a
comparison says what a map would show.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from drillstring.cosim.scenario import Scenario
from drillstring.cosim.sink import EventDetector
from drillstring.cosim.spectra import find_peaks, welch
from drillstring.cosim.system import build_system, step_loop

#: FMU outputs recorded by :func:`record_run`
OUTPUTS = ("omega_bit", "omega_surface", "torque_surface", "wob", "hook_load", "bit_lateral",
           "contact_force_max", "n_contacts", "ssi")
#: a bit lateral displacement beyond this factor times the radial clearance at the bit is whirl
#: (the operating maps' threshold, sweep/engine.py)
WHIRL_FACTOR = 1.25

#: statistic -> (unit, meaning); the order of the printed tables
STATS: dict[str, tuple[str, str]] = {
    "omega_bit_mean": ("rad/s", "mean bit speed"),
    "omega_bit_std": ("rad/s", "standard deviation of the bit speed"),
    "stick_fraction": ("1", "fraction of the window with the bit stuck"),
    "ssi": ("1", "stick-slip index (max - min)/(2 mean) of the bit speed"),
    "torque_mean": ("N*m", "mean surface torque"),
    "torque_std": ("N*m", "standard deviation of the surface torque"),
    "wob_mean": ("N", "mean weight on bit"),
    "wob_std": ("N", "standard deviation of the weight on bit"),
    "hook_load_mean": ("N", "mean hook load"),
    "hook_load_std": ("N", "standard deviation of the hook load"),
    "contact_force_mean": ("N", "mean of the largest wall contact force"),
    "contact_force_p99": ("N", "99th percentile of the largest wall contact force"),
    "contact_force_max": ("N", "maximum of the largest wall contact force"),
    "n_contacts_mean": ("1", "mean number of nodes in wall contact"),
    "lateral_max": ("m", "largest lateral bit displacement"),
    "stick_slip": ("1", "1: the bit sticks in the window"),
    "whirl": ("1", "1: lateral_max above the whirl threshold"),
}

#: statistic -> (kind, tolerance) of the reduced-against-full targets (issue 11 item 3):
#: ``rel``: ``|a - b| <= tol |b|``; ``scale:NAME``: ``|a - b| <= tol |b[NAME]|`` (a standard
#: deviation against the mean it fluctuates about: a near-steady run has a std near 0, whose
#: relative error means nothing); ``abs``: ``|a - b| <= tol`` (the SSI is already normalised by the
#: mean speed: 0.05 is 5 % of the mean); ``same``: equal (the regime flags).
TARGETS: dict[str, tuple[str, float]] = {
    "omega_bit_mean": ("rel", 0.05),
    "omega_bit_std": ("scale:omega_bit_mean", 0.05),
    "ssi": ("abs", 0.05),
    "torque_mean": ("rel", 0.05),
    "torque_std": ("scale:torque_mean", 0.05),
    "contact_force_p99": ("rel", 0.30),
    "stick_slip": ("same", 0.0),
    "whirl": ("same", 0.0),
}


@dataclass(frozen=True, eq=False)
class RunRecord:
    """The FMU outputs of a run at every communication point: ``t`` (n,) [s], ``y[name]`` (n,)
    (:data:`OUTPUTS`, SI), ``omega_set``/``wob_set`` (n,) the scenario's set-points, ``stuck``
    (n,) the stick flag of :class:`~drillstring.cosim.sink.EventDetector`; ``error`` the failure
    that ended the run ("" if it reached the end); ``wall_time`` [s]."""

    t: np.ndarray
    y: dict
    omega_set: np.ndarray
    wob_set: np.ndarray
    stuck: np.ndarray
    error: str = ""
    wall_time: float = 0.0
    messages: tuple = field(default=())


def record_run(fmu_path, scenario: Scenario, parameters: dict | None = None) -> RunRecord:
    """Run ``scenario`` on the FMU at ``fmu_path`` (a .fmu or an unzipped folder) and keep its
    outputs (:data:`OUTPUTS`). A unit failure or a diverged run ends the record early with
    ``error`` set; the samples up to it are kept."""
    t0 = time.perf_counter()
    system = build_system(fmu_path, scenario, parameters=parameters)
    sig_names = [n for n in OUTPUTS if ("drillstring", n) in system.slots]
    extra = [n for n in OUTPUTS if n not in sig_names]  # integer outputs (n_contacts): read directly
    order = sig_names + extra
    idx = [system.slot("drillstring", n) for n in sig_names]
    i_bit, i_wob_out = idx[sig_names.index("omega_bit")], idx[sig_names.index("wob")]
    i_om, i_wob = system.slot("scenario", "omega_set"), system.slot("scenario", "wob_set")
    det = EventDetector()
    rows, error, msgs = [], "", []
    try:
        system.start(scenario.start_time, scenario.start_time + scenario.duration)
        for s in step_loop(system, scenario):
            msgs += [m for m in s.messages if m[1] >= 2]
            if s.failed:
                error = s.failed
                break
            sig = s.sig
            det.update(s.t, sig[i_bit], sig[i_om], sig[i_wob_out], sig[i_wob])
            more = system.fmu.get_values(*extra) if extra else ()
            rows.append((s.t, *sig[idx], *more, sig[i_om], sig[i_wob], float(det.stuck)))
    finally:
        system.terminate()
    a = np.array(rows, float).reshape(-1, len(OUTPUTS) + 4)
    return RunRecord(t=a[:, 0], y={n: a[:, 1 + i] for i, n in enumerate(order)},
                     omega_set=a[:, -3], wob_set=a[:, -2], stuck=a[:, -1] > 0.5, error=error,
                     wall_time=time.perf_counter() - t0, messages=tuple(msgs))


def run_statistics(rec: RunRecord, t_from: float, bit_clearance: float) -> dict:
    """:data:`STATS` of ``rec`` over ``t >= t_from`` [s] (plus ``lateral_peaks_hz``, a list);
    ``bit_clearance`` [m] the radial clearance at the bit (whirl threshold
    ``WHIRL_FACTOR * bit_clearance``). Raises ValueError when the window holds fewer than 16
    samples (a run that ended before ``t_from``)."""
    w = rec.t >= t_from - 1e-12
    if np.count_nonzero(w) < 16:
        raise ValueError(f"t_from: got {t_from:g} s; the run ends at {rec.t[-1] if rec.t.size else 0:g} s "
                         f"({rec.error or 'no samples'})")
    y = {k: v[w] for k, v in rec.y.items()}
    om = y["omega_bit"]
    lat, cf = np.abs(y["bit_lateral"]), y["contact_force_max"]
    mean = float(om.mean())
    fs = 1.0 / float(np.median(np.diff(rec.t[w])))
    f, p = welch(y["bit_lateral"], fs)
    out = {
        "omega_bit_mean": mean, "omega_bit_std": float(om.std()),
        "stick_fraction": float(rec.stuck[w].mean()),
        "ssi": float((om.max() - om.min()) / (2 * mean)) if mean > 0 else math.nan,
        "torque_mean": float(y["torque_surface"].mean()), "torque_std": float(y["torque_surface"].std()),
        "wob_mean": float(y["wob"].mean()), "wob_std": float(y["wob"].std()),
        "hook_load_mean": float(y["hook_load"].mean()), "hook_load_std": float(y["hook_load"].std()),
        "contact_force_mean": float(cf.mean()), "contact_force_p99": float(np.percentile(cf, 99)),
        "contact_force_max": float(cf.max()), "n_contacts_mean": float(y["n_contacts"].mean()),
        "lateral_max": float(lat.max()),
    }
    out["stick_slip"] = float(out["stick_fraction"] > 0)
    out["whirl"] = float(out["lateral_max"] > WHIRL_FACTOR * bit_clearance)
    out["lateral_peaks_hz"] = [fp for fp, _ in find_peaks(f, p, 3, fmin=f[1])]
    return out


def compare_statistics(stats: dict, ref: dict) -> dict:
    """``{name: (error, tolerance, ok)}`` of ``stats`` against ``ref`` for every target of
    :data:`TARGETS` (error in the target's own measure: relative, scaled, absolute or 0/1)."""
    out = {}
    for name, (kind, tol) in TARGETS.items():
        a, b = stats[name], ref[name]
        if kind == "rel":
            err = abs(a - b) / abs(b) if b != 0 else (0.0 if a == b else math.inf)
        elif kind.startswith("scale:"):
            s = abs(ref[kind[6:]])
            err = abs(a - b) / s if s > 0 else math.inf
        elif kind == "abs":
            err = abs(a - b)
        else:
            err = float(a != b)
        out[name] = (err, tol, bool(err <= tol))
    return out
