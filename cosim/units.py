"""Co-simulation units with one step interface: the FMUs (drillstring, controller) through fmpy,
the scenario set-points, and the wiring between them (used by :mod:`drillstring.cosim.run` and :mod:`drillstring.cosim.ssp`).

Interface: ``start(t0, t_stop)``, ``set_inputs(values)``, ``output_values(k)``, ``do_step(t, h)``,
``terminate()``; ``feedthrough`` tells whether outputs depend on the inputs at the same time.
"""
from __future__ import annotations

import ctypes
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drillstring.cosim.controller import ControllerParams, TopDriveController
from drillstring.cosim.scenario import Scenario, setpoints

#: instance name -> message sink of the running FMI 2 units (see ``_fmi2_logger``)
_LOG_SINKS: dict = {}
_LOGGER = None


def _fmi2_logger():
    """The one FMI 2 logger callback of this process.

    fmpy formats the variadic FMI 2 log messages in a native proxy that keeps a single, global
    pointer to the Python logger (``fmpy.logging.addLoggerProxy``); a callback owned by one unit
    would dangle there after the unit is freed and crash the next FMU that logs. So the proxy is
    pointed once at a module-level dispatcher, which routes messages by instance name and falls
    back to fmpy's default printer.
    """
    global _LOGGER
    if _LOGGER is None:
        import ctypes

        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage

        def dispatch(env, instance_name, status, category, message):
            sink = _LOG_SINKS.get(instance_name.decode("utf-8", "replace") if instance_name else "")
            if sink is None:
                printLogMessage(env, instance_name, status, category, message)
            else:
                sink(status, category, message)

        holder = fmi2CallbackFunctions()
        holder.logger = fmi2CallbackLoggerTYPE(dispatch)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(holder))
        except Exception:  # pragma: no cover - proxy library missing: messages stay unformatted
            pass
        _LOGGER = (holder, holder.logger)  # keep both alive for the life of the process
    return _LOGGER[0].logger


class RunError(ValueError):
    """A run that cannot start or an FMU that does not fit (one line, names the variable)."""


#: FMU variable names the master uses (docs/fmu-variables.md); missing outputs read as 0.
FMU_INPUTS = ("omega_td_set", "torque_motor", "wob_set")
FMU_OUTPUTS = ("omega_bit", "omega_surface", "torque_surface", "tob", "wob", "hook_load",
               "bit_lateral", "bit_axial", "contact_force_max", "ssi")


@dataclass(frozen=True)
class Connection:
    """``start_unit.start_var -> end_unit.end_var``."""
    start_unit: str
    start_var: str
    end_unit: str
    end_var: str


def wiring(drive: str) -> tuple[Connection, ...]:
    """Connections of the system for a drive mode (``speed``, ``pi`` or ``soft_torque``)."""
    c = [Connection("scenario", "wob_set", "drillstring", "wob_set")]
    if drive == "speed":
        c.append(Connection("scenario", "omega_set", "drillstring", "omega_td_set"))
    else:
        c += [Connection("scenario", "omega_set", "controller", "omega_set"),
              Connection("drillstring", "omega_surface", "controller", "omega_surface"),
              Connection("drillstring", "torque_surface", "controller", "torque_surface"),
              Connection("scenario", "torque_pulse", "controller", "torque_ff"),
              Connection("controller", "torque_motor", "drillstring", "torque_motor")]
    return tuple(c)


