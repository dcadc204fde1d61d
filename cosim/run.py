"""Co-simulation master: the drillstring FMU, a top-drive controller and scenario set-points.

Units share one step interface (``start``, ``set_inputs``, ``output_values``, ``do_step``,
``terminate``; ``feedthrough`` tells whether outputs depend on the inputs at the same time).
The master uses a fixed communication step ``h``; time is counted by an integer,
``t_k = t0 + k h`` (never accumulated). At each ``t_k``:

1. read the outputs of the units without feedthrough (the FMU: its state at ``t_k``),
2. evaluate the feedthrough units in order (scenario set-points, then the controller),
3. set the FMU inputs, log the signals at ``t_k``, 4. step every unit over ``[t_k, t_k + h]``.

The wiring (:func:`drillstring.cosim.units.wiring`) depends on the drive: ``speed`` (the scenario's speed set-point goes
to the FMU's ``omega_td_set``, FMU ``drive_mode`` 0) or ``pi`` / ``soft_torque`` (the controller
closes the loop on ``omega_surface`` and ``torque_surface`` and commands ``torque_motor``,
``drive_mode`` 1). The controller is the Python unit :class:`drillstring.cosim.controller.TopDriveController`
(``controller="python"``, default) or the native controller FMU of :mod:`drillstring.cosim.controller_fmu`
stepped like the drillstring FMU (``controller="fmu"``); both compute the same torques. The same
wiring is written as SSP by :mod:`drillstring.cosim.ssp`. The command line (``drillstring run``) is
:mod:`drillstring.cli.run`, the FMU cache :mod:`drillstring.fmu.cache`.

Results stream to MCAP (:mod:`drillstring.cosim.mcap_log`) while the run goes; events (stick phases, bit
bounce, solver trouble, interruption) are logged as they happen. Ctrl-C (SIGINT) stops the run
at the end of the current step and closes a valid log.
"""
from __future__ import annotations

import json
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drillstring.cosim.mcap_log import McapLog
from drillstring.cosim.scenario import Scenario
from drillstring.cosim.units import (  # noqa: F401  (FmuUnit, RunError: re-exported as the master's public names)
    FMU_INPUTS, FMU_OUTPUTS, FmuUnit, RunError, ScenarioUnit, controller_unit, set_start_torque, wiring)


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


@dataclass(frozen=True)
class ProfileSpec:
    """Where the per-node profiles come from: output-node MDs and the FMU variables."""
    md: np.ndarray
    lateral: tuple[str, ...]
    contact_force: tuple[str, ...]
    axial_force: tuple[str, ...] = ()
    torque: tuple[str, ...] = ()
    clearance: np.ndarray | None = None


def profile_spec(fmu: FmuUnit, md=None) -> ProfileSpec | None:
    """Profile layout of an FMU: ``lateral_k``/``contact_force_k`` (and ``axial_force_k``,
    ``torque_k`` when present); node MDs from ``md``, else ``resources/profile.npz`` (``md``
    indexed by ``out_nodes``, as written by :mod:`drillstring.fmu.export`), else ``resources/*.json``
    (key ``output_md``), else the node numbers 1..n_out."""
    lat, k = [], 1
    while f"lateral_{k}" in fmu.variables:
        lat.append(f"lateral_{k}")
        k += 1
    if not lat:
        return None
    n = len(lat)
    names = lambda p: tuple(f"{p}_{i}" for i in range(1, n + 1)
                            if f"{p}_{i}" in fmu.variables)
    clearance = None
    npz = fmu.resources / "profile.npz"
    if md is None and npz.is_file():
        with np.load(npz) as data:  # fmu.export: mesh md, clearance and the output node indices
            if {"md", "out_nodes"} <= set(data.files) and data["out_nodes"].size == n:
                idx = np.asarray(data["out_nodes"], int)
                md = np.asarray(data["md"], float)[idx]
                if "clearance" in data.files:
                    clearance = np.asarray(data["clearance"], float)[idx]
    if md is None:
        for js in sorted(fmu.resources.glob("*.json")):
            try:
                data = json.loads(js.read_text())
            except (ValueError, OSError):
                continue
            for key in ("output_md", "output_nodes_md", "out_md"):
                if isinstance(data, dict) and len(data.get(key, [])) == n:
                    md = data[key]
                    clearance = data.get("output_clearance")
                    break
            if md is not None:
                break
    md = np.arange(1.0, n + 1) if md is None else np.asarray(md, float)
    if len(md) != n:
        raise RunError(f"profile md: got {len(md)} values; expected {n} (the FMU's output nodes)")
    return ProfileSpec(md=md, lateral=tuple(lat), contact_force=names("contact_force"),
                       axial_force=names("axial_force"), torque=names("torque"),
                       clearance=None if clearance is None else np.asarray(clearance, float))


