"""Co-simulation master on a real FMU stepped by fmpy.

The drillstring FMU of ``fmu/`` is built by other stages; these tests use a small FMI 2.0
Co-Simulation FMU compiled here from C (:data:`TOY_C`) with the same variable names: a torsional
pendulum (spring ``k_t`` from an imposed or torque-driven top drive to a bit inertia ``J_b``) and a
lateral oscillator forced by the WOB set-point. Its exact answers: undamped torsional frequency
``sqrt(k_t/J_b)/(2 pi)`` = 3.1831 Hz, lateral 7 Hz; steady state omega_bit = omega_set with twist
``c_b omega / k_t``.
"""
from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from drillstring.cosim.mcap_read import read_log
from drillstring.cosim.run import FmuUnit, RunError, run_cosim
from drillstring.cosim.scenario import parse_scenario


TOY_C = r"""
/* Toy drillstring FMU (FMI 2.0 Co-Simulation) for the co-simulation master tests.
   Torsion: surface speed imposed (first-order lag tau_td, drive_mode 0) or driven by
   torque_motor on J_td (drive_mode 1); string = torsional spring k_t, damper c_t to a bit
   inertia J_b with viscous bit torque c_b*omega_b. Lateral: damped oscillator (f_lat, zeta_lat)
   forced by wob_set - wob0. Exact frequencies: sqrt(k_t/J_b) and 2 pi f_lat (undamped). */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    double time, phi, om_s, om_b, x, xd;     /* phi = twist phi_s - phi_b */
    double in[4];                            /* vr 1..3 */
    int drive_mode; double J_td;
    int initialized;
} Toy;

static const double k_t = 1.0e4, J_b = 25.0, c_t = 10.0, c_b = 10.0, tau_td = 0.01;
static const double f_lat = 7.0, zeta_lat = 0.01, wob0 = 5.0e4, g_lat = 1.0e-7, W = 2.0e5;
#define PI 3.14159265358979323846

static void deriv(const Toy *m, const double *s, double *ds) {
    double phi = s[0], om_s = s[1], om_b = s[2], x = s[3], xd = s[4];
    double T = k_t * phi + c_t * (om_s - om_b);
    double w = 2 * PI * f_lat;
    ds[0] = om_s - om_b;
    ds[1] = m->drive_mode == 0 ? (m->in[1] - om_s) / tau_td : (m->in[2] - T) / m->J_td;
    ds[2] = (T - c_b * om_b) / J_b;
    ds[3] = xd;
    ds[4] = -2 * zeta_lat * w * xd - w * w * x + g_lat * (m->in[3] - wob0) * w * w;
}

fmi2Component fmi2Instantiate(fmi2String n, fmi2Type t, fmi2String g, fmi2String r,
                              const fmi2CallbackFunctions *cb, fmi2Boolean v, fmi2Boolean l) {
    Toy *m = calloc(1, sizeof(Toy));
    m->in[1] = 2 * PI; m->in[2] = 0.0; m->in[3] = wob0; m->J_td = 1000.0;
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[]) { return fmi2OK; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real tol, fmi2Real t0, fmi2Boolean b, fmi2Real t1) {
    ((Toy *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Toy *m = c; double om = m->in[1];
    m->om_s = om; m->om_b = om; m->phi = c_b * om / k_t; m->x = 0; m->xd = 0;
    m->initialized = 1; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

static double out(const Toy *m, unsigned vr) {
    double T = k_t * m->phi + c_t * (m->om_s - m->om_b);
    switch (vr) {
    case 1: case 2: case 3: return m->in[vr];
    case 4: return m->om_b;  case 5: return m->om_s;  case 6: return T;
    case 7: return c_b * m->om_b;  case 8: return m->in[3];  case 9: return W - m->in[3];
    case 10: return m->x;  case 11: return 0.0;  case 12: return fmax(0.0, 1e6 * (fabs(m->x) - 1e-3));
    case 14: return 0.0;  case 18: return m->J_td;
    case 36: return m->x;  case 37: return -0.5 * m->x;
    case 38: return fmax(0.0, 1e6 * (fabs(m->x) - 1e-3));  case 39: return 0.0;
    default: return NAN;
    }
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) { v[i] = out(c, vr[i]); if (isnan(v[i])) return fmi2Error; }
    return fmi2OK; }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 16) return fmi2Error; v[i] = ((Toy *)c)->drive_mode; }
    return fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Toy *m = c;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(v[i])) return fmi2Error;
        if (vr[i] >= 1 && vr[i] <= 3) m->in[vr[i]] = v[i];
        else if (vr[i] == 18) m->J_td = v[i];
        else return fmi2Error;
    }
    return fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != 16) return fmi2Error; ((Toy *)c)->drive_mode = v[i]; }
    return fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
    const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real df[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosave) {
    Toy *m = c; int nsub = (int)ceil(h / 1e-4 - 1e-9); double dt = h / nsub;
    if (!m->initialized || !(h > 0)) return fmi2Error;
    for (int k = 0; k < nsub; k++) {
        double s[5] = {m->phi, m->om_s, m->om_b, m->x, m->xd}, k1[5], k2[5], k3[5], k4[5], tmp[5];
        deriv(m, s, k1); for (int i = 0; i < 5; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        deriv(m, tmp, k2); for (int i = 0; i < 5; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        deriv(m, tmp, k3); for (int i = 0; i < 5; i++) tmp[i] = s[i] + dt * k3[i];
        deriv(m, tmp, k4);
        for (int i = 0; i < 5; i++) s[i] += dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
        m->phi = s[0]; m->om_s = s[1]; m->om_b = s[2]; m->x = s[3]; m->xd = s[4];
    }
    m->time = t + h; return fmi2OK; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Error; }
"""

