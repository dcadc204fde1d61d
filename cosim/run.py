"""Co-simulation master: the drillstring FMU, a top-drive controller and scenario set-points.

A run is three pieces: the wiring builder (:func:`drillstring.cosim.system.build_system`), the
step loop without I/O that yields the samples at ``t_k = t0 + k h``
(:func:`drillstring.cosim.system.step_loop`), and the MCAP sink that writes them
(:class:`drillstring.cosim.sink.McapSink`). :func:`run_cosim` strings them together with the
options of a :class:`RunOptions`.

The wiring (:func:`drillstring.cosim.components.wiring`) depends on the drive: ``speed`` (the
scenario's speed set-point goes to the FMU's ``omega_td_set``, FMU ``drive_mode`` 0) or ``pi`` /
``soft_torque`` (the controller closes the loop on ``omega_surface`` and ``torque_surface`` and
commands ``torque_motor``, ``drive_mode`` 1). The controller is the Python unit
:class:`drillstring.cosim.controller.TopDriveController` (``controller="python"``, default) or the
native controller FMU of :mod:`drillstring.cosim.controller_fmu` stepped like the drillstring FMU
(``controller="fmu"``); both compute the same torques. The same wiring is written as SSP by
:mod:`drillstring.cosim.ssp`. The command line (``drillstring run``) is :mod:`drillstring.cli.run`,
the FMU cache :mod:`drillstring.fmu.cache`.

Results stream to MCAP while the run goes; events (stick phases, bit bounce, solver trouble,
interruption) are logged as they happen. Ctrl-C (SIGINT) stops the run at the end of the current
step and closes a valid log.
"""
from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from tqdm import tqdm

from drillstring.cosim.scenario import Scenario
from drillstring.cosim.sink import McapSink
from drillstring.cosim.system import build_system, step_loop
from drillstring.fmu.fmi_unit import FmuUnit, RunError  # noqa: F401  (the master's public names)


@dataclass(frozen=True)
class RunOptions:
    """Options of :func:`run_cosim`.

    parameters : FMU parameters, over those of the scenario (``drive_mode`` is set from the drive).
    profile_md : MDs [m] of the FMU's output nodes (default: from the FMU resources).
    case_name : written to the log's metadata.
    progress : show a tqdm progress bar.
    start_ns : wall-clock start [ns]; log_time = start_ns + sim_time.
    compression : ``"zstd"``, ``"lz4"`` or ``"none"``.
    campbell : a :class:`drillstring.cosim.spectra.CampbellData`: written to ``/campbell`` at the
        start; at the end the Welch spectra of the run (from ``compare_from``, default half the
        duration) are matched to it and written to ``/spectra`` before the log is closed.
    controller : ``"python"`` or ``"fmu"``: the top-drive controller of the ``pi`` /
        ``soft_torque`` drives (same law, same torques).
    controller_fmu : controller FMU to use with ``controller="fmu"`` (default: built once into
        ``<out folder>/.fmu-cache/``, same FMI version as the drillstring FMU).
    sinks : further sinks fed with the same samples as the MCAP sink, as factories
        ``make(system, scenario) -> sink`` (a sink has ``start(t0)``, ``write(sample)`` and
        ``close(t_end, steps, interrupted)``), e.g. the live viewer of
        :class:`drillstring.cosim.rerun_sink.RerunSink`.
    """

    parameters: dict = field(default_factory=dict)
    profile_md: object = None
    case_name: str = ""
    progress: bool = True
    start_ns: int | None = None
    compression: str = "zstd"
    campbell: object = None
    compare_from: float | None = None
    controller: str = "python"
    controller_fmu: object = None
    sinks: tuple = ()


