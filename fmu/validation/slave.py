"""Small helpers to drive the drillstring FMU through fmpy's low-level API (tests, bench)."""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


class InstantiationError(RuntimeError):
    """The FMU refused to instantiate (fmpy's ``instantiate`` got a null instance; the FMU's log,
    when captured, says why)."""


@dataclass
class Slave:
    """An instantiated FMU with its value references by name."""

    fmu: object
    version: int
    vr: dict
    types: dict

    def set(self, **values) -> None:
        for name, v in values.items():
            if self.types[name] == "Integer":
                if self.version == 2:
                    self.fmu.setInteger([self.vr[name]], [int(v)])
                else:
                    self.fmu.setInt32([self.vr[name]], [int(v)])
            elif self.version == 2:
                self.fmu.setReal([self.vr[name]], [float(v)])
            else:
                self.fmu.setFloat64([self.vr[name]], [float(v)])

    def get(self, *names) -> np.ndarray:
        out = np.zeros(len(names))
        real = [i for i, n in enumerate(names) if self.types[n] == "Real"]
        ints = [i for i, n in enumerate(names) if self.types[n] == "Integer"]
        if real:
            refs = [self.vr[names[i]] for i in real]
            out[real] = self.fmu.getReal(refs) if self.version == 2 else self.fmu.getFloat64(refs)
        if ints:
            refs = [self.vr[names[i]] for i in ints]
            out[ints] = self.fmu.getInteger(refs) if self.version == 2 else self.fmu.getInt32(refs)
        return out

    def init(self, start_time: float = 0.0, **values) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time)
            self.set(**values)
            self.fmu.enterInitializationMode()
        else:
            self.set(**values)
            self.fmu.enterInitializationMode(startTime=start_time)
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def run(self, stop: float, h: float, names: tuple[str, ...], t0: float = 0.0, every: int = 1):
        """Step from t0 to stop (t = t0 + k h) and record ``names`` every ``every`` steps."""
        n = int(round((stop - t0) / h))
        ts, ys = [], []
        for k in range(n):
            self.step(t0 + k * h, h)
            if (k + 1) % every == 0:
                ts.append(t0 + (k + 1) * h)
                ys.append(self.get(*names))
        return np.array(ts), np.array(ys)

    def free(self) -> None:
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()


def unzip(fmu_path: str | Path, directory: str | Path) -> Path:
    """Extract an FMU archive and return the directory."""
    directory = Path(directory)
    zipfile.ZipFile(fmu_path).extractall(directory)
    return directory


def open_slave(unzipped: str | Path, instance_name: str = "ds", logger=None, messages: list | None = None) -> Slave:
    """Instantiate the FMU unzipped in ``unzipped`` (FMI 2 or 3 read from its model description).

    ``messages``: for an FMI 3 FMU, a list that receives the FMU's log messages (str) instead of
    fmpy printing them. Raises :class:`InstantiationError` when the FMU does not instantiate.
    """
    unzipped = str(unzipped)
    md = read_model_description(unzipped)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: ("Integer" if v.type in ("Integer", "Int32") else "Real") for v in md.modelVariables}
    kw = dict(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName=instance_name)
    if md.fmiVersion.startswith("2"):
        fmu, version = FMU2Slave(**kw), 2
        instantiate = (lambda: fmu.instantiate(callbacks=None)) if logger is None else fmu.instantiate
    else:
        fmu, version = FMU3Slave(**kw), 3
        if messages is None:
            instantiate = fmu.instantiate
        else:
            def instantiate():
                fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(
                    message.decode("utf-8", "replace") if message else ""))
    try:
        instantiate()
    except Exception as err:  # fmpy raises a bare Exception when the instance pointer is null
        if fmu.component:
            raise
        raise InstantiationError(f"{unzipped}: FMI {version} instantiate failed ({err})") from err
    return Slave(fmu, version, vr, types)
