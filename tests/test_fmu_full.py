"""The full-order FMU (``export-fmu --model full``, fmu/c/full_model.c; issue 11 item 1): band
storage, the C integrator against the Python full-order reference (fmu/validation/full_order.py)
while a contact opens and closes, energy conservation, FMI 2/3 validation, state save/restore,
Discard with rollback, the coarser transient mesh. academic-1: 600 free dofs, builds in seconds."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from drillstring.fmu.export import package_full_fmu
from drillstring.fmu.full import coarser_case, from_band, full_case, to_band
from drillstring.fmu.validation.full_order import equilibrium, integrate
from drillstring.fmu.validation.reference import default_params, wall_forces
from drillstring.fmu.validation.slave import open_slave, unzip
from drillstring.model.case_load import load_case
from drillstring.model.pipeline import build_model

ALPHA = -0.1  # HHT-alpha of the comparison (both integrators): damps the impact ringing near 1/h


@pytest.fixture(scope="module")
def a1(tmp_path_factory):
    d = tmp_path_factory.mktemp("full")
    out = {}
    for alpha in (0.0, ALPHA):
        fm, ts, prof = full_case("academic-1", alpha=alpha)
        out[alpha] = (fm, ts, {v: package_full_fmu(fm, d / f"a{alpha}-{v}.fmu", v, profile=prof) for v in (2, 3)})
    return out, d


def _kick(fm, ts, speed):
    """Kick of the stop node's lateral dof closest to its inner normal (away from the wall): (dof, velocity)."""
    j = int(np.argmax(np.abs(ts.c_static[0, :2])))
    return int(fm.cand_dofs[0, j]), -speed * float(np.sign(ts.c_static[0, j]))


def test_band_storage_holds_every_matrix_exactly_within_half_bandwidth_11(a1):
    """Free dofs ordered node by node, 6 dofs per node, 2-node elements: a dof couples to the 12
    dofs of its element's two nodes, so |i - j| <= 11 (the gyroscopic and fluid terms included)."""
    fm, ts, _ = a1[0][0.0]
    assert fm.bw <= 11
    for k in ("M", "C0", "G", "K0", "K2"):
        A = sp.csr_matrix(getattr(ts, k))
        assert (from_band(to_band(A, fm.bw)) != A).nnz == 0
    # every node with a stop carries the wall law, no permanent-contact spring is left
    mesh = build_model("academic-1").mesh
    assert np.array_equal(ts.cand_nodes, np.flatnonzero(mesh.can_contact))


def test_full_fmu_matches_the_python_full_order_reference_when_the_contact_opens_and_closes(a1, tmp_path):
    """academic-1, the tube resting on its mid-span stop: a 2 m/s kick of the stop node's lateral
    dof away from the wall lifts it, it lands and bounces. The C core and the Python reference
    integrate the same equations (same matrices, laws, HHT-alpha scheme and local error estimate),
    each at rtol 1e-5; they differ by their step sequences only, i.e. by their global errors. The
    size of those: the reference itself changes from rtol 1e-5 to 1e-6 by 3.5 % of the lift in r,
    6.1 % in the peak force and 5.6 % in the contact impulse (measured; the bounces chatter, 40
    openings and closings in 50 ms). Tolerances: 5 % of the lift, 10 % of the peak force and of
    the impulse (measured FMU against the reference at rtol 1e-5: 3.0 %, 0.25 %, 0.94 %)."""
    fm, ts, fmus = a1[0][ALPHA]
    dof, qd = _kick(fm, ts, 2.0)
    p = default_params(fm)
    dt, t_end, rtol = 2.5e-4, 0.05, 1e-5
    ref = integrate(ts, p, t_end, dt, x0=equilibrium(ts, p), v0=qd * np.eye(ts.n)[dof], obs=ts.P_c[:2], rtol=rtol,
                    alpha=ALPHA)
    s = open_slave(unzip(fmus[2], tmp_path / "u"))
    s.init(kick_mode=dof + 1, kick_qd=qd, rtol=rtol)
    r0, n0 = s.get("lateral_1", "contact_force_1")
    _, y = s.run(t_end, dt, ("lateral_1", "contact_force_1"))
    s.free()
    j0 = ts.j0[0]
    r_ref = np.linalg.norm(ref.y + ts.c_static[0, :2], axis=1)
    r_fmu = np.r_[r0, y[:, 0]]
    N_ref, N_fmu = np.maximum(ref.N[:, 0], 0.0), np.maximum(np.r_[n0, y[:, 1]], 0.0)
    # precondition: the contact opens and closes (at least twice each)
    assert np.count_nonzero(np.diff((r_ref > j0).astype(int))) >= 4
    lift = j0 - r_ref.min()
    assert lift > 0
    assert np.abs(r_fmu - r_ref).max() < 0.05 * lift
    assert abs(N_fmu.max() - N_ref.max()) < 0.10 * N_ref.max()
    J_ref = np.trapezoid(N_ref, ref.t)
    assert abs(np.trapezoid(N_fmu, ref.t) - J_ref) < 0.10 * J_ref


