"""Unit conversion of case-file quantities to SI (the case-file error type: :mod:`drillstring.model.errors`).

A quantity in a case file is either a plain number, taken as SI, or a string with a unit that
pint understands: ``"8.5 in"``, ``"12 ppg"``, ``"25 klbf"``, ``"120 rpm"``, ``"5 kft.lbf"``,
``"5 kN*m"``, ``"3 deg/30m"``. A weight (dimension ``"weight"``: the WOB, a hook load) is a force
or, as drillers write it, a mass (``"10 t"``, ``"25 klb"``) taken under standard gravity
``G0 = 9.80665 m/s^2``: ``W = m G0`` (``"10 t"`` -> 98066.5 N). Oilfield units missing from pint (``ppg``, ``lbm``, ``sg``) are
defined in the module's own registry. Two shorthands are rewritten before pint parses the
string: a dot between two unit names is a product (``ft.lbf`` -> ``ft*lbf``) and a number
glued to a unit after a slash is a per-length (``deg/30m`` -> ``deg/(30 m)``, the dogleg
severity convention).
"""
from __future__ import annotations

import math
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from drillstring.model.errors import CaseError, Text  # noqa: F401  (re-exported)

#: Angular speed of one revolution per minute [rad/s]: ``Omega [rad/s] = rpm * RAD_PER_S_PER_RPM``.
RAD_PER_S_PER_RPM = 2.0 * math.pi / 60.0

#: dimension name -> (SI unit the value is converted to, example shown in errors)
DIMENSIONS: dict[str, tuple[str, str]] = {
    "length": ("m", "'8.5 in' or metres"),
    "mass": ("kg", "'100 lb' or kilograms"),
    "force": ("N", "'25 klbf' or newtons"),
    "weight": ("N", "'25 klbf', '10 t', '25 klb' or newtons"),
    "torque": ("N*m", "'5 kft.lbf', '5 kN*m' or N*m"),
    "density": ("kg/m^3", "'12 ppg' or kg/m^3"),
    "modulus": ("Pa", "'210 GPa' or pascals"),
    "angle": ("rad", "'30 deg' or radians"),
    "angular_velocity": ("rad/s", "'120 rpm' or rad/s"),
    "kinematic_viscosity": ("m^2/s", "'1 cSt' or m^2/s"),
    "acceleration": ("m/s^2", "'9.81 m/s^2' or m/s^2"),
    "stiffness": ("N/m", "'1e9 N/m' or N/m"),
    "damping": ("N*s/m", "'1e5 N*s/m' or N*s/m"),
    "inverse_length": ("1/m", "'7e9 1/m' or 1/m"),
    "curvature": ("rad/m", "'3 deg/30m' or rad/m"),
    "velocity": ("m/s", "'0.01 m/s' or m/s"),
    "inverse_time": ("1/s", "'0.03 1/s' or 1/s"),
    "time": ("s", "'0.1 ms' or seconds"),
    "dimensionless": ("dimensionless", "a plain number"),
}

#: Standard gravity [m/s^2] (ISO 80000-3, the conventional value): the weight of a mass given
#: for a quantity of dimension ``"weight"``.
G0 = 9.80665

_OILFIELD = (
    "lbm = pound",
    "klb = 1000 * pound",
    "ppg = pound / gallon",  # pint's gallon is the US liquid gallon
    "sg = 1000 * kilogram / meter ** 3",  # specific gravity relative to water
    "kft = 1000 * foot",
)


@lru_cache(maxsize=1)
def registry():
    """The module's pint registry (a ``pint.UnitRegistry``), with the oilfield units added.

    Built once per process, on the first quantity with a unit outside :data:`_FAST_UNITS` (plain
    numbers and those never import pint); pint caches its parsed definition files in the user
    cache folder, which cuts the construction from about 1 s to 0.1 s after the first run. The
    folder is one per pint installation (``pint/<hash of its path>``): pint's own ``":auto:"``
    folder is shared by every environment, and an entry left by a deleted one names definition
    files that no longer exist, so that every later construction failed over to the slow parse.
    """
    import hashlib

    import pint
    import platformdirs

    tag = hashlib.sha1(str(Path(pint.__file__).resolve().parent).encode()).hexdigest()[:12]
    try:
        ureg = pint.UnitRegistry(cache_folder=platformdirs.user_cache_path("pint", appauthor=False) / tag)
    except Exception:  # pragma: no cover - no writable cache folder: parse the definitions
        ureg = pint.UnitRegistry()
    for line in _OILFIELD:
        try:
            ureg.define(line)
        except pint.errors.RedefinitionError:  # pragma: no cover - pint already has it
            pass
    return ureg


#: Units converted without pint, the common ones of case and survey files: dimension -> unit text ->
#: exact SI factor (the international foot and inch, the degree as pi/180). Importing pint and
#: building its registry costs about a second; a case file whose unit strings are all in this table
#: never pays it (``tests/test_case.py`` checks each factor against pint). Anything else, prefixes
#: included, goes to pint.
_FAST_UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3, "ft": 0.3048, "in": 0.0254},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "force": {"N": 1.0, "kN": 1e3},
    "weight": {"N": 1.0, "kN": 1e3},
    "torque": {"N*m": 1.0, "kN*m": 1e3, "N.m": 1.0, "kN.m": 1e3},
    "angular_velocity": {"rad/s": 1.0, "rpm": RAD_PER_S_PER_RPM},
    "density": {"kg/m^3": 1.0},
    "modulus": {"Pa": 1.0, "GPa": 1e9},
}
_FAST_QUANTITY = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s+(\S+)\s*")


