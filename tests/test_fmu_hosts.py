"""The FMUs in other people's systems (issue 12): declared dependencies, the SSP in libcosim,
builds from sources/ that give the shipped numbers, buildDescription through CMake, both FMUs in
one process, Discard with rollback and the Error state, the instantiation token, FMI 3 details,
and what a host shows its user. Uses the lumped test string (fmu/validation/lumped.py: the real C
core, built in about a second) and the controller FMU."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from drillstring.cosim.controller_fmu import build_controller_fmu
from drillstring.cosim.scenario import parse_scenario
from drillstring.fmu.export import package_fmu
from drillstring.fmu.validation.lumped import lumped_string
from drillstring.fmu.validation.slave import InstantiationError, open_slave, unzip

ROOT = Path(__file__).resolve().parents[1]
HOST_SRC = ROOT / "fmu" / "c" / "host" / "host.c"
FMA = re.compile(r"\bv?f(n)?m(add|sub)\w*", re.I)
#: a run with impacts, stick-slip and Newton refreshes (the baseline/AVX2 test's)
KICK = dict(kick_mode=1, kick_qd=2.0, mu_bs=0.9, v_rb=0.002)
NAMES = ("omega_bit", "tob", "wob", "torque_surface", "q_1", "q_2", "qd_3", "energy", "contact_force_max")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("hosts")
    rm = lumped_string()
    out = {"rm": rm}
    for v in (2, 3):
        out[v] = package_fmu(rm, d / f"lumped{v}.fmu", v)
        out[f"ctl{v}"] = build_controller_fmu(d / f"ctl{v}.fmu", v)
    return out


def _run(d: Path, stop: float = 0.4, h: float = 1e-3, **params) -> np.ndarray:
    s = open_slave(d)
    s.init(**{**KICK, **params})
    _, y = s.run(stop, h, NAMES)
    s.free()
    return y


def _outputs(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def _inputs(md):
    return [v.name for v in md.modelVariables if v.causality == "input"]


# ---------------------------------------------------------------- 1. output dependencies
def _changed_by_each_input(s, md, step: float) -> dict[str, set[str]]:
    """For each input: the outputs that change when it alone is perturbed, without a doStep."""
    outs = _outputs(md)
    base = s.get(*outs)
    out = {}
    for name in _inputs(md):
        v0 = s.get(name)[0]
        s.set(**{name: v0 + step * (1.0 + abs(v0)) * 1e-2})
        y = s.get(*outs)
        s.set(**{name: v0})
        assert np.array_equal(s.get(*outs), base)  # restored: the outputs are functions of the inputs
        out[name] = {o for o, a, b in zip(outs, base, y) if a != b}
    return out


def _declared(md) -> dict[str, set[str]]:
    return {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("drive_mode", [0, 1])
def test_drillstring_declares_exactly_the_inputs_its_outputs_change_with_at_a_communication_point(
        fmus, tmp_path, version, drive_mode):
    d = unzip(fmus[version], tmp_path / "u")
    md = read_model_description(str(d))
    declared = _declared(md)
    assert set(declared) == set(_outputs(md))  # every output listed, with its dependencies
    s = open_slave(d)
    s.init(drive_mode=drive_mode, kick_mode=2, kick_qd=0.05)
    s.run(0.05, 1e-3, ("omega_bit",))  # a generic state: the string moves
    changed = _changed_by_each_input(s, md, 1.0)
    s.free()
    for out_name, deps in declared.items():
        assert {i for i, c in changed.items() if out_name in c} == deps, out_name
    # the measurement of issue 12: only the energy (its bit-rock term) follows wob_set at once;
    # speeds and torques follow the drive inputs through the integration: no algebraic loop
    assert declared["energy"] == {"wob_set"}
    assert not declared["omega_surface"] and not declared["torque_surface"]


@pytest.mark.parametrize("version", [2, 3])
def test_controller_declares_the_inputs_its_outputs_change_with(fmus, tmp_path, version):
    d = unzip(fmus[f"ctl{version}"], tmp_path / "c")
    md = read_model_description(str(d))
    declared = _declared(md)
    seen = {o: set() for o in declared}
    for mode in (0, 1):  # torque_surface acts in soft torque only: the union over the modes
        s = open_slave(d)
        s.init(mode=mode, torque_init=2000.0, k_torque=1e-4, torque_limit=1e4)
        s.set(omega_set=8.0, omega_surface=7.9, torque_surface=2500.0, torque_ff=10.0)
        s.step(0.0, 1e-3)
        for i, outs in _changed_by_each_input(s, md, 1.0).items():
            for o in outs:
                assert i in declared[o], (mode, i, o)  # nothing undeclared
                seen[o].add(i)
        s.free()
    assert seen == declared  # and every declared dependency is real


# ---------------------------------------------------------------- 2. the SSP in libcosim
def test_libcosim_runs_both_fmus_from_the_ssp_with_the_parameters_and_tracks_the_set_point(fmus, tmp_path):
    """libcosim (FMI 2 only: it has no FMI 3 import) loads the SSP written by write_ssp (the file of
    ``drillstring run --ssp``), applies the component parameter sets (drive_mode 1, controller
    mode, gains, torque_init) and the closed loop takes the string from its start speed to the
    scenario's set-point."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from drillstring.cosim.ssp import write_ssp
    rm, target = fmus["rm"], 8.0
    sc = parse_scenario({"name": "pi", "duration": "6 s", "step": "1 ms", "rpm": {"initial": f"{target} rad/s"},
                         "drive": {"mode": "pi", "kp": 2e4, "ki": 2e4}})
    ssp = write_ssp(tmp_path / "pi.ssp", fmus[2], sc, parameters={"mu_bs": 0.5}, controller_fmu=fmus["ctl2"])
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))  # step size from the SSD's OSP annotation
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    assert set(idx) == {"drillstring", "controller"}
    vr = {k: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for k, i in idx.items()}
    last = CosimObserver.create_last_value()
    series = CosimObserver.create_time_series()
    ex.add_observer(last)
    ex.add_observer(series)
    ds, om = idx["drillstring"], vr["drillstring"]["omega_surface"]
    assert series.start_time_series(ds, om, CosimVariableType.REAL)
    assert ex.simulate_until(int(6e9))
    assert ex.status().current_time == int(6e9)
    # the parameters were honoured (issue 12: they were silently ignored)
    assert last.last_integer_values(ds, [vr["drillstring"]["drive_mode"]]) == [1]
    c = idx["controller"]
    assert last.last_real_values(c, [vr["controller"]["torque_init"], vr["controller"]["omega_set"]]) == [rm.T_s, target]
    assert last.last_real_values(ds, [vr["drillstring"]["mu_bs"]]) == [0.5]
    t, _, w = series.time_series_real_samples(ds, om, from_step=1, sample_count=6000)
    t, w = np.array(t) * 1e-9, np.array(w)
    # started at the case speed, 2 rad/s below the set-point (after 1 ms at kp e = 40 kN m: +0.1)
    assert abs(rm.Omega0 - target) > 1.0 and abs(w[0] - rm.Omega0) < 0.1 * abs(target - rm.Omega0)
    # PI with integral action: within 1 % of the set-point from t = 5 s on (the 2 rad/s step
    # decays with the closed-loop pole ki/kp = 1/s: ~1e-2 rad/s left at 5 s)
    assert np.max(np.abs(w[t >= 5.0] - target)) < 0.01 * target


