"""Survey files: CSV exports and WITSML 1.4.1.1 ``trajectory`` XML -> survey stations (SI).

:func:`read_survey_file` reads the file that a case names in ``well.survey_file`` and returns
a :class:`SurveyFile`: the stations MD [m], inclination and azimuth [rad], where each station
came from (``line 7`` of a CSV, ``trajectoryStation[3] (uid 'st-4')`` of an XML file) and the
optional exported positions (TVD, north, east [m]) and dogleg severities [rad/m].
:func:`cross_check` compares those with the minimum-curvature trajectory computed from the
stations and returns one warning line per column that disagrees beyond the tolerance

    |x_file - x_computed| <= POS_ATOL + POS_RTOL * MD            (TVD, N/S, E/W) [m]
    |DLS_file * L - beta| <= DLS_ATOL + DLS_RTOL * beta          (per course of length L) [rad]

Positions are compared relative to the first station (``x_file - x_file[0]``), so a TVD
referenced to another datum or grid coordinates with an offset are not flagged.

The XML is read by :mod:`xml.etree.ElementTree`: it resolves no external entities, and the
expat (>= 2.4.1) of Python 3.11 refuses entity-expansion bombs, so defusedxml is not needed.

Format, chosen by content and extension: XML when the extension is ``.xml`` or ``.witsml`` or
the text starts with ``<``; otherwise CSV (comma, semicolon or tab separated). Every bad input
raises :class:`drillstring.model.units.CaseError` naming the file, the line or element, the value and
what was expected.
"""
from __future__ import annotations

import csv
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drillstring.model.units import CaseError, Text, to_si

#: Position tolerance of the cross-check: absolute [m] and per metre of MD [-]. A station
#: angle rounded to 0.01 deg (half unit 8.7e-5 rad) moves the positions below it by at most
#: 8.7e-5 * MD; 2e-4 * MD covers that twice, 0.1 m covers positions exported to 0.01 ft/m.
POS_ATOL, POS_RTOL = 0.1, 2.0e-4
#: Dogleg tolerance of the cross-check per course: 0.02 deg (two angles rounded to 0.01 deg)
#: and 1 % of the dogleg (a DLS exported with 2-3 significant digits).
DLS_ATOL, DLS_RTOL = math.radians(0.02), 0.01

# normalised header (lower case, letters and digits only) -> column key
_ALIASES = {
    "md": ("md", "measureddepth", "measdepth", "measdep", "meadepth", "depth", "dmea", "mdepth"),
    "inc": ("inc", "incl", "inclination", "inclangle", "inclinationangle", "incangle", "holeangle",
            "deviation", "dev"),
    "azi": ("azi", "az", "azm", "azim", "azimuth", "azimuthtrue", "trueazimuth", "azitrue", "aztrue",
            "azimuthgrid", "gridazimuth", "azigrid", "azgrid"),
    "tvd": ("tvd", "trueverticaldepth", "truevertdepth", "truevertical"),
    "ns": ("ns", "north", "northing", "nsoffset", "localn", "dispns", "northsouth", "localnorth"),
    "ew": ("ew", "east", "easting", "ewoffset", "locale", "dispew", "eastwest", "localeast"),
    "dls": ("dls", "doglegseverity", "dogleg", "dleg"),
}
_COLUMN = {alias: key for key, names in _ALIASES.items() for alias in names}
_DIMENSION = {"md": "length", "tvd": "length", "ns": "length", "ew": "length",
              "inc": "angle", "azi": "angle", "dls": "curvature"}
_CHECKED = ("tvd", "ns", "ew", "dls")
_LABEL = {"tvd": "TVD", "ns": "N/S", "ew": "E/W", "dls": "DLS"}
_UNIT_IN_HEADER = re.compile(r"^(.*?)\s*[\[(]([^\[\]()]*)[\])]\s*$")
_UNIT_WORDS = {"°": "deg", "º": "deg", "dega": "deg", "degrees": "deg", "ftus": "survey_foot",
               "usft": "survey_foot", "ft(us)": "survey_foot", "sft": "survey_foot"}