TOY_VARS = [  # name, vr, type, causality, variability, start
    ("omega_td_set", 1, "Real", "input", "continuous", 6.283185307179586),
    ("torque_motor", 2, "Real", "input", "continuous", 0.0),
    ("wob_set", 3, "Real", "input", "continuous", 5.0e4),
    ("omega_bit", 4, "Real", "output", "continuous", None),
    ("omega_surface", 5, "Real", "output", "continuous", None),
    ("torque_surface", 6, "Real", "output", "continuous", None),
    ("tob", 7, "Real", "output", "continuous", None),
    ("wob", 8, "Real", "output", "continuous", None),
    ("hook_load", 9, "Real", "output", "continuous", None),
    ("bit_lateral", 10, "Real", "output", "continuous", None),
    ("bit_axial", 11, "Real", "output", "continuous", None),
    ("contact_force_max", 12, "Real", "output", "continuous", None),
    ("ssi", 14, "Real", "output", "continuous", None),
    ("drive_mode", 16, "Integer", "parameter", "fixed", 0),
    ("J_td", 18, "Real", "parameter", "tunable", 1000.0),
    ("lateral_1", 36, "Real", "output", "continuous", None),
    ("lateral_2", 37, "Real", "output", "continuous", None),
    ("contact_force_1", 38, "Real", "output", "continuous", None),
    ("contact_force_2", 39, "Real", "output", "continuous", None),
]