def test_energy_is_conserved_without_damping_friction_and_bit_torque_at_constant_speed(a1, tmp_path):
    """Trapezoidal rule (alpha = 0), damping, wall friction, contact damping and bit friction off,
    speed constant: the motion in the frame turning at Omega is conservative (M, K0 symmetric,
    G skew, the wall and bit-rock springs have potentials). The kick lifts the stop node, so the
    energy passes through the nonlinear contact; the trapezoidal rule conserves the energy of the
    linear part exactly and that of the contact to the local error (rtol 1e-8): drift below 1e-4
    of the kick's kinetic energy (measured 4.5e-6)."""
    fm, ts, fmus = a1[0][0.0]
    dof, qd = _kick(fm, ts, 2.0)
    s = open_slave(unzip(fmus[3], tmp_path / "u"))
    s.init(kick_mode=dof + 1, kick_qd=qd, rtol=1e-8, damping_scale=0.0, mu_scale=0.0, contact_damping_scale=0.0,
           mu_bs=0.0, mu_bd=0.0)
    E0 = s.get("energy")[0]
    _, y = s.run(0.05, 1e-3, ("energy", "n_contacts", "omega_surface"))
    s.free()
    m_dof = fm.bands["M"][dof, fm.bw]
    Ek = 0.5 * m_dof * qd**2  # kinetic energy of the kick (the mass matrix diagonal at the dof)
    assert np.ptp(y[:, 1]) > 0  # the contact opened or closed
    assert np.ptp(y[:, 2]) == 0  # constant speed
    assert np.abs(y[:, 0] - E0).max() < 1e-4 * Ek


@pytest.mark.parametrize("version", [2, 3])
def test_full_fmu_passes_fmpy_validate_and_stays_at_its_equilibrium(a1, version):
    import fmpy
    fm, ts, fmus = a1[0][0.0]
    path = fmus[version]
    assert validate_fmu(str(path)) == []
    r = fmpy.simulate_fmu(str(path), stop_time=0.05, output_interval=1e-3,
                          output=["omega_bit", "lateral_1", "wob", "equilibrium_residual"])
    # the start is the equilibrium at the set speed (Newton to 1e-9 of the loads): nothing moves
    # beyond round-off and the Newton tolerance
    assert r["equilibrium_residual"][0] <= 1e-9 * np.linalg.norm(ts.f_bias) + 1e-6
    assert np.allclose(r["omega_bit"], fm.Omega0, rtol=1e-9)
    assert np.ptp(r["lateral_1"]) < 1e-9 * ts.j0[0]


STAY = ("bit_u", "bit_v", "bit_lateral", "lateral_2", "wob", "torque_surface", "contact_force_max", "omega_bit",
        "penetration_ratio_max", "equilibrium_residual")


def _stay_run(path, tmp, **init):
    """Outputs at t = 0 and every 1 ms over 0.2 s, and the largest second difference / dt^2 of each
    (the accelerations seen in the outputs) [unit/s^2]."""
    s = open_slave(unzip(path, tmp))
    s.init(**init)
    y0 = np.array(s.get(*STAY))
    _, y = s.run(0.2, 1e-3, STAY)
    s.free()
    y = np.vstack([y0, y])
    return y, np.abs(np.diff(y, 2, axis=0)).max(axis=0) / 1e-6


