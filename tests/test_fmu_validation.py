"""Validation of the drillstring FMU on FE cases (issue 4, items 2 and 6; docs/fmu-validation.md):
reduced transient against a full-order transient while a contact opens and closes, linear-limit
frequencies against the Campbell diagram, stick-slip on a vertical well built from a case file,
penetration at the nodes that carry no nonlinear contact law."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from drillstring.fmu.export import export_fmu, package_fmu
from drillstring.fmu.validation.full_order import equilibrium, full_order_system, integrate, node_selector, reduced_system
from drillstring.fmu.reduce import MARGIN, reduce_for_transient
from drillstring.fmu.validation.reference import default_params
from drillstring.fmu.validation.slave import open_slave, unzip
from drillstring.model.campbell import campbell
from drillstring.model.mesh import by_node
from drillstring.model.pipeline import build_model, case_linear_model
from drillstring.model.units import RAD_PER_S_PER_RPM
from conftest import spectral_peaks


# ---------------------------------------------------------------- reduced vs full order (item 2)
@pytest.fixture(scope="module")
def academic1(tmp_path_factory):
    chain = case_linear_model("academic-1")
    model, st, lm = chain.model, chain.static, chain.linear
    kw = dict(static_problem=chain.problem, K_a_full=sp.csr_matrix(model.matrices.K_a))
    ts = full_order_system(model.case, lm, **kw)
    rm, profile = reduce_for_transient(model.case, lm, 24, **kw)
    d = tmp_path_factory.mktemp("a1")
    fmu_dir = unzip(package_fmu(rm, d / "a1.fmu", 2, profile=profile), d / "u")
    return model, st, lm, ts, rm, fmu_dir


def _landing(t, r, j0):
    """First time after lift-off at which the gap closes again (r back to j0), interpolated."""
    k0 = np.flatnonzero(r < j0)[0]
    k = k0 + np.flatnonzero(r[k0:] >= j0)[0]
    return t[k - 1] + (j0 - r[k - 1]) / (r[k] - r[k - 1]) * (t[k] - t[k - 1])


def test_reduced_transient_matches_full_order_when_contact_opens_and_closes(academic1):
    """academic-1 (600 free dofs, one stop at mid-span, gravity presses the tube on it): a kick of
    0.4 m/s away from the wall in the lowest basis mode lifts the mid-span 5.4 mm off the stop, it
    flies, lands and bounces. Full order (fmu/validation/full_order.py on the sparse system) against the
    reduced model (28 coordinates) integrated by the same Python integrator and by the FMU."""
    model, st, lm, ts, rm, fmu_dir = academic1
    mid = int(np.flatnonzero(lm.mesh.can_contact)[0])
    j0 = lm.mesh.clearance[mid]
    T = rm.info["T"]
    S = node_selector(ts, lm, [mid], ("u", "v"))
    d = by_node(st.delta)[mid, :2]
    normal = d / np.linalg.norm(d)
    shape = (S @ T)[:, 0]  # lateral (u, v) motion of the stop node in the kicked basis vector
    # precondition: the kick is radial (the basis orientation inside the degenerate u/v pair of the
    # lowest mode is deterministic, fmu.reduce._orient): no tangential velocity at the stop node
    assert abs(shape @ np.array([-normal[1], normal[0]])) < 1e-6 * np.linalg.norm(shape)
    qd = -0.4 / (normal @ shape)  # 0.4 m/s along the inner normal
    p = default_params(rm)
    dt, t_end = 2.5e-4, 0.3
    # same scheme for both: HHT alpha = -0.1 (damps the impact ringing near 1/h, second order)
    full = integrate(ts, p, t_end, dt, x0=equilibrium(ts, p), v0=qd * T[:, 0], obs=S, rtol=1e-5, alpha=-0.1)
    red = integrate(reduced_system(rm), p, t_end, dt, x0=equilibrium(reduced_system(rm), p),
                    v0=qd * np.eye(rm.n)[0], obs=S @ T, rtol=1e-5, alpha=-0.1)
    s = open_slave(fmu_dir)
    s.init(kick_mode=1, kick_qd=qd, rtol=1e-7)
    r0, n0 = s.get("lateral_1", "contact_force_1")
    _, y = s.run(t_end, dt, ("lateral_1", "contact_force_1"))
    s.free()
    t = full.t
    r_full = np.linalg.norm(full.y + d, axis=1)
    r_red = np.linalg.norm(red.y + d, axis=1)
    r_fmu = np.r_[r0, y[:, 0]]
    N_full, N_red, N_fmu = (np.maximum(a, 0.0) for a in (full.N[:, 0], red.N[:, 0], np.r_[n0, y[:, 1]]))

    # the contact opens at once, closes again, then bounces (opens and closes again)
    assert r_full[1] < j0
    changes = np.count_nonzero(np.diff((r_full > j0).astype(int)))
    assert changes >= 3
    lift = j0 - r_full.min()
    assert lift > 0.4 * j0
    t_land = _landing(t, r_full, j0)
    # Flight (open contact): a free linear string; the kick lies in the basis, the loads at the
    # node (friction, contact damping at lift-off) are carried by its static corrections, so the
    # basis error is that of the modes above the cut-off (f_24 ~ 500 Hz against a ~7 Hz motion):
    # well below 1 % of the lift (measured 0.2 %, 1.1e-5 m). The integrators' own error at
    # rtol 1e-5 is below 1e-5 m (full order at rtol 1e-6 as reference).
    fl = t < t_land - 1e-3
    for r in (r_red, r_fmu):
        assert np.abs(r[fl] - r_full[fl]).max() < 0.01 * lift
        assert abs((j0 - r.min()) - lift) < 0.01 * lift
        # landing time within 1 % of the flight time (measured 0.4 %)
        assert abs(_landing(t, r, j0) - t_land) < 0.01 * t_land
    # After landing the bounce sequence depends on modes outside the basis (impact ringing), so
    # the closing/opening instants differ after the first landing. The contact impulse over the
    # bounce phase (3.5 flight times) is the static load share N_s W plus the momentum exchanged
    # with the bouncing motion, which the basis carries up to that ringing: within 5 % (measured
    # 2.0 % Python reduced, 0.7 % FMU; 8 % and 4 % over a window half as long). The peak impact
    # force is NOT reproduced (reduced 1.4-1.6x the full order: the local contact mass of two
    # static corrections), see docs/fmu-validation.md.
    after = t >= t_land - 2e-3
    J_full = np.trapezoid(N_full[after], t[after])
    for N in (N_red, N_fmu):
        assert abs(np.trapezoid(N[after], t[after]) - J_full) < 0.05 * J_full


# ---------------------------------------------------------------- linear limit vs Campbell (item 6)
@pytest.mark.parametrize("case", ["academic-1", "academic-2"])
def test_linear_limit_free_response_frequencies_equal_campbell(case, tmp_path):
    """Small kicks about the frictionless static state, contacts closed: the free response's
    spectral peaks equal the frequencies of ``model.campbell.campbell`` at the same speed.

    Consistent models (docs/fmu-validation.md): both linearise about the same frictionless
    static state; Campbell with ``contact_model="tangent"`` (the tangent of eq. 2, which the FMU's
    law has at a closed candidate, and the K_b the FMU keeps at non-candidates); FMU with
    ``mu_scale = 0`` and bit friction off (Campbell does not linearise friction), ``k_bit = 0``
    (no bit-rock spring in Campbell), no contact damping (none in Campbell); the Rayleigh damping
    and the gyroscopic terms are in both."""
    chain = case_linear_model(case, contact_model="tangent", friction=False)
    model, lm, prob = chain.model, chain.linear, chain.problem
    rpm = model.case.loads.rpm
    f_c = np.sort(campbell(lm, [rpm - 1.0, rpm, rpm + 1.0], 16).f_hz[:, 1])
    rm, profile = reduce_for_transient(model.case, lm, 24, static_problem=prob,
                                       K_a_full=sp.csr_matrix(model.matrices.K_a))
    fmu_dir = unzip(package_fmu(rm, tmp_path / "c.fmu", 2, profile=profile), tmp_path / "u")
    found = []
    for k in range(1, 10):  # one small kick per basis mode (in turn: each excites a few modes)
        s = open_slave(fmu_dir)
        s.init(kick_mode=k, kick_qd=1e-3, rtol=1e-8, h_max=2.5e-4, mu_scale=0.0, mu_bs=0.0, mu_bd=0.0,
               k_bit=0.0, contact_damping_scale=0.0)
        t, y = s.run(8.0, 2e-3, (f"q_{k}", "n_contacts"))
        s.free()
        assert np.ptp(y[:, 1]) == 0  # contacts stay closed (linear limit)
        for f in spectral_peaks(t, y[:, 0], 3, floor=1e-2):
            # 8 s record: 0.125 Hz bins; Hann + parabolic interpolation locate an isolated peak
            # to ~1 % of a bin, 1e-3 Hz, i.e. < 0.03 % at the lowest mode (5.4 Hz); the trapezoidal
            # rule lengthens periods by (2 pi f h)^2/12 < 9e-4 below 65 Hz at h <= 2.5e-4 s. So
            # 1 % tests the consistency of the two models, not the resolution (measured <= 6e-4)
            rel = np.min(np.abs(f_c - f) / f_c)
            assert rel < 0.01, (k, f, f_c)
            found.append(f)
    # every Campbell mode below 65 Hz is seen in some free response (degenerate pairs as one)
    for fc in f_c[f_c < 65.0]:
        assert np.min(np.abs(np.array(found) - fc)) < 0.01 * fc, (fc, sorted(found))


# ---------------------------------------------------------------- stick-slip, vertical well (item 6)
# the material, wall stops and damping of the test wells below (as paper-3d), and their boundary
_STEEL_STOPS_DAMPING = """[material]
rho = 7860.0
E = 2.1e11
nu = 0.3