@dataclass(frozen=True)
class RunResult:
    """Outcome of :func:`run_cosim`: log path, steps done, whether it was cut short (``failed``
    holds the failure), timings [s] (``fmu_time``: in the step loop, exchange and doStep;
    ``log_time``: in the sink); with a Campbell result, the ``analysis`` written to ``/spectra``
    (:class:`drillstring.cosim.compare.Analysis`, None if the run was too short), the ``signals`` it
    analysed (``name -> (t, x, unit)``) and the ``surface_speed`` ``(t, omega)`` [s, rad/s]."""
    path: Path
    steps: int
    t_end: float
    interrupted: bool
    failed: str
    wall_time: float
    log_time: float
    fmu_time: float
    analysis: object = None
    signals: dict = field(default_factory=dict)
    surface_speed: tuple = ((), ())


def run_cosim(fmu_path, scenario: Scenario, out, options: RunOptions | None = None, **changes) -> RunResult:
    """Run a scenario on an FMU and stream the results to an MCAP log.

    Parameters
    ----------
    fmu_path : str or Path
        Drillstring FMU (FMI 2 or 3 Co-Simulation) with the variables of
        ``docs/fmu-variables.md`` (inputs ``omega_td_set``, ``torque_motor``, ``wob_set``).
    scenario : Scenario
    out : str or Path
        Output ``.mcap``.
    options : RunOptions, optional
        ``changes``: fields of :class:`RunOptions` given by name, over ``options``.

    Returns
    -------
    RunResult
        ``interrupted`` is True after Ctrl-C, ``failed`` holds the FMU error (the log is valid
        in both cases and holds the event).
    """
    known = {f.name for f in fields(RunOptions)}
    bad = sorted(set(changes) - known)
    if bad:
        raise TypeError(f"run_cosim: unknown option(s) {bad}; expected fields of RunOptions")
    o = replace(options or RunOptions(), **changes)
    sc = scenario
    system = build_system(fmu_path, sc, parameters=o.parameters, profile_md=o.profile_md, controller=o.controller,
                          controller_fmu=o.controller_fmu, cache_dir=Path(out).parent / ".fmu-cache")
    sink = McapSink(out, system, sc, case_name=o.case_name, start_ns=o.start_ns, compression=o.compression,
                    campbell=o.campbell, compare_from=o.compare_from, controller=o.controller)
    extra = []
    try:
        for make in o.sinks:
            extra.append(make(system, sc))
    except BaseException:
        sink.close(sc.start_time, 0, False)
        system.terminate()
        raise
    stop = {"flag": False}
    old_handler = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, lambda signum, frame: stop.update(flag=True))
    except ValueError:  # not in the main thread: Ctrl-C arrives as KeyboardInterrupt
        old_handler = None
    bar = tqdm(total=sc.n_steps, unit="step", desc=sc.name, mininterval=0.5, leave=True) if o.progress else None
    wall0 = time.perf_counter()
    t_log = t_fmu = 0.0
    k, failed, analysis = 0, "", None
    try:
        system.start(sc.start_time, sc.start_time + sc.duration)
        sink.start(sc.start_time)
        for s in extra:
            s.start(sc.start_time)
        loop = step_loop(system, sc, stop=lambda: stop["flag"])
        while True:
            tf = time.perf_counter()
            sample = next(loop, None)
            t_fmu += time.perf_counter() - tf
            if sample is None:
                break
            tl = time.perf_counter()
            sink.write(sample)
            for s in extra:
                s.write(sample)
            t_log += time.perf_counter() - tl
            k = sample.k
            if sample.failed:
                failed = sample.failed
                break
            if bar is not None and k % 100 == 0 and k:
                bar.update(k - bar.n)
    except KeyboardInterrupt:
        stop["flag"] = True
    finally:
        t_end = sc.start_time + k * sc.step
        analysis = sink.close(t_end, k, stop["flag"])
        for s in extra:
            s.close(t_end, k, stop["flag"])
        system.terminate()
        if bar is not None:
            bar.update(k - bar.n)
            bar.close()
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)
    return RunResult(path=Path(out), steps=k, t_end=t_end, interrupted=stop["flag"], failed=failed,
                     wall_time=time.perf_counter() - wall0, log_time=t_log, fmu_time=t_fmu, analysis=analysis,
                     signals=sink.signals() if analysis is not None else {},
                     surface_speed=sink.surface_speed() if analysis is not None else ((), ()))