class FmuUnit:
    """An FMI 2.0 or 3.0 Co-Simulation FMU stepped through fmpy.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file (extracted into a temporary directory, removed by :meth:`terminate`), or
        the directory of an FMU already unzipped (used in place, kept).
    inputs, outputs : sequence of str
        Variable names set and read each step (outputs missing in the FMU read as 0).
    parameters : dict
        Start values set before initialisation (``int`` for Integer variables).
    name : str
        Instance name.
    """

    feedthrough = False

    def __init__(self, path, inputs=(), outputs=(), parameters=None, name="drillstring"):
        from fmpy import extract, read_model_description
        self.path, self.name = Path(path), name
        unzipped = self.path.is_dir()
        if not (unzipped or self.path.is_file()):
            raise RunError(f"fmu: got {str(path)!r}; expected an existing .fmu file")
        self.md = read_model_description(str(self.path), validate=False)
        if self.md.coSimulation is None:
            raise RunError(f"fmu: {self.path.name} has no Co-Simulation interface")
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.variables = {v.name: v for v in self.md.modelVariables}
        for n in inputs:
            if n not in self.variables or self.variables[n].causality != "input":
                raise RunError(f"fmu input: got {n!r}; expected an input of {self.path.name}")
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)
        self.parameters = dict(parameters or {})
        for n in self.parameters:
            if n not in self.variables:
                raise RunError(f"fmu parameter: got {n!r}; expected a variable of "
                               f"{self.path.name}")
        self.messages: list[tuple[int, str]] = []  # (status, text) from the FMU logger
        self._owns_dir = not unzipped
        self._unzipdir = str(self.path) if unzipped else extract(str(self.path))
        self.resources = Path(self._unzipdir) / "resources"
        self._fmu = None

    def start_value(self, name: str, default: float = 0.0) -> float:
        """Start value of a variable from the model description (``default`` when absent)."""
        v = self.variables.get(name)
        return float(v.start) if v is not None and v.start not in (None, "") else default

    def _logger(self, *args) -> None:
        status, message = args[-3], args[-1]
        self.messages.append((int(status), message.decode("utf-8", "replace") if message else ""))

    def start(self, t0: float, t_stop: float) -> None:
        """Instantiate, set parameters and initialise at ``t0``."""
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave
        kw = dict(guid=self.md.guid, unzipDirectory=self._unzipdir, instanceName=self.name,
                  modelIdentifier=self.md.coSimulation.modelIdentifier)
        if self.fmi3:
            self._fmu = FMU3Slave(**kw)
            self._fmu.instantiate(logMessage=lambda env, st, cat, msg: self._logger(st, cat, msg))
        else:
            from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackAllocateMemoryTYPE, \
                fmi2CallbackFreeMemoryTYPE, calloc, free
            cb = fmi2CallbackFunctions()
            cb.logger = _fmi2_logger()
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            _LOG_SINKS[self.name] = self._logger
            self._callbacks = cb
            self._fmu = FMU2Slave(**kw)
            self._fmu.instantiate(callbacks=cb)
            self._fmu.setupExperiment(startTime=t0, stopTime=t_stop)
        self._set_parameters()
        if self.fmi3:
            self._fmu.enterInitializationMode(startTime=t0, stopTime=t_stop)
        else:
            self._fmu.enterInitializationMode()
        self._fmu.exitInitializationMode()
        self._prepare_io()

    def _set_parameters(self) -> None:
        for n, value in self.parameters.items():
            v = self.variables[n]
            if v.type in ("Integer", "Int32", "Enumeration"):
                (self._fmu.setInt32 if self.fmi3 else self._fmu.setInteger)(
                    [v.valueReference], [int(value)])
            else:
                (self._fmu.setFloat64 if self.fmi3 else self._fmu.setReal)(
                    [v.valueReference], [float(value)])

    def _prepare_io(self) -> None:
        vr_t = ctypes.c_uint32
        self._in_vr = (vr_t * len(self.inputs))(*[self.variables[n].valueReference
                                                  for n in self.inputs])
        self._in_val = (ctypes.c_double * len(self.inputs))()
        present = [n for n in self.outputs if n in self.variables
                   and self.variables[n].type in ("Real", "Float64")]
        self._out_pos = np.array([self.outputs.index(n) for n in present], int)
        self._out_vr = (vr_t * len(present))(*[self.variables[n].valueReference for n in present])
        self._out_val = (ctypes.c_double * len(present))()
        self._out_np = np.frombuffer(self._out_val, dtype=np.float64)
        self._result = np.zeros(len(self.outputs))
        f = self._fmu
        if self.fmi3:
            self._get = lambda: f.fmi3GetFloat64(f.component, self._out_vr, len(self._out_vr),
                                                 self._out_val, len(self._out_vr))
            self._set = lambda: f.fmi3SetFloat64(f.component, self._in_vr, len(self._in_vr),
                                                 self._in_val, len(self._in_vr))
        else:
            self._get = lambda: f.fmi2GetReal(f.component, self._out_vr, len(self._out_vr),
                                              self._out_val)
            self._set = lambda: f.fmi2SetReal(f.component, self._in_vr, len(self._in_vr),
                                              self._in_val)

    def set_inputs(self, values) -> None:
        """Set the FMU inputs (same order as ``inputs``)."""
        if len(self._in_vr):
            self._in_val[:] = [float(v) for v in values]
            self._set()

    def output_values(self, k: int = 0) -> np.ndarray:
        """Outputs at the current communication point (order of ``outputs``)."""
        if len(self._out_vr):
            self._get()
            self._result[self._out_pos] = self._out_np
        return self._result.copy()

    def do_step(self, t: float, h: float) -> None:
        """``doStep(t, h)``; raises fmpy's ``FMICallException`` when the FMU fails."""
        self._fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def terminate(self) -> None:
        """Terminate, free the instance and remove the files it extracted (idempotent)."""
        if self._fmu is not None:
            try:
                self._fmu.terminate()
            except Exception:
                pass
            self._fmu.freeInstance()
            self._fmu = None
            if _LOG_SINKS.get(self.name) == self._logger:
                del _LOG_SINKS[self.name]
        if self._owns_dir:
            shutil.rmtree(self._unzipdir, ignore_errors=True)