[contact]
k_c = 1.0e9
lambda_k = 7.0e9
stops = "all"

[damping]
c_M = 0.03
c_K = 0.0

"""
_TOP_CLAMPED_BIT_FREE = """[boundary]
top = ["u", "v", "w", "theta_x", "theta_y", "theta_z"]
bottom = []

"""
def _string(collars: int, pipes: int, pup_length: float) -> str:
    """The [[string]] blocks of the test wells: bit, ``collars`` 10 m collars, ``pipes`` 9.5 m drill
    pipes and a pup joint of ``pup_length`` [m]."""
    return f"""[[string]]
kind = "bit"
name = "bit"
length = 0.5
outer_diameter = 0.159
inner_diameter = 0.071
blade_diameter = 0.214

[[string]]
kind = "collar"
name = "drill collars"
length = 10.0
outer_diameter = 0.159
inner_diameter = 0.071
count = {collars}

[[string]]
kind = "pipe"
name = "drill pipe"
length = 9.5
outer_diameter = 0.127
inner_diameter = 0.108
count = {pipes}

[[string]]
kind = "pipe"
name = "pup joint"
length = {pup_length}
outer_diameter = 0.127
inner_diameter = 0.108

"""


VERTICAL_CASE = """
name = "vertical-1000"
description = "1000 m vertical well, dry: bit, 100 m of collars, drill pipe (torsional stick-slip)"

