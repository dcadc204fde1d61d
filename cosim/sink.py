"""The MCAP sink of a run: writes the samples of :func:`drillstring.cosim.system.step_loop` to a log.

Topics at the scenario's output intervals (``/bit``, ``/surface``, ``/hook``, ``/profile`` with
``/string/modal`` and, once, the FMU's ``profile.npz`` as an attachment), the
events as they happen (stick phases and bit bounce from :class:`EventDetector`, what the FMUs
logged, solver trouble, interruption, start and end), ``/campbell`` at the start when the run
has a Campbell result and, at the end, the Welch spectra of the run matched to it (``/spectra``),
computed once from the signals the sink holds (no read-back of the log).
"""
from __future__ import annotations

import numpy as np

from drillstring.cosim.compare import Analysis, analyse_run
from drillstring.cosim.mcap_log import McapLog
from drillstring.cosim.scenario import Scenario
from drillstring.cosim.system import Sample, System


class EventDetector:
    """Stick phases (bit speed below ``stick_fraction`` of the set-point, released at twice
    that) and bit bounce (WOB <= 0 while the WOB set-point is positive)."""

    def __init__(self, stick_fraction: float = 0.05):
        self.frac, self.stuck, self.off = stick_fraction, False, False

    def update(self, t: float, omega_bit: float, omega_set: float, wob: float, wob_set: float):
        """Return a list of ``(kind, level, text)`` for the transitions at time ``t``."""
        out = []
        thr = self.frac * max(abs(omega_set), 1e-3)
        if not self.stuck and abs(omega_bit) < thr:
            self.stuck = True
            out.append(("stick_start", 3, f"bit stuck at t = {t:.3f} s (omega_bit = "
                                          f"{omega_bit:.3g} rad/s)"))
        elif self.stuck and abs(omega_bit) > 2 * thr:
            self.stuck = False
            out.append(("stick_end", 2, f"bit released at t = {t:.3f} s"))
        if wob_set > 0 and not self.off and wob <= 0:
            self.off = True
            out.append(("bit_bounce", 3, f"bit off bottom (WOB = {wob:.3g} N) at t = {t:.3f} s"))
        elif self.off and wob > 0:
            self.off = False
        return out