class ScenarioUnit:
    """Set-points of a scenario, tabulated at every communication point ``t_k``."""

    name = "scenario"
    inputs = ()
    outputs = ("omega_set", "wob_set", "torque_pulse")
    feedthrough = True

    def __init__(self, sc: Scenario, omega0: float, wob0: float):
        t = sc.start_time + np.arange(sc.n_steps + 1) * sc.step
        sp = setpoints(sc, t, omega0, wob0)
        self.table = np.column_stack([sp[n] for n in self.outputs])

    def start(self, t0, t_stop): pass
    def set_inputs(self, values): pass
    def output_values(self, k: int = 0) -> np.ndarray: return self.table[k]
    def do_step(self, t, h): pass
    def terminate(self): pass


def controller_unit(sc: Scenario, torque0: float, controller: str = "python",
                    controller_fmu=None, *, fmi_version: int = 2, cache_dir=None):
    """The top-drive controller unit of a ``pi`` / ``soft_torque`` scenario.

    ``controller="python"``: :class:`drillstring.cosim.controller.TopDriveController`; ``"fmu"``: the
    native controller FMU (``controller_fmu``, or built once into ``cache_dir``) stepped as an
    :class:`FmuUnit` named ``controller`` with the same parameters. ``torque0`` [N m] is the
    start value ``I(t0) = T_bar(t0)``; :func:`run_cosim` replaces it by the string's measured
    torque at ``t0`` (:func:`set_start_torque`) before the unit starts.

    Raises
    ------
    RunError
        ``controller`` is neither ``"python"`` nor ``"fmu"``.
    """
    d = sc.drive
    params = ControllerParams(d.mode, d.kp, d.ki, d.k_torque, d.tau_torque, d.torque_limit)
    if controller == "python":
        return TopDriveController(params, torque0)
    if controller != "fmu":
        raise RunError(f"controller: got {controller!r}; expected 'python' or 'fmu'")
    from drillstring.cosim.controller_fmu import cached_controller_fmu, fmu_parameters
    path = controller_fmu or cached_controller_fmu(cache_dir or ".fmu-cache", fmi_version)
    return FmuUnit(path, inputs=TopDriveController.inputs, outputs=TopDriveController.outputs,
                   parameters=fmu_parameters(params, torque0), name="controller")


def set_start_torque(unit, torque0: float) -> None:
    """Set the controller's ``I(t0) = T_bar(t0)`` [N m] before its ``start`` (Python unit or
    controller FMU parameter ``torque_init``)."""
    if isinstance(unit, FmuUnit):
        unit.parameters["torque_init"] = torque0
    else:
        unit.reset(torque0)