[well]
survey = { md = [0.0, 1000.0], inc = [0.0, 0.0], azi = [0.0, 0.0], angle_unit = "deg" }

[[well.sections]]
kind = "open_hole"
name = "open hole"
bottom_md = 1000.0
inner_diameter = 0.216
mu_s = 0.3

""" + _string(collars=10, pipes=94, pup_length=6.5) + """""" + _STEEL_STOPS_DAMPING + """[loads]
gravity = 9.81
wob = "40 kN"
tob = "2.2 kN*m"
rpm = "100 rpm"

""" + _TOP_CLAMPED_BIT_FREE + """[mesh]
max_element_length = 10.0
"""


@pytest.fixture(scope="module")
def vertical_fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("vertical")
    (d / "vertical-1000.toml").write_text(VERTICAL_CASE)
    return unzip(export_fmu(str(d / "vertical-1000.toml"), d / "v.fmu", 2), d / "u")


@pytest.mark.parametrize("rpm, stick", [(60.0, True), (200.0, False)])
def test_stick_slip_on_a_vertical_well_at_low_speed_only(vertical_fmu, rpm, stick):
    """Default damping (c_M = 0.03 1/s), WOB 40 kN, bit_law 0 (velocity weakening): the steady
    rotation is unstable when the bit's negative damping WOB R_b^2 |mu_b'(omega R_b)| exceeds the
    torsional damping c_M (first torsional mode, 0.59 Hz, mass-normalised: WOB R_b^2 |mu_b'| phi_bit^2
    = 7.8 c_M at 60 rpm, 0.75 c_M at 200 rpm; docs/fmu-validation.md).
    Both runs start from the reduced equilibrium at their own speed (the export is at 100 rpm);
    at 60 rpm the steady rotation is unstable and stick-slip grows out of the start's residual."""
    s = open_slave(vertical_fmu)
    s.init(omega_td_set=rpm * RAD_PER_S_PER_RPM, wob_set=4e4)
    t, y = s.run(30.0, 1e-3, ("omega_bit", "ssi"), every=5)
    s.free()
    late = y[t > 15.0]
    mean = late[:, 0].mean()
    assert abs(mean - rpm * RAD_PER_S_PER_RPM) < 0.05 * rpm * RAD_PER_S_PER_RPM  # the bit turns at the surface speed on average
    if stick:
        assert late[:, 0].min() < 0.05 * mean  # the bit stops ...
        assert np.mean(late[:, 0] < 0.05 * mean) > 0.05  # ... for a part of each cycle (measured 8 %)
        assert late[-1, 1] > 0.8  # full stick-slip: SSI ~ 1 (measured 1.11)
    else:
        assert late[:, 0].min() > 0.9 * mean  # no stick phase
        assert late[-1, 1] < 0.01  # the start's residual has died out (measured 2e-4)


