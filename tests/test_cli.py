"""The ``drillstring`` command line: documented outputs and one-line errors with exit code 2."""
from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from drillstring.cli.export_fmu import BASES, BASIS_KW, DEFAULT_MODES

STATIC_KEYS = {
    "nodes": {"md", "xyz", "u", "v", "w", "theta_x", "theta_y", "theta_z", "radial_displacement", "clearance",
              "in_contact", "normal_force", "friction_force", "friction_torque"},
    "elements": {"md_start", "md_end", "axial_force", "torque"},
    "reactions": {"hook_load", "surface_torque"},
    "solver": {"converged", "iterations", "residual"},
}


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "drillstring.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_examples_lists_the_built_in_cases():
    out = run("examples")
    assert out.returncode == 0
    assert {"academic-1", "academic-2", "academic-3", "academic-3b", "paper-3d"} <= set(out.stdout.split())


def test_static_writes_the_documented_json_and_plots(tmp_path):
    out = run("static", "academic-2", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "static.json").read_text())
    for group, keys in STATIC_KEYS.items():
        assert keys <= set(data[group]), group
    n = len(data["nodes"]["md"])
    assert all(len(data["nodes"][k]) == n for k in STATIC_KEYS["nodes"])
    assert len(data["elements"]["axial_force"]) == n - 1
    assert data["solver"]["converged"] is True
    assert sum(data["nodes"]["in_contact"]) >= 3
    assert {p.name for p in tmp_path.glob("*.png")} >= {"radial_displacement.png", "contact_forces.png",
                                                        "axial_force_torque.png"}


PIPE = "[[string]]\nkind='pipe'\nlength=11.0\nouter_diameter=0.12\ninner_diameter=0.08\n"
BAD_CASES = {
    "id_ge_od": ("[[string]]\nkind='pipe'\nlength=11.0\nouter_diameter=0.12\ninner_diameter=0.12\n", "inner_diameter"),
    "unknown_key": ("[[string]]\nkind='pipe'\nlength=11.0\nouter_diameter=0.12\ninner_diameter=0.08\ncolour='red'\n", "colour"),
    "bad_unit": ("[[string]]\nkind='pipe'\nlength='11 blargs'\nouter_diameter=0.12\ninner_diameter=0.08\n", "length"),
    "mismatched_unit": ("[[string]]\nkind='pipe'\nlength='11 kg'\nouter_diameter=0.12\ninner_diameter=0.08\n", "length"),
    "wider_than_hole": ("[[string]]\nkind='pipe'\nlength=11.0\nouter_diameter=0.15\ninner_diameter=0.08\n", "outer_diameter"),
    "longer_than_well": ("[[string]]\nkind='pipe'\nlength=12.0\nouter_diameter=0.12\ninner_diameter=0.08\n", "length"),
    "nan": ("[[string]]\nkind='pipe'\nlength=nan\nouter_diameter=0.12\ninner_diameter=0.08\n", "length"),
    "survey_md_not_increasing": (PIPE, "md", "md = [0.0, 11.0]", "md = [0.0, 0.0]"),
    "inclination_out_of_range": (PIPE, "inc", "inc = [90.0, 90.0]", "inc = [90.0, 190.0]"),
}
HEAD = """name = "bad"
[well]
survey = { md = [0.0, 11.0], inc = [90.0, 90.0], azi = [0.0, 0.0], angle_unit = "deg" }
[[well.sections]]
kind = "open_hole"
bottom_md = 11.0
inner_diameter = 0.14
[material]
rho = 7860.0
E = 2.1e11
nu = 0.3
"""