def _fast_si(text: str, dimension: str) -> float | None:
    """``text`` in SI when it is ``"<number> <unit>"`` with a unit of :data:`_FAST_UNITS`, else None."""
    m = _FAST_QUANTITY.fullmatch(text)
    if m is None:
        return None
    factor = _FAST_UNITS.get(dimension, {}).get(m.group(2))
    return None if factor is None else float(m.group(1)) * factor


_DOT_PRODUCT = re.compile(r"(?<=[A-Za-z])\.(?=[A-Za-z])")
_PER_NUMBER = re.compile(r"/\s*(\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*([A-Za-z]\w*)")


def _normalise(text: str) -> str:
    text = _DOT_PRODUCT.sub("*", text.strip())
    return _PER_NUMBER.sub(r"/(\1 \2)", text)


def _expected(dimension: str) -> str:
    return f"a finite {dimension.replace('_', ' ')} ({DIMENSIONS[dimension][1]})"


def to_si(value: Any, dimension: str, field: str = "") -> float:
    """Convert one case-file quantity to a float in SI units.

    Parameters
    ----------
    value : float | int | str
        A plain number (already SI) or a string ``"<number> <unit>"``.
    dimension : str
        A key of :data:`DIMENSIONS`, e.g. ``"length"`` (-> m) or ``"angular_velocity"``
        (-> rad/s).
    field : str
        Field path used in the error message.

    Returns
    -------
    float
        The value in the SI unit of ``dimension``.

    Raises
    ------
    CaseError
        Unknown unit, a unit of another dimension, a non-number, NaN or infinity.
    """
    if dimension not in DIMENSIONS:
        raise KeyError(f"unknown dimension {dimension!r}")
    si_unit, _ = DIMENSIONS[dimension]
    if isinstance(value, bool) or not isinstance(value, (int, float, str, np.floating, np.integer)):
        raise CaseError(field, value, _expected(dimension))
    fast = _fast_si(value, dimension) if isinstance(value, str) else None
    if fast is not None:
        number = fast
    elif isinstance(value, str):
        import pint

        ureg = registry()
        try:
            q = ureg.Quantity(_normalise(value))
        except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError) as err:
            raise CaseError(field, value, f"{_expected(dimension)}; unknown unit: {err}") from None
        except Exception:
            raise CaseError(field, value, _expected(dimension)) from None
        try:
            if not isinstance(q, pint.Quantity):
                number = float(q)
            elif q.dimensionless and dimension != "dimensionless" and not re.search("[A-Za-z]", value):
                number = float(q.magnitude)  # a number written as a string: SI
            else:
                number = None
        except (OverflowError, TypeError, ValueError):  # e.g. a 400-digit integer
            raise CaseError(field, value, _expected(dimension)) from None
        if number is None:
            if dimension == "weight" and q.check("[mass]"):
                q = q * ureg.Quantity(G0, "m/s^2")  # a mass given as a weight: W = m G0
            try:
                number = float(q.to(si_unit).magnitude)
            except pint.errors.DimensionalityError:
                raise CaseError(field, value, f"{_expected(dimension)}; "
                                f"'{q.units:~}' is not a unit of {dimension.replace('_', ' ')}") from None
            except Exception:
                raise CaseError(field, value, _expected(dimension)) from None
    else:
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the float range (TOML allows 10**400)
            raise CaseError(field, value, _expected(dimension)) from None
    if not math.isfinite(number):
        raise CaseError(field, value, _expected(dimension))
    return number


def to_si_array(values: Any, dimension: str, field: str = "", unit: str | None = None) -> np.ndarray:
    """Convert a list of case-file quantities to a float array in SI units.

    Parameters
    ----------
    values : sequence of float | str
        Plain numbers (in ``unit`` if given, else SI) or strings with units.
    dimension : str
        A key of :data:`DIMENSIONS`.
    field : str
        Field path; the error names the element, e.g. ``"well.survey.md[3]"``.
    unit : str, optional
        Unit of the plain numbers in ``values`` (e.g. ``"ft"``, ``"deg"``).

    Returns
    -------
    numpy.ndarray
        Shape ``(len(values),)``, SI.

    Raises
    ------
    CaseError
        As :func:`to_si`, for the first bad element; also when ``values`` is not a list.
    """
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise CaseError(field, values, f"a list of numbers ({dimension.replace('_', ' ')})")
    scale = 1.0
    if unit is not None:
        scale = to_si(f"1 {unit}", dimension, field + "_unit" if field else "unit")
    out = np.empty(len(values))
    for k, v in enumerate(values):
        where = f"{field}[{k}]"
        out[k] = to_si(v, dimension, where) * (1.0 if isinstance(v, str) else scale)
    return out
