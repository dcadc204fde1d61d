"""The one fmpy wrapper of the toolkit: an FMI 2.0 or 3.0 Co-Simulation FMU stepped through fmpy.

:class:`FmuUnit` is the co-simulation unit of :mod:`drillstring.cosim` (drillstring and controller
FMUs) and, through the thin by-name adapter :class:`drillstring.fmu.validation.slave.Slave`, the
handle the tests and benches drive an FMU with. It reads the model description, checks the names
it is given, captures the FMU's log messages (``messages``), and offers both the fast per-step
path of a master (``set_inputs`` / ``output_values`` through preallocated ctypes buffers) and
access by name (``set_values`` / ``get_values``).
"""
from __future__ import annotations

import ctypes
import shutil
from pathlib import Path

import numpy as np

#: instance name -> message sink of the live FMI 2 instances (see ``_fmi2_logger``)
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


class InstantiationError(RunError):
    """The FMU refused to instantiate (fmpy got a null instance); the text ends with the FMU's
    log messages, which say why."""


_INTEGER_TYPES = ("Integer", "Int32", "Enumeration")


class FmuUnit:
    """An FMI 2.0 or 3.0 Co-Simulation FMU stepped through fmpy.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file (extracted into a temporary directory, removed by :meth:`terminate`), or
        the directory of an FMU already unzipped (used in place, kept).
    inputs, outputs : sequence of str
        Variable names set and read each step by :meth:`set_inputs` / :meth:`output_values`
        (outputs missing in the FMU read as 0).
    parameters : dict
        Start values set before initialisation (``int`` for Integer variables).
    name : str
        Instance name.

    Life cycle: :meth:`start` (= :meth:`instantiate` + :meth:`initialize`), steps, :meth:`terminate`.
    ``messages`` collects ``(status, text)`` of every message the instance logs.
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
        self.version = 3 if self.fmi3 else 2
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

    @property
    def fmu(self):
        """The instantiated fmpy slave (``FMU2Slave`` / ``FMU3Slave``), for calls beyond this API."""
        return self._fmu

    def start_value(self, name: str, default: float = 0.0) -> float:
        """Start value of a variable from the model description (``default`` when absent)."""
        v = self.variables.get(name)
        return float(v.start) if v is not None and v.start not in (None, "") else default

    def _logger(self, *args) -> None:
        status, message = args[-3], args[-1]
        self.messages.append((int(status), message.decode("utf-8", "replace") if message else ""))

    def instantiate(self) -> None:
        """Instantiate; raises :class:`InstantiationError` (with the FMU's messages) on refusal."""
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave
        kw = dict(guid=self.md.guid, unzipDirectory=self._unzipdir, instanceName=self.name,
                  modelIdentifier=self.md.coSimulation.modelIdentifier)
        try:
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
        except Exception as err:  # fmpy raises a bare Exception when the instance pointer is null
            if self._fmu is not None and self._fmu.component:
                raise
            self._fmu = None
            said = "; ".join(m for _, m in self.messages) or "no message"
            raise InstantiationError(f"{self.path}: FMI {self.version} instantiate failed ({err}): "
                                     f"{said}") from err

    def initialize(self, t0: float = 0.0, t_stop: float | None = None, **values) -> None:
        """Set ``parameters`` and ``values`` (by name), then enter and exit initialisation at ``t0``."""
        if self.fmi3:
            self._set_parameters({**self.parameters, **values})
            self._fmu.enterInitializationMode(startTime=t0, stopTime=t_stop)
        else:
            self._fmu.setupExperiment(startTime=t0, stopTime=t_stop)
            self._set_parameters({**self.parameters, **values})
            self._fmu.enterInitializationMode()
        self._fmu.exitInitializationMode()
        self._prepare_io()

    def start(self, t0: float, t_stop: float) -> None:
        """Instantiate, set parameters and initialise at ``t0``."""
        self.instantiate()
        self.initialize(t0, t_stop)

    def _set_parameters(self, values: dict) -> None:
        for n, value in values.items():
            v = self.variables[n]
            if v.type in _INTEGER_TYPES:
                (self._fmu.setInt32 if self.fmi3 else self._fmu.setInteger)(
                    [v.valueReference], [int(value)])
            else:
                (self._fmu.setFloat64 if self.fmi3 else self._fmu.setReal)(
                    [v.valueReference], [float(value)])

    def set_values(self, **values) -> None:
        """Set variables by name (any causality the FMU accepts in its current state)."""
        self._set_parameters(values)

    def get_values(self, *names: str) -> np.ndarray:
        """Values of variables by name (Integer variables as floats)."""
        out = np.zeros(len(names))
        f = self._fmu
        ints = [i for i, n in enumerate(names) if self.variables[n].type in _INTEGER_TYPES]
        real = [i for i in range(len(names)) if i not in ints]
        if real:
            refs = [self.variables[names[i]].valueReference for i in real]
            out[real] = f.getFloat64(refs) if self.fmi3 else f.getReal(refs)
        if ints:
            refs = [self.variables[names[i]].valueReference for i in ints]
            out[ints] = f.getInt32(refs) if self.fmi3 else f.getInteger(refs)
        return out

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

    def free(self) -> None:
        """Terminate (when it still can) and free the instance; keeps the extracted files."""
        if self._fmu is not None:
            try:
                self._fmu.terminate()
            except Exception:  # an instance in the Error state refuses terminate: free it anyway
                pass
            self._fmu.freeInstance()
            self._fmu = None
            if _LOG_SINKS.get(self.name) == self._logger:
                del _LOG_SINKS[self.name]

    def terminate(self) -> None:
        """Terminate, free the instance and remove the files it extracted (idempotent)."""
        self.free()
        if self._owns_dir:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