def build_toy_fmu(folder: Path) -> Path:
    """Compile the toy FMU into ``folder/toy.fmu`` (FMI 2.0 CS, linux64)."""
    import fmpy
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "toy.c").write_text(TOY_C)
    inc = Path(fmpy.__file__).parent / "c-code"
    so = folder / "toy.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-std=c99", f"-I{inc}", str(folder / "toy.c"),
                    "-o", str(so), "-lm"], check=True)
    rows, outputs = [], []
    for i, (name, vr, typ, caus, var, start) in enumerate(TOY_VARS, start=1):
        st = "" if start is None else f' start="{start}"'
        init = ' initial="exact"' if caus == "parameter" else ""
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}" '
                    f'variability="{var}"{init}><{typ}{st}/></ScalarVariable>')
        if caus == "output":
            outputs.append(f'<Unknown index="{i}"/>')
    md = ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
          'modelName="toy" guid="{toy-0001}" numberOfEventIndicators="0">'
          '<CoSimulation modelIdentifier="toy" canHandleVariableCommunicationStepSize="true"/>'
          '<ModelVariables>' + "".join(rows) + '</ModelVariables><ModelStructure><Outputs>'
          + "".join(outputs) + '</Outputs></ModelStructure></fmiModelDescription>')
    fmu = folder / "toy.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", md)
        z.write(so, "binaries/linux64/toy.so")
        z.writestr("resources/output_nodes.json", '{"output_md": [100.0, 200.0]}')
    return fmu


@pytest.fixture(scope="module")
def toy_fmu(tmp_path_factory):
    return build_toy_fmu(tmp_path_factory.mktemp("toy"))


F_T = math.sqrt(1.0e4 / 25.0) / (2 * math.pi)      # toy torsional natural frequency [Hz]
ZETA_T = (10.0 + 10.0) / (2 * math.sqrt(1.0e4 * 25.0))  # (c_t + c_b) / (2 sqrt(k_t J_b))
F_LAT = 7.0                                          # toy lateral frequency [Hz], zeta 0.01


def _sc(**kw):
    return parse_scenario({"name": "t", "duration": "2 s", "step": "1 ms", **kw})


def test_time_is_t0_plus_k_h_exactly(toy_fmu, tmp_path):
    sc = _sc(start_time=0.1, duration="1 s")
    res = run_cosim(toy_fmu, sc, tmp_path / "a.mcap", progress=False)
    t = read_log(res.path).series["/bit"]["sim_time"]
    assert res.steps == 1000 and len(t) == 1001
    np.testing.assert_array_equal(t, 0.1 + np.arange(1001) * 1e-3)


def test_speed_mode_holds_the_quasi_static_state(toy_fmu, tmp_path):
    # no scenario initial: the FMU's start speed (60 rpm), at which the toy starts in equilibrium
    log = read_log(run_cosim(toy_fmu, _sc(), tmp_path / "a.mcap", progress=False).path)
    omega = 2 * math.pi
    assert np.all(log.series["/surface"]["omega_set"] == omega)
    np.testing.assert_allclose(log.series["/bit"]["omega"], omega, rtol=1e-12)
    # surface torque = bit torque c_b omega (twist k_t phi balances it exactly)
    np.testing.assert_allclose(log.series["/surface"]["torque"], 10.0 * omega, rtol=1e-9)
    np.testing.assert_allclose(log.series["/hook"]["wob_set"], 5e4)


def test_impulse_spectra_match_the_exact_frequencies_within_2_percent(toy_fmu, tmp_path):
    from drillstring.cosim.spectra import Branch, CampbellData
    f_d = F_T * math.sqrt(1 - ZETA_T**2)
    campbell = CampbellData(np.array([0.0, 200.0]), (
        Branch(0, np.full(2, F_T), np.zeros(2), ("T", "T"), ("none", "none")),
        Branch(1, np.full(2, F_LAT), np.zeros(2), ("F", "F"), ("forward", "forward"))))
    sc = _sc(duration="20 s", pulses=[
        {"input": "rpm", "at": "0.2 s", "width": "10 ms", "amplitude": "5 rpm"},
        {"input": "wob", "at": "0.2 s", "width": "10 ms", "amplitude": "10 kN"}])
    run_cosim(toy_fmu, sc, tmp_path / "a.mcap", progress=False, campbell=campbell,
              compare_from=0.3)
    log = read_log(tmp_path / "a.mcap")
    assert log.campbell is not None and len(log.campbell.branches) == 2
    spectra = {s.signal: s for s in log.spectra}
    top = lambda name: max(spectra[name].peaks, key=lambda p: p.psd)
    # Welch bins of 8.19 s segments are 0.12 Hz wide; the parabolic refinement is far better
    # than a bin, and the damped frequency differs from F_T by sqrt(1 - zeta^2) - 1 = -2e-4
    assert top("bit.omega").branch == 0 and abs(top("bit.omega").frequency_hz / f_d - 1) < 0.005
    assert abs(top("bit.omega").rel_error) < 0.02
    for name in ("bit.lateral", "lateral@100.0m", "lateral@200.0m"):
        assert top(name).branch == 1 and abs(top(name).rel_error) < 0.02


