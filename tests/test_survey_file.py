"""Survey files (model/survey_file.py): CSV layouts and WITSML 1.4.1.1 give the same trajectory;
the TVD/N/S/E/W/DLS cross-check; one-line errors naming the file, the line or element.

The reference is the plain ``md[m],inc[deg],azi[deg]`` CSV of the same stations (the format the
tool had before), loaded through the same case path. The TVD, N/S, E/W and DLS columns of the
samples were computed by wellpathpy (an independent minimum-curvature code), so the absence of a
cross-check warning on them is a check against an independent reference.
"""
import contextlib
import io
import re
import tomllib
import warnings

import numpy as np
import pytest

from drillstring.cli.main import main
from drillstring.model.case_load import EXAMPLES_DIR, SurveyCheckWarning, case_from_dict
from drillstring.model.survey import build_trajectory
from drillstring.model.units import CaseError

FT = 0.3048
SAMPLE_CSV = EXAMPLES_DIR / "j-well-survey-ft.csv"
SAMPLE_XML = EXAMPLES_DIR / "j-well-trajectory.xml"


def _case(survey_file):
    data = tomllib.loads((EXAMPLES_DIR / "academic-1.toml").read_text())
    del data["well"]["survey"]
    data["well"]["survey_file"] = survey_file
    return data


