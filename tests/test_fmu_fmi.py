"""The FMI layers of the drillstring FMU: validation, hosts, state machine, state save/restore,
bad inputs and resources, several instances, valgrind. Uses the lumped test string
(fmu/validation/lumped.py), whose FMU builds in about a second."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from drillstring.fmu.export import package_fmu
from drillstring.fmu.validation.lumped import lumped_string
from drillstring.fmu.reduced import read_resources, to_bytes
from drillstring.fmu.validation.slave import InstantiationError, open_slave, unzip

HOST_SRC = Path(__file__).resolve().parents[1] / "fmu" / "c" / "host" / "host.c"
FMI2_INC = Path(__file__).resolve().parents[1] / "fmu" / "c" / "fmi2"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    rm = lumped_string()
    out = {}
    for v in (2, 3):
        p = package_fmu(rm, d / f"lumped{v}.fmu", v)
        out[v] = (p, unzip(p, d / f"lumped{v}"))
    return rm, out


@pytest.mark.parametrize("version", [2, 3])
def test_validate_fmu_reports_nothing(fmus, version):
    assert validate_fmu(str(fmus[1][version][0])) == []


@pytest.mark.parametrize("version", [2, 3])
def test_runs_under_fmpy_simulate_and_stays_at_equilibrium(fmus, version):
    rm = fmus[0]
    r = fmpy.simulate_fmu(str(fmus[1][version][0]), stop_time=0.2, output_interval=1e-3,
                          output=["omega_bit", "wob", "omega_surface"])
    # q = 0 is an equilibrium of the lumped string at Omega0 (built that way): speeds stay put
    # to round-off and WOB equals the static WOB to the penalty smoothing (k_bit * 1e-7 m / 2)
    assert np.allclose(r["omega_bit"], rm.Omega0, rtol=1e-9)
    assert np.allclose(r["omega_surface"], rm.Omega0, rtol=1e-12)
    assert np.allclose(r["wob"], rm.WOB_s, atol=0.5 * rm.k_bit * 1e-7 + 1e-6)


def test_resource_file_roundtrip(fmus):
    rm = fmus[0]
    back = read_resources(fmus[1][2][1] / "resources" / "drillstring.bin")
    assert to_bytes(back) == to_bytes(rm)


@pytest.mark.parametrize("version", [2, 3])
def test_state_save_restore_and_serialisation_replay_bit_for_bit(fmus, version):
    s = open_slave(fmus[1][version][1])
    names = ("omega_bit", "tob", "q_1", "qd_3", "energy")
    s.init(kick_mode=3, kick_qd=0.05)
    s.run(0.05, 1e-3, names)
    fmu = s.fmu
    state = fmu.getFMUstate() if version == 2 else fmu.getFMUState()
    blob = fmu.serializeFMUstate(state) if version == 2 else fmu.serializeFMUState(state)
    t1, y1 = s.run(0.15, 1e-3, names, t0=0.05)
    if version == 2:
        fmu.setFMUstate(state)
    else:
        fmu.setFMUState(state)
    t2, y2 = s.run(0.15, 1e-3, names, t0=0.05)
    st2 = fmu.deSerializeFMUstate(blob) if version == 2 else fmu.deserializeFMUState(blob)
    if version == 2:
        fmu.setFMUstate(st2)
    else:
        fmu.setFMUState(st2)
    t3, y3 = s.run(0.15, 1e-3, names, t0=0.05)
    assert np.array_equal(y1, y2) and np.array_equal(y1, y3)
    assert np.ptp(y1[:, 2]) > 0  # something moved
    s.free()


def test_variable_communication_step_size_matches_fixed_steps(fmus):
    """Communication points do not enter the dynamics beyond the integrator tolerance."""
    a = open_slave(fmus[1][2][1], "a")
    b = open_slave(fmus[1][2][1], "b")  # two instances alive at once
    a.init(kick_mode=2, kick_qd=0.05, rtol=1e-8)
    b.init(kick_mode=2, kick_qd=0.05, rtol=1e-8)
    a.run(0.2, 1e-3, ("q_2",))
    t = 0.0
    for h in [0.0004, 0.0011, 0.0025, 0.0003, 0.0057] * 8:
        b.step(t, h)
        t += h
    h_last = 0.2 - t
    b.step(t, h_last)
    qa, qb = a.get("q_2")[0], b.get("q_2")[0]
    amp = 0.05 / 10.0  # |q_2| <~ qd0 / omega_2 (omega_2 > 10 rad/s for the lumped string)
    assert abs(qa - qb) < 1e-3 * amp
    a.free()
    b.free()


def test_nan_and_inf_inputs_are_rejected(fmus):
    s = open_slave(fmus[1][2][1])
    s.init()
    for bad in (float("nan"), float("inf")):
        with pytest.raises(FMICallException):
            s.set(omega_td_set=bad)
    with pytest.raises(FMICallException):
        s.set(rtol=-1.0) or s.step(0.0, 1e-3)  # tunable accepted, the step refuses it
    s.free()


def test_wrong_state_calls_are_refused(fmus):
    s = open_slave(fmus[1][2][1])
    with pytest.raises(FMICallException):
        s.step(0.0, 1e-3)  # doStep before initialisation
    s.init()
    with pytest.raises(FMICallException):
        s.fmu.enterInitializationMode()  # already initialised
    with pytest.raises(FMICallException):
        s.set(drive_mode=1)  # fixed parameter after initialisation
    with pytest.raises(FMICallException):
        s.step(0.5, 1e-3)  # not the FMU time
    s.fmu.terminate()
    with pytest.raises(FMICallException):
        s.step(0.0, 1e-3)
    s.fmu.freeInstance()


@pytest.mark.parametrize("damage, reason", [("missing", "cannot open resource file"), ("truncated", "truncated"),
                                            ("corrupt", "checksum mismatch (corrupt)"), ("magic", "bad magic")])
@pytest.mark.parametrize("version", [2, 3])
def test_bad_resources_fail_instantiation_without_crash(fmus, tmp_path, damage, reason, version):
    """A damaged resources/drillstring.bin: the FMU returns no instance (InstantiationError, not a
    crash), while the same copy undamaged instantiates; the error carries the FMU's reason."""
    d = tmp_path / "fmu"
    shutil.copytree(fmus[1][version][1], d)
    open_slave(d).fmu.freeInstance()  # control: the copy itself is good
    res = d / "resources" / "drillstring.bin"
    data = res.read_bytes()
    if damage == "missing":
        res.unlink()
    elif damage == "truncated":
        res.write_bytes(data[: len(data) // 2])
    elif damage == "corrupt":
        res.write_bytes(data[:100] + bytes([data[100] ^ 0xFF]) + data[101:])
    else:
        res.write_bytes(b"NOTDSFMU" + data[8:])
    with pytest.raises(InstantiationError, match=re.escape(reason)):
        open_slave(d)


def _build_host(tmp_path) -> Path:
    exe = tmp_path / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(FMI2_INC), str(HOST_SRC), "-o", str(exe), "-ldl", "-lm"],
                   check=True, capture_output=True)
    return exe


