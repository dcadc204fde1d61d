"""The Campbell sweep along the drilled depth: the case at a bit depth (exact string length,
survey and sections cut at the bit), case values by dotted path with units, and the sweep's
critical speeds at the case's own depth equal to those of `drillstring campbell` on the case."""
from __future__ import annotations

import distributed  # noqa: F401  (the test extra installs it: a missing one fails here, not skipped)
import numpy as np
import pytest

from drillstring.cli.main import main
from drillstring.model.case_load import load_case
from drillstring.model.errors import CaseError
from drillstring.sweep.depth import case_at_depth, si_value


@pytest.fixture(scope="module")
def p3d():
    return load_case("paper-3d")


def test_case_at_depth_lengthens_the_drill_pipe_and_cuts_the_well_at_the_bit(p3d):
    c = case_at_depth(p3d, 1000.0)
    # paper-3d: 104.8 m below and above the drill pipe (BHA 95.5 m + 4.3 m pup... = 2000 - 206 x 9.2);
    # 1000 m: 97 joints of 9.2 m (892.4 m) and a 2.8 m make-up pup joint
    rest = 2000.0 - 206 * 9.2
    n = int((1000.0 - rest) // 9.2)
    assert c.string[5].count == n == 97
    assert c.string[-1].name == "make-up pup joint"
    assert c.string[-1].length == pytest.approx(1000.0 - rest - n * 9.2, abs=1e-9)
    assert c.string_length == pytest.approx(1000.0, abs=1e-9)
    assert c.well.survey.md[-1] == 1000.0 and c.well.sections[-1].bottom_md == 1000.0
    assert [s.name for s in c.well.sections] == ["casing 1", "casing 2"]
    md, inc = np.asarray(p3d.well.survey.md), np.asarray(p3d.well.survey.inc)
    assert c.well.survey.inc[-1] == pytest.approx(np.interp(1000.0, md, inc), abs=1e-12)


def test_case_at_its_own_depth_is_the_case(p3d):
    c = case_at_depth(p3d, p3d.string_length)
    assert c.string == p3d.string and c.well.sections == p3d.well.sections


def test_a_remainder_shorter_than_a_metre_takes_one_joint_with_it(p3d):
    rest = 2000.0 - 206 * 9.2
    c = case_at_depth(p3d, rest + 50 * 9.2 + 0.3)
    assert c.string[5].count == 49 and c.string[-1].length == pytest.approx(9.5, abs=1e-9)


def test_depth_shallower_than_the_bha_is_refused(p3d):
    with pytest.raises(CaseError, match="--bit-depths"):
        case_at_depth(p3d, 50.0)


def test_case_value_with_unit_is_validated_by_the_case_schema(p3d):
    assert si_value(p3d, "fluid.density", "10 ppg") == pytest.approx(10 * 0.45359237 / 0.003785411784, rel=1e-12)
    with pytest.raises(CaseError, match="fluid.density"):
        si_value(p3d, "fluid.density", "3 m")
    with pytest.raises(CaseError, match="a case key"):
        si_value(p3d, "fluid.colour", 1.0)


@pytest.mark.parametrize("args, words", [
    (["--bit-depths", "50:2000:3"], "--bit-depths"),
    (["--bit-depths", "500:2000:0"], "at least one value"),
    (["--bit-depths", "500 kN:2000 m:3"], "another dimension"),
    (["--bit-depths", "1000:2000:2", "--grid", "fluid.density=3m:4m:2"], "fluid.density"),
])
def test_bad_campbell_sweep_input_is_one_line_and_exit_2(args, words, capsys, tmp_path):
    code = main(["campbell-sweep", "paper-3d", *args, "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err


def test_sweep_critical_speeds_at_the_case_depth_equal_the_campbell_command(p3d, tmp_path):
    from drillstring.report.campbell_report import run_campbell
    from drillstring.sweep.campbell_sweep import depth_axis, run_campbell_sweep
    from drillstring.sweep.engine import dask_client

    speeds = np.linspace(0.0, 100.0, 11)
    with dask_client(1, processes=False) as client:
        res = run_campbell_sweep(p3d, depth_axis("1500,2000"), (), tmp_path, client, speeds_rpm=speeds, n_modes=4,
                                 orders=(1,), progress=False)
    ds = res.dataset
    assert (ds["status"].values == 1).all(), ds["error"].values
    ref = run_campbell(p3d, tmp_path / "ref", speeds_rpm=speeds, n_modes=4, orders=(1,), plots=False)
    crit = sorted(c.rpm for c in ref.critical_speeds if c.order == 1 and c.rpm > 0)
    got = ds["critical_rpm"].sel(bit_depth=2000.0, order=1).values
    np.testing.assert_allclose(got[np.isfinite(got)], crit, rtol=1e-12)
    assert ds["n_dofs"].sel(bit_depth=1500.0) < ds["n_dofs"].sel(bit_depth=2000.0)  # a shorter string
