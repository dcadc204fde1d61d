"""A by-name handle on an FMU for tests and benches: a thin adapter over the toolkit's one fmpy
wrapper, :class:`drillstring.fmu.fmi_unit.FmuUnit` (same instantiation, logging and value access)."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..fmi_unit import FmuUnit, InstantiationError

__all__ = ["InstantiationError", "Slave", "open_slave", "unzip"]


class Slave:
    """An instantiated FMU driven by variable name: ``set``, ``get``, ``init``, ``step``, ``run``.

    ``fmu`` is the fmpy slave for calls beyond this API (FMU state, reset, status);
    ``messages`` the texts the instance logged.
    """

    def __init__(self, unit: FmuUnit):
        self.unit = unit

    @property
    def fmu(self):
        return self.unit.fmu

    @property
    def version(self) -> int:
        return self.unit.version

    @property
    def messages(self) -> list[str]:
        return [m for _, m in self.unit.messages]

    def set(self, **values) -> None:
        self.unit.set_values(**values)

    def get(self, *names) -> np.ndarray:
        return self.unit.get_values(*names)

    def init(self, start_time: float = 0.0, **values) -> None:
        self.unit.initialize(start_time, None, **values)

    def step(self, t: float, h: float) -> None:
        self.unit.do_step(t, h)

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
        self.unit.free()


def unzip(fmu_path: str | Path, directory: str | Path) -> Path:
    """Extract an FMU archive and return the directory."""
    directory = Path(directory)
    zipfile.ZipFile(fmu_path).extractall(directory)
    return directory


def open_slave(unzipped: str | Path, instance_name: str = "ds") -> Slave:
    """Instantiate the FMU unzipped in ``unzipped`` (FMI 2 or 3 read from its model description);
    its log messages are collected in ``Slave.messages``. Raises :class:`InstantiationError`
    (naming the FMU's reason) when the FMU does not instantiate."""
    unit = FmuUnit(unzipped, name=instance_name)
    unit.instantiate()
    return Slave(unit)
