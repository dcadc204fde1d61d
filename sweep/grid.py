"""Grid axes of a sweep: ``KEY=A:B:N`` (N values from A to B, both included) or ``KEY=v1,v2,...``.

Each value may carry a unit (``wob=5klbf:40klbf:8``, ``rpm=40:200:9``); a plain number is in the
axis unit (rpm for ``rpm``, SI otherwise). The keys of a transient sweep (:data:`SCENARIO_KEYS`
and the FMU parameters of :func:`fmu_keys`) and those of a Campbell sweep (dotted case paths,
:func:`case_axis`) are listed in ``docs/sweep.md``. A bad grid raises :class:`CaseError` (one line
naming the key, the value and what was expected; exit code 2 on the command line).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pint

from drillstring.fmu.variables import variable_table
from drillstring.model.errors import CaseError
from drillstring.model.units import _normalise, registry

#: Scenario keys of a transient sweep: key -> (axis unit, description). ``rpm`` and ``wob`` are
#: the set-point levels (:func:`drillstring.sweep.engine.point_scenario`); ``drive.*`` the
#: top-drive controller's fields.
SCENARIO_KEYS: dict[str, tuple[str, str]] = {
    "rpm": ("rpm", "rotary-speed set-point"),
    "wob": ("N", "weight-on-bit set-point"),
    "drive.kp": ("N*m*s/rad", "proportional gain of the top-drive controller"),
    "drive.ki": ("N*m/rad", "integral gain of the top-drive controller"),
    "drive.k_torque": ("rad/(s*N*m)", "soft-torque feedback gain"),
    "drive.tau_torque": ("s", "low-pass time constant of the soft-torque feedback"),
    "drive.torque_limit": ("N*m", "top-drive torque limit"),
}

#: FMU parameters that cannot be a grid key (the sweep sets them itself).
_NOT_KEYS = ("drive_mode",)


def _pint_unit(fmu_unit: str) -> str:
    """FMU unit names (``N.m``, ``kg.m2``, ``N.s/m``) in pint's syntax."""
    return fmu_unit.replace(".", "*").replace("m2", "m**2")


def fmu_keys() -> dict[str, tuple[str, str]]:
    """FMU parameters usable as grid keys: name -> (pint unit, description)."""
    return {v.name: (_pint_unit(v.unit), v.description) for v in variable_table(1, 1)
            if v.causality == "parameter" and v.name not in _NOT_KEYS}


def integer_keys() -> set[str]:
    """The FMU parameters of type Integer (their grid values must be whole numbers)."""
    return {v.name for v in variable_table(1, 1) if v.causality == "parameter" and v.kind == "Integer"}


@dataclass(frozen=True)
class GridAxis:
    """One axis: ``key``, its ``values`` in ``unit``, ``kind`` (``scenario``, ``fmu`` or
    ``case``) and the ``spec`` it was parsed from."""

    key: str
    values: tuple[float, ...]
    unit: str
    kind: str
    spec: str

    @property
    def size(self) -> int:
        return len(self.values)


def split_spec(spec: str) -> tuple[str, list[str], int | None]:
    """``KEY=A:B:N`` -> (key, [A, B], N); ``KEY=v1,v2`` -> (key, [v1, v2], None)."""
    key, sep, rest = spec.partition("=")
    key, rest = key.strip(), rest.strip()
    if not sep or not key or not rest:
        raise CaseError("--grid", spec, "KEY=A:B:N or KEY=v1,v2,... (e.g. rpm=40:200:9)")
    if ":" in rest:
        parts = [p.strip() for p in rest.split(":")]
        if len(parts) != 3:
            raise CaseError(f"--grid {key}", rest, "A:B:N (start, stop, number of values)")
        try:
            n = int(parts[2])
        except ValueError:
            raise CaseError(f"--grid {key}", parts[2], "a whole number of values N in A:B:N") from None
        if n < 1:
            raise CaseError(f"--grid {key}", rest, "a range of at least one value (N >= 1 in A:B:N)")
        if n > 1 and parts[0] == parts[1]:
            raise CaseError(f"--grid {key}", rest, f"A != B for N = {n} values (an empty range)")
        return key, parts[:2], n
    vals = [v.strip() for v in rest.split(",")]
    if any(not v for v in vals):
        raise CaseError(f"--grid {key}", rest, "a comma-separated list of values without empty items")
    return key, vals, None


def to_unit(text: str, unit: str, field: str) -> float:
    """One grid value in ``unit``: a plain number is taken in ``unit``; ``"5 klbf"`` converted."""
    try:
        x = float(text)
    except ValueError:
        ureg = registry()
        try:
            q = ureg.Quantity(_normalise(text))
            x = float(q.to(unit or "dimensionless").magnitude)
        except pint.errors.DimensionalityError:
            dim = ureg.Quantity(1, unit or "dimensionless").dimensionality
            raise CaseError(field, text, f"a value in {unit or 'no unit'} ({dim}); "
                            f"'{q.units:~}' is of another dimension") from None
        except Exception:
            raise CaseError(field, text, f"a number with a unit of {unit or 'no unit'}") from None
    if not math.isfinite(x):
        raise CaseError(field, text, "a finite number")
    return x


def expand(key: str, items: list[str], n: int | None, unit: str) -> tuple[float, ...]:
    """The axis values in ``unit``: ``n`` values from ``items[0]`` to ``items[1]``, or the list."""
    vals = [to_unit(t, unit, f"--grid {key}") for t in items]
    if n is not None:
        vals = list(np.linspace(vals[0], vals[1], n)) if n > 1 else vals[:1]
    if len(set(vals)) != len(vals):
        raise CaseError(f"--grid {key}", ",".join(items), "distinct values")
    return tuple(float(v) for v in vals)


def transient_axis(spec: str) -> GridAxis:
    """A grid axis of a transient sweep: a key of :data:`SCENARIO_KEYS` or :func:`fmu_keys`."""
    key, items, n = split_spec(spec)
    fmu = fmu_keys()
    if key in SCENARIO_KEYS:
        unit, kind = SCENARIO_KEYS[key][0], "scenario"
    elif key in fmu:
        unit, kind = fmu[key][0], "fmu"
    else:
        raise CaseError("--grid", key, f"a key among {', '.join(SCENARIO_KEYS)} or an FMU parameter "
                        f"({', '.join(fmu)}); see docs/sweep.md")
    vals = expand(key, items, n, unit)
    if key in integer_keys() and any(v != round(v) for v in vals):
        raise CaseError(f"--grid {key}", ",".join(f"{v:g}" for v in vals), "whole numbers (an Integer FMU parameter)")
    return GridAxis(key, vals, unit, kind, spec)


def parse_grid(specs, axis=transient_axis) -> tuple[GridAxis, ...]:
    """All axes of ``specs`` (each key once); at least one axis."""
    axes = tuple(axis(s) for s in specs or ())
    if not axes:
        raise CaseError("--grid", "nothing", "at least one KEY=A:B:N axis")
    keys = [a.key for a in axes]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise CaseError("--grid", dup[0], "each key once")
    return axes