def test_full_fmu_starts_at_the_equilibrium_of_its_own_laws_and_stays_put_on_a_coarse_3d_case(tmp_path):
    """paper-3d on the coarse transient mesh (9.5 m, 2616 free dofs, 437 stops), 60 rpm, 40 kN: the
    quasi-static state is not an equilibrium of the transient laws (the wall friction mu(v_g) of
    the rotating string instead of the quasi-static solver's), the start solves it (Newton with k_c
    continuation, pivoted band LU: the static tangent is indefinite where a span turns above its
    lateral critical speed). Residual below 1e-9 of the loads + 1e-6 N; the accelerations read off
    the outputs (second differences at 1 ms) stay at the round-off of the outputs: below 1e-8 m/s^2
    at the bit (measured 5e-11), 1e-3 rad/s^2 in the bit speed (8.6e-5), 1 N/s^2 in WOB and surface
    torque (2e-3) over 0.2 s. The same FMU started from the quasi-static state (init_equilibrium =
    0) moves by orders of magnitude more (measured: bit 3-13 m/s^2, bit speed 4e7 rad/s^2, WOB 1e6
    N/s^2), so the test tells the two starts apart."""
    fm, ts, prof = full_case("paper-3d", element_length=9.5)
    path = package_full_fmu(fm, tmp_path / "p.fmu", 2, profile=prof)
    y, acc = _stay_run(path, tmp_path / "eq", omega_td_set=2 * np.pi)
    k = {n: i for i, n in enumerate(STAY)}
    assert 0 < y[0, k["equilibrium_residual"]] <= 1e-9 * np.linalg.norm(ts.f_bias) + 1e-6
    assert max(acc[k["bit_u"]], acc[k["bit_v"]], acc[k["lateral_2"]]) < 1e-8
    assert acc[k["omega_bit"]] < 1e-3
    assert max(acc[k["wob"]], acc[k["torque_surface"]]) < 1.0
    assert np.allclose(y[:, k["omega_bit"]], 2 * np.pi, rtol=1e-9)
    # bit_u, bit_v are the components of bit_lateral
    assert np.allclose(np.hypot(y[:, k["bit_u"]], y[:, k["bit_v"]]), y[:, k["bit_lateral"]], rtol=1e-12)
    # contrast: from the quasi-static state
    y0, acc0 = _stay_run(path, tmp_path / "qs", omega_td_set=2 * np.pi, init_equilibrium=0)
    assert y0[0, k["equilibrium_residual"]] == 0.0
    assert max(acc0[k["bit_u"]], acc0[k["bit_v"]]) > 1e3 * 1e-8 and acc0[k["omega_bit"]] > 1e3 * 1e-3


def test_full_fmu_penetration_and_force_outputs_cover_every_stop_with_the_node_depth(a1, tmp_path):
    """academic-1 has one stop: the largest penetration over all stops is that node's (r - j0)/j0,
    the largest force its contact_force_1, both at its measured depth; during a kick's bounces too."""
    fm, ts, fmus = a1[0][ALPHA]
    dof, qd = _kick(fm, ts, 0.5)
    s = open_slave(unzip(fmus[2], tmp_path / "u"))
    s.init(kick_mode=dof + 1, kick_qd=qd)
    names = ("lateral_1", "contact_force_1", "contact_force_max", "penetration_ratio_max",
             "penetration_ratio_max_md", "contact_force_max_md")
    _, y = s.run(0.03, 1e-3, names)
    s.free()
    j0, md = ts.j0[0], fm.cand_md[0]
    pen = np.maximum(y[:, 0] - j0, 0.0) / j0
    assert (pen == 0).any() and (pen > 0).any()  # precondition: it lifts off and lands
    assert np.allclose(y[:, 3], pen, rtol=1e-9, atol=1e-15)
    assert np.array_equal(y[:, 2], y[:, 1])
    assert np.all(y[pen > 0, 4] == md) and np.all(y[pen == 0, 4] == 0.0)
    assert np.all(y[y[:, 2] > 0, 5] == md)
    assert md == pytest.approx(build_model("academic-1").mesh.md[ts.cand_nodes[0]])