@dataclass(frozen=True)
class RunResult:
    """Outcome of :func:`run_cosim`: log path, steps done, whether it was cut short, timings."""
    path: Path
    steps: int
    t_end: float
    interrupted: bool
    failed: str
    wall_time: float
    log_time: float
    fmu_time: float
    extras: dict = field(default_factory=dict)


def run_cosim(fmu_path, scenario: Scenario, out, *, parameters=None, profile_md=None,
              case_name: str = "", progress: bool = True, start_ns: int | None = None,
              compression: str = "zstd", campbell=None, compare_from: float | None = None,
              controller: str = "python", controller_fmu=None) -> RunResult:
    """Run a scenario on an FMU and stream the results to an MCAP log.

    Parameters
    ----------
    fmu_path : str or Path
        Drillstring FMU (FMI 2 or 3 Co-Simulation) with the variables of
        ``docs/fmu-variables.md`` (inputs ``omega_td_set``, ``torque_motor``, ``wob_set``).
    scenario : Scenario
    out : str or Path
        Output ``.mcap``.
    parameters : dict, optional
        FMU parameters, over those of the scenario (``drive_mode`` is set from the drive).
    profile_md : array, optional
        MDs [m] of the FMU's output nodes (default: from the FMU resources).
    case_name : str
    progress : bool
        Show a tqdm progress bar.
    start_ns : int, optional
        Wall-clock start [ns]; log_time = start_ns + sim_time.
    compression : {"zstd", "lz4", "none"}
    campbell : CampbellData, optional
        Campbell result: written to ``/campbell`` at the start, and at the end the Welch
        spectra of the run (from ``compare_from``, default half the duration) are matched to
        it and written to ``/spectra`` before the log is closed.
    controller : {"python", "fmu"}
        Top-drive controller of the ``pi`` / ``soft_torque`` drives: the Python unit or the
        native controller FMU (same law, same torques).
    controller_fmu : str or Path, optional
        Controller FMU to use with ``controller="fmu"`` (default: built once into
        ``<out folder>/.fmu-cache/``, same FMI version as the drillstring FMU).

    Returns
    -------
    RunResult
        ``interrupted`` is True after Ctrl-C, ``failed`` holds the FMU error (the log is valid
        in both cases and holds the event).
    """
    sc, drive = scenario, scenario.drive.mode
    params = {**sc.parameters, **(parameters or {})}
    fmu = FmuUnit(fmu_path, inputs=[n for n in FMU_INPUTS], outputs=FMU_OUTPUTS,
                  parameters=params, name="drillstring")
    if "drive_mode" in fmu.variables:
        fmu.parameters["drive_mode"] = 0 if drive == "speed" else 1
    elif drive != "speed":
        raise RunError(f"drive.mode: got {drive!r}; expected 'speed' ({fmu.path.name} has no "
                       f"drive_mode parameter)")
    spec = profile_spec(fmu, profile_md)
    prof_vars = () if spec is None else spec.lateral + spec.contact_force + spec.axial_force \
        + spec.torque
    fmu.outputs = FMU_OUTPUTS + prof_vars
    scen = ScenarioUnit(sc, fmu.start_value("omega_td_set"), fmu.start_value("wob_set"))
    units = [fmu, scen]
    torque0 = fmu.start_value("torque_motor")  # replaced by the measured torque at t0
    if drive != "speed":
        units.append(controller_unit(sc, torque0, controller, controller_fmu,
                                     fmi_version=3 if fmu.fmi3 else 2,
                                     cache_dir=Path(out).parent / ".fmu-cache"))
    # signal table: every unit output has a slot
    slots, pos = {}, 0
    for u in units:
        for n in u.outputs:
            slots[(u.name, n)] = pos
            pos += 1
    sig = np.zeros(pos)
    conns = wiring(drive)
    in_src = {}
    for u in units:
        src = []
        for n in u.inputs:
            c = [c for c in conns if c.end_unit == u.name and c.end_var == n]
            src.append(slots[(c[0].start_unit, c[0].start_var)] if c else -1)
        in_src[u.name] = np.array(src, int)
    defaults = {u.name: np.array([fmu.start_value(n) if u is fmu else 0.0 for n in u.inputs])
                for u in units}

    def inputs_of(u):
        idx = in_src[u.name]
        return np.where(idx >= 0, sig[np.maximum(idx, 0)], defaults[u.name])

    def s(unit, var):
        return slots[(unit, var)]
    i_fmu = {n: s("drillstring", n) for n in fmu.outputs}
    i_om_set, i_wob_set = s("scenario", "omega_set"), s("scenario", "wob_set")
    i_tm = s("controller", "torque_motor") if drive != "speed" else None
    every, every_p = sc.every(sc.output.interval), sc.every(sc.output.profile_interval)
    topics = set(sc.output.topics)
    t0, h, n_steps = sc.start_time, sc.step, sc.n_steps
    log = McapLog(out, start_ns=start_ns, compression=compression)
    log.metadata("run", {"case": case_name, "scenario": sc.name, "fmu": fmu.path.name,
                         "step": repr(h), "duration": repr(sc.duration), "drive": drive,
                         "controller": controller if drive != "speed" else ""})
    log.message("/run/info", t0, case_name=case_name, scenario=sc.name, fmu=fmu.path.name,
                step=h, duration=sc.duration, start_unix_ns=log.start_ns,
                schema_version="drillstring.v1", drive=drive)
    if spec is not None and "profile" in topics:
        log.nodes(spec.md, spec.clearance, sim_time=t0)
    if campbell is not None:
        write_campbell(log, campbell, t0)
    detector = EventDetector()
    stop = {"flag": False}
    old_handler = signal.getsignal(signal.SIGINT)

    def on_sigint(signum, frame):
        stop["flag"] = True

    try:
        signal.signal(signal.SIGINT, on_sigint)
    except ValueError:  # not in the main thread: Ctrl-C arrives as KeyboardInterrupt
        old_handler = None
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_steps, unit="step", desc=sc.name, mininterval=0.5, leave=True)
    wall0 = time.perf_counter()
    t_log = t_fmu = 0.0
    k, failed = 0, ""
    seen = {u.name: 0 for u in units if hasattr(u, "messages")}  # FMU log messages copied so far

    def new_messages(u):
        """The messages ``u`` logged since the last call (none for units without a logger)."""
        if u.name not in seen:
            return []
        m = u.messages[seen[u.name]:]
        seen[u.name] = len(u.messages)
        return m
    if spec is not None:
        prof_idx = [np.array([i_fmu[n] for n in names], int) for names in
                    (spec.lateral, spec.contact_force, spec.axial_force, spec.torque)]
        zeros_p = np.zeros(len(spec.md))
    i_out_fmu = np.array([i_fmu[n] for n in fmu.outputs], int)
    i_out = {u.name: np.array([slots[(u.name, n)] for n in u.outputs], int) for u in units}
    g = lambda n: sig[i_fmu[n]]
    try:
        fmu.start(t0, t0 + sc.duration)
        if drive != "speed":  # bumpless: I(t0) = T_bar(t0) = the string's torque at t0
            set_start_torque(units[2], float(fmu.output_values(0)[
                fmu.outputs.index("torque_surface")]))
        for u in units[1:]:
            u.start(t0, t0 + sc.duration)
        log.event(t0, "run_start", f"run {sc.name!r} on {fmu.path.name}, drive {drive}",
                  name="master")
        while True:
            t = t0 + k * h
            try:
                cur = fmu
                sig[i_out_fmu] = fmu.output_values(k)
                for u in units[1:]:
                    cur = u
                    u.set_inputs(inputs_of(u))
                    sig[i_out[u.name]] = u.output_values(k)
                cur = fmu
                fmu.set_inputs(inputs_of(fmu))
            except Exception as exc:  # FMU error status: stop cleanly, keep the log valid
                failed = _failure("exchange", t, exc, new_messages(cur), cur.name)
                log.event(t, "solver_trouble", failed, level=4, name=cur.name)
                break
            tl = time.perf_counter()
            if k % every == 0 or k == n_steps:
                if "bit" in topics:
                    log.scalars("/bit", t, (g("omega_bit"), g("tob"), g("wob"), g("bit_lateral"),
                                            g("bit_axial"), g("ssi")))
                if "surface" in topics:
                    log.scalars("/surface", t, (g("omega_surface"), sig[i_om_set],
                                                g("torque_surface"),
                                                sig[i_tm] if i_tm is not None else 0.0))
                if "hook" in topics:
                    log.scalars("/hook", t, (g("hook_load"), sig[i_wob_set],
                                             g("contact_force_max")))
                if "events" in topics:
                    for kind, level, text in detector.update(t, g("omega_bit"), sig[i_om_set],
                                                             g("wob"), sig[i_wob_set]):
                        log.event(t, kind, text, level=level, name="detector")
            if spec is not None and "profile" in topics and (k % every_p == 0 or k == n_steps):
                vals = [sig[idx] if len(idx) else zeros_p for idx in prof_idx]
                log.profile(t, *vals)
            for u in units:  # warnings and errors the FMUs logged: events under the unit's name
                for st, text in new_messages(u):
                    if st >= 1:
                        log.event(t, "solver_trouble" if st >= 2 else "fmu_warning", text,
                                  level=3 if st == 1 else 4, name=u.name)
            t_log += time.perf_counter() - tl
            if k == n_steps or stop["flag"]:
                break
            tf = time.perf_counter()
            try:
                for u in units:
                    cur = u
                    u.do_step(t, h)
            except Exception as exc:  # FMU error status: stop cleanly, keep the log valid
                failed = _failure("doStep", t, exc, new_messages(cur), cur.name)
                log.event(t, "solver_trouble", failed, level=4, name=cur.name)
                break
            t_fmu += time.perf_counter() - tf
            k += 1
            if bar is not None and k % 100 == 0:
                bar.update(100)
    except KeyboardInterrupt:
        stop["flag"] = True
    finally:
        t_end = t0 + k * h
        if stop["flag"]:
            log.event(t_end, "interrupted", f"run interrupted at t = {t_end:.6g} s", level=3,
                      name="master")
        log.event(t_end, "run_end", f"run ended at t = {t_end:.6g} s after {k} steps",
                  name="master")
        if campbell is not None and k > 0:
            try:
                write_spectra(log, campbell, t0 + (sc.duration / 2 if compare_from is None
                                                   else compare_from), t_end)
            except ValueError as exc:
                log.event(t_end, "compare_failed", str(exc), level=3, name="master")
        log.close()
        for u in units:
            u.terminate()
        if bar is not None:
            bar.update(k - bar.n)
            bar.close()
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)
    wall = time.perf_counter() - wall0
    return RunResult(path=Path(out), steps=k, t_end=t_end, interrupted=stop["flag"],
                     failed=failed, wall_time=wall, log_time=t_log, fmu_time=t_fmu)


