"""Case variants of a Campbell sweep: the case drilled to another bit depth, and case values set
by dotted path (``fluid.density``, ``contact.mu_s``, ``loads.wob``, ...).

The variants are built from the case's data (``Case.model_dump()``, changed, validated again by
:func:`drillstring.model.case_load.case_from_dict`), so every check of a case file applies to them.
"""
from __future__ import annotations

import math

import numpy as np

from drillstring.model.case import Case
from drillstring.model.case_load import case_from_dict
from drillstring.model.errors import CaseError
from drillstring.model.units import DIMENSIONS

MIN_PUP = 1.0  # m: shortest make-up pup joint (a shorter remainder takes one joint with it)


def case_data(case: Case) -> dict:
    """The case as input data (SI numbers), ready for :func:`case_from_dict`."""
    data = case.model_dump(mode="json")
    data["well"].pop("survey_file", None)  # the survey is inline now
    return data


def drill_pipe_index(case: Case) -> int:
    """Index in ``case.string`` of the drill pipe: the ``pipe`` component with the most joints."""
    pipes = [(c.count, -i) for i, c in enumerate(case.string) if c.kind == "pipe"]
    if not pipes:
        raise CaseError("string", "no component of kind 'pipe'", "a drill pipe to lengthen the string with")
    return -max(pipes)[1]


def case_at_depth(case: Case, bit_depth: float) -> Case:
    """The case with the bit at MD ``bit_depth`` [m]: the string lengthened (or shortened) with
    joints of drill pipe (:func:`drill_pipe_index`), the remainder made up by a pup joint of the
    drill-pipe body at the top (at least :data:`MIN_PUP` long); the survey cut at the bit (a
    station interpolated at ``bit_depth``, inclination and azimuth linear in MD), the well sections
    below the bit dropped and the last one ending at the bit, wall stops below the bit dropped.
    """
    data = case_data(case)
    ip = drill_pipe_index(case)
    dp = case.string[ip]
    joint = dp.total_length / dp.count
    other = case.string_length - dp.total_length
    need = bit_depth - other
    if need < -1e-9:
        raise CaseError("--bit-depths", bit_depth, f">= {other:.6g} m (the string without its drill pipe)")
    if bit_depth > case.well.survey.md[-1] + 1e-9:
        raise CaseError("--bit-depths", bit_depth, f"<= {case.well.survey.md[-1]:.6g} m (the last survey MD)")
    n = int(math.floor(need / joint + 1e-9))
    rem = need - n * joint
    if 1e-9 < rem < MIN_PUP and n >= 1:
        n, rem = n - 1, rem + joint
    string = list(data["string"])
    if n >= 1:
        string[ip] = {**string[ip], "count": n}
    else:
        string.pop(ip)
    if rem > 1e-9:
        string.append({"kind": "pipe", "name": "make-up pup joint", "length": rem,
                       "outer_diameter": dp.outer_diameter, "inner_diameter": dp.inner_diameter})
    data["string"] = string
    sv = data["well"]["survey"]
    md, inc, azi = (np.asarray(sv[k], float) for k in ("md", "inc", "azi"))
    keep = md < bit_depth - 1e-9
    azi_u = np.unwrap(azi)
    data["well"]["survey"] = {**sv, "md": [*md[keep], bit_depth], "inc": [*inc[keep], float(np.interp(bit_depth, md, inc))],
                              "azi": [*azi[keep], float(np.interp(bit_depth, md, azi_u))]}
    secs, top = [], 0.0
    for s in data["well"]["sections"]:
        if top >= bit_depth - 1e-9:
            break
        secs.append({**s, "bottom_md": min(s["bottom_md"], bit_depth)})
        top = s["bottom_md"]
    data["well"]["sections"] = secs
    stops = data["contact"]["stops"]
    if stops != "all":
        data["contact"]["stops"] = [s for s in stops if s <= bit_depth + 1e-9]
    return case_from_dict(data)


def _get(data: dict, path: str):
    cur = data
    for p in path.split("."):
        if not isinstance(cur, dict) or p not in cur:
            raise KeyError(path)
        cur = cur[p]
    return cur


def with_values(case: Case, values: dict) -> Case:
    """The case with the values of ``values`` (dotted path -> number in SI or string with a unit)."""
    if not values:
        return case
    data = case_data(case)
    for path, v in values.items():
        *head, last = path.split(".")
        cur = data
        for p in head:
            cur = cur[p]
        cur[last] = v
    return case_from_dict(data)


def case_keys(case: Case) -> list[str]:
    """Dotted paths of the case's scalar numbers outside the well and the string (grid keys)."""
    data = case_data(case)
    out = []
    for top, v in data.items():
        if top in ("well", "string") or not isinstance(v, dict):
            continue
        out += [f"{top}.{k}" for k, x in v.items() if isinstance(x, (int, float)) and not isinstance(x, bool)]
    return out


def si_value(case: Case, path: str, value) -> float:
    """``value`` (number or string with a unit) at ``path`` as the validated case holds it [SI]."""
    try:
        _get(case_data(case), path)
    except KeyError:
        raise CaseError("--grid", path, f"a case key among {', '.join(case_keys(case))}; see docs/sweep.md") from None
    try:
        c = with_values(case, {path: value})
    except CaseError as err:
        raise CaseError(f"--grid {path}", value, err.expected) from None
    return float(_get(case_data(c), path))


def si_unit(case: Case, path: str) -> str:
    """The SI unit of the case value at ``path`` (``"1"`` for a plain number)."""
    for unit, _ in DIMENSIONS.values():
        if unit == "dimensionless":
            continue
        try:
            with_values(case, {path: f"1 {unit}"})
            return unit
        except CaseError:
            pass
    return "1"