@pytest.mark.parametrize("version", [2, 3])
def test_full_fmu_state_save_restore_and_serialisation_replay_bit_for_bit(a1, tmp_path, version):
    fm, ts, fmus = a1[0][ALPHA]
    dof, qd = _kick(fm, ts, 0.5)
    s = open_slave(unzip(fmus[version], tmp_path / "u"))
    names = ("omega_bit", "lateral_1", "contact_force_1", "energy", "substeps")
    s.init(kick_mode=dof + 1, kick_qd=qd)
    s.run(0.01, 1e-3, names)
    fmu = s.fmu
    get, put = (fmu.getFMUstate, fmu.setFMUstate) if version == 2 else (fmu.getFMUState, fmu.setFMUState)
    state = get()
    blob = fmu.serializeFMUstate(state) if version == 2 else fmu.serializeFMUState(state)
    _, y1 = s.run(0.03, 1e-3, names, t0=0.01)
    put(state)
    _, y2 = s.run(0.03, 1e-3, names, t0=0.01)
    put(fmu.deSerializeFMUstate(blob) if version == 2 else fmu.deserializeFMUState(blob))
    _, y3 = s.run(0.03, 1e-3, names, t0=0.01)
    s.free()
    assert np.ptp(y1[:, 1]) > 0
    assert np.array_equal(y1, y2) and np.array_equal(y1, y3)


def test_full_fmu_integrator_failure_is_discard_with_the_state_rolled_back(a1, tmp_path):
    fm, ts, fmus = a1[0][ALPHA]
    dof, qd = _kick(fm, ts, 0.5)
    s = open_slave(unzip(fmus[2], tmp_path / "u"))
    s.init(kick_mode=dof + 1, kick_qd=qd)
    s.run(0.01, 1e-3, ("lateral_1",))
    names = ("lateral_1", "contact_force_1", "energy", "substeps", "omega_bit")
    before = s.get(*names)
    s.set(max_substeps=5)  # a 0.1 s doStep needs >= 100 internal steps (h_max 1 ms)
    with pytest.raises(FMICallException) as e:
        s.step(0.01, 0.1)
    assert e.value.status == 2
    assert any("discarded, state rolled back" in m for m in s.messages), s.messages
    assert np.array_equal(s.get(*names), before)
    s.set(max_substeps=2000000)
    s.run(0.02, 1e-3, ("lateral_1",), t0=0.01)  # and it continues
    s.free()


def test_coarser_transient_mesh_keeps_the_string_and_raises_every_element_limit():
    case = load_case("paper-3d")
    c = coarser_case(case, 9.5)
    assert c.mesh.max_element_length == 9.5
    assert all(a.max_element_length is None or a.max_element_length == 9.5 for a in c.string)
    assert [(a.kind, a.length, a.count) for a in c.string] == [(a.kind, a.length, a.count) for a in case.string]
    fine, coarse = build_model(case).mesh, build_model(c).mesh
    assert coarse.n_nodes < 0.5 * fine.n_nodes
    assert coarse.md[-1] == pytest.approx(fine.md[-1])