def test_pi_controller_reaches_the_set_point_through_the_fmu(toy_fmu, tmp_path):
    sc = _sc(duration="20 s", drive={"mode": "pi", "kp": 2e4, "ki": 2e4},
             rpm={"changes": [{"at": "1 s", "to": "100 rpm", "ramp": "2 s"}]}, output={
                 "interval": "10 ms"})
    log = read_log(run_cosim(toy_fmu, sc, tmp_path / "a.mcap", progress=False).path)
    s = log.series["/surface"]
    # the bit's torsional oscillation decays as exp(-0.4 t) (zeta omega = (c_t + c_b) / (2 J_b)):
    # after 15 s it is below 1e-2 of its start
    late = s["sim_time"] > 18
    np.testing.assert_allclose(s["omega"][late], 100 * 2 * math.pi / 60, rtol=1e-3)
    # steady motor torque balances the bit torque c_b omega (integral action: no offset)
    np.testing.assert_allclose(s["torque_motor"][late], 10.0 * 100 * 2 * math.pi / 60, rtol=2e-2)


def test_soft_torque_damps_torsional_oscillation_more_than_pi(toy_fmu, tmp_path):
    def residual(mode):
        sc = _sc(duration="8 s", drive={"mode": mode, "kp": 2e4, "ki": 2e4, "k_torque": 2e-3,
                                        "tau_torque": "2 s"},
                 pulses=[{"input": "torque_motor", "at": "0.5 s", "width": "20 ms",
                          "amplitude": "2 kN*m"}])
        log = read_log(run_cosim(toy_fmu, sc, tmp_path / f"{mode}.mcap", progress=False).path)
        b = log.series["/bit"]
        w = (b["sim_time"] > 2.0) & (b["sim_time"] < 4.0)
        return np.std(b["omega"][w])
    assert residual("soft_torque") < 0.5 * residual("pi")


def test_fmu_error_stops_the_run_with_a_valid_log(toy_fmu, tmp_path):
    sc = _sc(drive={"mode": "pi"})
    res = run_cosim(toy_fmu, sc, tmp_path / "a.mcap", parameters={"J_td": 0.0}, progress=False)
    assert res.failed and res.steps < sc.n_steps
    log = read_log(res.path)
    assert log.complete
    kinds = [e.kind for e in log.events]
    assert "solver_trouble" in kinds and kinds[-1] == "run_end"


def test_a_diverging_run_is_stopped_and_says_so(toy_fmu, tmp_path):
    """A top drive of negative inertia (J_td < 0) under the PI loop is unstable: after a torque pulse
    the surface speed grows without bound. The master stops the run at the first exchange whose
    speed exceeds 10x the largest set-point, names the output, and the log stays valid."""
    sc = _sc(drive={"mode": "pi"}, pulses=[{"input": "torque_motor", "at": "0.5 s", "width": "20 ms",
                                             "amplitude": "2 kN*m"}])
    stable = run_cosim(toy_fmu, sc, tmp_path / "s.mcap", progress=False)
    assert not stable.failed and stable.steps == sc.n_steps  # the same pulse, J_td > 0: no alarm
    res = run_cosim(toy_fmu, sc, tmp_path / "a.mcap", parameters={"J_td": -1.0}, progress=False)
    assert res.steps < sc.n_steps
    assert re.search(r"drillstring diverged at t = 0\.5\d* s: omega_surface = \S+ rad/s exceeds 10 x the largest "
                     r"speed set-point \(62\.83 rad/s\)", res.failed), res.failed
    log = read_log(res.path)
    assert log.complete and [e.kind for e in log.events][-2:] == ["solver_trouble", "run_end"]
    assert np.max(np.abs(log.series["/surface"]["omega"])) <= 10 * 2 * math.pi  # nothing past the limit logged


