"""Spectra vs Campbell: peak finding and matching on signals with known frequencies, the
compare command's outputs, and (when the drillstring FMU can be exported) the impulse test of
issue 5: a small impulse around the quasi-static state at constant speed gives dominant peaks
within 2 % of the Campbell frequencies."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drillstring.cosim.compare import compare
from drillstring.cosim.mcap_log import McapLog
from drillstring.cosim.mcap_read import read_log
from drillstring.cosim.sink import write_campbell
from drillstring.cosim.spectra import (Branch, CampbellData, CompareError, find_peaks, harmonic_series,
                                      label_peaks, load_campbell, speed_varies, track_ramp, welch)

FS = 1000.0


def _campbell(tmp_path=None):
    # branch 0 linear in speed: f = 2 + 0.01 rpm (3.2 Hz at 120 rpm); branch 1 constant 11 Hz
    data = {"speeds_rpm": [0.0, 100.0, 200.0], "modes": [
        {"branch": 0, "f_hz": [2.0, 3.0, 4.0], "alpha": [-0.1] * 3, "type": ["F"] * 3,
         "whirl": ["forward"] * 3},
        {"branch": 1, "f_hz": [11.0] * 3, "alpha": [-0.1] * 3, "type": ["T"] * 3,
         "whirl": ["none"] * 3}], "critical_speeds": [{"branch": 0, "order": 1, "rpm": 120.0,
                                                        "f_hz": 2.0, "type": "F"}]}
    if tmp_path is not None:
        (tmp_path / "campbell.json").write_text(json.dumps(data))
    return data


def test_welch_peaks_are_found_to_a_fraction_of_a_bin():
    rng = np.random.default_rng(1)
    t = np.arange(0, 30, 1 / FS)
    x = (1e-3 * np.sin(2 * np.pi * 3.2 * t) + 4e-4 * np.sin(2 * np.pi * 11.37 * t + 1)
         + 1e-6 * rng.standard_normal(t.size) + 0.01 * t)  # drift removed by the detrend
    f, p = welch(x, FS)
    df = f[1] - f[0]
    peaks = find_peaks(f, p, n_peaks=4)
    assert len(peaks) == 2
    assert abs(peaks[0][0] - 3.2) < 0.2 * df and abs(peaks[1][0] - 11.37) < 0.2 * df


def _branches(*pairs):
    """CampbellData.at-like dicts of constant branches ``(f_hz, type)``."""
    return [{"branch": i, "f_hz": f, "alpha": 0.0, "type": t, "whirl": "none"} for i, (f, t) in enumerate(pairs)]


def test_peaks_match_a_branch_within_one_bin_with_signed_relative_error():
    branches = CampbellData(np.array([0.0, 200.0]), (
        Branch(0, np.array([2.0, 4.0]), np.zeros(2), ("F", "F"), ("forward",) * 2),
        Branch(1, np.array([11.0, 11.0]), np.zeros(2), ("T", "T"), ("none",) * 2))).at(100.0)
    assert [b["f_hz"] for b in branches] == [3.0, 11.0]
    got = label_peaks("x", [(3.03, 1.0), (10.95, 0.5), (6.0, 0.1), (10.8, 0.1)], branches, resolution=0.1)
    assert (got[0].label, got[0].branch, got[0].type) == ("mode", 0, "F")
    assert got[0].rel_error == pytest.approx(0.01)
    assert got[1].branch == 1 and got[1].rel_error == pytest.approx(-0.05 / 11)
    assert got[2].label == "unmatched" and got[2].branch == -1 and math.isnan(got[2].rel_error)
    assert got[3].label == "unmatched"  # 0.2 Hz = 2 bins from 11 Hz: the old 10 % rule matched it


def test_harmonics_of_a_periodic_signal_are_labelled_and_not_matched_to_nearby_branches():
    # stick-slip-like: a fundamental at 0.357 Hz and its harmonics 2..5; branches 2 % and 3 % from
    # harmonics 2 and 3 (the old 10 % rule matched both)
    fs, f0 = 50.0, 0.357
    t = np.arange(0, 240, 1 / fs)
    x = sum(np.sin(2 * np.pi * n * f0 * t + n) / n for n in range(1, 6))
    f, p = welch(x, fs)
    res = f[1] - f[0]
    assert res < 0.05
    branches = _branches((0.70, "T"), (1.10, "F"), (5.0, "F"))
    peaks = label_peaks("bit.omega", find_peaks(f, p, n_peaks=6), branches, res)
    by_n = {pk.harmonic: pk for pk in peaks if pk.harmonic}
    assert sorted(by_n) == [1, 2, 3, 4, 5]
    assert by_n[1].label == "fundamental" and all(by_n[n].label == "harmonic" for n in (2, 3, 4, 5))
    assert all(pk.branch == -1 for n, pk in by_n.items() if n >= 2)
    assert abs(by_n[1].fundamental_hz - f0) < 0.05 * res  # least squares over five members


def test_harmonic_series_needs_three_members_in_integer_ratio():
    f0, members = harmonic_series([1.0, 2.0, 3.0, 7.3], resolution=0.04)
    assert f0 == pytest.approx(1.0) and members == {0: 1, 1: 2, 2: 3}
    assert harmonic_series([1.0, 2.0], 0.04) == (pytest.approx(float("nan"), nan_ok=True), {})
    assert harmonic_series([1.0, 2.3, 3.7], 0.04)[1] == {}


def test_a_record_too_short_to_separate_two_branches_says_unresolved():
    fs = 100.0
    branches = _branches((3.0, "F"), (3.2, "T"))
    for duration, label in ((10.0, "unresolved"), (200.0, "mode")):
        t = np.arange(0, duration, 1 / fs)
        f, p = welch(np.sin(2 * np.pi * 3.0 * t), fs)
        res = f[1] - f[0]
        (pk,) = label_peaks("x", find_peaks(f, p, n_peaks=1), branches, res)
        assert pk.label == label, (duration, res)
        if label == "unresolved":
            assert res > 0.2 and set(pk.candidates) == {0, 1} and pk.branch == -1
        else:
            assert pk.branch == 0 and abs(pk.frequency_hz - 3.0) < 0.2 * res


def test_a_peak_at_a_rotation_order_is_labelled_as_such():
    (pk,) = label_peaks("x", [(4.0, 1.0)], _branches((7.0, "F")), resolution=0.05, rpm=120.0)
    assert (pk.label, pk.order) == ("rotation", 2)  # 2 x 120 rpm / 60 = 4 Hz


def test_speed_ramp_peaks_are_tracked_along_the_campbell_branch():
    # rpm ramps 30 -> 120 over 300 s; branch 0: f = 2 + 0.01 rpm; the signal follows it exactly
    fs = 50.0
    t = np.arange(0, 300, 1 / fs)
    rpm = 30 + 90 * t / t[-1]
    f_inst = 2 + 0.01 * rpm
    x = np.sin(2 * np.pi * np.cumsum(f_inst) / fs) + 0.5 * np.sin(2 * np.pi * 11.0 * t)
    camp = CampbellData(np.array([0.0, 200.0]), (
        Branch(0, np.array([2.0, 4.0]), np.zeros(2), ("F", "F"), ("forward",) * 2),
        Branch(1, np.array([11.0, 11.0]), np.zeros(2), ("T", "T"), ("none",) * 2)))
    assert speed_varies(rpm) and not speed_varies(np.full(100, 120.0))
    tr = track_ramp(t, x, rpm, camp, n_peaks=2)
    on0 = [p for p in tr.points if abs(p["f_hz"] - (2 + 0.01 * p["rpm"])) <= tr.resolution_hz]
    assert len(on0) >= 0.9 * len(tr.t)  # the chirp is found in (almost) every column
    assert all(p["branch"] == 0 for p in on0)
    assert all(p["branch"] == 1 for p in tr.points if abs(p["f_hz"] - 11.0) <= tr.resolution_hz)
    assert np.all(np.diff(tr.rpm) > 0) and tr.rpm[0] > 30 and tr.rpm[-1] < 120


def test_compare_and_run_share_the_window_default():
    from drillstring.cosim.compare import analyse_run, window_start

    t = np.arange(0, 20, 1e-3)
    sig = {"bit.omega": (t, np.sin(2 * np.pi * 3.0 * t), "rad/s")}
    a = analyse_run(sig, t, np.full(t.size, 120 / RPM_PER_RAD_S), load_campbell_data())
    assert a.t_start == window_start(t, None) == pytest.approx(t[-1] / 2)
    assert a.spectra[0].t_start >= t[-1] / 2 - 1e-3 and a.ramp is None


RPM_PER_RAD_S = 60 / (2 * math.pi)


def load_campbell_data():
    return CampbellData(np.array([0.0, 200.0]), (
        Branch(0, np.array([2.0, 4.0]), np.zeros(2), ("F", "F"), ("forward",) * 2),))


def test_campbell_file_errors_are_named(tmp_path):
    with pytest.raises(CompareError, match="expected a folder with campbell.json"):
        load_campbell(tmp_path)
    bad = _campbell()
    bad["modes"][1]["f_hz"] = [1.0, 2.0]
    (tmp_path / "campbell.json").write_text(json.dumps(bad))
    with pytest.raises(CompareError, match=r"modes\[1\].f_hz: got 2 values; expected 3"):
        load_campbell(tmp_path)
    _campbell(tmp_path)
    with pytest.raises(CompareError, match="rpm: got 300; expected within the Campbell speeds"):
        load_campbell(tmp_path).at(300.0)


def test_compare_writes_json_and_png_with_matched_peaks(tmp_path):
    _campbell(tmp_path)
    md = np.array([50.0, 150.0])
    omega = 120 * 2 * math.pi / 60
    with McapLog(tmp_path / "run.mcap", start_ns=0) as log:
        log.nodes(md)
        write_campbell(log, load_campbell(tmp_path), 0.0)
        for k in range(20000):
            t = k / FS
            lat = np.array([1e-3 * math.sin(2 * math.pi * 3.2 * t),
                            5e-4 * math.sin(2 * math.pi * 3.2 * t) + 2e-4 * math.sin(
                                2 * math.pi * 11.0 * t)])
            log.scalars("/bit", t, (omega + 0.1 * math.sin(2 * math.pi * 11.0 * t), 0.0, 1e4,
                                    lat[0], 0.0, 0.0))
            log.scalars("/surface", t, (omega, omega, 1e3, 0.0))
            log.scalars("/hook", t, (1e6, 1e4, 0.0))
            log.profile(t, lat, np.zeros(2), np.zeros(2), np.zeros(2))
    res = compare(tmp_path / "run.mcap", tmp_path, tmp_path / "cmp", t_start=1.0)
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 10000
    on_disk = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert on_disk["rpm"] == pytest.approx(120.0)
    assert on_disk["window_s"][0] == pytest.approx(1.0)
    assert {b["branch"] for b in on_disk["branches_at_rpm"]} == {0, 1}
    for key in ("signal", "frequency_hz", "psd", "branch", "campbell_f_hz", "type", "rel_error"):
        assert all(key in p for p in on_disk["peaks"])
    by_sig = {}
    for p in on_disk["peaks"]:
        by_sig.setdefault(p["signal"], []).append(p)
    top = lambda s: max(by_sig[s], key=lambda p: p["psd"])
    assert top("lateral@50.0m")["branch"] == 0 and top("lateral@50.0m")["type"] == "F"
    assert abs(top("lateral@50.0m")["rel_error"]) < 0.005  # exact 3.2 Hz, 0.12 Hz bins
    assert top("bit.omega")["branch"] == 1 and abs(top("bit.omega")["rel_error"]) < 0.005
    assert {p["branch"] for p in by_sig["lateral@150.0m"]} >= {0, 1}
    assert res == on_disk


def test_compare_checks_the_campbell_contact_reading_and_records_it(tmp_path):
    """campbell.json without ``reduction.contact_model`` is the paper's isotropic reading;
    ``compare(..., contact_model=M)`` refuses a Campbell of another reading with a one-line error
    naming the field, both readings and the command, and compare.json carries the reading."""
    from drillstring.cosim.spectra import require_contact_model

    data = _campbell(tmp_path)
    assert load_campbell(tmp_path).contact_model == "isotropic"
    with pytest.raises(CompareError, match=r"contact_model: got 'isotropic'; expected 'transient' "
                                           r"\(drillstring campbell CASE --contact-model transient\)"):
        require_contact_model(load_campbell(tmp_path), "transient")
    (tmp_path / "campbell.json").write_text(json.dumps({**data, "reduction": {"contact_model": "transient"}}))
    cd = load_campbell(tmp_path)
    assert require_contact_model(cd, "transient") is cd and require_contact_model(cd, None) is cd
    omega = 120 * 2 * math.pi / 60
    with McapLog(tmp_path / "run.mcap", start_ns=0) as log:
        for k in range(4000):
            t = k / FS
            log.scalars("/bit", t, (omega, 0.0, 1e4, 1e-3 * math.sin(2 * math.pi * 3.2 * t), 0.0, 0.0))
            log.scalars("/surface", t, (omega, omega, 1e3, 0.0))
            log.scalars("/hook", t, (1e6, 1e4, 0.0))
    with pytest.raises(CompareError, match="contact_model"):
        compare(tmp_path / "run.mcap", tmp_path, tmp_path / "cmp", contact_model="tangent")
    res = compare(tmp_path / "run.mcap", tmp_path, tmp_path / "cmp", contact_model="transient")
    assert res["contact_model"] == "transient"


def test_impulse_on_the_drillstring_fmu_matches_campbell(tmp_path):
    """Issue 5 item 4 on the real FMU: academic-2 at its static speed, kick of mode 1 and small
    WOB/rpm pulses (the scenario's 1 rpm for 20 ms at 0.5 s, and 1 kN for 20 ms at 1 s, both seen
    in the logged set-points): the lateral spectra's peaks are Campbell (F) branches."""
    from drillstring.report import campbell_report as report
    from drillstring.fmu import export

    fmu = export.export_fmu("academic-2", tmp_path / "a2.fmu", 2)
    from drillstring.cosim.run import run_cosim
    from drillstring.cosim.scenario import Pulse, load_scenario
    from drillstring.model.units import RAD_PER_S_PER_RPM
    from fmpy import read_model_description
    md = read_model_description(str(fmu), validate=False)
    omega0 = float([v for v in md.modelVariables if v.name == "omega_td_set"][0].start)
    rpm0 = omega0 / RAD_PER_S_PER_RPM
    report.run_campbell("academic-2", tmp_path / "camp", speeds_rpm=np.linspace(
        max(rpm0 - 20, 0), rpm0 + 20, 9), plots=False)
    campbell = load_campbell(tmp_path / "camp")
    # the built-in impulse scenario (kick of mode 1 + rpm pulse) with a WOB pulse added, 10 s
    sc = load_scenario("constant-speed-impulse")
    assert [(p.input, p.at, p.width, p.amplitude) for p in sc.pulses] == [
        ("rpm", 0.5, pytest.approx(0.02), pytest.approx(RAD_PER_S_PER_RPM))]
    wob_pulse = Pulse.model_validate({"input": "wob", "at": "1 s", "width": "20 ms", "amplitude": "1 kN"})
    sc = sc.model_copy(update={"duration": 10.0, "pulses": sc.pulses + (wob_pulse,)})
    res = run_cosim(fmu, sc, tmp_path / "run.mcap", progress=False, campbell=campbell,
                    compare_from=0.0)
    assert not res.failed
    log = read_log(tmp_path / "run.mcap")
    for topic, name, pulse in (("/surface", "omega_set", sc.pulses[0]), ("/hook", "wob_set", wob_pulse)):
        t, x = np.asarray(log.series[topic]["sim_time"]), np.asarray(log.series[topic][name])
        on = (t >= pulse.at + 1e-9) & (t < pulse.at + pulse.width - 1e-9)
        base = x[(t > pulse.at - 0.1) & (t < pulse.at)]
        assert on.any() and np.allclose(x[on] - base.mean(), pulse.amplitude, rtol=1e-9), (topic, name)
    out = compare(tmp_path / "run.mcap", tmp_path / "camp", tmp_path / "cmp", t_start=0.0)  # the whole free response
    tops = {}
    for p in out["peaks"]:
        if p["signal"].startswith("lateral@") and (p["signal"] not in tops
                                                    or p["psd"] > tops[p["signal"]]["psd"]):
            tops[p["signal"]] = p
    # nodes that the kicked mode moves (a node at rest only shows round-off: PSD < 1e-6 max)
    biggest = max(p["psd"] for p in tops.values())
    moving = {s: p for s, p in tops.items() if p["psd"] > 1e-6 * biggest}
    assert moving
    at = {b["branch"]: b for b in out["branches_at_rpm"]}
    for sig, p in moving.items():
        # a mode within its tolerance, or unresolved between the forward/backward pair of one
        # bending mode (split by less than the 10 s record resolves): within 2 % of a candidate
        assert p["label"] in ("mode", "unresolved"), (sig, p)
        cands = [p["branch"]] if p["label"] == "mode" else p["candidates"]
        assert cands and all(at[b]["type"] == "F" for b in cands), (sig, p)
        err = min(abs(p["frequency_hz"] - at[b]["f_hz"]) / at[b]["f_hz"] for b in cands)
        assert err < 0.02, (sig, p)