# ---------------------------------------------------------------- 3. builds from sources/
def _fma_count(so: Path) -> int:
    dump = subprocess.run(["objdump", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    return sum(1 for line in dump.splitlines() if "\t" in line and FMA.search(line.split("\t")[-1]))


def _plain_build(src: Path, out: Path, version: int, *extra: str) -> Path:
    """What a host does with sources/: cc -std=gnu99 -O3 (contraction allowed by the flags), no
    project flags (no -fvisibility=hidden, no -Bsymbolic)."""
    files = [str(p) for p in sorted(src.glob("*.c")) if p.name != f"fmi{5 - version}_cs.c"]
    subprocess.run(["gcc", "-std=gnu99", "-O3", "-shared", "-fPIC", *extra, "-I", str(src), *files, "-o", str(out),
                    "-lm"], check=True, capture_output=True, text=True)
    return out


def test_gnu99_O3_build_of_the_shipped_sources_has_no_fma_and_reproduces_the_shipped_binary(fmus, tmp_path):
    shipped = unzip(fmus[2], tmp_path / "shipped")
    rebuilt = unzip(fmus[2], tmp_path / "rebuilt")
    so = rebuilt / "binaries" / "linux64" / "drillstring.so"
    _plain_build(rebuilt / "sources", so, 2)
    assert _fma_count(so) == 0  # the AVX2 clone included: the sources forbid contraction
    assert _fma_count(shipped / "binaries" / "linux64" / "drillstring.so") == 0
    # the check has teeth: the same sources without the floating-point pragma do contract
    bare = tmp_path / "bare"
    shutil.copytree(rebuilt / "sources", bare)
    core = bare / "model_core.h"
    core.write_text(re.sub(r'#pragma GCC optimize\("fp-contract=off"\)', "", core.read_text()))
    assert _fma_count(_plain_build(bare, tmp_path / "bare.so", 2)) > 10
    a, b = _run(shipped), _run(rebuilt)
    assert np.ptp(a[:, 4]) > 0 and np.array_equal(a, b)  # bit for bit


# ---------------------------------------------------------------- 4. buildDescription + CMake
def _cmake_project(src: Path, build_dir: Path) -> tuple[Path, str]:
    """A plain CMake project written from sources/buildDescription.xml alone; returns the built
    library and the compiler output."""
    bd = ET.parse(src / "buildDescription.xml").getroot()
    conf = bd.find("BuildConfiguration")
    ident = conf.get("modelIdentifier")
    fs = conf.find("SourceFileSet")
    assert fs.get("language") == "C99"
    files = [f.get("name") for f in fs.findall("SourceFile")]
    libs = [lib.get("name") for lib in conf.findall("Library")]
    defs = [f"{p.get('name')}={p.get('value')}" for p in fs.findall("PreprocessorDefinition")]
    build_dir.mkdir()
    (build_dir / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(fmu C)\n"
        f"add_library({ident} SHARED {' '.join(str(src / f) for f in files)})\n"
        f'set_target_properties({ident} PROPERTIES C_STANDARD 99 PREFIX "")\n'
        f"target_include_directories({ident} PRIVATE {src})\n"
        + (f"target_compile_definitions({ident} PRIVATE {' '.join(defs)})\n" if defs else "")
        + f"target_compile_options({ident} PRIVATE -Wall -Wextra)\n"
        + (f"target_link_libraries({ident} PRIVATE {' '.join(libs)})\n" if libs else ""))
    cfg = subprocess.run(["cmake", "-S", str(build_dir), "-B", str(build_dir / "b"), "-DCMAKE_BUILD_TYPE=Release"],
                         capture_output=True, text=True)
    assert cfg.returncode == 0, cfg.stderr
    b = subprocess.run(["cmake", "--build", str(build_dir / "b")], capture_output=True, text=True)
    assert b.returncode == 0, b.stdout + b.stderr
    return build_dir / "b" / f"{ident}.so", b.stdout + b.stderr


def test_cmake_build_from_the_build_description_alone_has_no_warnings_links_libm_and_runs(fmus, tmp_path):
    d = unzip(fmus[3], tmp_path / "fmu3")
    bd = (d / "sources" / "buildDescription.xml").read_text()
    assert '<Library name="m"' in bd and "DS_GUID" not in bd and "PreprocessorDefinition" not in bd
    so, out = _cmake_project(d / "sources", tmp_path / "cmake")
    assert "warning" not in out.lower(), out
    needed = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    assert "libm.so" in needed  # fmod, exp, ... resolved without the host providing libm
    assert _fma_count(so) == 0  # CMake's C_STANDARD 99 is -std=gnu99: contraction allowed, none done
    ref = _run(d)
    shutil.copy(so, d / "binaries" / "x86_64-linux" / "drillstring.so")
    assert np.array_equal(_run(d), ref)  # the shipped numbers, bit for bit


# ---------------------------------------------------------------- 5. two FMUs, one process
def test_both_fmus_built_from_sources_run_in_one_c_host_loaded_rtld_global(fmus, tmp_path):
    rm = fmus["rm"]
    ds = unzip(fmus[2], tmp_path / "ds")
    ctl = unzip(fmus["ctl2"], tmp_path / "ctl")
    for d, name in ((ds, "drillstring"), (ctl, "topdrive_controller")):
        so = _plain_build(d / "sources", d / "binaries" / "linux64" / f"{name}.so", 2)
        syms = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                              check=True).stdout.split()
        exported = [s for s in syms[2::3]]
        assert exported and all(s.startswith("fmi2") for s in exported), exported  # no ds_* leaks
    exe = tmp_path / "host"
    subprocess.run(["gcc", "-O2", "-std=c99", "-I", str(ROOT / "fmu" / "c" / "fmi2"), str(HOST_SRC), "-o", str(exe),
                    "-ldl", "-lm"], check=True, capture_output=True)
    target = 8.0
    r = subprocess.run([str(exe), str(ds), "6.0", "0.001", "drive_mode=1", "mu_bs=0.5", f"ctl.omega_set={target}",
                        "ctl.kp=20000", "ctl.ki=20000", f"ctl.torque_init={rm.T_s!r}"],
                       capture_output=True, text=True, timeout=300, env={**os.environ, "DS_HOST_CONTROLLER": str(ctl)})
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    header = lines[0].split()
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    t, om = rows[:, 0], rows[:, header.index("omega_surface")]
    assert header[-1] == "torque_motor" and np.ptp(rows[:, -1]) > 100.0  # the controller acts
    assert np.max(np.abs(om[t >= 5.0] - target)) < 0.01 * target  # and tracks its set-point


# ---------------------------------------------------------------- 6. Discard and the Error state
@pytest.mark.parametrize("version", [2, 3])
def test_integrator_failure_returns_discard_with_the_state_rolled_back_to_the_step_start(fmus, tmp_path, version):
    d = unzip(fmus[version], tmp_path / "u")
    names = ("omega_bit", "q_1", "qd_3", "substeps", "energy")
    ref = open_slave(d, "ref")
    ref.init(**KICK, rtol=1e-10)
    ref.run(0.1, 1e-3, ("q_1",))
    a = open_slave(d, "a")
    a.init(**KICK, rtol=1e-10)
    a.run(0.1, 1e-3, ("q_1",))
    before = a.get(*names)
    a.set(max_substeps=20)  # one doStep of 0.1 s takes >= 100 internal steps (h_max 1 ms)
    with pytest.raises(FMICallException) as e:
        a.step(0.1, 0.1)
    assert e.value.status == 2  # Discard
    assert any("step from t = 0.1 discarded, state rolled back" in m for m in a.messages), a.messages
    assert np.array_equal(a.get(*names), before)  # the state of the step start, bit for bit
    if version == 2:
        from fmpy.fmi2 import fmi2LastSuccessfulTime
        assert a.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.1
    else:
        assert a.fmu.getFloat64([0])[0] == 0.1  # time
    # a host with step-size control retries from t with shorter steps and continues as if the
    # failed step had never been tried: the same state, only the tangent caches (iteration
    # matrix) are rebuilt, so the Newton iterates differ within the Newton tolerance, far below
    # rtol = 1e-10 per step: 1e-7 of the signal range over 10 steps leaves orders of margin
    a.set(max_substeps=2000000)
    t1, y1 = a.run(0.2, 0.01, names[:3], t0=0.1)
    t2, y2 = ref.run(0.2, 0.01, names[:3], t0=0.1)
    assert np.ptp(y2[:, 1]) > 0
    assert np.all(np.abs(y1 - y2) <= 1e-7 * np.ptp(y2, axis=0))  # per signal
    a.free()
    ref.free()


@pytest.mark.parametrize("version", [2, 3])
def test_a_model_error_in_dostep_enters_the_error_state(fmus, tmp_path, version):
    d = unzip(fmus[version], tmp_path / "u")
    s = open_slave(d)
    s.init()
    s.run(0.01, 1e-3, ("q_1",))
    s.set(mu_bs=0.3, mu_bd=0.6)  # each in its range, together inconsistent (mu_bd <= mu_bs)
    with pytest.raises(FMICallException) as e:
        s.step(0.01, 1e-3)
    assert e.value.status == 3
    assert "mu_bd: got 0.6; expected <= mu_bs = 0.3" in s.messages[-1]
    for call in (lambda: s.set(mu_bd=0.2), lambda: s.step(0.01, 1e-3)):
        with pytest.raises(FMICallException):
            call()
        assert "not allowed in state Error" in s.messages[-1]
    assert s.get("omega_bit")[0] == s.get("omega_bit")[0]  # Get* stays allowed (diagnostics)
    s.fmu.reset()  # the way out: reset, then a new run
    s.init()
    s.run(0.01, 1e-3, ("q_1",))
    s.free()


# ---------------------------------------------------------------- 7. instantiation token
def test_the_token_covers_the_resources_and_mixed_exports_are_refused_at_instantiation(fmus, tmp_path):
    other = package_fmu(replace(fmus["rm"], k_bit=2.0 * fmus["rm"].k_bit, name="other"), tmp_path / "o.fmu", 2)
    ta = read_model_description(str(fmus[2])).guid
    tb = read_model_description(str(other)).guid
    assert ta != tb and ta[:20] == tb[:20]  # same binary sources, other resources
    d = unzip(fmus[2], tmp_path / "mixed")
    zipfile.ZipFile(other).extract("resources/drillstring.bin", d)  # another export's resources
    with pytest.raises(InstantiationError, match="instantiate failed .*the resources belong to another export"):
        open_slave(d)


# ---------------------------------------------------------------- 8. FMI 3 details
def test_fmi3_native_resource_path_readable_time_and_zero_length_calls(fmus, tmp_path):
    d = unzip(fmus[3], tmp_path / "dir%41b")  # a literal %41 in the path: not percent-decoded
    s = open_slave(d)
    s.init()
    s.run(0.005, 1e-3, ("q_1",))
    f = s.fmu
    assert f.getFloat64([0])[0] == pytest.approx(0.005, abs=1e-15)  # time is readable
    for get in (f.getBoolean, f.getInt8, f.getUInt16, f.getInt64, f.getString, f.getFloat32):
        assert len(get([])) == 0  # zero variables of an unused type: OK, as in FMI 2
    for put in (f.setBoolean, f.setInt8, f.setUInt16, f.setInt64, f.setString, f.setFloat32):
        put([], [])
    with pytest.raises(FMICallException):
        f.setFloat64([0], [1.0])  # the independent variable cannot be set
    s.free()


# ---------------------------------------------------------------- 9. what a host shows its user
@pytest.mark.parametrize("version", [2, 3])
def test_model_description_gives_experiment_ranges_tool_and_annotation(fmus, version):
    md = read_model_description(str(fmus[version]))
    de = md.defaultExperiment
    assert tuple(float(x) for x in (de.startTime, de.stopTime, de.tolerance, de.stepSize)) == (0.0, 10.0, 1e-4, 1e-3)
    for v in md.modelVariables:
        if v.causality in ("input", "parameter"):
            assert v.min is not None and v.max is not None, v.name
            assert float(v.min) <= float(v.start) <= float(v.max), v.name
    assert re.fullmatch(r"drillstring \S+ \(git ([0-9a-f]{12}(\+dirty)?|unknown)\)", md.generationTool)
    xml = zipfile.ZipFile(fmus[version]).read("modelDescription.xml").decode()
    rm = fmus["rm"]
    assert f'case="{rm.name}"' in xml and f'nModes="{rm.n}"' in xml and f'nCandidates="{rm.nc}"' in xml
    assert "<candidates nodes=" in xml and "generationDateAndTime" not in xml


@pytest.mark.parametrize("kind", ["drillstring", "controller"])
def test_out_of_range_values_are_rejected_naming_variable_value_and_range(fmus, tmp_path, kind):
    d = unzip(fmus[2] if kind == "drillstring" else fmus["ctl2"], tmp_path / "u")
    name, bad = ("omega_td_set", 1.0e6) if kind == "drillstring" else ("omega_set", -1.0e3)
    md = {v.name: v for v in read_model_description(str(d)).modelVariables}
    s = open_slave(d)
    s.init()
    before = s.get(name)[0]
    with pytest.raises(FMICallException):
        s.set(**{name: bad})
    lo, hi = float(md[name].min), float(md[name].max)
    assert f"{name}: got {bad:.17g}; expected {lo:.15g} <= {name} <= {hi:.15g}" in s.messages[-1]
    assert s.get(name)[0] == before  # nothing set
    s.step(0.0, 1e-3)  # and the instance goes on
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_archives_are_reproducible_and_carry_documentation_and_licence(fmus, tmp_path, version):
    again = package_fmu(fmus["rm"], tmp_path / "again.fmu", version)
    assert again.read_bytes() == Path(fmus[version]).read_bytes()
    z = zipfile.ZipFile(again)
    assert z.namelist() == sorted(z.namelist())
    assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    html = z.read("documentation/index.html").decode()
    md = read_model_description(str(again))
    for v in md.modelVariables:
        if v.name != "time":
            assert f"<td>{v.name}</td>" in html
    assert "Equations" in html and "N.m" in html and fmus["rm"].name in html
    assert "MIT" in z.read("documentation/licenses/LICENSE.txt").decode()
    c = zipfile.ZipFile(fmus[f"ctl{version}"])
    assert "documentation/index.html" in c.namelist() and "documentation/licenses/LICENSE.txt" in c.namelist()
    assert build_controller_fmu(tmp_path / "c.fmu", version).read_bytes() == Path(fmus[f"ctl{version}"]).read_bytes()
