"""Scenario files: units, piecewise-linear set-points, one-line errors, built-ins."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring.cosim.scenario import (ScenarioError, list_scenarios, load_scenario, parse_scenario,
                            schedule, setpoints)
from drillstring.model.units import RAD_PER_S_PER_RPM

BASE = {"name": "s", "duration": "10 s", "step": "1 ms"}


def test_units_are_converted_to_si():
    sc = parse_scenario({**BASE, "step": "0.5 ms", "rpm": {"initial": "60 rpm"},
                         "wob": {"initial": "25 klbf"}})
    assert sc.step == 5e-4 and sc.duration == 10.0 and sc.n_steps == 20000
    assert sc.rpm.initial == pytest.approx(2 * math.pi)
    assert sc.wob.initial == pytest.approx(25e3 * 4.4482216152605)


def test_ramp_and_step_schedule_exact_values():
    sc = parse_scenario({**BASE, "rpm": {"initial": "60 rpm", "changes": [
        {"at": "1 s", "to": "120 rpm", "ramp": "2 s"}, {"at": "5 s", "to": "30 rpm"}]}})
    t = np.array([0.0, 0.999, 1.0, 2.0, 3.0, 4.0, 4.999, 5.0, 9.0])
    v = schedule(sc.rpm.initial, sc.rpm.changes, t) / RAD_PER_S_PER_RPM
    np.testing.assert_allclose(v, [60, 60, 60, 90, 120, 120, 120, 30, 30], rtol=1e-12)


def test_off_bottom_then_on_bottom_ramp_and_pulse():
    sc = parse_scenario({**BASE, "wob": {"initial": "40 kN", "off_bottom_until": "2 s",
                                         "on_bottom_ramp": "1 s"},
                         "pulses": [{"input": "rpm", "at": "6 s", "width": "0.5 s",
                                     "amplitude": "6 rpm"}]})
    t = np.array([0.0, 1.99, 2.0, 2.5, 3.0, 6.0, 6.49, 6.5])
    sp = setpoints(sc, t, rpm0=1.0, wob0=7.0)
    np.testing.assert_allclose(sp["wob_set"], [0, 0, 0, 20e3, 40e3, 40e3, 40e3, 40e3])
    np.testing.assert_allclose(sp["omega_set"] - 1.0, [0, 0, 0, 0, 0, 6 * RAD_PER_S_PER_RPM, 6 * RAD_PER_S_PER_RPM, 0],
                               atol=1e-15)


def test_missing_initial_takes_the_fmu_start_values():
    sp = setpoints(parse_scenario(BASE), np.array([0.0, 5.0]), rpm0=3.0, wob0=1e4)
    assert list(sp["omega_set"]) == [3.0, 3.0] and list(sp["wob_set"]) == [1e4, 1e4]


@pytest.mark.parametrize("data, expected", [
    ({**BASE, "duration": "10 kg"}, "duration: got '10 kg'; expected a finite time"),
    ({**BASE, "speed": 3}, "speed: got 3; expected no such key"),
    ({"duration": 1, "step": 0.001}, "name: got <missing>"),
    ({**BASE, "duration": "10.0005 s"}, "duration: got 10.0005; expected a whole number of steps"),
    ({**BASE, "step": -1}, "step: got -1.0; expected greater than 0"),
    ({**BASE, "drive": {"mode": "fast"}}, "drive.mode: got 'fast'; expected 'speed', 'pi'"),
    ({**BASE, "rpm": {"changes": [{"at": 1, "to": 1}, {"at": 2, "to": "5 kN"}]}},
     "rpm.changes[1].to: got '5 kN'; expected a finite angular velocity"),
    ({**BASE, "rpm": {"changes": [{"at": 1, "to": 1, "ramp": 5}, {"at": 2, "to": 3}]}},
     "rpm.changes[1].at: got 2; expected >= 6 s"),
    ({**BASE, "pulses": [{"input": "wob", "at": 1, "width": 1, "amplitude": "3 rpm"}]},
     "pulses[0].amplitude: got '3 rpm'; expected a finite force"),
    ({**BASE, "pulses": [{"input": "hook", "at": 1, "width": 1, "amplitude": 1}]},
     "pulses[0].input: got 'hook'"),
    ({**BASE, "output": {"interval": "1.5 ms"}},
     "output.interval: got 0.0015; expected a whole multiple of the step"),
    ({**BASE, "duration": "nan s"}, "duration: got 'nan s'; expected a finite time"),
])
def test_bad_scenarios_give_one_line_naming_field_value_expectation(data, expected):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "x.toml")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("x.toml: ")
    assert expected in msg, msg


def test_toml_syntax_and_unknown_name(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ScenarioError, match="bad.toml: got invalid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="scenario: got 'nope'; expected a TOML file or one of"):
        load_scenario("nope")


def test_builtin_scenarios_load():
    names = list_scenarios()
    assert {"constant-speed-impulse", "rpm-ramp", "stick-slip-pi", "soft-torque",
            "bench-60s"} <= set(names)
    for n in names:
        sc = load_scenario(n)
        assert sc.n_steps * sc.step == pytest.approx(sc.duration)
    assert load_scenario("soft-torque").drive.mode == "soft_torque"


def test_a_misspelt_key_is_named_with_the_key_it_was_meant_to_be(tmp_path):
    p = tmp_path / "typo.toml"
    p.write_text('name = "typo"\ndurtion = 10\nstep = 0.001\n')
    with pytest.raises(ScenarioError, match=r"typo.toml: durtion: got 10; expected no such key "
                                            r"\(did you mean 'duration'\?\)"):
        load_scenario(p)