@dataclass(frozen=True, eq=False)
class SurveyFile:
    """Stations read from a survey file, SI.

    Attributes
    ----------
    label : str
        How errors name the file, e.g. ``"well.survey_file 'my-survey.csv'"``.
    md, inc, azi : (n,) ndarray
        Measured depth [m], inclination and azimuth [rad] of the stations, in file order.
    where : tuple of str
        Location of each station in the file (``"line 7"``, ``"trajectoryStation[3]"``).
    raw : tuple of dict
        The values of each station as written in the file (column key -> text).
    names : dict
        Column key -> the name the file gives it (``"Inc"``, ``"incl"``).
    extra : dict
        Exported values to cross-check: ``"tvd"``, ``"ns"``, ``"ew"`` [m] and ``"dls"`` [rad/m],
        each an ``(n,)`` array with NaN where the file gives no value.
    """

    label: str
    md: np.ndarray
    inc: np.ndarray
    azi: np.ndarray
    where: tuple[str, ...]
    raw: tuple[dict, ...]
    names: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def survey_table(self) -> dict:
        """The stations as a ``well.survey`` table (SI units stated)."""
        return {"md": self.md.tolist(), "inc": self.inc.tolist(), "azi": self.azi.tolist(),
                "md_unit": "m", "angle_unit": "rad"}

    def locate(self, err: CaseError) -> CaseError:
        """Rewrite an error on ``md[k]``/``inc[k]``/``azi[k]`` of the stations to the file location."""
        m = re.fullmatch(r"(?:well\.survey\.)?(md|inc|azi)\[(\d+)\]", err.field or "")
        if m is None:
            return CaseError(f"{self.label}: {err.field}" if err.field else self.label, err.value, err.expected)
        key, k = m.group(1), int(m.group(2))
        raw = self.raw[k].get(key) if k < len(self.raw) else None
        value = Text(raw) if raw is not None else err.value
        expected = re.sub(r"\b(md|inc|azi)\[(\d+)\] = \S+ (m|deg)",
                          lambda m: f"{self.names.get(m.group(1), m.group(1))} {self.raw[int(m.group(2))].get(m.group(1))} "
                                    f"at {self.where[int(m.group(2))]}", err.expected)
        return CaseError(f"{self.label} {self.where[k]} {self.names.get(key, key)}", value, expected)


def _unit_text(text: str) -> str:
    t = text.strip()
    if t[:1] in "[(" and t[-1:] in "])":
        t = t[1:-1].strip()
    for word, unit in _UNIT_WORDS.items():
        t = re.sub(rf"(?i)(?<![A-Za-z]){re.escape(word)}(?![A-Za-z])", unit, t) if word.isalpha() else t.replace(word, unit)
    return t


def _scale(unit: str, key: str, where: str) -> float:
    """SI value of one ``unit`` of the dimension of column ``key``."""
    dim = _DIMENSION[key]
    try:
        return to_si(f"1 {_unit_text(unit)}", dim, where)
    except CaseError as err:
        raise CaseError(where, unit, f"a unit of {dim} ({err.expected.rpartition('; ')[2]})") from None


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CaseError(where, text, "a number") from None
    if not math.isfinite(value):
        raise CaseError(where, text, "a finite number")
    return value


def _decode(data: bytes, label: str) -> str:
    if b"\0" in data:
        raise CaseError(label, Text("a binary file"), "a text file (CSV or WITSML XML)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")  # Windows exports (a degree sign in cp1252)


# --------------------------------------------------------------------------- CSV
def _split_header(cell: str) -> tuple[str, str | None]:
    m = _UNIT_IN_HEADER.match(cell.strip())
    if m and m.group(2).strip() not in ("", "+", "-"):
        return m.group(1), m.group(2).strip()
    return cell.strip(), None


def _key(name: str) -> str | None:
    return _COLUMN.get(re.sub(r"[^a-z0-9]", "", name.lower()))


