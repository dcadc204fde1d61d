"""The live Rerun sink of a run: the samples of :func:`drillstring.cosim.system.step_loop` streamed
to a viewer while the run goes, with the blueprint and entities of :mod:`drillstring.cosim.view`.

Fed by the orchestrator next to the MCAP sink (``drillstring run ... --live``, option ``sinks`` of
:class:`drillstring.cosim.run.RunOptions`). It logs the time series at most every ``scalar_dt``
of simulated time and a frame of the string (rebuilt from the FMU's modal coordinates and its
``resources/profile.npz``) every ``frame_dt``; the axis ranges are fixed at the start from the
scenario's set-points and the static state, so that start-up spikes do not set the scale. The
measured Campbell diagram needs the whole record: it is in the replay (``drillstring view``).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from drillstring.cosim.scenario import Scenario, setpoints
from drillstring.cosim.system import Sample, System
from drillstring.cosim.view import (PANELS, RPM_PER_RAD_S, Layout, blueprint, eye_of, log_campbell, log_frame,
                                    log_spectrogram, log_static_profiles, log_well, open_stream, shape_charts,
                                    spectrogram_of)
from drillstring.cosim.view_charts import Chart
from drillstring.cosim.view_string import load_shape, magnification, string_state

# (topic, field) of the view's panels -> (unit, variable) of the system's signal vector
SIGNALS = {("/bit", "omega"): ("drillstring", "omega_bit"), ("/bit", "tob"): ("drillstring", "tob"),
           ("/bit", "wob"): ("drillstring", "wob"), ("/bit", "lateral"): ("drillstring", "bit_lateral"),
           ("/bit", "ssi"): ("drillstring", "ssi"), ("/surface", "omega"): ("drillstring", "omega_surface"),
           ("/surface", "omega_set"): ("scenario", "omega_set"),
           ("/surface", "torque"): ("drillstring", "torque_surface"),
           ("/surface", "torque_motor"): ("controller", "torque_motor"),
           ("/hook", "hook_load"): ("drillstring", "hook_load"), ("/hook", "wob_set"): ("scenario", "wob_set"),
           ("/hook", "contact_force_max"): ("drillstring", "contact_force_max")}


class RerunSink:
    """Streams a run to a Rerun viewer: spawned (``port``) or at ``connect`` (an address).

    Parameters
    ----------
    system, scenario : the run's :class:`System` and :class:`Scenario`
    campbell : :class:`drillstring.cosim.spectra.CampbellData` or None (the Campbell panel)
    connect : str or None, ``HOST:PORT`` or a ``rerun+http://`` URL of a running viewer
    port : int, the spawned viewer's port
    recording_id : str, the recording's id (the log's name)
    scalar_dt, frame_dt : float, least simulated time [s] between two logged samples and frames
    rec : a ``rerun.RecordingStream`` already connected (then ``connect``/``port`` are unused)
    """

    def __init__(self, system: System, scenario: Scenario, *, campbell=None, connect: str | None = None,
                 port: int = 9876, recording_id: str | None = None, scalar_dt: float = 0.01,
                 frame_dt: float = 0.1, rec=None):
        import rerun as rr
        sc, fmu = scenario, system.fmu
        self.system, self.scenario = system, sc
        self.every = max(1, int(round(scalar_dt / sc.step)))
        self.every_f = max(1, int(round(frame_dt / sc.step)))
        spec = system.spec
        npz = fmu.resources / "profile.npz"
        self.shape = load_shape(npz) if spec is not None and len(spec.q) and npz.is_file() else None
        self.items = []
        for p, (_, items) in PANELS.items():
            for topic, fld, name, fac, col in items:
                unit, var = SIGNALS[(topic, fld)]
                if (unit, var) in system.slots:
                    self.items.append((f"/series/{p}/{fld if topic != '/bit' or p != 'speed' else 'bit'}",
                                       system.slot(unit, var), fac, name, col))
        lo = Layout(series=self._series_ranges(), panels=tuple(PANELS))
        if self.shape is not None:
            s = self.shape
            lo.magnify, lo.eye = magnification(s), eye_of(s)
            self.q_idx = np.array([system.slot("drillstring", n) for n in spec.q], int)
            self.qd_idx = np.array([system.slot("drillstring", n) for n in spec.qd], int)
            st = string_state(s, np.zeros(s.n_modes), np.zeros(s.n_modes))
            f0 = max(float(st.contact_force.max()), 1e3)
            self.f_scale = 2.0 * f0
            ax = st.axial_force * 1e-3
            span = max(float(np.ptp(ax)), 1.0)
            tq = st.torque * 1e-3
            lo.charts.update(shape_charts(s, {
                "lateral": (0.0, 1.15e3 * float(s.clearance.max())),
                "contact_force": (0.0, 3e-3 * f0),
                "axial_force": (float(ax.min()) - 0.5 * span, float(ax.max()) + 0.5 * span),
                "torque": (min(0.0, float(tq.min())), 2.5 * max(float(np.abs(tq).max()), 1e-3))}))
            n_win = max(2, int(round(2.0 / (self.every_f * sc.step))))
            self.trail = deque(maxlen=n_win)
        self.campbell_chart = None
        if campbell is not None and len(campbell.speeds_rpm):
            fmax = 1.15 * max((float(np.max(b.f_hz)) for b in campbell.branches if len(b.f_hz)), default=1.0)
            x1 = float(min(np.asarray(campbell.speeds_rpm)[-1], max(1.5 * self.rpm_max, 10.0)))
            self.campbell_chart = lo.charts["campbell"] = Chart("/campbell", (0.0, x1), (0.0, fmax),
                                                                "rotary speed [rpm]", "", box=(1.3, 1.0))
        self.layout = lo
        self.held, self.i_lat = [], system.slot("drillstring", "bit_lateral")
        self.fmax = self.campbell_chart.y[1] if self.campbell_chart is not None else 10.0
        self.rec = rec or rr.RecordingStream("drillstring", recording_id=recording_id or sc.name)
        if rec is None:
            open_stream(self.rec, blueprint(lo), connect=connect, port=port)
        else:
            self.rec.send_blueprint(blueprint(lo))
        r = self.rec
        for ent, _, _, name, col in self.items:
            r.log(ent, rr.SeriesLines(names=name, colors=[col], widths=[1.5]), static=True)
        if self.shape is not None:
            log_well(r, self.shape, lo.magnify)
            log_static_profiles(r, self.shape, lo.charts)
        if self.campbell_chart is not None:
            log_campbell(r, campbell, self.campbell_chart)

    def _series_ranges(self) -> dict:
        sc, fmu = self.scenario, self.system.fmu
        t = np.linspace(sc.start_time, sc.start_time + sc.duration, 2001)
        sp = setpoints(sc, t, fmu.start_value("omega_td_set"), fmu.start_value("wob_set"))
        self.rpm_max = float(np.max(np.abs(sp["omega_set"]))) * RPM_PER_RAD_S
        wob = float(np.max(sp["wob_set"])) * 1e-3
        return {"speed": (0.0, 2.5 * max(self.rpm_max, 1.0)), "wob": (0.0, 2.0 * max(wob, 1.0))}

    def start(self, t0: float) -> None:
        """Nothing to do at the start (the static entities are logged in the constructor)."""

    def write(self, sample: Sample) -> None:
        """Log the sample's time series (every ``scalar_dt``) and a frame (every ``frame_dt``)."""
        import rerun as rr
        if sample.failed:
            self.rec.set_time("sim_time", duration=float(sample.t))
            self.rec.log("/events", rr.TextLog(sample.failed, level="ERROR"))
            return
        k, sig, r = sample.k, sample.sig, self.rec
        last = k == self.scenario.n_steps
        if k % self.every and not last:
            return
        r.set_time("sim_time", duration=float(sample.t))
        for ent, i, fac, _, _ in self.items:
            r.log(ent, rr.Scalars(float(sig[i]) * fac))
        self.held.append((sample.t, float(sig[self.i_lat])))
        if k % self.every_f and not last:
            return
        if self.shape is not None:
            q = np.array(sig[self.q_idx])
            self.trail.append(q)
            st = string_state(self.shape, q, sig[self.qd_idx])
            log_frame(r, self.shape, self.layout.magnify, st, np.array(self.trail), self.f_scale, self.layout.charts)
        if self.campbell_chart is not None:
            rpm = float(sig[self.system.slot("drillstring", "omega_surface")]) * RPM_PER_RAD_S
            fmax = self.campbell_chart.y[1]
            r.log(f"{self.campbell_chart.plot}/operating_speed", rr.LineStrips2D(
                [[[rpm, 0.0], [rpm, fmax]]], colors=[(255, 255, 255)], radii=[rr.Radius.ui_points(1.5)],
                draw_order=30.0))
            r.log(f"{self.campbell_chart.plot}/operating_speed/label", rr.Points2D(
                [[rpm, 0.05 * fmax]], labels=[f"{rpm:.0f} rpm"], colors=[(255, 255, 255)],
                radii=[rr.Radius.ui_points(3.0)], show_labels=True, draw_order=31.0))
        for unit, st_, text in sample.messages:
            if st_ >= 1:
                r.log("/events", rr.TextLog(f"[{unit}] {text}", level="WARN" if st_ == 1 else "ERROR"))

    def close(self, t_end: float, steps: int, interrupted: bool) -> None:
        """Log the spectrogram of the bit's lateral displacement (it needs the whole record), the end
        event and flush (the viewer keeps the recording)."""
        import rerun as rr
        h = np.array(self.held).reshape(-1, 2)
        if len(h) > 64 and np.ptp(h[:, 1]) > 0:
            f, ts, S = spectrogram_of(h[:, 0], h[:, 1], self.fmax)
            if S.size and len(ts) > 1:
                log_spectrogram(self.rec, f, ts, S, "bit lateral")
        self.rec.set_time("sim_time", duration=float(t_end))
        self.rec.log("/events", rr.TextLog(f"[run_end] run {'interrupted' if interrupted else 'ended'} at "
                                           f"t = {t_end:.6g} s after {steps} steps", level="INFO"))
        self.rec.flush()