# ---------------------------------------------------------------- hybrid contacts (docs/fmu.md)
@pytest.fixture(scope="module")
def paper3d_fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("paper3d")
    return unzip(export_fmu("paper-3d", d / "p.fmu", 2), d / "u")


def test_initial_equilibrium_far_from_the_export_speed_by_continuation(paper3d_fmu):
    """paper-3d exported at 100 rpm, started at 100 and at 250 rpm. At 250 rpm plain Newton from
    q = 0 stalls (the contact nodes have to slide along the wall); the stop-stiffness continuation
    finds the reduced equilibrium there. An equilibrium stays put: over 50 ms the modal velocities
    stay at round-off (both states are unstable, growth ~10 1/s, so a start error would grow, not
    decay), and the 250 rpm state differs from the 100 rpm one (fluid stiffness Omega^2 k2, friction
    law at the new sliding speed)."""
    n = np.load(paper3d_fmu / "resources" / "profile.npz")["shapes"].shape[2]
    qs = []
    for rpm in (100.0, 250.0):
        s = open_slave(paper3d_fmu)
        s.init(omega_td_set=rpm * RAD_PER_S_PER_RPM)
        q0 = s.get(*(f"q_{i + 1}" for i in range(n)))
        t, y = s.run(0.05, 1e-3, tuple(f"q_{i + 1}" for i in range(n)) + tuple(f"qd_{i + 1}" for i in range(n)))
        s.free()
        scale = np.abs(q0).max()
        assert np.abs(y[:, n:]).max() < 1e-8 * scale  # measured ~1e-13 (round-off)
        assert np.abs(y[:, :n] - q0).max() < 1e-8 * scale
        qs.append(q0)
    assert np.abs(qs[1] - qs[0]).max() > 0.01 * np.abs(qs[0]).max()  # a different equilibrium


def test_penetration_at_non_candidate_nodes_stays_below_the_candidate_margin(paper3d_fmu):
    """paper-3d at its case point (100 rpm, WOB 40 kN) for 12 s, through the onset of stick-slip
    and whirl: the nodes that are not contact candidates (no contact law: their static gap is
    wider than the margin, fmu.reduce.MARGIN j0; no node carries a linear spring) must not enter
    the wall by more than that margin (a node that does has left the set the model assumed: raise
    the margin). Reconstructed along MD from q (profile.npz)."""
    u = paper3d_fmu
    prof = np.load(u / "resources" / "profile.npz")
    n = prof["shapes"].shape[2]
    s = open_slave(u)
    s.init()
    t, y = s.run(12.0, 1e-3, tuple(f"q_{i + 1}" for i in range(n)), every=5)
    s.free()
    uv = prof["delta_static"][None, :, :2] + np.einsum("nkm,tm->tnk", prof["shapes"][:, :2, :], y)
    gap = np.linalg.norm(uv, axis=2) - prof["clearance"][None]

    stops = np.flatnonzero(build_model("paper-3d").mesh.can_contact)
    non = np.setdiff1d(stops, prof["cand_nodes"])
    worst = (gap[:, non] / prof["clearance"][non]).max()
    print(f"largest non-candidate penetration {gap[:, non].max():.3g} m = {worst:.3g} j0; "
          f"candidates {gap[:, prof['cand_nodes']].max():.3g} m")
    assert worst < MARGIN