def test_c_host_loads_steps_and_reads_outputs(fmus, tmp_path):
    rm = fmus[0]
    exe = _build_host(tmp_path)
    r = subprocess.run([str(exe), str(fmus[1][2][1]), "0.1", "0.001", "kick_mode=2", "kick_qd=0.01"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    header = lines[0].split()
    rows = np.array([[float(x) for x in line.split()] for line in lines[1:]])
    assert header[:3] == ["time", "omega_bit", "omega_surface"]
    assert rows.shape == (100, len(header))
    assert np.isclose(rows[-1, 0], 0.1)
    assert np.allclose(rows[:, 2], rm.Omega0)  # imposed speed held
    assert "realtime_factor" in r.stderr


def test_valgrind_clean_over_instantiate_and_free(fmus, tmp_path):
    exe = _build_host(tmp_path)
    for repeat in ("1", "5"):  # one cycle, then 5 instantiate/step/free cycles in one process
        r = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=9", str(exe), str(fmus[1][2][1]),
                            "0.02", "0.001"], capture_output=True, text=True, timeout=300,
                           env={**os.environ, "DS_HOST_REPEAT": repeat})
        assert r.returncode == 0, r.stderr[-2000:]
        assert r.stderr.count("realtime_factor") == int(repeat)  # each cycle ran its steps
        assert "ERROR SUMMARY: 0 errors" in r.stderr
        assert "definitely lost: 0 bytes" in r.stderr or "no leaks are possible" in r.stderr


def test_baseline_and_avx2_kernels_give_identical_runs(fmus, tmp_path):
    """The core is compiled for the x86-64 baseline and for AVX2 (chosen at load time; DS_SIMD=0
    forces the baseline). Both perform the same IEEE operations in the same order (no contraction
    under -std=c99, fixed partial-sum order in the reductions), so a run with impacts, stick-slip
    and Newton refreshes must print the same table byte for byte."""
    exe = _build_host(tmp_path)
    args = [str(exe), str(fmus[1][2][1]), "2.0", "0.001", "kick_mode=1", "kick_qd=2.0", "mu_bs=0.9", "v_rb=0.002"]
    avx = subprocess.run(args, capture_output=True, text=True, timeout=120, env={**os.environ, "DS_DEBUG": "1"})
    base = subprocess.run(args, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "DS_DEBUG": "1", "DS_SIMD": "0"})
    assert avx.returncode == 0 and base.returncode == 0, avx.stderr + base.stderr
    if " simd 1" not in avx.stderr:
        pytest.skip("no AVX2/FMA on this CPU: only the baseline kernels run")
    assert " simd 0" in base.stderr
    counters = [ln for ln in avx.stderr.splitlines() if ln.startswith("ds: steps")][0].split()
    assert float(counters[counters.index("tangent_updates") + 1]) > 0  # the run exercised the refreshes
    assert avx.stdout == base.stdout
