"""Buckling diagnosis and torque along the bend, against closed forms and conservation laws.

- Vertical string, free (not held) bit: the straight state loses stability at the heavy-string
  load ``W = |a'_1| (E I w^2)^(1/3)`` (``a'_1`` the first zero of Ai', model/buckling.py). The
  lowest mode spans a few ``m = (E I / w)^(1/3)`` = 17 m over 1 m elements: the FE critical load
  is within 0.1 % of it, so 3 % above it the state must be reported unstable and 3 % below not.
- Dawson-Paslay: the closed form itself (``2 sqrt(E I w sin(alpha)/r)``).
- Torque along the bend ("bend" reading): a Kirchhoff rod carries its twist moment unchanged
  but for the distributed friction torque, so surface torque = TOB + sum of the wall friction
  torques; the paper's reading loses most of it to bending on paper-3d (documented).
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.special as ss

from corpus import case_dict, corpus
from drillstring.model.buckling import AIRY_DERIVATIVE_ZERO, BucklingError, buckling_loads
from drillstring.model.case_load import case_from_dict
from drillstring.model.pipeline import build_model, solve_model_static

OD, ID, E, RHO, G_ACC = 0.127, 0.108, 2.1e11, 7860.0, 9.81
EI = E * np.pi / 4 * ((OD / 2) ** 4 - (ID / 2) ** 4)
W_LEN = RHO * np.pi / 4 * (OD**2 - ID**2) * G_ACC  # dry weight per length [N/m]
W_CRIT = AIRY_DERIVATIVE_ZERO * np.cbrt(EI * W_LEN**2)


def vertical(wob: float, L: float = 300.0) -> dict:
    return {"name": "vertical", "well": {
        "survey": {"md": [0, L], "inc": [0, 0], "azi": [0, 0], "angle_unit": "deg"},
        "sections": [{"kind": "open_hole", "bottom_md": L, "inner_diameter": 0.216}]},
        "string": [{"kind": "pipe", "length": 10.0, "outer_diameter": OD, "inner_diameter": ID, "count": int(L // 10)}],
        "material": {"rho": RHO, "E": E, "nu": 0.3}, "loads": {"wob": wob, "rpm": 60.0},
        "mesh": {"max_element_length": 1.0}}


def test_airy_constant_is_the_first_zero_of_the_airy_derivative():
    assert AIRY_DERIVATIVE_ZERO == pytest.approx(-ss.ai_zeros(1)[1][0], rel=1e-14)


def test_vertical_string_just_below_the_heavy_string_load_is_stable():
    s = solve_model_static(build_model(case_from_dict(vertical(0.97 * W_CRIT))), check=True)
    assert s.converged


def test_vertical_string_above_the_heavy_string_load_is_reported_buckled_at_the_bottom():
    with pytest.raises(BucklingError, match="sinusoidal buckling") as exc:
        solve_model_static(build_model(case_from_dict(vertical(1.03 * W_CRIT))), check=True)
    msg = str(exc.value)
    assert "\n" not in msg and "vertical heavy-string critical" in msg
    lo, hi = (float(x) for x in msg.split(" at MD ")[1].split(" m")[0].split("-"))
    assert hi == pytest.approx(300.0) and 300.0 - lo < 5 * np.cbrt(EI / W_LEN)  # at the bit, a few m long
    assert f"{W_CRIT / 1e3:.4g} kN" in msg


def test_dawson_paslay_load_of_a_horizontal_pipe_is_the_closed_form():
    d = vertical(0.0)
    d["well"]["survey"] = {"md": [0, 300], "inc": [90, 90], "azi": [0, 0], "angle_unit": "deg"}
    m = build_model(case_from_dict(d)).mesh
    b = buckling_loads(m, G_ACC, np.zeros(m.n_el))
    dp = 2 * np.sqrt(EI * W_LEN / (0.108 - OD / 2))
    assert b.sinusoidal == pytest.approx(np.full(m.n_el, dp), rel=1e-12)
    assert b.helical == pytest.approx(np.sqrt(2) * b.sinusoidal, rel=1e-12)


def j_well() -> dict:
    spec = next(s for s in corpus() if s.name == "k1000-i60-v0")
    return case_dict(spec, coarse=True)


@pytest.mark.parametrize("name", ["paper-3d", "j-well"])
def test_surface_torque_is_tob_plus_wall_friction_torques_within_1_percent(name):
    case = "paper-3d" if name == "paper-3d" else case_from_dict(j_well())
    m = build_model(case)
    s = solve_model_static(m, check=True)
    balance = m.case.loads.tob + np.sum(np.abs(s.friction_torque[s.in_contact]))
    assert s.surface_torque == pytest.approx(balance, rel=0.01)
    assert s.torque[0] == pytest.approx(s.surface_torque, rel=1e-6)


def test_paper_reading_loses_most_of_the_torque_to_bending_on_paper_3d():
    m = build_model("paper-3d")
    s = solve_model_static(m, reading="paper")
    balance = m.case.loads.tob - np.sum(s.friction_torque)
    assert s.surface_torque < 0.5 * balance


def test_cli_reports_buckling_in_one_line_with_exit_1_and_writes_no_static_json(tmp_path):
    toml = f"""name = "vertical"
[well]
survey = {{ md = [0.0, 300.0], inc = [0.0, 0.0], azi = [0.0, 0.0], angle_unit = "deg" }}
[[well.sections]]
kind = "open_hole"
bottom_md = 300.0
inner_diameter = 0.216
[[string]]
kind = "pipe"
length = 10.0
outer_diameter = {OD}
inner_diameter = {ID}
count = 30
[material]
rho = {RHO}
E = {E}
nu = 0.3
[loads]
wob = {1.03 * W_CRIT}
rpm = 60.0
[mesh]
max_element_length = 1.0
"""
    path = tmp_path / "vertical.toml"
    path.write_text(toml)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "drillstring.cli", "static", str(path), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "sinusoidal buckling" in lines[0] and "MD" in lines[0]
    assert not (out / "static.json").exists()
