"""``drillstring view FILE.mcap [--save FILE.rrd] [--web]``: the run in Rerun (rerun-sdk 0.41).

The recording (application id ``drillstring``) uses one timeline, ``sim_time`` (a duration,
simulated seconds). Entities:

``/bit/{omega,tob,wob,lateral,ssi}``, ``/surface/{omega,omega_set,torque,torque_motor}``,
``/hook/{hook_load,wob_set,contact_force_max}``
    ``Scalars`` at every logged sample (SI units, as in the MCAP log).
``/profile/lateral``, ``/profile/contact_force``
    ``BarChart`` of the value at each profile node with the node MDs [m] as abscissa, at the
    profile samples (at most ``max_frames`` of them): the bar chart view shows the profile along
    MD at the time cursor.
``/spectrogram``
    static ``Tensor`` (frequency x time) of log10 PSD of the most energetic lateral signal, with
    ``/spectrogram/axes`` (``TextDocument``) giving the frequency and time ranges.
``/campbell/branch_<i>``
    static ``LineStrips2D`` of each Campbell branch (x = rpm, y = Hz), coloured by type
    (F red, T orange, L cyan); ``/campbell/operating_speed`` a vertical line at the run's surface
    speed [rpm], time-varying. ``/campbell`` carries a ``Transform3D`` scale (1, -s, 1) so that
    frequency points up and the diagram is not squashed (the data stay in rpm and Hz).
``/events``
    ``TextLog`` of the run events (level from the event severity).

The default blueprint arranges time series, profiles, spectrogram, Campbell diagram and events.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drillstring.cosim.mcap_read import RunLog, read_log
from drillstring.model.units import RAD_PER_S_PER_RPM

SCALARS = {"/bit": ("omega", "tob", "wob", "lateral", "ssi"),
           "/surface": ("omega", "omega_set", "torque", "torque_motor"),
           "/hook": ("hook_load", "wob_set", "contact_force_max")}
TYPE_COLOURS = {"F": (220, 50, 50), "T": (240, 150, 30), "L": (40, 190, 220)}
_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}


def blueprint():
    """The default Rerun blueprint of a run."""
    import rerun.blueprint as rrb
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/bit", name="bit"),
                rrb.TimeSeriesView(origin="/surface", name="surface"),
                rrb.TimeSeriesView(origin="/hook", name="hook"),
            ),
            rrb.Horizontal(
                rrb.BarChartView(origin="/profile/lateral", name="lateral displacement vs MD [m]"),
                rrb.BarChartView(origin="/profile/contact_force",
                                 name="contact force vs MD [N]"),
            ),
            rrb.Horizontal(
                rrb.TensorView(origin="/spectrogram", name="spectrogram (log10 PSD)"),
                rrb.Spatial2DView(origin="/campbell", name="Campbell: Hz vs rpm"),
                rrb.TextLogView(origin="/events", name="events"),
            ),
            row_shares=[2, 2, 2],
        ),
        collapse_panels=True,
    )


def _frames(n: int, max_frames: int) -> np.ndarray:
    return np.arange(0, n, max(1, int(math.ceil(n / max_frames)))) if n else np.zeros(0, int)


def log_run(rec, log: RunLog, max_frames: int = 1000) -> None:
    """Log a decoded run into the Rerun recording stream ``rec``."""
    import rerun as rr
    from drillstring.cosim.compare import signals_from_log
    from drillstring.cosim.spectra import spectrogram
    for topic, fields in SCALARS.items():
        s = log.series[topic]
        if not len(s["sim_time"]):
            continue
        for f in fields:
            ent = f"{topic}/{f}"
            rec.log(ent, rr.SeriesLines(names=f), static=True)
            rec.send_columns(ent, indexes=[rr.TimeColumn("sim_time", duration=s["sim_time"])],
                             columns=rr.Scalars.columns(scalars=s[f]))
    if log.nodes is not None and len(log.profile_time):
        md = np.asarray(log.nodes.md, float)
        for k in _frames(len(log.profile_time), max_frames):
            rec.set_time("sim_time", duration=float(log.profile_time[k]))
            for name in ("lateral", "contact_force"):
                rec.log(f"/profile/{name}", rr.BarChart(log.profiles[name][k], abscissa=md))
    sig = signals_from_log(log)
    lat = {k: v for k, v in sig.items() if k.startswith("lateral@") or k == "bit.lateral"}
    pool = {k: v for k, v in (lat or sig).items() if len(v[0]) >= 64 and np.ptp(v[1]) > 0}
    if pool:
        name = max(pool, key=lambda k: float(np.var(pool[k][1])))
        t, x, unit = pool[name]
        fs = 1.0 / float(np.median(np.diff(t)))
        f, ts, S = spectrogram(x, fs)
        rec.log("/spectrogram", rr.Tensor(np.log10(S + 1e-300).astype(np.float32),
                                          dim_names=["frequency", "time"]), static=True)
        rec.log("/spectrogram/axes", rr.TextDocument(
            f"signal {name} [{unit}]: rows f = {f[0]:g}..{f[-1]:g} Hz ({len(f)}), columns "
            f"t = {ts[0] + t[0]:g}..{ts[-1] + t[0]:g} s ({len(ts)})"), static=True)
    if log.campbell is not None and len(log.campbell.speeds_rpm):
        c = log.campbell
        rpm = np.asarray(c.speeds_rpm, float)
        fmax = max((max(b.f_hz) for b in c.branches if len(b.f_hz)), default=1.0)
        span = (rpm[-1] - rpm[0]) or 1.0
        rec.log("/campbell", rr.Transform3D(scale=[1.0, -0.6 * span / max(fmax, 1e-9), 1.0]),
                static=True)
        for b in c.branches:
            col = TYPE_COLOURS.get(b.type[0] if len(b.type) else "", (200, 200, 200))
            rec.log(f"/campbell/branch_{b.branch}",
                    rr.LineStrips2D([np.column_stack([rpm, np.asarray(b.f_hz)])], colors=[col],
                                    labels=[f"{b.branch} {b.type[0] if len(b.type) else ''}"]),
                    static=True)
        s = log.series["/surface"]
        for k in _frames(len(s["sim_time"]), max_frames):
            r = float(s["omega"][k] / RAD_PER_S_PER_RPM)
            rec.set_time("sim_time", duration=float(s["sim_time"][k]))
            rec.log("/campbell/operating_speed",
                    rr.LineStrips2D([[[r, 0.0], [r, 1.05 * fmax]]], colors=[(255, 255, 255)]))
    for e in log.events:
        rec.set_time("sim_time", duration=float(e.sim_time))
        rec.log("/events", rr.TextLog(f"[{e.kind}] {e.message}", level=_LEVELS.get(e.level, "INFO")))


def view(path, save=None, web: bool = False, max_frames: int = 1000):
    """Open a run log in Rerun: save to ``.rrd``, serve the web viewer, or spawn the viewer.

    Returns
    -------
    rerun.RecordingStream
    """
    import rerun as rr
    log = read_log(path)
    rec = rr.RecordingStream("drillstring", recording_id=Path(path).stem)
    bp = blueprint()
    if save is not None:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(save), default_blueprint=bp)
    elif web:
        url = rec.serve_grpc(default_blueprint=bp)
        rr.serve_web_viewer(connect_to=url)
    else:
        rec.spawn(default_blueprint=bp)
    log_run(rec, log, max_frames)
    rec.flush()
    if save is not None:
        rec.disconnect()  # writes the .rrd footer
    return rec