def _failure(where: str, t: float, exc: Exception, messages, unit: str = "drillstring") -> str:
    text = f"{unit} {where} at t = {t:.6g} s failed: {exc}"
    for _, m in messages:
        text += f"; {m}"
    return text


def write_campbell(log: McapLog, campbell, sim_time: float) -> None:
    """Write a :class:`drillstring.cosim.spectra.CampbellData` as a ``/campbell`` message."""
    branches = [dict(branch=b.index, f_hz=b.f_hz.tolist(), alpha=b.alpha.tolist(),
                     type=list(b.type), whirl=list(b.whirl)) for b in campbell.branches]
    log.message("/campbell", sim_time, speeds_rpm=campbell.speeds_rpm.tolist(),
                branches=branches,
                critical_rpm=[float(c["rpm"]) for c in campbell.critical_speeds if "rpm" in c])


def write_spectra(log: McapLog, campbell, t_start: float, t_end: float) -> list:
    """Spectra of the run so far (read back from the flushed log) matched to ``campbell``,
    written to ``/spectra`` at ``t_end``; returns the :class:`drillstring.cosim.spectra.Spectrum` list."""
    from drillstring.cosim.compare import run_rpm, signals_from_log
    from drillstring.cosim.mcap_read import read_log
    from drillstring.cosim.spectra import analyse
    log.flush()
    partial = read_log(log.path)
    rpm = run_rpm(partial, t_start)
    spectra = analyse(signals_from_log(partial), rpm, campbell, t_start=t_start)
    for sp in spectra:
        peaks = [dict(frequency_hz=p.frequency_hz, psd=p.psd, branch=p.branch,
                      campbell_f_hz=p.campbell_f_hz, type=p.type, rel_error=p.rel_error)
                 for p in sp.peaks]
        log.message("/spectra", t_end, signal=sp.signal, unit=sp.unit,
                    frequency_hz=sp.f.tolist(), psd=sp.psd.tolist(), peaks=peaks, rpm=rpm)
    return spectra