# ---------------------------------------------------------------- q = 0 is an equilibrium (issue 11 item 2)
CURVED_CASE = """
name = "curved-300"
description = "300 m well building from 0 to 40 deg: collars and pipe on the low side of the bend"

[well]
survey = { md = [0.0, 100.0, 300.0], inc = [0.0, 0.0, 40.0], azi = [0.0, 0.0, 30.0], angle_unit = "deg" }

[[well.sections]]
kind = "open_hole"
name = "open hole"
bottom_md = 300.0
inner_diameter = 0.216
mu_s = 0.3

""" + _string(collars=5, pipes=26, pup_length=2.5) + """""" + _STEEL_STOPS_DAMPING + """[loads]
gravity = 9.81
wob = "20 kN"
tob = "0 kN*m"
rpm = "60 rpm"

""" + _TOP_CLAMPED_BIT_FREE + """[mesh]
max_element_length = 5.0
"""


@pytest.fixture(scope="module")
def curved_case(tmp_path_factory):
    d = tmp_path_factory.mktemp("curved")
    (d / "curved-300.toml").write_text(CURVED_CASE)
    return str(d / "curved-300.toml")


@pytest.mark.parametrize("which", ["academic-1", "curved"])
def test_the_static_state_is_an_equilibrium_of_the_reduced_model_without_any_contact_spring(which, curved_case,
                                                                                             tmp_path):
    """No node is held by a linear spring (K_t = K_a + K_geo) and every node within the margin of
    the wall carries the nonlinear law, whose normal force at the static gap is the static one
    (eq. 2; f_bias takes out the off-contact offset k_c/(pi^2 lambda_k) = 14.5 mN by which the
    static law is shifted, fmu.reduce.transient_system), so with the frictionless static state,
    the wall and bit friction off (no TOB in the case) and constant speed, q = 0 is an equilibrium
    of the FMU: started at q = 0 with no kick, the string stays at rest. What is left is the static
    solver's residual (its convergence tolerance), which drives the softest basis modes (0.03 Hz on
    the curved well): measured 1.4e-10 m over 1 s (4e-13 m with another basis); bound 1e-8 m (1e-6
    of the clearance). Without the offset correction the 14.5 mN per candidate moved the string by
    3.9e-6 m in 1 s."""
    case = "academic-1" if which == "academic-1" else curved_case
    chain = case_linear_model(case, friction=False)
    model, lm = chain.model, chain.linear
    rm, profile = reduce_for_transient(model.case, lm, 16, static_problem=chain.problem,
                                       K_a_full=sp.csr_matrix(model.matrices.K_a))
    G = lm.static.radial_displacement - lm.mesh.clearance
    in_contact = np.flatnonzero(lm.mesh.can_contact & (G > 0))
    assert in_contact.size >= 1 and set(in_contact) <= set(rm.cand_nodes.tolist())
    fmu_dir = unzip(package_fmu(rm, tmp_path / "c.fmu", 2, profile=profile), tmp_path / "u")
    s = open_slave(fmu_dir)
    s.init(init_equilibrium=0, mu_scale=0.0, mu_bs=0.0, mu_bd=0.0, rtol=1e-8)
    names = tuple(f"lateral_{k + 1}" for k in range(rm.n_out))
    y0 = s.get(*names)
    _, y = s.run(1.0, 1e-3, names + ("omega_bit",))
    s.free()
    print(f"{which}: n = {rm.n}, {rm.nc} candidates ({in_contact.size} in static contact); largest lateral "
          f"motion {np.abs(y[:, :-1] - y0).max():.3g} m")
    assert np.abs(y[:, :-1] - y0).max() < 1e-8
    assert np.allclose(y[:, -1], rm.Omega0, rtol=1e-9)