@pytest.mark.parametrize("key", sorted(BAD_CASES))
def test_bad_case_gives_one_line_error_exit_2_and_no_traceback(tmp_path, key):
    text, field, *edit = BAD_CASES[key]
    head = HEAD.replace(*edit) if edit else HEAD
    f = tmp_path / "bad.toml"
    f.write_text(head + text)
    out = run("static", str(f), "--out", str(tmp_path / "o"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert field in lines[0]
    assert not (tmp_path / "o" / "static.json").exists()


def test_scenarios_lists_the_built_in_scenarios_with_their_descriptions():
    from drillstring.cosim.scenario import list_scenarios

    out = run("scenarios")
    assert out.returncode == 0, out.stderr
    names = [line.split()[0] for line in out.stdout.splitlines()]
    assert names == list_scenarios() and "rpm-ramp" in names
    assert all(len(line.split()) > 1 for line in out.stdout.splitlines())  # each has its description


def test_out_naming_an_existing_file_is_a_one_line_error(tmp_path):
    f = tmp_path / "taken.json"
    f.write_text("{}")
    for cmd in (("static", "academic-1"), ("campbell", "academic-1")):
        out = run(*cmd, "--out", str(f))
        assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
        assert "--out: got" in out.stderr and "an existing file; expected a folder" in out.stderr


@pytest.mark.parametrize("damage", ["random", "corrupt_chunk"])
def test_compare_refuses_a_damaged_mcap_in_one_line(tmp_path, damage):
    import numpy as np

    from drillstring.cosim.mcap_log import McapLog

    path = tmp_path / "run.mcap"
    rng = np.random.default_rng(0)
    if damage == "random":
        path.write_bytes(rng.bytes(50_000))
    else:
        with McapLog(path, start_ns=0) as log:
            for k in range(20_000):
                log.scalars("/surface", k * 1e-3, (float(k), 1.0, 2.0, 0.0))
        from mcap.reader import make_reader

        with open(path, "rb") as fh:  # damage the middle of the first chunk's compressed records
            chunk = make_reader(fh).get_summary().chunk_indexes[0]
        data = bytearray(path.read_bytes())
        mid = chunk.chunk_start_offset + chunk.chunk_length // 2
        data[mid:mid + 2000] = rng.bytes(2000)
        path.write_bytes(bytes(data))
    (tmp_path / "camp").mkdir()
    out = run("compare", str(path), "--campbell", str(tmp_path / "camp"), "--out", str(tmp_path / "cmp"))
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "Traceback" not in out.stderr and "run.mcap" in out.stderr
    assert not (tmp_path / "cmp" / "compare.json").exists()


def test_contact_model_choices_are_the_model_stages_readings():
    from drillstring.cli.campbell import CONTACT_MODELS
    from drillstring.model.linearize import CONTACT_MODELS as MODEL_READINGS

    assert CONTACT_MODELS == MODEL_READINGS


def test_export_fmu_help_default_is_the_fmu_default():
    from drillstring.fmu.reduced import DEFAULT_MODES as FMU_DEFAULT

    assert DEFAULT_MODES == FMU_DEFAULT


def test_export_fmu_basis_option_exports_the_interface_basis_and_is_refused_for_the_full_model(tmp_path):
    """``--basis interface`` exports the reduced model of ``reduce_case(..., basis="interface",
    margin=1e9)`` (its coordinate count: one ``q_k`` variable per coordinate in the model
    description), not the default basis, whose count on academic-1 differs; with ``--model full``
    it is a one-line error naming the option (exit 2)."""
    import zipfile

    from drillstring.fmu.reduce import reduce_case

    def n_coords(path):
        xml = zipfile.ZipFile(path).read("modelDescription.xml").decode()
        return len(set(re.findall(r'name="q_([0-9]+)"', xml)))

    want = {b: reduce_case("academic-1", n_modes=DEFAULT_MODES, **BASIS_KW[b])[0].n for b in BASES}
    assert want["interface"] != want["modes"]  # precondition: the two bases differ here
    for b in BASES:
        out = run("export-fmu", "academic-1", "--out", str(tmp_path / f"{b}.fmu"), "--basis", b)
        assert out.returncode == 0, out.stderr
        assert n_coords(tmp_path / f"{b}.fmu") == want[b]
    out = run("export-fmu", "academic-1", "--out", str(tmp_path / "f.fmu"), "--basis", "interface", "--model", "full")
    assert out.returncode == 2 and not (tmp_path / "f.fmu").exists()
    assert out.stderr.strip().splitlines() == ["drillstring: error: --basis: got interface; expected only with --model reduced"]


def test_campbell_of_a_renamed_case_takes_its_defaults_from_the_content_and_lists_every_critical_speed(tmp_path):
    from drillstring.model.case_load import EXAMPLES_DIR

    text = (EXAMPLES_DIR / "academic-3.toml").read_text().replace('name = "academic-3"', 'name = "my-well"', 1)
    (tmp_path / "my-well.toml").write_text(text)
    out = run("campbell", str(tmp_path / "my-well.toml"), "--out", str(tmp_path / "c"), "--no-plots")
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "c" / "campbell.json").read_text())
    assert data["case"] == "my-well"
    assert data["speeds_rpm"][-1] >= 4 * 250.0  # four times the case's 250 rpm at least
    assert data["unstable_ranges"], "academic-3's whirl instability must show with the defaults"
    listed = [line for line in out.stdout.splitlines() if line.strip().startswith("critical:")]
    assert len(listed) == len(data["critical_speeds"])
    static = json.loads((tmp_path / "c" / "static.json").read_text())  # the state it linearises around
    assert static["rpm"] == pytest.approx(data["static_rpm"])


def test_campbell_types_option_keeps_the_torsional_and_axial_modes(tmp_path):
    out = run("campbell", "academic-1", "--out", str(tmp_path), "--types", "T,L", "--modes", "4",
              "--speeds", "0:500:3", "--no-plots")
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "campbell.json").read_text())
    assert len(data["modes"]) == 4
    assert {m["type"][0] for m in data["modes"]} <= {"T", "L"}
    bad = run("campbell", "academic-1", "--out", str(tmp_path), "--types", "X")
    assert bad.returncode == 2 and "--types: got 'X'" in bad.stderr


def test_campbell_plots_are_drawn_and_a_figure_that_fails_fails_the_command_with_its_error(tmp_path):
    out = run("campbell", "academic-1", "--out", str(tmp_path / "ok"), "--speeds", "0:300:5", "--modes", "4")
    assert out.returncode == 0, out.stderr
    pngs = {"campbell.png", "campbell_alpha.png", "campbell_modes.png", "radial_displacement.png",
            "lateral_displacement.png", "contact_forces.png", "axial_force_torque.png", "buckling_margin.png"}
    assert {p.name for p in (tmp_path / "ok").iterdir()} == pngs | {"campbell.json", "campbell.csv", "static.json"}
    # a figure drawn in a worker process that raises: exit 1, its one-line error, no PNG at all
    code = ("import sys; import drillstring.report.static_report as s\n"
            "def bad(*a): raise OSError('disk full while drawing')\n"
            "s._STATIC_DRAW['contact_forces'] = bad\n"
            "from drillstring.cli.main import main\n"
            f"sys.exit(main(['campbell', 'academic-1', '--out', {str(tmp_path / 'bad')!r}, '--speeds', '0:300:5', "
            "'--modes', '4']))")
    bad = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines() == [
        "drillstring: error: drawing the figures failed: OSError: disk full while drawing"]
    assert not list((tmp_path / "bad").glob("*.png")) and not list((tmp_path / "bad").glob(".plots-*"))


def test_campbell_of_a_missing_case_is_a_one_line_error_and_leaves_no_plot_folder(tmp_path):
    out = run("campbell", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o"))
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not list((tmp_path / "o").glob(".plots-*"))
