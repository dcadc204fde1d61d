"""Case files: units to SI, built-in examples, and one-line errors for bad input.

Unit conversions are checked against the exact definitions (1 in = 0.0254 m, 1 lb =
0.45359237 kg, 1 US gal = 3.785411784e-3 m^3, 1 lbf = 4.4482216152605 N, 1 ft = 0.3048 m).
"""
import copy
import math
import re
import tomllib

import numpy as np
import pytest

from drillstring.model.case_load import EXAMPLES_DIR, case_from_dict, list_examples, load_case
from drillstring.model.units import CaseError, to_si, to_si_array

LBF = 4.4482216152605
LINE = re.compile(r"^\S+.*: got .+; expected .+$")


def _raw(name="academic-1"):
    with open(EXAMPLES_DIR / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def _error(data, base_dir=EXAMPLES_DIR) -> str:
    with pytest.raises(CaseError) as info:
        case_from_dict(data, base_dir)
    msg = str(info.value)
    assert "\n" not in msg and LINE.match(msg), msg
    return msg


# ------------------------------------------------------------------ units
@pytest.mark.parametrize("text, dimension, exact", [
    ("8.5 in", "length", 8.5 * 0.0254),
    ("12 ppg", "density", 12 * 0.45359237 / 3.785411784e-3),
    ("25 klbf", "force", 25e3 * LBF),
    ("120 rpm", "angular_velocity", 120 * 2 * math.pi / 60),
    ("5 kft.lbf", "torque", 5e3 * 0.3048 * LBF),
    ("5 kN*m", "torque", 5e3),
    ("3 deg/30m", "curvature", math.radians(3) / 30),
    ("1 cSt", "kinematic_viscosity", 1e-6),
    ("210 GPa", "modulus", 2.1e11),
    (7.5, "length", 7.5),
])
def test_quantities_convert_to_si_exactly(text, dimension, exact):
    assert to_si(text, dimension, "f") == pytest.approx(exact, rel=1e-14)


def test_units_converted_without_pint_agree_with_pint(monkeypatch):
    """Each factor of the table that spares the pint import is pint's value (to round-off)."""
    from drillstring.model import units

    table = {d: dict(t) for d, t in units._FAST_UNITS.items()}
    for dimension, factors in table.items():
        for unit, factor in factors.items():
            text = f"-2.5e1 {unit}"
            fast = units._fast_si(text, dimension)
            monkeypatch.setitem(units._FAST_UNITS, dimension, {})  # force the pint path
            assert fast == pytest.approx(to_si(text, dimension, "f"), rel=1e-15), (unit, dimension)
            monkeypatch.setitem(units._FAST_UNITS, dimension, factors)
    assert units._fast_si("2.5 ft", "angle") is None  # a unit of another dimension goes to pint (and fails there)
    with pytest.raises(CaseError, match="not a unit of angle"):
        to_si("2.5 ft", "angle", "f")


@pytest.mark.parametrize("value, dimension, hint", [
    ("5 m", "force", "is not a unit of force"),
    ("5 furlongz", "length", "unknown unit"),
    (float("nan"), "length", "a finite length"),
    ("inf m", "length", "a finite length"),
    (True, "force", "a finite force"),
])
def test_bad_quantities_name_field_value_and_dimension(value, dimension, hint):
    with pytest.raises(CaseError) as info:
        to_si(value, dimension, "loads.wob")
    msg = str(info.value)
    assert msg.startswith("loads.wob: got ") and hint in msg and LINE.match(msg)
    assert (repr(value) if isinstance(value, str) else str(value)) in msg


def test_array_variant_applies_the_unit_and_names_the_element():
    assert np.allclose(to_si_array([0, 100, "10 m"], "length", "md", unit="ft"), [0, 30.48, 10.0])
    with pytest.raises(CaseError, match=r"^md\[2\]: got nan"):
        to_si_array([0, 1, float("nan")], "length", "md")


# ------------------------------------------------------------------ examples
def test_builtin_examples_are_listed_and_load():
    names = list_examples()
    assert {"academic-1", "academic-2", "academic-3", "academic-3b", "paper-3d"} <= set(names)
    for name in names:
        assert load_case(name).name == name


def test_paper_3d_values_are_si_and_follow_the_paper():
    case = load_case("paper-3d")
    assert case.loads.wob == pytest.approx(40e3) and case.loads.tob == pytest.approx(3e3)
    assert case.loads.rpm == pytest.approx(100.0)
    assert case.loads.Omega == pytest.approx(100 * 2 * math.pi / 60)
    assert [s.inner_diameter for s in case.well.sections] == [0.451, 0.222, 0.216]
    assert [s.mu_s for s in case.well.sections] == [0.2, 0.2, 0.3]
    assert case.well.sections[1].bottom_md == 1300.0
    assert case.fluid.friction_coefficient == 0.013 and case.fluid.density == 1200.0
    assert case.string_length == pytest.approx(2000.0, abs=1e-9)
    assert case.well.survey.md[-1] == 2000.0 and case.well.survey.inc[-1] == pytest.approx(math.pi / 2)


def test_academic_cases_follow_paper_section_4():
    c1, c3, c3b = load_case("academic-1"), load_case("academic-3"), load_case("academic-3b")
    assert c1.contact.stops == (5.5,) and load_case("academic-2").contact.stops == "all"
    assert c1.fluid is None
    assert c3.fluid.friction_coefficient == 0.02 and c3b.fluid.friction_coefficient == 0.05
    assert c1.boundary.top == ("u", "v", "w", "theta_z") and c1.boundary.bottom == ("u", "v")
    assert c1.damping.c_M == 0.03 and c1.material.E == 2.1e11


def test_section_friction_defaults_come_from_contact():
    data = _raw()
    data["contact"]["mu_s"], data["contact"]["mu_d"] = 0.4, 0.3
    assert case_from_dict(data).well.sections[0].mu_d == pytest.approx(0.3)
    data["well"]["sections"][0]["mu_s"] = 0.2  # section mu_s only: same mu_d/mu_s ratio
    assert case_from_dict(data).well.sections[0].mu_d == pytest.approx(0.15)
    del data["contact"]["mu_d"]  # contact default mu_d = 0.75 mu_s
    assert case_from_dict(data).contact.mu_d == pytest.approx(0.3)


def _replace_once(text: str, old: str, new: str) -> str:
    """``text`` with its one occurrence of ``old`` replaced (fails if ``old`` is not there once)."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times in the example"
    return text.replace(old, new)


def test_units_in_the_case_file_are_converted(tmp_path):
    text = (EXAMPLES_DIR / "academic-1.toml").read_text()
    plain = load_case("academic-1")
    assert plain.well.sections[0].inner_diameter == 0.14 and plain.loads.rpm == 250.0
    text = _replace_once(text, "inner_diameter = 0.14 ", 'inner_diameter = "5.5 in" ')
    text = _replace_once(text, "rpm = 250.0", 'rpm = "30 rad/s"')
    path = tmp_path / "c.toml"
    path.write_text(text)
    case = load_case(path)
    # new values, not the example's: 5.5 in = 0.1397 m (exact inch), 30 rad/s = 900/pi rev/min
    assert case.well.sections[0].inner_diameter == pytest.approx(5.5 * 0.0254, rel=1e-12)
    assert case.loads.rpm == pytest.approx(30.0 * 60.0 / (2.0 * math.pi), rel=1e-12)


def test_survey_file_is_read_relative_to_the_case_file(tmp_path):
    (tmp_path / "s.csv").write_text("md[ft],inc[deg],azi[deg]\n0,90,0\n100,90,0\n")
    text = (EXAMPLES_DIR / "academic-1.toml").read_text()
    text = re.sub(r"^survey = .*$", 'survey_file = "s.csv"', text, flags=re.M)
    (tmp_path / "c.toml").write_text(text)
    case = load_case(tmp_path / "c.toml")
    assert case.well.survey.md == pytest.approx((0.0, 30.48))


# ------------------------------------------------------------------ bad input
def _set(data, path, value):
    d = data
    for k in path[:-1]:
        d = d[k]
    if value is KeyError:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return data


BAD = [  # (path in the raw academic-1 dict, bad value, field in the message, value in the message)
    (("string", 0, "inner_diameter"), 0.12, "string[0].inner_diameter", "0.12"),
    (("string", 0, "inner_diameter"), 0.2, "string[0].inner_diameter", "0.2"),
    (("string", 0, "outer_diameter"), 0.15, "string[0].outer_diameter", "0.15"),
    (("well", "survey", "md"), [0.0, 0.0], "well.survey.md[1]", "0"),
    (("well", "survey"), {"md": [0, 11, 10], "inc": [90] * 3, "azi": [0] * 3, "angle_unit": "deg"},
     "well.survey.md[2]", "10"),
    (("well", "survey", "inc"), [90.0, 90.0, 90.0], "well.survey.inc", "3 values"),
    (("well", "survey", "inc"), [90.0, 190.0], "well.survey.inc[1]", "190 deg"),
    (("well", "survey", "inc"), [-1.0, 90.0], "well.survey.inc[0]", "-1 deg"),
    (("well", "survey", "azi"), [0.0, float("nan")], "well.survey.azi[1]", "nan"),
    (("well", "survey", "md"), [0.0, 10.0], "string", "total length 11 m"),
    (("well", "sections", 0, "bottom_md"), 10.0, "string", "total length 11 m"),
    (("well", "survey", "md"), [1.0, 11.0], "well.survey.md[0]", "1"),
    (("well", "survey", "angle_unit"), KeyError, "well.survey.angle_unit", "nothing"),
    (("well", "survey", "angle_unit"), "furlong", "well.survey.angle_unit", "'furlong'"),
    (("material", "E"), float("nan"), "material.E", "nan"),
    (("material", "E"), "210 GPaa", "material.E", "'210 GPaa'"),
    (("material", "rho"), "7860 m", "material.rho", "'7860 m'"),
    (("loads", "wob"), "5 m", "loads.wob", "'5 m'"),
    (("loads", "rpm"), "120 N", "loads.rpm", "'120 N'"),
    (("material", "nu"), 0.5, "material.nu", "0.5"),
    (("material", "nu"), -1.2, "material.nu", "-1.2"),
    (("string", 0, "length"), -11.0, "string[0].length", "-11"),
    (("string", 0, "length"), "-3 in", "string[0].length", "'-3 in'"),
    (("string", 0, "colour"), "red", "string[0].colour", "'red'"),
    (("fluidd",), {"density": 1000}, "fluidd", "{density}"),
    (("contact", "mu_d"), 0.5, "contact.mu_d", "0.5"),
    (("contact", "stops"), [20.0], "contact.stops[0]", "20"),
    (("contact", "stops"), "some", "contact.stops", "'some'"),
    (("boundary", "top"), ["u", "phi"], "boundary.top[1]", "'phi'"),
    (("boundary", "top"), ["u", "u"], "boundary.top", "['u', 'u']"),
    (("string", 0, "kind"), "drill", "string[0].kind", "'drill'"),
    (("string", 0, "count"), 0, "string[0].count", "0"),
    (("string", 0, "blade_diameter"), 0.13, "string[0].blade_diameter", "0.13"),
    (("string", 0, "tool_joint"), {"length": 0.3, "outer_diameter": 0.1, "inner_diameter": 0.1},
     "string[0].tool_joint.inner_diameter", "0.1"),
    (("string", 0, "tool_joint"), {"length": 0.3, "outer_diameter": 0.15, "inner_diameter": 0.1},
     "string[0].tool_joint.outer_diameter", "0.15"),
    (("mesh", "max_element_length"), 0.0, "mesh.max_element_length", "0"),
    (("name",), KeyError, "name", "nothing"),
    (("damping", "c_M"), "0.03 s", "damping.c_M", "'0.03 s'"),
]


@pytest.mark.parametrize("path, value, field, shown", BAD, ids=[f"{b[2]}={b[1]!r}" for b in BAD])
def test_bad_input_names_the_field_and_the_value(path, value, field, shown):
    data = _set(copy.deepcopy(_raw()), path, value)
    if path[:2] == ("string", 0) and path[-1] == "tool_joint":
        data["well"]["survey"]["md"] = [0.0, 11.5]
        data["well"]["sections"][0]["bottom_md"] = 11.5
    msg = _error(data)
    assert msg.startswith(f"{field}: got {shown}"), msg


def test_sections_must_go_downwards():
    data = _raw("paper-3d")
    data["well"]["sections"][1]["bottom_md"] = 400.0
    assert _error(data).startswith("well.sections[1].bottom_md: got 400")


def test_component_wider_than_the_hole_section_it_sits_in():
    data = _raw("paper-3d")
    data["string"][3]["blade_diameter"] = 0.22  # string stabiliser, in the 0.216 m open hole
    msg = _error(data)
    assert msg.startswith("string[3].blade_diameter: got 0.22; expected <= 0.216 m")
    assert "well.sections[2] 'open hole'" in msg
    data = _raw("paper-3d")
    data["string"][5]["tool_joint"]["outer_diameter"] = 0.23  # drill pipe through casing 2
    assert _error(data).startswith("string[5].tool_joint.outer_diameter: got 0.23; expected < 0.222 m")


def test_several_errors_report_the_first_and_the_count():
    data = _raw()
    data["material"]["rho"] = "x"
    data["material"]["E"] = -1.0
    msg = _error(data)
    assert msg.startswith("material.rho: got 'x'") and msg.endswith("(and 1 more error)")


def test_unknown_key_lists_the_allowed_keys():
    data = _raw()
    data["loads"]["weight_on_bit"] = 1.0
    msg = _error(data)
    assert msg.startswith("loads.weight_on_bit: got 1") and "allowed: gravity, wob, tob, rpm" in msg


def test_nan_in_the_toml_file_is_an_error(tmp_path):
    text = (EXAMPLES_DIR / "academic-1.toml").read_text().replace("E = 2.1e11", "E = nan")
    (tmp_path / "c.toml").write_text(text)
    with pytest.raises(CaseError, match=r"^material\.E: got nan; expected a finite modulus"):
        load_case(tmp_path / "c.toml")


def test_bad_survey_csv_names_the_line_and_column(tmp_path):
    (tmp_path / "s.csv").write_text("md[m],inc[deg],azi[deg]\n0,90,0\n11,ninety,0\n")
    data = _raw()
    del data["well"]["survey"]
    data["well"]["survey_file"] = "s.csv"
    msg = _error(data, tmp_path)
    assert msg.startswith("well.survey_file 's.csv' line 3 column inc: got 'ninety'; expected a number")
    (tmp_path / "s.csv").write_text("md,inc,azi\n0,90,0\n11,90,0\n")
    assert "expected the angle unit in the header (e.g. inc[deg])" in _error(data, tmp_path)


def test_unknown_case_name_or_bad_toml():
    with pytest.raises(CaseError, match=r"^case: got 'no-such-case'; expected .*academic-1"):
        load_case("no-such-case")
    with pytest.raises(CaseError, match="valid TOML"):
        path = EXAMPLES_DIR.parent / "_bad_case_for_test.toml"
        try:
            path.write_text("name = [\n")
            load_case(path)
        finally:
            path.unlink()


def test_the_complete_example_of_the_documentation_loads():
    doc = (EXAMPLES_DIR.parents[1] / "docs" / "case-format.md").read_text()
    text = doc.split("## Complete example")[1].split("```toml")[1].split("```")[0]
    case = case_from_dict(tomllib.loads(text))
    assert case.loads.wob == pytest.approx(20e3 * LBF)
    assert case.loads.tob == pytest.approx(4e3 * 0.3048 * LBF)
    assert case.fluid.density == pytest.approx(10 * 0.45359237 / 3.785411784e-3)
    assert case.well.sections[1].mu_d == pytest.approx(0.3 * 0.2 / 0.25)


def test_weights_given_as_masses_are_taken_under_standard_gravity():
    from drillstring.model.units import G0, to_si

    assert G0 == 9.80665  # the conventional standard gravity (ISO 80000-3)
    assert to_si("10 t", "weight") == pytest.approx(10_000 * G0, rel=1e-15)
    assert to_si("25 klb", "weight") == pytest.approx(25_000 * 0.45359237 * G0, rel=1e-15)
    assert to_si("25 klb", "weight") == pytest.approx(to_si("25 klbf", "force"), rel=1e-15)  # 1 lbf = 1 lb x G0
    assert to_si("12 kN", "weight") == 12_000.0
    with pytest.raises(CaseError, match="'t' is not a unit of force"):
        to_si("2 t", "force")  # only the keys that are weights take a mass


def test_a_full_gauge_bit_is_accepted_with_zero_clearance_at_its_blade():
    from drillstring.model.pipeline import build_model

    data = _raw("paper-3d")
    hole = data["well"]["sections"][2]["inner_diameter"]
    assert data["string"][0]["kind"] == "bit"
    data["string"][0]["blade_diameter"] = hole  # full gauge: blade = hole diameter
    mesh = build_model(case_from_dict(data, EXAMPLES_DIR)).mesh
    bit = int(np.argmax(mesh.md))
    assert mesh.clearance[bit] == 0.0  # j0 = hole radius - blade radius, exactly
    assert np.all(mesh.clearance >= 0.0)