def test_unknown_fmu_names_are_rejected(toy_fmu, tmp_path):
    with pytest.raises(RunError, match="fmu parameter: got 'nope'"):
        run_cosim(toy_fmu, _sc(), tmp_path / "a.mcap", parameters={"nope": 1})
    with pytest.raises(RunError, match="fmu input: got 'x'"):
        FmuUnit(toy_fmu, inputs=["x"])
    with pytest.raises(RunError, match="expected an existing .fmu file"):
        FmuUnit(tmp_path / "none.fmu")


RUNNER = textwrap.dedent("""
    import sys
    from drillstring.cosim.run import run_cosim
    from drillstring.cosim.scenario import parse_scenario
    sc = parse_scenario({"name": "long", "duration": "600 s", "step": "1 ms"})
    res = run_cosim(sys.argv[1], sc, sys.argv[2], progress=False)
    print("steps", res.steps, "interrupted", res.interrupted, flush=True)
""")


def test_ctrl_c_stops_cleanly_with_a_complete_log(toy_fmu, tmp_path):
    out = tmp_path / "int.mcap"
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    p = subprocess.Popen([sys.executable, "-c", RUNNER, str(toy_fmu), str(out)],
                         stdout=subprocess.PIPE, text=True, env=env)
    # wait, however long it takes on a loaded machine, until the run is under way: its first
    # chunks are flushed (so the SIGINT handler is installed and steps are being logged); fail
    # only if the runner exits first
    while not (out.exists() and out.stat().st_size > 20000):
        if p.poll() is not None:
            pytest.fail(f"runner exited with {p.returncode} before the run was under way: {p.stdout.read()}")
        time.sleep(0.01)  # polling interval, not a deadline
    p.send_signal(signal.SIGINT)
    stdout, _ = p.communicate()  # the run stops at its next step (at worst it ends at 600 s sim)
    assert p.returncode == 0 and "interrupted True" in stdout
    steps = int(stdout.split()[1])
    assert 0 < steps < 600000
    log = read_log(out)
    assert log.complete  # summary and footer written
    kinds = [e.kind for e in log.events]
    assert kinds[-2:] == ["interrupted", "run_end"]
    assert len(log.series["/bit"]["sim_time"]) == steps + 1


