"""Any input, never a traceback: generated case and survey files through ``drillstring static``.

A hypothesis strategy builds valid cases (short wells, 20-400 m, vertical to 95 deg, one or two
sections, a bit, collars and pipe that fit the hole, coarse meshes of a few dozen elements) with
the survey inline, in a CSV file (several layouts) or in a WITSML file, then applies 0-3
mutations: wrong types, units of the wrong dimension, out-of-range and non-finite values,
stations out of order, components wider than the hole, strings longer than the well, unknown
or missing keys, broken TOML, broken survey cells, units and XML elements. Each file goes
through the real command line entry, in-process (``drillstring.cli.main.main``), and must end

- with exit 0, a ``static.json`` whose numbers are all finite and ``solver.converged`` true; or
- with exit 2 and exactly one error line ``drillstring: error: <field>: got <value>; expected
  <what>`` (the CaseError form) and no ``static.json``; or
- with exit 1 and exactly one error line (the solver's diagnosis) and no ``static.json``;

never with an exception (a traceback), a NumPy warning (a non-finite computation) or any other
stderr line than a survey cross-check warning.

Why 120 examples: each runs in ~0.02-0.5 s (a load, or a solve of <= ~100 elements), so the test
takes well under a minute in CI; 120 draw every mutation kind (18) several times over with each
survey form. Longer searches (``DRILLSTRING_FUZZ_EXAMPLES=2500``, ~10 min) were run when the
test was written; the crashes they and probes with the same bad values found are pinned below,
one case each (``test_each_crash_found_ends_with_its_one_line_error``), so CI need not find them
again. ``derandomize=True`` and no example database make it the same run on every fresh clone.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

from drillstring.cli.main import main

CASE_ERROR = re.compile(r"^drillstring: error: .+: got .*; expected .+$")
#: examples per run (see the module docstring); DRILLSTRING_FUZZ_EXAMPLES=5000 for a longer search
N_EXAMPLES = int(os.environ.get("DRILLSTRING_FUZZ_EXAMPLES", "120"))


# --------------------------------------------------------------------------- TOML writer
def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def to_toml(data: dict) -> str:
    return "".join(f"{_key(k)} = {_toml(v)}\n" for k, v in data.items())


# --------------------------------------------------------------------------- valid cases
FT = 0.3048


@st.composite
def stations(draw):
    depth = draw(st.floats(20.0, 400.0))
    n = draw(st.integers(2, 6))
    md = np.sort(np.concatenate([[0.0, depth], draw(st.lists(st.floats(1.0, depth - 1.0), min_size=n - 2,
                                                               max_size=n - 2, unique=True))]))
    inc = np.sort(draw(st.lists(st.floats(0.0, 95.0), min_size=md.size, max_size=md.size)))
    azi = draw(st.lists(st.floats(0.0, 359.0), min_size=md.size, max_size=md.size))
    return [round(float(x), 3) for x in md], [round(float(x), 3) for x in inc], [round(float(x), 3) for x in azi]


@st.composite
def valid_case(draw):
    md, inc, azi = draw(stations())
    depth = md[-1]
    hole = draw(st.floats(0.15, 0.45))
    sections = []
    if draw(st.booleans()):
        sections.append({"kind": "casing", "bottom_md": round(depth * draw(st.floats(0.2, 0.8)), 3),
                         "inner_diameter": f"{hole * 1.2 / 0.0254:.4f} in", "name": "casing"})
    sections.append({"kind": "open_hole", "bottom_md": depth, "inner_diameter": hole})
    od = hole * draw(st.floats(0.4, 0.85))
    frac = draw(st.floats(0.3, 1.0))
    length = depth * frac
    bha = [{"kind": "bit", "length": 0.3, "outer_diameter": od, "inner_diameter": od * 0.4,
            "blade_diameter": hole * 0.99}]
    if draw(st.booleans()):
        bha.append({"kind": "stabilizer", "length": 2.0, "outer_diameter": od, "inner_diameter": od * 0.4,
                    "blade_diameter": hole * 0.98})
    bha.append({"kind": "collar", "length": 9.0, "outer_diameter": od, "inner_diameter": od * 0.4,
                "count": draw(st.integers(1, 2))})
    rest = length - sum(c["length"] * c.get("count", 1) for c in bha)
    string = bha
    if rest > 2.0:
        count = draw(st.integers(1, 4))
        tj = draw(st.booleans())
        body = rest / count - (0.4 if tj else 0.0)
        pipe = {"kind": "pipe", "length": round(body, 3) - 0.01, "outer_diameter": od * 0.7,
                "inner_diameter": od * 0.6, "count": count}
        if tj and body > 1.0:
            pipe["tool_joint"] = {"length": 0.4, "outer_diameter": od * 0.9, "inner_diameter": od * 0.4}
        else:
            pipe["length"] = round(rest / count, 3) - 0.01
        string.append(pipe)
    case = {
        "name": draw(st.text("abc-_ 1", min_size=1, max_size=8)),
        "well": {"survey": {"md": md, "inc": inc, "azi": azi, "angle_unit": "deg"}, "sections": sections},
        "string": string,
        "material": {"rho": 7850.0, "E": "207 GPa", "nu": 0.3},
        "contact": {"mu_s": draw(st.floats(0.0, 0.4))},
        "loads": {"wob": f"{draw(st.floats(0.0, 20.0)):.3f} kN", "rpm": draw(st.floats(-100.0, 200.0)),
                  "tob": draw(st.sampled_from([0.0, "1 kN*m", "2 kft.lbf"]))},
        "mesh": {"max_element_length": round(depth / draw(st.integers(5, 25)), 3)},
    }
    if draw(st.booleans()):
        case["fluid"] = {"density": draw(st.sampled_from(["8.5 ppg", "12 ppg", 1600.0])),
                         "kinematic_viscosity": "20 cSt"}
    if draw(st.booleans()):
        case["boundary"] = {"top": ["u", "v", "w", "theta_x", "theta_y", "theta_z"],
                            "bottom": draw(st.sampled_from([[], ["u", "v"]]))}
    return case


# --------------------------------------------------------------------------- survey files
def csv_text(md, inc, azi, layout):
    if layout == "plain":
        return "md[m],inc[deg],azi[deg]\n" + "".join(f"{a},{b},{c}\n" for a, b, c in zip(md, inc, azi))
    if layout == "feet_units_row":
        return "Azi,MD,Inc,Remark\ndeg,ft,deg,\n" + "".join(
            f"{c};{a / FT!r};{b};x\n".replace(";", ",") for a, b, c in zip(md, inc, azi))
    return "Measured Depth (m);Inclination (°);Azimuth (°)\n" + "".join(f"{a};{b};{c}\n" for a, b, c in zip(md, inc, azi))


def witsml_text(md, inc, azi):
    st_ = "".join(f'<trajectoryStation uid="s{k}"><md uom="m">{a}</md><incl uom="dega">{b}</incl>'
                  f'<azi uom="dega">{c}</azi></trajectoryStation>' for k, (a, b, c) in enumerate(zip(md, inc, azi)))
    return ('<?xml version="1.0"?>\n<trajectorys xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1">'
            f'<trajectory uid="t">{st_}</trajectory></trajectorys>\n')


# --------------------------------------------------------------------------- mutations
BAD_VALUES = st.sampled_from([
    -1.0, 0.0, -0.0, 1e-300, 1e300, -1e300, 1e30, float("nan"), float("inf"), float("-inf"), 10 ** 30,
    True, "abc", "", [1.0, 2.0], [], {"a": 1}, {}, "5 kg", "3 s", "2 rpm", "1 N", "12 ppg", "7 deg", "nan m",
    "inf in", "-3 in", "1e400 m", "0 m", "1e-300 m", "5 kN*m", "1/0", "m", "3 deg/30m", "9" * 400,
])


def _leaves(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(d, list) and d and isinstance(d[0], (dict, list, str, float, int)):
        for k, v in enumerate(d):
            yield from _leaves(v, path + (k,))
    if path:
        yield path


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def mutate_case(draw, case):
    try:
        return _mutate_case(draw, case)
    except (TypeError, KeyError, IndexError, AttributeError):  # an earlier mutation changed the structure
        return "skipped"


def _mutate_case(draw, case):
    kind = draw(st.sampled_from(["leaf", "leaf", "leaf", "drop", "extra", "swap_stations", "md0", "inc_range",
                                 "too_wide", "too_long", "tiny_mesh", "stops", "numbers_as_strings", "boundary"]))
    paths = sorted(_leaves(case), key=str)
    if kind == "leaf":
        path = draw(st.sampled_from(paths))
        _get(case, path[:-1])[path[-1]] = draw(BAD_VALUES)
    elif kind == "drop":
        path = draw(st.sampled_from(paths))
        parent = _get(case, path[:-1])
        if isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent.pop(path[-1])
    elif kind == "extra":
        path = draw(st.sampled_from([p for p in paths if isinstance(_get(case, p), dict)] + [()]))
        _get(case, path)["colour"] = "red"
    elif kind in ("swap_stations", "md0", "inc_range") and "survey" in case.get("well", {}):
        s = case["well"]["survey"]
        if not isinstance(s, dict) or not isinstance(s.get("md"), list) or len(s["md"]) < 2:
            return kind
        if kind == "swap_stations":
            i = draw(st.integers(0, len(s["md"]) - 2))
            s["md"][i], s["md"][i + 1] = s["md"][i + 1], s["md"][i]
        elif kind == "md0":
            s["md"][0] = draw(st.sampled_from([1.0, -1.0, 1e-9]))
        elif isinstance(s.get("inc"), list) and s["inc"]:
            s["inc"][-1] = draw(st.sampled_from([180.0, 181.0, -0.1, 360.0, 179.9999999]))
    elif kind == "too_wide" and isinstance(case.get("string"), list) and case["string"]:
        comp = draw(st.sampled_from(case["string"]))
        if isinstance(comp, dict):
            key = draw(st.sampled_from(["outer_diameter", "blade_diameter", "tool_joint"]))
            if key == "tool_joint":
                comp["tool_joint"] = {"length": 0.4, "outer_diameter": 0.6, "inner_diameter": 0.05}
            else:
                comp[key] = 0.6
    elif kind == "too_long" and isinstance(case.get("string"), list) and case["string"]:
        comp = case["string"][-1]
        if isinstance(comp, dict):
            comp["count"] = draw(st.sampled_from([50, 10 ** 6, 10 ** 18]))
    elif kind == "tiny_mesh":
        case.setdefault("mesh", {})["max_element_length"] = draw(st.sampled_from([1e-6, 1e-300, "1 um", 5e-324]))
    elif kind == "stops":
        case.setdefault("contact", {})["stops"] = draw(st.sampled_from([[0.0], [1e9], [float("nan")], ["x"], [[1]], "all"]))
    elif kind == "boundary":
        dofs = st.lists(st.sampled_from(["u", "v", "w", "theta_x", "theta_y", "theta_z"]), max_size=6, unique=True)
        case["boundary"] = {"top": draw(dofs), "bottom": draw(dofs)}
    elif kind == "numbers_as_strings":
        path = draw(st.sampled_from([p for p in paths if isinstance(_get(case, p), float)] or paths))
        _get(case, path[:-1])[path[-1]] = str(_get(case, path))
    return kind


def mutate_text(draw, text):
    kind = draw(st.sampled_from(["truncate", "garbage", "cell", "swap_lines", "nul", "latin1"]))
    lines = text.splitlines()
    if kind == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if kind == "garbage":
        k = draw(st.integers(0, len(text)))
        return text[:k] + draw(st.sampled_from(['"', "<", "]]", ",", "\t", "=", "nan", "inf", "1e999", "-"])) + text[k:]
    if kind == "cell":
        k = draw(st.integers(0, len(lines) - 1))
        lines[k] = re.sub(r"[-\d.]+", lambda m: draw(st.sampled_from(["", "nan", "-1", "1e999", "x", m.group(0)])),
                          lines[k], count=1)
        return "\n".join(lines) + "\n"
    if kind == "swap_lines" and len(lines) > 2:
        k = draw(st.integers(1, len(lines) - 2))
        lines[k], lines[k + 1] = lines[k + 1], lines[k]
        return "\n".join(lines) + "\n"
    if kind == "nul":
        return text + "\0"
    return text.replace("°", "\xb0")


@st.composite
def inputs(draw):
    """(case TOML text, {file name: survey text}, description of the mutations)."""
    case = draw(valid_case())
    files: dict[str, str | bytes] = {}
    form = draw(st.sampled_from(["inline", "inline_ft", "csv", "csv", "witsml"]))
    s = case["well"]["survey"]
    if form == "inline_ft":
        s["md"], s["md_unit"] = [x / FT for x in s["md"]], "ft"
    elif form != "inline":
        del case["well"]["survey"]
        if form == "witsml":
            name, text = "survey.xml", witsml_text(s["md"], s["inc"], s["azi"])
        else:
            layout = draw(st.sampled_from(["plain", "feet_units_row", "semicolon"]))
            name, text = "survey.csv", csv_text(s["md"], s["inc"], s["azi"], layout)
        case["well"]["survey_file"] = name
        files[name] = text
    done = [form]
    for _ in range(draw(st.integers(0, 3))):
        target = draw(st.sampled_from(["case", "case", "case", "survey_file", "toml_text"]))
        if target == "survey_file" and files:
            name = next(iter(files))
            files[name] = mutate_text(draw, files[name])
            done.append("survey text")
        elif target == "toml_text":
            done.append("toml text")
        else:
            done.append(mutate_case(draw, case))
    text = to_toml(case)
    if "toml text" in done:
        text = mutate_text(draw, text)
    return text, files, done


# --------------------------------------------------------------------------- the property
def _finite(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite(v) for v in obj)
    return True


@settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(inputs())
def test_any_case_or_survey_file_ends_with_a_result_or_one_line_error(inp):
    text, files, done = inp
    note(f"mutations: {done}\ncase:\n{text}\nfiles: {files}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "case.toml").write_text(text, encoding="utf-8", errors="surrogatepass")
        for name, content in files.items():
            (tmp / name).write_text(content, encoding="latin-1" if "\xb0" in content else "utf-8")
        out, err = io.StringIO(), io.StringIO()
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # a NaN/overflow in NumPy is a bug too
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = main(["static", str(tmp / "case.toml"), "--out", str(tmp / "out"), "--no-plots"])
        note(f"exit {rc}\nstderr: {err.getvalue()}")
        event(f"exit {rc}")
        event(f"exit {rc}: " + re.sub(r"\d[\d.e+-]*", "#", (err.getvalue().splitlines() or [""])[-1])[:90])
        lines = err.getvalue().splitlines()
        errors = [x for x in lines if not x.startswith("drillstring: warning: well.survey_file ")]
        result = tmp / "out" / "static.json"
        assert "Traceback" not in err.getvalue()
        if rc == 0:
            assert errors == []
            data = json.loads(result.read_text())
            assert data["solver"]["converged"] is True
            assert _finite(data)
        else:
            assert rc in (1, 2)
            assert len(errors) == 1 and errors[0].startswith("drillstring: error: ")
            if rc == 2:
                assert CASE_ERROR.match(errors[0]), errors[0]
            assert not result.exists()


# --------------------------------------------------------------------------- the crashes found
BASE = {
    "name": "found", "well": {
        "survey": {"md": [0.0, 50.0, 100.0], "inc": [0.0, 20.0, 40.0], "azi": [0.0, 30.0, 60.0], "angle_unit": "deg"},
        "sections": [{"kind": "open_hole", "bottom_md": 100.0, "inner_diameter": 0.2}]},
    "string": [{"kind": "bit", "length": 0.3, "outer_diameter": 0.15, "inner_diameter": 0.05, "blade_diameter": 0.198},
               {"kind": "collar", "length": 9.0, "outer_diameter": 0.15, "inner_diameter": 0.05},
               {"kind": "pipe", "length": 30.0, "outer_diameter": 0.12, "inner_diameter": 0.1, "count": 2,
                "tool_joint": {"length": 0.4, "outer_diameter": 0.16, "inner_diameter": 0.08}}],
    "material": {"rho": 7850.0, "E": 2.07e11, "nu": 0.3}, "loads": {"wob": 1e4, "rpm": 100.0},
    "fluid": {"density": 1200.0}, "contact": {"mu_s": 0.2}, "mesh": {"max_element_length": 5.0},
}
FOUND = [  # (path, value, what it did before the fix, start of the one-line error now)
    (("fluid", "density"), "9" * 400, "OverflowError", "fluid.density: got '999"),
    (("fluid", "density"), 10 ** 400, "OverflowError", "fluid.density: got 1000"),
    (("string", 2, "count"), 10 ** 400, "OverflowError", "string[2].count: got 1000"),
    (("mesh", "max_element_length"), 1e-6, "7e7 elements allocated: process killed (out of memory)",
     "mesh.max_element_length: got 1e-06; expected a value >= 0.001"),
    (("string", 2, "tool_joint", "length"), 1e-300, "RuntimeWarning: divide by zero", "string[2].tool_joint.length: got 1e-300"),
    (("string", 1, "length"), 1e-300, "RuntimeWarning: invalid value", "string[1].length: got 1e-300"),
    (("string", 0, "blade_position"), 1e-300, "RuntimeWarning: invalid value", "string[0].blade_position: got 1e-300"),
    (("string", 1, "outer_diameter"), 0.0500000001, "exit 1: Newton stalls on a 1e-10 m wall",
     "string[1].inner_diameter: got 0.05"),
    (("material", "E"), 1e300, "RuntimeWarning: overflow", "material.E: got 1e+300"),
    (("material", "E"), 1e-300, "RuntimeError: Factor is exactly singular", "material.E: got 1e-300"),
    (("material", "rho"), 1e300, "RuntimeWarning: overflow", "material.rho: got 1e+300"),
    (("loads", "wob"), 1e300, "RuntimeWarning: overflow", "loads.wob: got 1e+300"),
    (("loads", "gravity"), 1e300, "RuntimeWarning: overflow", "loads.gravity: got 1e+300"),
    (("loads", "tob"), 1e300, "RuntimeWarning: overflow", "loads.tob: got 1e+300"),
    (("fluid", "density"), 1e300, "RuntimeWarning: overflow", "fluid.density: got 1e+300"),
    (("boundary",), {"top": [], "bottom": []}, "RuntimeError: Factor is exactly singular (straight well)",
     "boundary: got top [], bottom []; expected 'w' held"),
    (("boundary",), {"top": ["theta_z"]}, "RuntimeError: Factor is exactly singular", "boundary: got top ['theta_z']"),
    (("well", "survey_file"), "a\x00b.csv", "ValueError: embedded null byte (not a CaseError line)",
     r"well.survey_file: got 'a\x00b.csv'; expected a readable survey file"),
]


def _run_cli(case: dict):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "case.toml").write_text(to_toml(case))
        err = io.StringIO()
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                rc = main(["static", str(tmp / "case.toml"), "--out", str(tmp / "out"), "--no-plots"])
        return rc, err.getvalue().splitlines(), (tmp / "out" / "static.json").exists()


@pytest.mark.parametrize("path, value, before, message", FOUND, ids=[f"{'.'.join(map(str, f[0]))}-{k}" for k, f in enumerate(FOUND)])
def test_each_crash_found_ends_with_its_one_line_error(path, value, before, message):
    case = json.loads(json.dumps(BASE))
    if path == ("boundary",) or path == ("well", "survey_file"):
        case["well"]["survey"]["inc"] = [0.0, 0.0, 0.0]  # straight: no curvature couples the rigid motions
    if path == ("well", "survey_file"):
        del case["well"]["survey"]
    d = case
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    rc, lines, wrote = _run_cli(case)
    assert rc == 2 and len(lines) == 1 and not wrote, (before, lines)
    assert lines[0].startswith("drillstring: error: " + message), lines[0]
    assert CASE_ERROR.match(lines[0])


def test_a_mesh_beyond_max_elements_is_refused_before_it_is_built():
    from drillstring.model.case import MAX_ELEMENTS
    from drillstring.model.case_load import case_from_dict
    from drillstring.model.units import CaseError

    case = json.loads(json.dumps(BASE))
    case["well"]["survey"]["md"] = [0.0, 500.0, 1000.0]
    case["well"]["sections"][0]["bottom_md"] = 1000.0
    case["string"][2]["count"] = 30  # 939.6 m of string at 1 mm: ~9.4e5 elements
    case["mesh"]["max_element_length"] = 1e-3
    try:
        case_from_dict(case)
    except CaseError as err:
        msg = str(err)
    assert msg.startswith(f"mesh.max_element_length: got 0.001; expected a mesh of at most {MAX_ELEMENTS} elements")
    case["mesh"]["max_element_length"] = 5e-3  # ~1.9e5 elements: accepted
    assert case_from_dict(case).element_count_bound <= MAX_ELEMENTS