def _load(tmp_path, name, text=None):
    if text is not None:
        (tmp_path / name).write_text(text) if isinstance(text, str) else (tmp_path / name).write_bytes(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        case = case_from_dict(_case(name), tmp_path)
    return case, [str(w.message) for w in caught if issubclass(w.category, SurveyCheckWarning)]


def _error(tmp_path, name, text):
    with pytest.raises(CaseError) as info:
        _load(tmp_path, name, text)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def _sample_rows():
    """(header, rows) of the sample CSV, comment lines dropped."""
    lines = [x for x in SAMPLE_CSV.read_text().splitlines() if x and not x.startswith("#")]
    return lines[0].split(","), [x.split(",") for x in lines[1:]]


def _reference(tmp_path):
    """The sample's stations as the plain metric CSV (md converted exactly to metres)."""
    head, rows = _sample_rows()
    j = {h.split(" ")[0]: k for k, h in enumerate(head)}
    text = "md[m],inc[deg],azi[deg]\n" + "".join(
        f"{float(r[j['MD']]) * FT!r},{r[j['Inc']]},{r[j['Azi']]}\n" for r in rows)
    case, warned = _load(tmp_path, "reference.csv", text)
    assert not warned
    return build_trajectory(case)


def _same(traj, ref, atol):
    assert traj.md.shape == ref.md.shape
    assert np.allclose(traj.md, ref.md, rtol=0, atol=atol)
    assert np.allclose(traj.xyz, ref.xyz, rtol=0, atol=atol)
    q = np.linspace(0.0, min(traj.md[-1], ref.md[-1]), 257)
    assert np.allclose(traj.position(q), ref.position(q), rtol=0, atol=atol)


def test_sample_csv_in_feet_gives_the_trajectory_of_the_metric_csv_without_warning(tmp_path):
    ref = _reference(tmp_path)
    case, warned = _load(tmp_path, str(SAMPLE_CSV))
    assert warned == []  # its TVD/N/S/E/W/DLS (wellpathpy, rounded to 0.01) agree
    # same stations after the same ft -> m product: only round-off, 1e-12 of the 2743 m well
    _same(build_trajectory(case), ref, 1e-12 * ref.md[-1])


def test_sample_witsml_gives_the_trajectory_of_the_csv_without_warning(tmp_path):
    ref = _reference(tmp_path)
    case, warned = _load(tmp_path, str(SAMPLE_XML))
    assert warned == []
    # the XML gives md in metres to 0.001 m: stations move by <= 0.5 mm along the path
    _same(build_trajectory(case), ref, 1e-3)


def _variants():
    head, rows = _sample_rows()
    names = [h.split(" (")[0] for h in head]
    units = [h.split(" (")[1].rstrip(")") if " (" in h else "" for h in head]
    order = [2, 0, 6, 4, 1, 5, 3, 7]  # any column order
    out = {
        "brackets": ",".join(f"{n}[{u}]" if u else n for n, u in zip(names, units)),
        "units_row": ",".join(names) + "\n" + ",".join(units),
        "spelled_out": ",".join(["Azimuth (°)", "Measured Depth (ft)", "Inclination (°)", "True Vertical Depth (ft)",
                                 "Northing (ft)", "Easting (ft)", "Dogleg Severity (°/100ft)", "Remarks"]),
        "lower_case_no_position_units": ",".join(["azi[deg]", "md[ft]", "incl[deg]", "tvd", "ns", "ew", "dls", "x"]),
    }
    texts = {key: "Well: sample J-well\n" + h + "\n" + "".join(",".join(r) + "\n" for r in rows)
             for key, h in out.items()}
    perm = lambda cells: ",".join(cells[k] for k in order)  # noqa: E731
    texts["reordered"] = perm(head) + "\n" + "".join(perm(r) + "\n" for r in rows)
    texts["semicolon"] = texts["brackets"].replace(",", ";")
    texts["tab"] = texts["brackets"].replace(",", "\t")
    return texts


@pytest.mark.parametrize("layout", sorted(_variants()))
def test_csv_layouts_give_the_same_trajectory_without_warning(tmp_path, layout):
    ref = _reference(tmp_path)
    case, warned = _load(tmp_path, "s.csv", _variants()[layout])
    assert warned == []
    _same(build_trajectory(case), ref, 1e-12 * ref.md[-1])


def test_latin1_export_with_a_degree_sign_reads(tmp_path):
    ref = _reference(tmp_path)
    text = _variants()["spelled_out"]
    case, warned = _load(tmp_path, "s.csv", text.encode("cp1252"))
    assert warned == []
    _same(build_trajectory(case), ref, 1e-12 * ref.md[-1])


@pytest.mark.parametrize("style", ["prefixed", "no_namespace"])
def test_witsml_namespace_styles_give_the_same_trajectory(tmp_path, style):
    text = SAMPLE_XML.read_text()
    ref, _ = _load(tmp_path, str(SAMPLE_XML))
    if style == "prefixed":
        text = re.sub(r"<(/?)(?!\?|!)", r"<\1w:", text).replace('xmlns="', 'xmlns:w="')
    else:
        text = text.replace(' xmlns="http://www.witsml.org/schemas/1series"', "")
    case, warned = _load(tmp_path, "t.xml", text)
    assert warned == []
    _same(build_trajectory(case), build_trajectory(ref), 1e-12)


def _corrupt_csv(column, line_index, delta):
    lines = SAMPLE_CSV.read_text().splitlines()
    head = [k for k, x in enumerate(lines) if x.startswith("Azi")][0]
    j = [h.split(" ")[0] for h in lines[head].split(",")].index(column)
    cells = lines[head + 1 + line_index].split(",")
    cells[j] = f"{float(cells[j]) + delta:.2f}"
    lines[head + 1 + line_index] = ",".join(cells)
    return "\n".join(lines) + "\n", head + 2 + line_index


def test_cross_check_warns_on_a_corrupted_tvd_and_names_the_line(tmp_path):
    text, line = _corrupt_csv("TVD", 20, 5.0)  # 5 ft = 1.52 m, tolerance at MD ~1000 m: 0.3 m
    _, warned = _load(tmp_path, "s.csv", text)
    assert len(warned) == 1
    assert warned[0].startswith("well.survey_file 's.csv': column TVD disagrees") and f"line {line} " in warned[0]
    # 0.5 ft = 0.15 m, within the 0.1 m + 2e-4 MD tolerance at that depth: no warning
    text, _ = _corrupt_csv("TVD", 20, 0.5)
    assert _load(tmp_path, "s.csv", text)[1] == []


@pytest.mark.parametrize("column, delta, label", [("N/S", 10.0, "N/S"), ("E/W", -10.0, "E/W"), ("DLS", 1.0, "DLS")])
def test_cross_check_warns_on_other_corrupted_columns(tmp_path, column, delta, label):
    text, line = _corrupt_csv(column, 10, delta)
    _, warned = _load(tmp_path, "s.csv", text)
    assert len(warned) == 1 and f"column {label} disagrees" in warned[0] and f"line {line} " in warned[0]


def test_cross_check_ignores_a_tvd_datum_offset(tmp_path):
    lines = SAMPLE_CSV.read_text().splitlines()
    head = [k for k, x in enumerate(lines) if x.startswith("Azi")][0]
    for k in range(head + 1, len(lines)):
        cells = lines[k].split(",")
        cells[3] = f"{float(cells[3]) + 84.0:.2f}"  # TVD below mean sea level, KB 84 ft above
        lines[k] = ",".join(cells)
    assert _load(tmp_path, "s.csv", "\n".join(lines))[1] == []


def test_witsml_corrupted_tvd_warns_and_names_the_station(tmp_path):
    text = SAMPLE_XML.read_text()
    text = re.sub(r'(<trajectoryStation uid="ST-12">(?:(?!</trajectoryStation>).)*?<tvd uom="m" datum="KB">)([\d.]+)',
                  lambda m: m.group(1) + f"{float(m.group(2)) + 3.0:.3f}", text, flags=re.S)
    _, warned = _load(tmp_path, "t.xml", text)
    assert len(warned) == 1 and "column TVD" in warned[0] and "trajectoryStation[11] (uid 'ST-12')" in warned[0]


def test_cli_prints_the_warning_as_one_line_then_the_error(tmp_path):
    text, _ = _corrupt_csv("TVD", 20, 5.0)
    (tmp_path / "s.csv").write_text(text)
    case = (EXAMPLES_DIR / "academic-1.toml").read_text()
    case = re.sub(r"^survey = .*$", 'survey_file = "s.csv"', case, flags=re.M)
    case = case.replace("bottom_md = 11.0", "bottom_md = 10.0")  # string 11 m longer than the well: exit 2
    (tmp_path / "c.toml").write_text(case)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["static", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"), "--no-plots"])
    lines = err.getvalue().strip().splitlines()
    assert rc == 2 and len(lines) == 2
    assert lines[0].startswith("drillstring: warning: well.survey_file 's.csv': column TVD disagrees")
    assert lines[1].startswith("drillstring: error: string: got total length 11 m")
    assert not (tmp_path / "o" / "static.json").exists()


CSV_HEAD = "md[ft],inc[deg],azi[deg]\n"
BAD_CSV = [  # (content, start of the one-line message)
    ("", "well.survey_file 's.csv': got no data; expected a CSV file with a header naming md, inc and azi"),
    ("depth,angle\n0,0\n", "well.survey_file 's.csv' line 1 (header): got 'depth,angle'; expected columns md, inc, azi"),
    ("md,inc,azi\n0,0,0\n10,0,0\n", "well.survey_file 's.csv' line 1 column inc: got no unit; expected the angle unit"),
    ("md[kg],inc[deg],azi[deg]\n0,0,0\n", "well.survey_file 's.csv' line 1 column md unit: got 'kg'; expected a unit of length"),
    ("md[m],inc[deg],azi[m]\n0,0,0\n", "well.survey_file 's.csv' line 1 column azi unit: got 'm'; expected a unit of angle"),
    ("md[m],inc[deg],azi[furlongs per fortnight]\n0,0,0\n", "well.survey_file 's.csv' line 1 column azi unit: got "),
    ("md[m],inc[deg],inclination[deg],azi[deg]\n0,0,0,0\n",
     "well.survey_file 's.csv' line 1 (header): got 'inclination[deg]'; expected one inc column"),
    (CSV_HEAD + "0,0,0\n100,ninety,0\n", "well.survey_file 's.csv' line 3 column inc: got 'ninety'; expected a number"),
    (CSV_HEAD + "0,0,0\n100,nan,0\n", "well.survey_file 's.csv' line 3 column inc: got 'nan'; expected a finite number"),
    (CSV_HEAD + "0,0,0\n100,0,inf\n", "well.survey_file 's.csv' line 3 column azi: got 'inf'; expected a finite number"),
    (CSV_HEAD + "0,0,0\n100,0\n", "well.survey_file 's.csv' line 3 column azi: got ''; expected a number"),
    (CSV_HEAD + "0,0,0\n100,0,0\n90,5,0\n", "well.survey_file 's.csv' line 4 md: got 90; expected > md 100 at line 3 (MD strictly increasing)"),
    (CSV_HEAD + "0,0,0\n100,0,0\n100,5,0\n", "well.survey_file 's.csv' line 4 md: got 100; expected > md 100 at line 3"),
    (CSV_HEAD + "10,0,0\n100,0,0\n", "well.survey_file 's.csv' line 2 md: got 10; expected 0 m"),
    (CSV_HEAD + "0,0,0\n100,190,0\n", "well.survey_file 's.csv' line 3 inc: got 190; expected an inclination in [0, 180] deg"),
    (CSV_HEAD + "0,0,0\n", "well.survey_file 's.csv': md: got [0.0]; expected at least 2 survey stations"),
    (CSV_HEAD + "0,0,0\n100,180,0\n", "well.survey_file 's.csv' line 3 inc: got 180; expected a dogleg below 180 deg"),
    (b"md[m],inc[deg],azi[deg]\n0,0,0\x00\n", "well.survey_file 's.csv': got a binary file; expected a text file"),
]


@pytest.mark.parametrize("content, message", BAD_CSV, ids=[m[1].split(": got ")[0][18:] + f"#{k}" for k, m in enumerate(BAD_CSV)])
def test_bad_csv_gives_one_line_naming_file_line_value_and_expected(tmp_path, content, message):
    assert _error(tmp_path, "s.csv", content).startswith(message)


def _station(md, incl="0", azi="0", uom_md=' uom="m"', uid="s"):
    return (f'<trajectoryStation uid="{uid}"><md{uom_md}>{md}</md><incl uom="dega">{incl}</incl>'
            f'<azi uom="dega">{azi}</azi></trajectoryStation>')


def _xml(*stations):
    return ('<?xml version="1.0"?><trajectorys xmlns="http://www.witsml.org/schemas/1series" version="1.4.1.1">'
            '<trajectory uid="t">' + "".join(stations) + "</trajectory></trajectorys>")


BAD_XML = [
    ("<trajectorys><trajectory>", "well.survey_file 't.xml' line 1 column 26: got malformed XML; expected a well-formed"),
    ("<wells><well/></wells>", "well.survey_file 't.xml': got 0 trajectory elements under <wells>; expected one WITSML"),
    (_xml(_station(0), '<trajectoryStation uid="b"><md uom="m">10</md><azi uom="dega">0</azi></trajectoryStation>'),
     "well.survey_file 't.xml' trajectoryStation[1] (uid 'b'): got no <incl>; expected a <incl uom=\"...\"> element"),
    (_xml(_station(0), _station(10, uom_md="")),
     "well.survey_file 't.xml' trajectoryStation[1] (uid 's') md: got no uom attribute (value '10'); expected a unit of length"),
    (_xml(_station(0), _station(10, uom_md=' uom="dega"')),
     "well.survey_file 't.xml' trajectoryStation[1] (uid 's') md uom: got 'dega'; expected a unit of length"),
    (_xml(_station(0), _station("ten")),
     "well.survey_file 't.xml' trajectoryStation[1] (uid 's') md: got 'ten'; expected a number"),
    (_xml(_station(0), _station(20, uid="b"), _station(10, uid="c")),
     "well.survey_file 't.xml' trajectoryStation[2] (uid 'c') md: got 10; expected > md 20 at trajectoryStation[1] (uid 'b')"),
    (_xml(_station(0), _station(10, incl="-3")),
     "well.survey_file 't.xml' trajectoryStation[1] (uid 's') incl: got -3; expected an inclination in [0, 180] deg"),
    (_xml(_station(0)) + _xml(_station(0)).replace('<?xml version="1.0"?>', ""),
     "well.survey_file 't.xml' line 1 column"),
    # hostile XML: an entity-expansion bomb and an external entity are refused by the parser
    ('<?xml version="1.0"?><!DOCTYPE t [<!ENTITY a "aaaaaaaaaa">' + "".join(
        f'<!ENTITY {b} "{("&" + a + ";") * 10}">' for a, b in zip("abcdefg", "bcdefgh")) + "]><t>&h;</t>",
     "well.survey_file 't.xml' line 1 column"),
    ('<?xml version="1.0"?><!DOCTYPE t [<!ENTITY x SYSTEM "file:///etc/passwd">]><t>&x;</t>',
     "well.survey_file 't.xml' line 1 column 79: got malformed XML; expected a well-formed WITSML 1.4.1.1 trajectory file (undefined entity"),
]


@pytest.mark.parametrize("content, message", BAD_XML, ids=[f"xml{k}" for k in range(len(BAD_XML))])
def test_bad_witsml_gives_one_line_naming_file_element_value_and_expected(tmp_path, content, message):
    assert _error(tmp_path, "t.xml", content).startswith(message)


def test_missing_survey_file_names_it(tmp_path):
    msg = _error(tmp_path, "missing.csv", None)
    assert msg.startswith("well.survey_file: got 'missing.csv'; expected a readable survey file")


def test_two_trajectories_in_one_witsml_file_are_refused(tmp_path):
    text = _xml(_station(0), _station(10)).replace("</trajectorys>", '<trajectory uid="u"/></trajectorys>')
    assert _error(tmp_path, "t.xml", text).startswith(
        "well.survey_file 't.xml': got 2 trajectory elements under <trajectorys>; expected one")


def test_the_documentation_shows_both_sample_files():
    doc = (EXAMPLES_DIR.parents[1] / "docs" / "case-format.md").read_text()
    for sample in (SAMPLE_CSV, SAMPLE_XML):
        assert sample.name in doc
    head = [x for x in SAMPLE_CSV.read_text().splitlines() if x.startswith("Azi")][0]
    assert head in doc  # the documented header is the sample's
    assert (SAMPLE_XML.read_text().splitlines()[3]) in doc