class McapSink:
    """Writes a run's samples to ``out`` (.mcap); :meth:`close` ends the log.

    ``campbell`` (a :class:`drillstring.cosim.spectra.CampbellData` or None), ``compare_from``
    (start of the spectral window [s], default half the run), ``case_name``, ``start_ns``,
    ``compression``, ``controller``: as :func:`drillstring.cosim.run.run_cosim`.
    """

    def __init__(self, out, system: System, scenario: Scenario, *, case_name: str = "", start_ns=None,
                 compression: str = "zstd", campbell=None, compare_from: float | None = None,
                 controller: str = "python"):
        sc, fmu = scenario, system.fmu
        self.system, self.scenario, self.campbell = system, sc, campbell
        # None: the window default of analyse_run (half the record), the same as `drillstring compare`
        self.t_spectra = None if compare_from is None else sc.start_time + compare_from
        self.every, self.every_p = sc.every(sc.output.interval), sc.every(sc.output.profile_interval)
        self.topics = set(sc.output.topics)
        self.detector = EventDetector()
        s = system.slot
        self.i = {n: s("drillstring", n) for n in fmu.outputs}
        self.i_om_set, self.i_wob_set = s("scenario", "omega_set"), s("scenario", "wob_set")
        self.i_tm = s("controller", "torque_motor") if system.drive != "speed" else None
        spec = system.spec
        if spec is not None:
            self.prof_idx = [np.array([self.i[n] for n in names], int) for names in
                             (spec.lateral, spec.contact_force, spec.axial_force, spec.torque)]
            self.zeros_p = np.zeros(len(spec.md))
            self.q_idx = np.array([self.i[n] for n in spec.q], int)
            self.qd_idx = np.array([self.i[n] for n in spec.qd], int)
        self.held = {"bit": [], "surface": [], "lateral": [], "profile_time": []}  # for the spectra
        t0 = sc.start_time
        self.log = log = McapLog(out, start_ns=start_ns, compression=compression)
        drive = system.drive
        log.metadata("run", {"case": case_name, "scenario": sc.name, "fmu": fmu.path.name,
                             "step": repr(sc.step), "duration": repr(sc.duration), "drive": drive,
                             "controller": controller if drive != "speed" else ""})
        log.message("/run/info", t0, case_name=case_name, scenario=sc.name, fmu=fmu.path.name,
                    step=sc.step, duration=sc.duration, start_unix_ns=log.start_ns,
                    schema_version="drillstring.v1", drive=drive)
        if spec is not None and "profile" in self.topics:
            log.nodes(spec.md, spec.clearance, sim_time=t0)
            npz = fmu.resources / "profile.npz"
            if len(spec.q) and npz.is_file():  # the shapes that rebuild the string from /string/modal
                log.attachment("profile.npz", npz.read_bytes(), sim_time=t0)
        if campbell is not None:
            write_campbell(log, campbell, t0)

    def start(self, t0: float) -> None:
        fmu = self.system.fmu
        self.log.event(t0, "run_start", f"run {self.scenario.name!r} on {fmu.path.name}, drive {self.system.drive}",
                       name="master")

    def write(self, sample: Sample) -> None:
        """Log one sample: its topics when ``k`` is on an output interval (or the last step), its
        detector events and the FMU messages; a failure sample logs its failure event only."""
        log, t, sig, k = self.log, sample.t, sample.sig, sample.k
        if sample.failed:
            log.event(t, "solver_trouble", sample.failed, level=4, name=sample.unit)
        else:
            last = k == self.scenario.n_steps
            g = lambda n: sig[self.i[n]]  # noqa: E731
            topics = self.topics
            if k % self.every == 0 or last:
                bit = (g("omega_bit"), g("tob"), g("wob"), g("bit_lateral"), g("bit_axial"), g("ssi"))
                surface = (g("omega_surface"), sig[self.i_om_set], g("torque_surface"),
                           sig[self.i_tm] if self.i_tm is not None else 0.0)
                if "bit" in topics:
                    log.scalars("/bit", t, bit)
                if "surface" in topics:
                    log.scalars("/surface", t, surface)
                if "hook" in topics:
                    log.scalars("/hook", t, (g("hook_load"), sig[self.i_wob_set], g("contact_force_max")))
                if "events" in topics:
                    for kind, level, text in self.detector.update(t, g("omega_bit"), sig[self.i_om_set],
                                                                  g("wob"), sig[self.i_wob_set]):
                        log.event(t, kind, text, level=level, name="detector")
                if self.campbell is not None:  # what the spectra read, as logged
                    if "bit" in topics:
                        self.held["bit"].append((t, bit[0], bit[2], bit[3]))
                    if "surface" in topics:
                        self.held["surface"].append((t, surface[0], surface[2]))
            spec = self.system.spec
            if spec is not None and "profile" in topics and (k % self.every_p == 0 or last):
                vals = [sig[idx] if len(idx) else self.zeros_p for idx in self.prof_idx]
                log.profile(t, *vals)
                if len(self.q_idx):
                    log.modal(t, sig[self.q_idx], sig[self.qd_idx])
                if self.campbell is not None:
                    self.held["profile_time"].append(t)
                    self.held["lateral"].append(np.array(vals[0]))
        for unit, st, text in sample.messages:  # warnings and errors the FMUs logged
            if st >= 1:
                log.event(t, "solver_trouble" if st >= 2 else "fmu_warning", text,
                          level=3 if st == 1 else 4, name=unit)

    def signals(self) -> dict:
        """The held signals as ``name -> (t [s], x, unit)`` (:func:`drillstring.cosim.compare.signals_from_log`'s form)."""
        out = {}
        if self.held["bit"]:
            b = np.array(self.held["bit"])
            out["bit.omega"], out["bit.wob"], out["bit.lateral"] = ((b[:, 0], b[:, j], u) for j, u in
                                                                    ((1, "rad/s"), (2, "N"), (3, "m")))
        if self.held["surface"]:
            s = np.array(self.held["surface"])
            out["surface.torque"] = (s[:, 0], s[:, 2], "N m")
        if self.held["lateral"] and self.system.spec is not None:
            tp, lat = np.array(self.held["profile_time"]), np.array(self.held["lateral"])
            for j, md in enumerate(self.system.spec.md):
                out[f"lateral@{md:.1f}m"] = (tp, lat[:, j], "m")
        return out

    def close(self, t_end: float, steps: int, interrupted: bool) -> Analysis | None:
        """End events, the spectra (when the run has a Campbell result and steps), close the log.
        Returns the :class:`drillstring.cosim.compare.Analysis` written to ``/spectra`` (or None)."""
        log, spectra = self.log, None
        if interrupted:
            log.event(t_end, "interrupted", f"run interrupted at t = {t_end:.6g} s", level=3, name="master")
        log.event(t_end, "run_end", f"run ended at t = {t_end:.6g} s after {steps} steps", name="master")
        if self.campbell is not None and steps > 0:
            try:
                spectra = self._write_spectra(t_end)
            except ValueError as exc:
                log.event(t_end, "compare_failed", str(exc), level=3, name="master")
        log.close()
        return spectra

    def surface_speed(self):
        """``(t [s], omega [rad/s])`` of the surface as logged (empty without a Campbell result)."""
        s = np.array(self.held["surface"]).reshape(-1, 3)
        return s[:, 0], s[:, 1]

    def _write_spectra(self, t_end: float) -> Analysis:
        analysis = analyse_run(self.signals(), *self.surface_speed(), self.campbell, t_start=self.t_spectra)
        for sp in analysis.spectra:
            peaks = [dict(frequency_hz=p.frequency_hz, psd=p.psd, branch=p.branch,
                          campbell_f_hz=p.campbell_f_hz, type=p.type, rel_error=p.rel_error)
                     for p in sp.peaks]
            self.log.message("/spectra", t_end, signal=sp.signal, unit=sp.unit, frequency_hz=sp.f.tolist(),
                             psd=sp.psd.tolist(), peaks=peaks, rpm=analysis.rpm)
        return analysis


def write_campbell(log: McapLog, campbell, sim_time: float) -> None:
    """Write a :class:`drillstring.cosim.spectra.CampbellData` as a ``/campbell`` message."""
    branches = [dict(branch=b.index, f_hz=b.f_hz.tolist(), alpha=b.alpha.tolist(),
                     type=list(b.type), whirl=list(b.whirl)) for b in campbell.branches]
    log.message("/campbell", sim_time, speeds_rpm=campbell.speeds_rpm.tolist(),
                branches=branches,
                critical_rpm=[float(c["rpm"]) for c in campbell.critical_speeds if "rpm" in c])