def _read_csv(text: str, label: str) -> SurveyFile:
    lines = [(k, line) for k, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise CaseError(label, Text("no data"), "a CSV file with a header naming md, inc and azi columns")
    # the separator that splits most of the first lines into 3 or more cells
    head_lines = [s for _, s in lines[:20]]
    delim = max(("\t", ";", ","), key=lambda d: (sum(s.count(d) >= 2 for s in head_lines), d == ","))
    rows = [(k, [c.strip() for c in r]) for (k, _), r in zip(lines, csv.reader((s for _, s in lines), delimiter=delim))]
    # the header: the first row that names md, inc and azi (title lines above it are skipped)
    for h, (line_no, head) in enumerate(rows):
        keys = [_key(_split_header(c)[0]) for c in head]
        if {"md", "inc", "azi"} <= set(keys):
            break
    else:
        raise CaseError(f"{label} line {rows[0][0]} (header)", delim.join(rows[0][1]),
                        "columns md, inc, azi (e.g. md[ft],inc[deg],azi[deg]; any order, units in brackets)")
    cols: dict[str, int] = {}
    units: dict[str, str | None] = {}
    names: dict[str, str] = {}
    for j, (cell, key) in enumerate(zip(head, keys)):
        if key is None:
            continue
        if key in cols:
            raise CaseError(f"{label} line {line_no} (header)", cell,
                            f"one {key} column (also column {cols[key] + 1}: {head[cols[key]]!r})")
        cols[key], (names[key], units[key]) = j, _split_header(cell)
    body = rows[h + 1:]
    if body and not _is_number(_cell(body[0][1], cols["md"])):  # a units row under the header
        unit_line, unit_row = body[0]
        for key, j in cols.items():
            if units[key] is None and _cell(unit_row, j):
                units[key] = _cell(unit_row, j)
        body = body[1:]
        line_no = unit_line
    if units["md"] is None:
        units["md"] = "m"
    for key in ("inc", "azi"):
        if units[key] is None:
            raise CaseError(f"{label} line {line_no} column {names[key]}", Text("no unit"),
                            f"the angle unit in the header (e.g. {names[key]}[deg]) or in a units row below it")
    for key in ("tvd", "ns", "ew"):
        if key in cols and units[key] is None:
            units[key] = units["md"]  # positions without a unit: the unit of md
    scale = {key: _scale(u, key, f"{label} line {line_no} column {names[key]} unit")
             for key, u in units.items() if u is not None}
    n = len(body)
    values = {key: np.full(n, np.nan) for key in cols}
    raw: list[dict] = []
    for i, (k, row) in enumerate(body):
        raw.append({})
        for key, j in cols.items():
            cell = _cell(row, j)
            raw[-1][key] = cell
            if key in _CHECKED and (cell == "" or key not in scale):
                continue  # an extra column left empty, or a DLS without a unit: not checked
            values[key][i] = _number(cell, f"{label} line {k} column {names[key]}") * scale[key]
    return SurveyFile(label=label, md=values["md"], inc=values["inc"], azi=values["azi"],
                      where=tuple(f"line {k}" for k, _ in body), raw=tuple(raw), names=names,
                      extra={key: values[key] for key in _CHECKED if key in scale})


def _cell(row: list[str], j: int) -> str:
    return row[j] if j < len(row) else ""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# --------------------------------------------------------------------------- WITSML
_WITSML = {"md": "md", "inc": "incl", "azi": "azi", "tvd": "tvd", "ns": "dispNs", "ew": "dispEw", "dls": "dls"}


def _local(tag) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _read_witsml(data: bytes, label: str) -> SurveyFile:
    try:
        root = ET.fromstring(data)
    except ET.ParseError as err:
        line, col = err.position
        raise CaseError(f"{label} line {line} column {col + 1}", Text("malformed XML"),
                        f"a well-formed WITSML 1.4.1.1 trajectory file ({err})") from None
    trajs = [e for e in root.iter() if _local(e.tag) == "trajectory"]
    if len(trajs) != 1:
        raise CaseError(label, Text(f"{len(trajs)} trajectory elements under <{_local(root.tag)}>"),
                        "one WITSML 1.4.1.1 <trajectory> (in <trajectorys>) with its <trajectoryStation>s")
    stations = [e for e in trajs[0] if _local(e.tag) == "trajectoryStation"]
    n = len(stations)
    values = {key: np.full(n, np.nan) for key in _WITSML}
    where, raw = [], []
    for k, st in enumerate(stations):
        uid = st.get("uid")
        here = f"trajectoryStation[{k}]" + (f" (uid {uid!r})" if uid else "")
        where.append(here)
        raw.append({})
        children = {_local(c.tag): c for c in st}
        for key, tag in _WITSML.items():
            el = children.get(tag)
            if el is None:
                if key in ("md", "inc", "azi"):
                    raise CaseError(f"{label} {here}", Text(f"no <{tag}>"),
                                    f"a <{tag} uom=\"...\"> element in every trajectoryStation")
                continue
            text = (el.text or "").strip()
            raw[-1][key] = text
            uom = el.get("uom")
            if uom is None or not uom.strip():
                raise CaseError(f"{label} {here} {tag}", Text(f"no uom attribute (value {text!r})"),
                                f"a unit of {_DIMENSION[key]} in uom, e.g. <{tag} uom=\"{_EXAMPLE_UOM[key]}\">")
            scale = _scale(uom, key, f"{label} {here} {tag} uom")
            values[key][k] = _number(text, f"{label} {here} {tag}") * scale
    return SurveyFile(label=label, md=values["md"], inc=values["inc"], azi=values["azi"], where=tuple(where),
                      raw=tuple(raw), names={"md": "md", "inc": "incl", "azi": "azi"},
                      extra={key: values[key] for key in _CHECKED if np.any(np.isfinite(values[key]))})


_EXAMPLE_UOM = {"md": "m", "inc": "dega", "azi": "dega", "tvd": "m", "ns": "m", "ew": "m", "dls": "dega/30m"}


# --------------------------------------------------------------------------- entry points
def read_survey_file(path: str | Path, name: str | None = None) -> SurveyFile:
    """Read a CSV or WITSML 1.4.1.1 survey file.

    Parameters
    ----------
    path : path
        The file.
    name : str, optional
        How the case names the file (shown in errors; default: ``path``).

    Raises
    ------
    CaseError
        Unreadable file, unknown layout, a bad value, unit or element (one line naming the
        file, the line or element, the value and what was expected).
    """
    path = Path(path)
    label = f"well.survey_file {str(name if name is not None else path)!r}"
    try:
        data = path.read_bytes()
    except (OSError, ValueError) as err:  # ValueError: a NUL in the path
        reason = getattr(err, "strerror", None) or str(err)
        raise CaseError("well.survey_file", str(name if name is not None else path),
                        f"a readable survey file (CSV or WITSML XML): {reason}") from None
    head = data.lstrip(b"\xef\xbb\xbf \t\r\n")[:1]
    if path.suffix.lower() in (".xml", ".witsml") or head == b"<":
        return _read_witsml(data, label)
    return _read_csv(_decode(data, label), label)


def cross_check(sf: SurveyFile, xyz: np.ndarray, dogleg: np.ndarray) -> list[str]:
    """Warnings (one line each) where the file's TVD, N/S, E/W or DLS disagree with the stations.

    Parameters
    ----------
    sf : SurveyFile
        The file read.
    xyz : (n, 3) ndarray
        Minimum-curvature positions of its stations, X north, Y east, Z down [m], ``xyz[0] = 0``.
    dogleg : (n-1,) ndarray
        Dogleg of each course [rad].
    """
    out = []
    md = sf.md
    for key, values in sf.extra.items():
        if key == "dls":
            course = np.diff(md)
            got = np.concatenate([[np.nan], values[1:] * course])
            want = np.concatenate([[np.nan], dogleg])
            tol = DLS_ATOL + DLS_RTOL * np.abs(want)
            show = lambda v, k: f"{math.degrees(v / course[k - 1]) * 30.0:.4g} deg/30m"  # noqa: E731
        else:
            ref = values[np.isfinite(values)][:1]
            if ref.size == 0:
                continue
            got = values - ref[0]
            want = xyz[:, {"tvd": 2, "ns": 0, "ew": 1}[key]]
            tol = POS_ATOL + POS_RTOL * md
            show = lambda v, k: f"{v:.6g} m"  # noqa: E731
        err = np.abs(got - want)
        bad = np.flatnonzero(np.isfinite(err) & (err > tol))
        if bad.size == 0:
            continue
        k = int(bad[np.argmax((err / tol)[bad])])
        tol_text = (f"{math.degrees(DLS_ATOL):.2g} deg + {DLS_RTOL:.0%} of the dogleg per course" if key == "dls"
                    else f"{POS_ATOL:g} m + {POS_RTOL:g} x MD")
        out.append(f"{sf.label}: column {_LABEL[key]} disagrees with the minimum-curvature stations at "
                   f"{bad.size} of {int(np.isfinite(err).sum())} stations, worst at {sf.where[k]} (MD {md[k]:.6g} m): "
                   f"file {show(got[k], k)}, computed {show(want[k], k)} (tolerance {tol_text})"
                   + ("" if key == "dls" else "; positions relative to the first station"))
    return out
