"""Run statistics and the reduced-against-full comparison (cosim/run_stats.py, issue 11 item 3):
exact values on synthetic records, and a recorded run of a real FMU."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring.cosim.run_stats import (OUTPUTS, WHIRL_FACTOR, RunRecord, compare_statistics, record_run,
                                         run_statistics)
from drillstring.cosim.scenario import parse_scenario


def _record(t, **y):
    base = {n: np.zeros_like(t) for n in OUTPUTS}
    base.update(y)
    om = base["omega_bit"]
    return RunRecord(t=t, y=base, omega_set=np.full_like(t, 5.0), wob_set=np.full_like(t, 1e4),
                     stuck=np.abs(om) < 0.25)


def test_statistics_of_sinusoids_equal_their_closed_forms():
    """omega = 5 + sin(2 pi 2 t) over whole periods: mean 5, std 1/sqrt(2), SSI (6 - 4)/(2 5) = 0.2;
    bit_lateral = 1e-3 sin(2 pi 3 t): its largest value 1e-3 and its spectral peak at 3 Hz (Welch
    on 10 s at 1 kHz, parabolic refinement: well inside a 0.1 Hz bin); the p99 of a linear ramp
    0..1 is 0.99; the window starts at t_from."""
    t = np.arange(0, 20.0, 1e-3)
    rec = _record(t, omega_bit=np.where(t >= 10, 5 + np.sin(2 * np.pi * 2 * t), 0.0),
                  bit_lateral=1e-3 * np.sin(2 * np.pi * 3 * t),
                  contact_force_max=np.where(t >= 10, (t - 10) / 10, 7.0), torque_surface=np.full_like(t, 3e3))
    s = run_statistics(rec, 10.0, bit_clearance=1e-3)
    assert s["omega_bit_mean"] == pytest.approx(5.0, abs=1e-9)
    assert s["omega_bit_std"] == pytest.approx(1 / math.sqrt(2), rel=1e-6)
    assert s["ssi"] == pytest.approx(0.2, rel=1e-6)
    assert s["stick_fraction"] == 0.0 and s["stick_slip"] == 0.0
    assert s["lateral_max"] == pytest.approx(1e-3, rel=1e-6)
    assert s["whirl"] == 0.0  # 1e-3 < 1.25 x 1e-3
    assert s["lateral_peaks_hz"][0] == pytest.approx(3.0, abs=0.01)
    assert s["contact_force_p99"] == pytest.approx(0.99, abs=1e-3)
    assert s["contact_force_max"] == pytest.approx(1.0, abs=1e-3)
    assert s["torque_mean"] == 3e3 and s["torque_std"] == 0.0
    # whirl beyond WHIRL_FACTOR x the clearance; a bit that stops is stick-slip
    s2 = run_statistics(_record(t, omega_bit=np.where(t % 1 < 0.5, 0.0, 10.0),
                                bit_lateral=np.full_like(t, 1.3e-3)), 10.0, bit_clearance=1e-3)
    assert s2["whirl"] == 1.0 and 1.3 > WHIRL_FACTOR
    assert s2["stick_slip"] == 1.0 and s2["stick_fraction"] == pytest.approx(0.5, abs=1e-3)


def test_statistics_refuse_a_window_past_the_end_of_the_run():
    t = np.arange(0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="t_from"):
        run_statistics(_record(t, omega_bit=np.ones_like(t)), 2.0, 1e-3)


def test_comparison_measures_each_target_in_its_own_unit():
    ref = {"omega_bit_mean": 10.0, "omega_bit_std": 1.0, "ssi": 0.30, "torque_mean": 1e4, "torque_std": 0.0,
           "contact_force_p99": 1e5, "stick_slip": 1.0, "whirl": 0.0}
    red = {"omega_bit_mean": 10.4, "omega_bit_std": 1.6, "ssi": 0.34, "torque_mean": 1.06e4, "torque_std": 450.0,
           "contact_force_p99": 1.25e5, "stick_slip": 1.0, "whirl": 1.0}
    c = compare_statistics(red, ref)
    assert c["omega_bit_mean"][0] == pytest.approx(0.04) and c["omega_bit_mean"][2]
    assert c["omega_bit_std"][0] == pytest.approx(0.06) and not c["omega_bit_std"][2]  # 0.6 / mean 10
    assert c["ssi"][0] == pytest.approx(0.04) and c["ssi"][2]  # absolute
    assert not c["torque_mean"][2]
    assert c["torque_std"][0] == pytest.approx(0.045) and c["torque_std"][2]  # 450 / mean 1e4
    assert c["contact_force_p99"][0] == pytest.approx(0.25) and c["contact_force_p99"][2]
    assert c["stick_slip"][2] and not c["whirl"][2]


def test_recorded_run_holds_every_communication_point_and_the_integer_contact_count(tmp_path):
    """academic-1's reduced FMU at its export state: 201 points over 0.2 s at 1 ms; n_contacts
    (an Integer output) read at each point equals the FMU's own value at the end."""
    from drillstring.fmu.export import export_fmu
    fmu = export_fmu("academic-1", tmp_path / "a1.fmu", 2)
    sc = parse_scenario({"name": "t", "duration": 0.2, "step": 1e-3, "drive": {"mode": "speed"}}, "t")
    rec = record_run(fmu, sc)
    assert rec.error == "" and rec.t.size == 201
    assert np.allclose(np.diff(rec.t), 1e-3)
    n = rec.y["n_contacts"]
    assert np.all(n == np.round(n)) and n[-1] >= 1  # the tube rests on its stop
