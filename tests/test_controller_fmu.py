"""The native top-drive controller FMU (cosim/controller_fmu.py, fmu/c/controller/) against the
Python unit (cosim/controller.py) and against the exact answers of its law; the SSP system of
drillstring FMU + controller FMU run by fmpy's SSP simulator and by our master.

The drillstring FMU here is the lumped test string of fmu/validation/lumped.py (the real C core, built in
about a second). Its bit law is made rate-independent (``mu_bs = mu_bd``) where a smooth closed
loop is wanted: with the default velocity-weakening bit the set-point change drives the soft
lumped string into stick-slip.
"""
from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from drillstring.cosim.controller import ControllerParams, TopDriveController
from drillstring.cosim.controller_fmu import (CORE_DIR, build_controller_fmu, c_header, fmu_parameters,
                                  variable_table)
from drillstring.cosim.mcap_read import read_log
from drillstring.cosim.run import run_cosim
from drillstring.cosim.scenario import parse_scenario
from drillstring.fmu.validation.slave import open_slave, unzip

INPUTS = ("omega_set", "omega_surface", "torque_surface", "torque_ff")


@pytest.fixture(scope="module")
def ctl(tmp_path_factory):
    d = tmp_path_factory.mktemp("ctl")
    return {v: build_controller_fmu(d / f"ctl{v}.fmu", v) for v in (2, 3)}


@pytest.fixture(scope="module")
def lumped_fmu(tmp_path_factory):
    from drillstring.fmu.export import package_fmu
    from drillstring.fmu.validation.lumped import lumped_string
    rm = lumped_string()
    return rm, package_fmu(rm, tmp_path_factory.mktemp("lumped") / "lumped.fmu", 2)


def _slave(ctl, version, tmp_path, **params):
    s = open_slave(unzip(ctl[version], tmp_path / f"u{version}"))
    s.init(**params)
    return s


@pytest.mark.parametrize("version", [2, 3])
def test_validate_fmu_reports_nothing(ctl, version):
    assert validate_fmu(str(ctl[version])) == []


def test_header_and_model_description_come_from_the_one_table(ctl):
    # the committed header is the generated one (python -m cosim.controller_fmu rewrites it)
    assert (CORE_DIR / "variables.h").read_text() == c_header()
    from fmpy import read_model_description
    for v in (2, 3):
        md = {x.name: x.valueReference for x in read_model_description(str(ctl[v])).modelVariables}
        for var in variable_table():
            assert md[var.name] == var.vr
            assert f"VR_{var.name.upper()} = {var.vr}," in c_header()