def test_export_fmu_cli_model_full_writes_the_full_order_fmu_and_refuses_a_mesh_option_without_it(tmp_path):
    import subprocess
    import sys
    import zipfile
    out = tmp_path / "f.fmu"
    r = subprocess.run([sys.executable, "-m", "drillstring.cli", "export-fmu", "academic-1", "--model", "full",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    md = zipfile.ZipFile(out).read("modelDescription.xml").decode()
    assert 'model="full"' in md and 'name="q_1"' not in md
    r = subprocess.run([sys.executable, "-m", "drillstring.cli", "export-fmu", "academic-1", "--element-length", "2",
                        "--out", str(tmp_path / "g.fmu")], capture_output=True, text=True)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "--element-length" in r.stderr


def test_kicked_3d_run_with_1ms_steps_agrees_with_50us_steps_at_the_contacts(tmp_path):
    """paper-3d on the 9.5 m mesh, 120 rpm / 20 kN from the equilibrium, a 0.1 m/s kick of the bit's
    u dof: with the default h_max = 1 ms the local error control at every stop (|beta - 1/6| h^2
    |da_uv| <= rtol j0) takes the steps the contacts need, so the largest contact force and
    penetration over all stops agree with a run limited to 50 us steps (the reference; measured
    16.62 against 16.61 kN, 1.621 against 1.622 % of the clearance). With the global M-norm
    estimate alone the 1 ms run went into a spurious violent regime within 0.1 s (254 kN,
    penetration 24 % of the clearance, measured). Tolerance: 3 % of the reference's peak force and
    of its penetration (30x the measured difference: the kick also starts a torsional oscillation of
    the bit, whose step sequences differ between the runs)."""
    fm, ts, prof = full_case("paper-3d", element_length=9.5)
    path = package_full_fmu(fm, tmp_path / "p.fmu", 2, profile=prof)
    names = ("contact_force_max", "penetration_ratio_max", "n_contacts")
    out = {}
    for h_max in (1e-3, 5e-5):
        s = open_slave(unzip(path, tmp_path / f"u{h_max}"))
        s.init(omega_td_set=4 * np.pi, wob_set=2e4, kick_mode=int(fm.bit_dofs[0]) + 1, kick_qd=0.1, h_max=h_max)
        _, out[h_max] = s.run(0.1, 1e-3, names)
        s.free()
    F, P = out[1e-3][:, 0].max(), out[1e-3][:, 1].max()
    F_ref, P_ref = out[5e-5][:, 0].max(), out[5e-5][:, 1].max()
    assert P_ref < 0.05  # the reference stays below 5 % of the clearance
    assert abs(F - F_ref) < 0.03 * F_ref
    assert abs(P - P_ref) < 0.03 * P_ref


def test_full_fmu_finds_the_200rpm_equilibrium_by_pseudo_transient_continuation_agreeing_with_python(tmp_path):
    """paper-3d on the 9.5 m mesh at 200 rpm / 10 kN, where plain Newton and the k_c continuation
    stall (residual 21 kN: the string at 200 rpm lies on the casing wall turned by up to 3 rad from
    its quasi-static angle, and a Cartesian step along the wall leaves the wall's circle): the
    third stage, pseudo-transient continuation (``equilibrium_ptc``), finds the equilibrium of the
    FMU's own laws. Precondition: the FMU's log names that stage (the first two failed). Then, as
    at 60 rpm, the residual is below 1e-9 of the loads + 1e-6 N and the accelerations read off the
    outputs over 0.2 s stay at their round-off (bounds of the 60 rpm test; measured 1.8e-12 m/s^2
    at the bit, 1.1e-10 at lateral_2, 8.1e-5 rad/s^2, 5e-3 N/s^2 in the surface torque; the same
    FMU failed there before this stage: residual 21.1 kN after 540 Newton iterations). The
    Python mirror (``full_order.equilibrium``, the same three stages with the same tangent: the
    analytic wall law, the bit law by forward differences) reaches the same equilibrium: both stop
    within the residual tolerance r_tol of it, so their outputs differ by round-off and r_tol
    over the tangent's stiffness (measured 1e-11 relative: asserted 1e-6)."""
    fm, ts, prof = full_case("paper-3d", element_length=9.5)
    path = package_full_fmu(fm, tmp_path / "p.fmu", 2, profile=prof)
    om, wob = 200 * np.pi / 30, 1e4
    s = open_slave(unzip(path, tmp_path / "eq"))
    s.fmu.setDebugLogging(True, ["logEvents"])
    s.init(omega_td_set=om, wob_set=wob)
    logged = [m for m in s.messages if "initial equilibrium" in m]
    y0 = np.array(s.get(*STAY))
    _, y = s.run(0.2, 1e-3, STAY)
    names = ("torque_surface", "hook_load", "bit_u", "bit_v", "contact_force_max") + tuple(
        f"{q}_{k + 1}" for q in ("lateral", "contact_force") for k in range(ts.n_out))
    s.free()
    assert len(logged) == 1 and "with pseudo-transient continuation" in logged[0]
    k = {n: i for i, n in enumerate(STAY)}
    y = np.vstack([y0, y])
    acc = np.abs(np.diff(y, 2, axis=0)).max(axis=0) / 1e-6
    assert 0 < y[0, k["equilibrium_residual"]] <= 1e-9 * np.linalg.norm(ts.f_bias) + 1e-6
    assert max(acc[k["bit_u"]], acc[k["bit_v"]], acc[k["lateral_2"]]) < 1e-8
    assert acc[k["omega_bit"]] < 1e-3
    assert max(acc[k["wob"]], acc[k["torque_surface"]]) < 1.0
    # the Python mirror
    p = default_params(fm, omega_td_set=om, wob_set=wob)
    x = equilibrium(ts, p, tol=1e-9, atol=1e-6)
    yc = open_slave(unzip(path, tmp_path / "c"))
    yc.init(omega_td_set=om, wob_set=wob)
    c = dict(zip(names, yc.get(*names)))
    yc.free()
    y3 = (ts.P_c @ x).reshape(-1, 3)
    r = np.hypot(ts.c_static[:, 0] + y3[:, 0], ts.c_static[:, 1] + y3[:, 1])
    N = np.maximum(wall_forces(ts, p, y3, np.zeros_like(y3), om)[1], 0.0)
    b = ts.bit_static + ts.P_bit @ x
    py = {"torque_surface": ts.T_s + ts.T_row @ x, "hook_load": ts.H_s + ts.H_row @ x, "bit_u": b[0], "bit_v": b[1],
          "contact_force_max": N.max()}
    for j, i in enumerate(ts.out_idx):
        py[f"lateral_{j + 1}"], py[f"contact_force_{j + 1}"] = r[i], N[i]
    for n in names:
        assert abs(c[n] - py[n]) <= 1e-6 * max(abs(py[n]), 1e-3 if "lateral" in n or "bit" in n else 1.0), n


def test_pseudo_transient_continuation_reaches_newtons_equilibrium_on_academic_1(a1):
    """academic-1 (the tube on its mid-span stop), where plain Newton converges: the pseudo-transient
    stage of the start (``full_order._pseudo_transient``, the core's ``equilibrium_ptc``) from the
    quasi-static state reaches the same equilibrium, an independent path to the same root. Both
    stop within r_tol = 1e-9 |f_bias| + 1e-6 N (3.7e-6 N) of it, so they differ by at most
    |(K - J_x)^-1| 2 r_tol: measured 7.4e-12 m after 45 steps (|x| up to 3.8e-4 m); asserted 1e-9 m."""
    from drillstring.fmu.validation.full_order import _pseudo_transient
    fm, ts, _ = a1[0][0.0]
    p = default_params(fm)
    r_tol = 1e-9 * np.linalg.norm(ts.f_bias) + 1e-6
    x_n = equilibrium(ts, p, tol=1e-9, atol=1e-6)
    x_p, ok, r, steps = _pseudo_transient(ts, p, fm.Omega0, None, r_tol)
    assert ok and r <= r_tol and steps > 1
    assert np.abs(x_p - x_n).max() < 1e-9


def test_full_fmu_start_that_finds_no_equilibrium_is_an_error_naming_the_residual(tmp_path):
    """paper-3d on the 9.5 m mesh at 200 rpm / 10 kN with five times the wall friction
    (``mu_scale = 5``): none of the three stages converges (measured: 34 kN after 6540 iterations),
    and the FMU does not start from the last iterate: ExitInitializationMode returns Error and the
    log says why, with the residual above the tolerance and the way out (``init_equilibrium = 0``)."""
    import re
    fm, ts, prof = full_case("paper-3d", element_length=9.5)
    path = package_full_fmu(fm, tmp_path / "p.fmu", 2, profile=prof)
    s = open_slave(unzip(path, tmp_path / "u"))
    s.fmu.setDebugLogging(True, ["logStatusError"])
    with pytest.raises(FMICallException):
        s.init(omega_td_set=200 * np.pi / 30, wob_set=1e4, mu_scale=5.0)
    said = [m for m in s.messages if "initial equilibrium" in m]
    s.free()
    assert len(said) == 1 and "not found" in said[0] and "init_equilibrium = 0" in said[0]
    r = float(re.search(r"residual ([0-9.e+-]+) N", said[0]).group(1))
    assert r > 1e-9 * np.linalg.norm(ts.f_bias) + 1e-6