def test_ssp_is_schema_valid_and_fmpy_runs_it_with_the_scenario_start_values(toy_fmu, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    from drillstring.cosim.ssp import component_values, read_ssp, system_parameter_set, write_ssp
    sc = _sc(duration="1 s", rpm={"initial": "90 rpm", "changes": [
        {"at": "0.2 s", "to": "120 rpm", "ramp": "0.3 s"}]}, wob={"initial": "40 kN"})
    ssp = write_ssp(tmp_path / "sys.ssp", toy_fmu, sc)
    ssd = read_ssp(ssp)  # validates against the SSP 1.0 schema
    assert [c.name for c in ssd.system.elements] == ["drillstring"]
    assert ssd.system.connections == [] and ssd.system.connectors == []  # one FMU, nothing to wire
    vals = component_values(ssp)["drillstring"]
    # the scenario's set-points at t0 (not the toy's starts 2 pi rad/s, 50 kN) as start values
    assert float(vals["omega_td_set"]) == 90 * 2 * math.pi / 60 and float(vals["wob_set"]) == 4e4
    ref = simulate_ssp(str(ssp), stop_time=0.1, step_size=1e-3, parameter_set=system_parameter_set(ssp))
    # the toy's wob output echoes its wob_set input, its hook load is 2e5 - wob_set: the bound
    # start value is applied (and not overwritten: the input is no signal connector)
    np.testing.assert_array_equal(ref["drillstring.wob"], 4e4)
    np.testing.assert_array_equal(ref["drillstring.hook_load"], 2e5 - 4e4)


def test_master_equals_fmpy_simulate_fmu_on_the_same_inputs(toy_fmu, tmp_path):
    from fmpy import simulate_fmu
    from drillstring.cosim.scenario import setpoints
    sc = _sc(duration="1 s", rpm={"initial": "60 rpm", "changes": [
        {"at": "0.2 s", "to": "90 rpm", "ramp": "0.3 s"}]}, wob={"initial": "50 kN"})
    t = np.arange(1001) * 1e-3
    sp = setpoints(sc, t, 0.0, 0.0)
    sig = np.array(list(zip(t, sp["omega_set"], sp["wob_set"])),
                   dtype=[("time", float), ("omega_td_set", float), ("wob_set", float)])
    ref = simulate_fmu(str(toy_fmu), stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                       input=sig, output=["omega_bit", "torque_surface"])
    ours = read_log(run_cosim(toy_fmu, sc, tmp_path / "a.mcap", progress=False).path)
    assert np.ptp(ref["omega_bit"]) > 1.0  # the ramp is in it
    # same FMU, same inputs held over each step: the two masters agree to round-off
    np.testing.assert_allclose(ref["time"], t, atol=1e-12)
    np.testing.assert_allclose(ref["omega_bit"], ours.series["/bit"]["omega"], rtol=1e-9)
    np.testing.assert_allclose(ref["torque_surface"], ours.series["/surface"]["torque"],
                               rtol=1e-9)


def test_ssp_records_the_controller_in_torque_drives(toy_fmu, tmp_path):
    from drillstring.cosim.ssp import read_ssp, write_ssp
    import zipfile as zf
    sc = _sc(drive={"mode": "soft_torque", "kp": 1e4})
    read_ssp(write_ssp(tmp_path / "st.ssp", toy_fmu, sc))
    xml = zf.ZipFile(tmp_path / "st.ssp").read("SystemStructure.ssd").decode()
    assert 'type="org.drillstring.scenario"' in xml and 'drive="soft_torque"' in xml
    assert 'startElement="controller" startConnector="torque_motor" endElement="drillstring"' in xml
    assert '<ssv:Parameter name="drive_mode"><ssv:Integer value="1"/>' in xml


def test_cli_run_with_a_given_fmu(toy_fmu, tmp_path, capsys):
    import argparse
    from drillstring.cli.run import add_parser as add_run_parser
    parser = argparse.ArgumentParser()
    add_run_parser(parser.add_subparsers())
    sc_file = tmp_path / "s.toml"
    sc_file.write_text('name = "cli"\nduration = "0.5 s"\nstep = "1 ms"\n')
    args = parser.parse_args(["run", "toy", "--scenario", str(sc_file), "--out",
                              str(tmp_path / "cli.mcap"), "--fmu", str(toy_fmu), "--no-progress",
                              "--ssp", str(tmp_path / "cli.ssp")])
    assert args.func(args) == 0
    assert "500 steps" in capsys.readouterr().out
    assert (tmp_path / "cli.ssp").is_file() and read_log(tmp_path / "cli.mcap").complete
    bad = parser.parse_args(["run", "toy", "--scenario", str(sc_file), "--out",
                             str(tmp_path / "x.log"), "--fmu", str(toy_fmu)])
    with pytest.raises(RunError, match="--out: got .*expected a file name ending in .mcap"):
        bad.func(bad)


def test_cli_controller_fmu_gives_the_torques_of_the_python_unit(toy_fmu, tmp_path):
    import argparse
    from drillstring.cli.run import add_parser as add_run_parser
    parser = argparse.ArgumentParser()
    add_run_parser(parser.add_subparsers())
    sc_file = tmp_path / "pi.toml"
    sc_file.write_text('name = "pi"\nduration = "1 s"\nstep = "1 ms"\n[drive]\nmode = "soft_torque"\n'
                       'k_torque = 2e-3\n[rpm]\nchanges = [ { at = "0.1 s", to = "90 rpm", '
                       'ramp = "0.3 s" } ]\n')
    logs = {}
    for c in ("python", "fmu"):
        args = parser.parse_args(["run", "toy", "--scenario", str(sc_file), "--out",
                                  str(tmp_path / f"{c}.mcap"), "--fmu", str(toy_fmu),
                                  "--no-progress", "--controller", c])
        assert args.func(args) == 0
        logs[c] = read_log(tmp_path / f"{c}.mcap").series["/surface"]
    # the controller FMU was built once into the cache next to the log
    assert len(list((tmp_path / ".fmu-cache").glob("topdrive_controller-fmi2-*.fmu"))) == 1
    assert np.ptp(logs["python"]["torque_motor"]) > 100.0  # the controller acts
    # the same law in C and Python (tests/test_controller_fmu.py): equal to round-off
    np.testing.assert_allclose(logs["fmu"]["torque_motor"], logs["python"]["torque_motor"],
                               rtol=0, atol=1e-9 * 1e5)
    np.testing.assert_allclose(logs["fmu"]["omega"], logs["python"]["omega"], rtol=1e-12)


def test_cli_run_contact_model_computes_a_missing_campbell_with_that_reading_and_refuses_another(toy_fmu, tmp_path):
    """``run --campbell DIR --contact-model M``: a missing Campbell is computed with reading M (its
    campbell.json and the run's compare.json record M); a Campbell of another reading is refused
    with the one-line error of ``drillstring compare --contact-model`` before any step is taken;
    ``--contact-model`` without ``--campbell`` is refused too."""
    import argparse
    import json
    from drillstring.cli.run import add_parser as add_run_parser
    from drillstring.cosim.spectra import CompareError
    parser = argparse.ArgumentParser()
    add_run_parser(parser.add_subparsers())
    sc_file = tmp_path / "s.toml"
    sc_file.write_text('name = "cli"\nduration = "0.5 s"\nstep = "1 ms"\n')
    base = ["run", "academic-1", "--scenario", str(sc_file), "--fmu", str(toy_fmu), "--no-progress"]
    camp = tmp_path / "camp"
    args = parser.parse_args(base + ["--out", str(tmp_path / "t.mcap"), "--campbell", str(camp),
                                     "--contact-model", "transient"])
    assert args.func(args) == 0
    assert json.loads((camp / "campbell.json").read_text())["reduction"]["contact_model"] == "transient"
    assert json.loads((tmp_path / "t-compare" / "compare.json").read_text())["contact_model"] == "transient"
    for cm in ("isotropic", "tangent"):
        bad = parser.parse_args(base + ["--out", str(tmp_path / f"{cm}.mcap"), "--campbell", str(camp),
                                        "--contact-model", cm])
        with pytest.raises(CompareError, match=rf"contact_model: got 'transient'; expected '{cm}' "
                                               rf"\(drillstring campbell CASE --contact-model {cm}\)"):
            bad.func(bad)
        assert not (tmp_path / f"{cm}.mcap").exists()
    anyr = parser.parse_args(base + ["--out", str(tmp_path / "any.mcap"), "--campbell", str(camp)])
    assert anyr.func(anyr) == 0  # no reading asked: the given Campbell is used as it is
    lone = parser.parse_args(base + ["--out", str(tmp_path / "lone.mcap"), "--contact-model", "tangent"])
    with pytest.raises(RunError, match="--contact-model: got 'tangent' without --campbell"):
        lone.func(lone)