def _inputs(n: int, seed: int = 1):
    """Inputs that cross both torque limits and move the string torque: set-point steps, a
    wandering measured speed, torque pulses."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    omega_set = np.where(t < n // 3, 6.0, np.where(t < 2 * n // 3, 8.0, 5.0))
    omega_s = 6.0 + np.cumsum(rng.normal(0, 0.01, n)) + 0.3 * np.sin(t / 50.0)
    torque_s = 2500.0 + 300 * np.sin(t / 17.0) + rng.normal(0, 50, n) + 2000.0 * (t % 400 < 20)
    torque_ff = 1500.0 * ((t % 250) < 10)
    return np.column_stack([omega_set, omega_s, torque_s, torque_ff])


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("mode", ["pi", "soft_torque"])
def test_c_fmu_and_python_unit_give_the_same_torque_sequence(ctl, tmp_path, version, mode):
    p = ControllerParams(mode, kp=2.0e4, ki=5.0e4, k_torque=3.0e-4, tau_torque=0.5,
                         torque_limit=6.0e3)
    torque0 = 2532.0
    u = _inputs(1500)
    rng = np.random.default_rng(7)
    h = rng.uniform(0.5e-3, 2e-3, len(u))  # variable communication steps
    t = np.concatenate([[0.0], np.cumsum(h)])
    s = _slave(ctl, version, tmp_path, **fmu_parameters(p, torque0))
    py = TopDriveController(p, torque0)
    c_out, py_out, py_state = [], [], []
    for k in range(len(u)):
        s.set(**dict(zip(INPUTS, u[k])))
        py.set_inputs(u[k])
        c_out.append(s.get("torque_motor", "integral", "torque_mean"))
        py_out.append(py.output_values(k)[0])
        py_state.append((py.state.integral, py.state.t_bar))
        s.step(t[k], h[k])
        py.do_step(t[k], h[k])
    s.free()
    c_out, py_out, py_state = np.array(c_out), np.array(py_out), np.array(py_state)
    lim = p.torque_limit
    # the sequence exercises both limits (anti-windup branches) and the linear range
    assert np.sum(py_out == lim) > 20 and np.sum(py_out == -lim) > 20
    assert np.sum(np.abs(py_out) < lim) > 200
    # the same IEEE operations in the same order (libm exp in both): equal to round-off; the
    # tolerance leaves room for a 1-ulp different exp() accumulated over 1500 steps
    np.testing.assert_allclose(c_out[:, 0], py_out, rtol=0, atol=1e-9 * lim)
    np.testing.assert_allclose(c_out[:, 1], py_state[:, 0], rtol=0, atol=1e-9 * lim)
    if mode == "soft_torque":
        np.testing.assert_allclose(c_out[:, 2], py_state[:, 1], rtol=0, atol=1e-9 * lim)


def test_pi_law_exact_answers_ramp_saturation_and_anti_windup(ctl, tmp_path):
    kp, ki, lim, I0, h = 1.0e3, 2.0e3, 4.0e3, 500.0, 1e-3
    s = _slave(ctl, 3, tmp_path, mode=0, kp=kp, ki=ki, torque_limit=lim, torque_init=I0)
    e0 = 0.1  # constant error inside the limits: torque = kp e0 + I0 + ki e0 t (a ramp)
    s.set(omega_set=6.0 + e0, omega_surface=6.0)
    tq = []
    for k in range(1000):
        tq.append(s.get("torque_motor")[0])
        s.step(k * h, h)
    t = np.arange(1000) * h
    # float sums of ki e0 h: relative round-off ~1e-16 per step, 1e-13 after 1000 steps
    np.testing.assert_allclose(tq, kp * e0 + I0 + ki * e0 * t, rtol=1e-12)
    # a large error saturates the command: it sits at the limit and the integrator holds
    s.set(omega_surface=6.0 - 10.0)
    i_sat = s.get("integral")[0]
    for k in range(1000, 1500):
        assert s.get("torque_motor")[0] == lim
        s.step(k * h, h)
    assert s.get("integral")[0] == i_sat
    # error reversed while saturated: the integrator integrates again (down, out of the limit)
    s.set(omega_surface=6.0 + e0 + 3.0)  # e = -3 rad/s: raw = -3 kp + I, inside the limits
    out = s.get("torque_motor")[0]
    assert out == pytest.approx(-3.0 * kp + i_sat, rel=1e-14)
    s.step(1500 * h, h)
    assert s.get("integral")[0] == pytest.approx(i_sat - ki * 3.0 * h, rel=1e-14)
    s.free()


def test_soft_torque_mean_is_the_exact_first_order_lag(ctl, tmp_path):
    tau, kT, h, T0, T1 = 0.4, 1e-4, 1e-3, 2000.0, 3000.0
    s = _slave(ctl, 2, tmp_path, mode=1, k_torque=kT, tau_torque=tau, torque_init=T0)
    assert s.get("torque_mean")[0] == T0 and s.get("integral")[0] == T0  # T_bar(t0) = I(t0)
    s.set(omega_set=6.0, omega_surface=6.0, torque_surface=T1)
    tb, ref = [], []
    for k in range(2000):
        tb.append(s.get("torque_mean")[0])
        ref.append(s.get("omega_ref")[0])
        s.step(k * h, h)
    t = np.arange(2000) * h
    exact = T1 + (T0 - T1) * np.exp(-t / tau)
    # product of k factors exp(-h/tau) vs exp(-k h/tau): ~k ulp
    np.testing.assert_allclose(tb, exact, rtol=1e-12)
    np.testing.assert_allclose(ref, 6.0 - kT * (T1 - exact), rtol=1e-12)
    s.free()


@pytest.mark.parametrize("version", [2, 3])
def test_state_save_restore_and_serialisation_replay_bit_for_bit(ctl, tmp_path, version):
    s = _slave(ctl, version, tmp_path, mode=1, torque_limit=4e3, torque_init=1e3)
    u, h = _inputs(300), 1e-3
    names = ("torque_motor", "integral", "torque_mean", "omega_ref")

    def run(k0, k1):
        out = []
        for k in range(k0, k1):
            s.set(**dict(zip(INPUTS, u[k])))
            out.append(s.get(*names))
            s.step(k * h, h)
        return np.array(out)
    run(0, 100)
    f = s.fmu
    state = f.getFMUstate() if version == 2 else f.getFMUState()
    blob = f.serializeFMUstate(state) if version == 2 else f.serializeFMUState(state)
    y1 = run(100, 300)
    (f.setFMUstate if version == 2 else f.setFMUState)(state)
    y2 = run(100, 300)
    st2 = f.deSerializeFMUstate(blob) if version == 2 else f.deserializeFMUState(blob)
    (f.setFMUstate if version == 2 else f.setFMUState)(st2)
    y3 = run(100, 300)
    assert np.array_equal(y1, y2) and np.array_equal(y1, y3)
    bad = bytes(blob[:-1]) + bytes([blob[-1] ^ 1])  # corrupt checksum
    with pytest.raises(FMICallException):
        f.deSerializeFMUstate(bad) if version == 2 else f.deserializeFMUState(bad)
    s.free()


def test_bad_parameters_inputs_and_states_fail_with_a_logged_reason(ctl, tmp_path):
    from fmpy import read_model_description
    d = unzip(ctl[3], tmp_path / "bad")
    md = read_model_description(str(d))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    msgs = []
    f = FMU3Slave(guid=md.guid, unzipDirectory=str(d), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="c")
    f.instantiate(logMessage=lambda env, st, cat, m: msgs.append(m.decode()))
    with pytest.raises(FMICallException):
        f.doStep(0.0, 1e-3)
    assert "fmi3DoStep: not allowed in state Instantiated" in msgs[-1]
    with pytest.raises(FMICallException):  # outside the declared range: rejected, nothing set
        f.setFloat64([vr["kp"]], [-1.0])
    assert msgs[-1] == "kp: got -1; expected 1e-06 <= kp <= 1000000000"
    f.enterInitializationMode(startTime=0.0)
    f.setFloat64([vr["kp"]], [1.0e4])
    f.exitInitializationMode()
    with pytest.raises(FMICallException):
        f.setFloat64([vr["omega_surface"]], [math.nan])
    assert "expected a finite number" in msgs[-1]
    with pytest.raises(FMICallException):
        f.setInt32([vr["mode"]], [1])  # fixed parameter after initialisation
    assert "fixed parameter" in msgs[-1]
    with pytest.raises(FMICallException):
        f.setFloat64([vr["torque_motor"]], [1.0])
    assert "is an output" in msgs[-1]
    with pytest.raises(FMICallException):
        f.doStep(0.5, 1e-3)  # not the FMU time
    assert "currentCommunicationPoint" in msgs[-1]
    f.terminate()
    f.freeInstance()


def _closed_loop_scenario(mode: str, duration: str = "2 s"):
    return parse_scenario({
        "name": mode, "duration": duration, "step": "1 ms",
        "drive": {"mode": mode, "kp": 2e4, "ki": 2e4, "k_torque": 3e-4, "tau_torque": "0.5 s"},
        "rpm": {"changes": [{"at": "0.2 s", "to": "8 rad/s", "ramp": "0.5 s"}]},
        "pulses": [{"input": "torque_motor", "at": "1 s", "width": "20 ms", "amplitude": "3 kN*m"}],
        "output": {"topics": ["bit", "surface", "hook", "events"]}})


@pytest.mark.parametrize("mode", ["pi", "soft_torque"])
def test_master_with_controller_fmu_equals_the_python_unit(ctl, lumped_fmu, tmp_path, mode):
    rm, fmu = lumped_fmu
    sc = _closed_loop_scenario(mode)
    logs = {}
    for c in ("python", "fmu"):
        res = run_cosim(fmu, sc, tmp_path / f"{c}.mcap", parameters={"mu_bs": 0.5}, progress=False,
                        controller=c, controller_fmu=ctl[2])
        assert not res.failed and res.steps == sc.n_steps
        logs[c] = read_log(res.path).series
    sp, sf = logs["python"]["/surface"], logs["fmu"]["/surface"]
    assert np.ptp(sp["omega"]) > 1.5 and np.ptp(sp["torque_motor"]) > 2e3  # the loop acts
    # same drillstring FMU, controllers equal to round-off (test above), no chaotic
    # amplification (rate-independent bit): the runs agree to round-off
    scale = {"omega": 8.0, "torque_motor": 1e4, "torque": 1e4}
    for name, sc_ in scale.items():
        np.testing.assert_allclose(sf[name], sp[name], rtol=0, atol=1e-9 * sc_)
    np.testing.assert_allclose(logs["fmu"]["/bit"]["omega"], logs["python"]["/bit"]["omega"],
                               rtol=0, atol=1e-8)


def test_ssp_holds_both_fmus_the_element_wiring_and_per_component_values(ctl, lumped_fmu, tmp_path):
    from drillstring.cosim.ssp import component_values, read_ssp, write_ssp
    rm, fmu = lumped_fmu
    ssp = write_ssp(tmp_path / "st.ssp", fmu, _closed_loop_scenario("soft_torque"),
                    controller_fmu=ctl[2])
    ssd = read_ssp(ssp)  # schema-valid
    assert [e.name for e in ssd.system.elements] == ["drillstring", "controller"]
    names = zipfile.ZipFile(ssp).namelist()
    assert {"resources/drillstring.fmu", "resources/controller.fmu"} <= set(names)
    ends = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in ssd.system.connections}
    # only element-to-element connections: the FMU-to-FMU part of the master's wiring
    assert ends == {("controller", "torque_motor", "drillstring", "torque_motor"),
                    ("drillstring", "omega_surface", "controller", "omega_surface"),
                    ("drillstring", "torque_surface", "controller", "torque_surface")}
    assert ssd.system.connectors == []  # no system-level connectors
    vals = component_values(ssp)
    assert vals["drillstring"]["drive_mode"] == "1" and vals["controller"]["mode"] == "1"
    assert float(vals["controller"]["torque_init"]) == rm.T_s  # bumpless: the static torque
    assert float(vals["controller"]["k_torque"]) == 3e-4
    # the scenario's set-points at t0 as start values of the inputs the scenario feeds
    assert float(vals["controller"]["omega_set"]) == rm.Omega0  # no initial given: the FMU's
    assert float(vals["controller"]["torque_ff"]) == 0.0
    assert float(vals["drillstring"]["wob_set"]) == rm.WOB_s


def _tracking_scenario(mode: str, target: float):
    return parse_scenario({
        "name": mode, "duration": "6 s", "step": "1 ms",
        "drive": {"mode": mode, "kp": 2e4, "ki": 2e4, "k_torque": 3e-4, "tau_torque": "0.5 s"},
        "rpm": {"initial": f"{target} rad/s"}})


@pytest.mark.parametrize("mode", ["pi", "soft_torque"])
def test_fmpy_ssp_simulation_tracks_the_speed_set_point(ctl, lumped_fmu, tmp_path, mode):
    from fmpy.ssp.simulation import simulate_ssp
    from drillstring.cosim.ssp import system_parameter_set, write_ssp
    rm, fmu = lumped_fmu
    target = 8.0  # the scenario's set-point, away from the string's start speed
    ssp = write_ssp(tmp_path / f"{mode}.ssp", fmu, _tracking_scenario(mode, target),
                    parameters={"mu_bs": 0.5}, controller_fmu=ctl[2])
    r = simulate_ssp(str(ssp), stop_time=6.0, step_size=1e-3, parameter_set=system_parameter_set(ssp))
    t, om = r["time"], r["drillstring.omega_surface"]
    # started at the case speed (fmpy's row 0 holds the values after its first 1 ms step)
    assert abs(om[0] - rm.Omega0) < 0.01 * rm.Omega0
    assert abs(rm.Omega0 - target) > 1.0  # so reaching the target is the controller's doing
    # integral action: no steady error. The 2 rad/s step (25 % of the set-point) decays with the
    # slow closed-loop pole ki/kp = 1/s to ~2 e^-5 = 1e-2 rad/s at t = 5 s (soft torque: slower,
    # its torque feedback softens the loop), plus the ripple of the lightly damped string
    # torsion: within 1 % of the set-point from t = 5 s on
    late = t >= 5.0
    assert np.max(np.abs(om[late] - target)) < 0.01 * target
    assert abs(r["drillstring.omega_bit"][late].mean() - target) < 0.05 * target  # the string follows


def test_controller_fmu_messages_and_failures_reach_the_log_under_its_name(ctl, lumped_fmu, tmp_path,
                                                                           monkeypatch):
    """The master copies every FMU's logged warnings and errors into /events under the unit's
    name, and a failing controller FMU ends the run with its own reason. Faults injected into the
    real controller unit: its logger receives a warning at t = 0.1 s; at t = 0.2 s it logs a
    reason and its doStep raises."""
    from drillstring.fmu import fmi_unit as U
    real = U.FmuUnit.do_step

    def do_step(self, t, h):
        if self.name == "controller":
            if abs(t - 0.1) < 1e-9:
                self._logger(None, b"controller", 1, b"logStatusWarning", b"injected warning")
            if t > 0.2 - 1e-9:
                self._logger(None, b"controller", 3, b"logStatusError", b"injected reason")
                raise RuntimeError("doStep returned fmi2Error")
        return real(self, t, h)

    monkeypatch.setattr(U.FmuUnit, "do_step", do_step)
    rm, fmu = lumped_fmu
    res = run_cosim(fmu, _closed_loop_scenario("pi"), tmp_path / "f.mcap", progress=False,
                    controller="fmu", controller_fmu=ctl[2])
    assert res.failed and res.failed.startswith("controller doStep at t = 0.2 s failed")
    assert "injected reason" in res.failed
    log = read_log(res.path)
    assert log.complete
    warn = [(e.name, e.message) for e in log.events if e.kind == "fmu_warning"]
    assert warn == [("controller", "injected warning")]
    trouble = [e for e in log.events if e.kind == "solver_trouble"]
    assert trouble[-1].name == "controller" and "injected reason" in trouble[-1].message
    assert not [e for e in log.events if e.kind == "solver_trouble" and e.name == "drillstring"]