# ---------------------------------------------------------------- linear stability (issue 11 item 3)
def _as_sparse(ts):
    """The same dense system with every matrix sparse (exercises the shift-invert path)."""
    from dataclasses import replace as _replace
    return _replace(ts, **{k: sp.csr_matrix(np.atleast_2d(getattr(ts, k))) for k in ("M", "C0", "G", "K0", "K2",
                                                                                      "P_c", "P_bit")})


@pytest.mark.parametrize("sparse", [False, True])
def test_spectrum_of_a_free_chain_equals_the_closed_form(sparse):
    """Lumped chain without a wall (k_c = 0), Rayleigh damping c_M M, no gyroscopic or fluid
    term: the lateral roots are ``-c_M/2 +- j sqrt(w_j^2 - c_M^2/4)``, ``w_j = 2 sqrt(k/m)
    sin((2j - 1) pi / (2 (2n + 1)))`` of a fixed-free chain of n masses, each twice (u and v)."""
    from drillstring.fmu.validation.lumped import lumped_string
    from drillstring.fmu.validation.stability import spectrum
    n, m, k, cM = 5, 200.0, 2e5, 0.05
    rm = lumped_string(n_nodes=n, m_node=m, k_lat=k, contact_nodes=(), k_c=0.0, c_c=0.0, c_M=cM, c_K=0.0, gyro=0.0,
                       m_fluid=0.0)
    ts = reduced_system(rm)
    ts = _as_sparse(ts) if sparse else ts
    p = default_params(rm)
    x = equilibrium(ts, p, rm.Omega0)
    s = spectrum(ts, p, x, rm.Omega0, f_max=12.0, k=12)
    w = 2 * np.sqrt(k / m) * np.sin((2 * np.arange(1, n + 1) - 1) * np.pi / (2 * (2 * n + 1)))
    exact = -cM / 2 + 1j * np.sqrt(w**2 - cM**2 / 4)
    assert exact.imag.max() / (2 * np.pi) < 12.0
    for lam in exact:
        d = np.sort(np.abs(s.lam - lam))
        assert d[1] <= 1e-9 * abs(lam), (lam, d[:2])  # found twice: the u and the v mode
    if sparse:
        assert s.complete[0] < -cM / 2 / (2 * np.pi) and s.complete[1] > 0


def test_spectrum_of_a_node_on_the_wall_has_the_contact_tangent_roots():
    """One mass on its spring pressed on the wall by N (no friction): normal root of
    ``m l^2 + (c_M m + C_c) l + k + dN/dG = 0`` (``dN/dG = K_c + G k_c lam_k / (1 + (pi lam_k G)^2)``,
    ``C_c`` the contact damping at G) and tangential root of ``m l^2 + c_M m l + k + N/r = 0``."""
    from drillstring.fmu.validation.lumped import lumped_string
    from drillstring.fmu.validation.reference import reg_step
    from drillstring.fmu.validation.stability import spectrum
    m, k, cM, N, kc, lam_k, cc, lam_c, j0 = 200.0, 2e5, 0.05, 2e3, 1e7, 1e7, 500.0, 1e7, 0.02
    rm = lumped_string(n_nodes=1, m_node=m, k_lat=k, contact_nodes=(0,), N_static=N, c_M=cM, c_K=0.0, gyro=0.0,
                       m_fluid=0.0, mu_s=0.0, k_c=kc, lam_k=lam_k, c_c=cc, lam_c=lam_c, j0=j0)
    ts = reduced_system(rm)
    p = default_params(rm)
    x = equilibrium(ts, p, rm.Omega0)
    s = spectrum(ts, p, x, rm.Omega0, f_max=200.0)
    G = N / kc
    kn = reg_step(kc, lam_k, G) + G * kc * lam_k / (1 + (np.pi * lam_k * G) ** 2)
    Cc = reg_step(cc, lam_c, G)
    r = j0 + G
    for c, kk in ((cM * m + Cc, k + kn), (cM * m, k + reg_step(kc, lam_k, G) * G / r)):
        lam = np.roots([m, c, kk])
        lam = lam[np.argmax(lam.imag)]
        assert np.min(np.abs(s.lam - lam)) <= 1e-5 * abs(lam), (lam, s.lam)
