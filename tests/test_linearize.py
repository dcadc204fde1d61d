"""Linear model around the static state: explicit Omega dependence, permanent contact stiffness,
fluid terms against the one-node model of the notes (§2), c_eta ingredients."""

import numpy as np
import pytest

from conftest import tube_mesh
from drillstring.model.assembly import assemble_model, dofs_from_held
from drillstring.model.contact import ContactLaw, K_c
from drillstring.model.linearize import contact_stiffness, fluid_mean, lateral_l2, linear_model
from drillstring.model.mesh import by_node
from drillstring.model.modes import modal_basis, modal_fluid_damping, qep_modes, reduce, reduce_model

RHO_F, R_FI, R_FE, F_F, L = 1200.0, 0.06, 0.07, 0.05, 11.0


def _wet_tube(n_el=20):
    return tube_mesh(n_el, rho_f_out=RHO_F, r_hole=R_FE, f_f=F_F)


def test_C_and_K_keep_the_speed_dependence_explicit():
    mesh = _wet_tube()
    lm = linear_model(mesh, assemble_model(mesh), np.arange(mesh.n_dofs), c_M=0.03, c_K=1e-4)
    Om = 7.0
    assert abs(lm.C(Om) - lm.C_ad - Om * lm.G).max() <= 1e-12 * abs(lm.C(Om)).max()
    assert abs(lm.K(Om) - lm.K(0.0) - Om**2 * lm.K_fe).max() < 1e-9 * abs(lm.K_fe).max() * Om**2
    assert abs(lm.C_ad - 0.03 * lm.M_a - 1e-4 * lm.K_a).max() < 1e-9 * abs(lm.C_ad).max()


def test_one_node_fluid_model_of_the_notes_is_reproduced_by_the_assembled_matrices():
    # rigid lateral translations u = 1 and v = 1 of a wet tube turn the assembled matrices into the
    # one-node model  m z'' + k z + m_a L (d/dt - i W/2)^2 z + m_a L g W (d/dt - i W/2) z = 0
    mesh = _wet_tube()
    n = mesh.n_dofs
    lm = linear_model(mesh, assemble_model(mesh), np.arange(n))
    P = np.zeros((n, 2))
    by_node(P)[:, 0, 0] = 1.0  # u = 1 at every node
    by_node(P)[:, 1, 1] = 1.0  # v = 1
    m_a = RHO_F * np.pi * R_FI**2 * (R_FI**2 + R_FE**2) / (R_FE**2 - R_FI**2) * L
    gam = F_F * (R_FE + R_FI) / (2 * (R_FE - R_FI))
    Mf = P.T @ ((lm.M - lm.M_a) @ P)
    np.testing.assert_allclose(Mf, m_a * np.eye(2), rtol=1e-12, atol=1e-9 * m_a)
    m, k, Om = 300.0, 4.0e4, 25.0
    mm = m * np.eye(2) + Mf
    cc = Om * (P.T @ (lm.G @ P))  # gyroscopic part vanishes on translations
    kk = k * np.eye(2) + Om**2 * (P.T @ (lm.K_fe @ P))
    lam, _ = qep_modes(mm, cc, kk)
    # complex scalar form, its conjugate for z-bar: roots with Im > 0 of both
    p = [m + m_a, m_a * gam * Om - 1j * m_a * Om, k - m_a * Om**2 / 4 - 0.5j * m_a * gam * Om**2]
    roots = np.concatenate([np.roots(p), np.roots(np.conj(p))])
    roots = np.sort_complex(roots[roots.imag > 0])
    np.testing.assert_allclose(np.sort_complex(lam), roots, rtol=1e-10)


def test_permanent_contact_stiffness_is_minus_the_jacobian_of_the_normal_force():
    mesh = tube_mesh(4)
    law = ContactLaw(k_c=1e9, lam_k=7e9)
    j0 = mesh.clearance[2]
    delta = np.zeros(mesh.n_dofs)
    ang = 0.7
    r0 = j0 + 2e-5
    delta[12], delta[13] = r0 * np.cos(ang), r0 * np.sin(ang)
    Kb = contact_stiffness(mesh, delta, np.array([2]), law, "tangent").toarray()[12:14, 12:14]

    offset = law.k_c / (np.pi**2 * law.lam_k)  # eq. (2) without its off-contact pull (model.contact)

    def force(u, v):  # the normal force, built here from K_c and the closed-form offset only
        r = np.hypot(u, v)
        G = r - j0
        return -(K_c(G, law.k_c, law.lam_k) * G + offset) * np.array([u, v]) / r

    h = 1e-9
    J = np.column_stack([(force(delta[12] + h, delta[13]) - force(delta[12] - h, delta[13])) / (2 * h),
                         (force(delta[12], delta[13] + h) - force(delta[12], delta[13] - h)) / (2 * h)])
    np.testing.assert_allclose(Kb, -J, rtol=1e-5)
    # radially ~ k_c, tangentially the wall-curvature term f / r
    n = np.array([np.cos(ang), np.sin(ang)])
    t = np.array([-n[1], n[0]])
    f = K_c(r0 - j0, law.k_c, law.lam_k) * (r0 - j0) + offset
    assert n @ Kb @ n == pytest.approx(law.k_c, rel=1e-4)
    assert t @ Kb @ t == pytest.approx(f / r0, rel=1e-9)
    assert Kb[0, 1] == pytest.approx(Kb[1, 0])
    # the paper's reading: the same radial stiffness in both lateral directions
    Ki = contact_stiffness(mesh, delta, np.array([2]), law).toarray()[12:14, 12:14]
    np.testing.assert_allclose(Ki, (n @ Kb @ n) * np.eye(2), rtol=1e-12, atol=1e-12 * law.k_c)
    with pytest.raises(ValueError, match="contact_model"):
        contact_stiffness(mesh, delta, np.array([2]), law, "radial")


def test_lateral_l2_integrates_a_sine_squared_over_the_annulus():
    # int_0^L sin^2(pi z / L) dz = L / 2; trapezoidal (lumped) error O(h^2) (exact for this sine)
    mesh = _wet_tube(50)
    D = lateral_l2(mesh)
    x = np.zeros(mesh.n_dofs)
    by_node(x)[:, 0] = np.sin(np.pi * mesh.md / L)
    assert x @ (D @ x) == pytest.approx(L / 2, rel=1e-3)
    fm = fluid_mean(mesh, 1e-6)
    assert fm.R_fi == pytest.approx(R_FI) and fm.R_fe == pytest.approx(R_FE) and fm.rho_f == pytest.approx(RHO_F)
    assert fluid_mean(tube_mesh(5), 1e-6) is None


def test_modal_fluid_damping_follows_the_paper_formula_for_the_first_mode():
    mesh = _wet_tube(50)
    free = dofs_from_held(mesh.n_nodes, ("u", "v", "w", "theta_z"), ("u", "v")).free
    eta = 1e-6
    lm = linear_model(mesh, assemble_model(mesh), free, eta=eta)
    basis = modal_basis(lm, 2)
    c_eta = modal_fluid_damping(lm, basis)
    fm = lm.fluid_mean
    phi = np.zeros(mesh.n_dofs)
    phi[free] = basis.Phi[:, 0]
    U, V = by_node(phi)[:, 0], by_node(phi)[:, 1]
    l2 = float(np.sum(0.5 * (U[:-1] ** 2 + U[1:] ** 2 + V[:-1] ** 2 + V[1:] ** 2) * np.diff(mesh.md)))
    expected = fm.m_a * np.sqrt(2 * eta * basis.omega[0]) / (R_FE - R_FI) * l2
    assert c_eta[0] == pytest.approx(expected, rel=1e-9)
    m, c, k = reduce(lm, basis, 0.0)
    assert c[0, 0] == pytest.approx(c_eta[0], rel=1e-9)  # no Rayleigh damping here
    dry = linear_model(tube_mesh(50), assemble_model(tube_mesh(50)), free, eta=eta)
    assert np.all(modal_fluid_damping(dry, modal_basis(dry, 2)) == 0.0)


def test_reduced_pieces_are_projections_of_the_linear_model():
    mesh = _wet_tube()
    free = dofs_from_held(mesh.n_nodes, ("u", "v", "w", "theta_z"), ("u", "v")).free
    lm = linear_model(mesh, assemble_model(mesh), free, c_M=0.03)
    basis = modal_basis(lm, 6)
    red = reduce_model(lm, basis)
    P = basis.Phi
    Om = 30.0
    m, c, k = red.at(Om)
    np.testing.assert_allclose(m, np.eye(6), atol=1e-10)  # mass-normalised basis
    np.testing.assert_allclose(c, P.T @ (lm.C(Om) @ P), atol=1e-9 * np.abs(c).max())
    np.testing.assert_allclose(k, P.T @ (lm.K(Om) @ P), atol=1e-9 * np.abs(k).max())
    np.testing.assert_allclose(red.m_class.sum(0), P.T @ (lm.M_a @ P), atol=1e-10)


def _reference_wall(u, v, j0, R_e, mu_s, mu_d, law):
    """The transient cores' wall law in its Python mirror (fmu/validation/reference.py), at nodes
    with static positions (u, v): ``F(y3, yd3, Omega)`` -> (m, 3) forces (F_x, F_y, T_z)."""
    from types import SimpleNamespace

    from drillstring.fmu.validation.reference import Params, wall_forces

    m = u.size
    rm = SimpleNamespace(c_static=np.stack([u, v, np.zeros(m)], axis=1), j0=j0, R_e=R_e, k_c=np.full(m, law.k_c),
                         lam_k=np.full(m, law.lam_k), c_c=np.full(m, law.c_c), lam_c=np.full(m, law.lam_c),
                         mu_s=mu_s, mu_d=mu_d, v_r=np.full(m, law.v_r))
    return lambda y3, yd3, Om: wall_forces(rm, Params(), y3, yd3, Om)[0]


def test_transient_wall_tangent_is_minus_the_jacobian_of_the_cores_wall_law_at_random_states():
    """Central differences of the transient wall forces of the FMU cores' Python mirror
    (``reference.wall_forces``: eq. 2 as printed, contact damping, friction mu(v_g) of eq. 4) at
    random contact states: penetrations 1e-5..1e-4 m, directions all round, both senses of
    rotation, sliding speeds below and above the peak of mu (v_r = 0.01 m/s). Steps 1e-8 m and
    1e-6 m/s. Error of the differences: round-off of the gap ``G = r - j0`` (eps r k_c / h = 0.7 N/m
    at r = 0.03 m) and truncation h^2 N'''/6 < 1e-3 N/m (N''' ~ K_c'/G < 5e13 N/m^3 at G >= 1e-5 m);
    tolerance 1e-6 of each entry + 5 N/m (1e-3 N s/m in damping: round-off eps |F| / h < 2e-5),
    compared in the (n, t) frame of each node so that the small tangential terms N/r (> 2e5 N/m
    here, 2.5e-5 of it) and mu N/r are checked on their own scale."""
    from drillstring.model.contact import transient_wall_tangent

    rng = np.random.default_rng(11)
    m = 40
    law = ContactLaw(k_c=1e9, lam_k=7e9, c_c=1e5, lam_c=7e9, v_r=0.01)
    j0 = rng.uniform(0.01, 0.05, m)
    G = 10 ** rng.uniform(-5, -4, m)
    phi = rng.uniform(0, 2 * np.pi, m)
    u, v = (j0 + G) * np.cos(phi), (j0 + G) * np.sin(phi)
    R_e = rng.uniform(0.06, 0.09, m)
    mu_s = rng.uniform(0.15, 0.4, m)
    mu_d = mu_s * rng.uniform(0.5, 1.0, m)
    F = _reference_wall(u, v, j0, R_e, mu_s, mu_d, law)
    for Om in (-6.0, -0.05, 0.02, 0.3, 4.2, 12.0):
        wt = transient_wall_tangent(u, v, j0, R_e, mu_s, mu_d, law, Om)
        n = np.stack([u, v], axis=1) / np.hypot(u, v)[:, None]
        R = np.zeros((m, 3, 3))  # rows: the (n, t, z) frame of each node
        R[:, 0, :2], R[:, 1, :2], R[:, 2, 2] = n, np.stack([-n[:, 1], n[:, 0]], axis=1), 1.0
        K_fd, C_fd = np.zeros((m, 3, 3)), np.zeros((m, 3, 3))  # (n, t, z) components
        z = np.zeros((m, 3))
        hx, hv = 1e-8, 1e-6
        for a in range(3):  # steps along n, t, z: no truncation error of one direction in another
            e = R[:, a, :]
            K_fd[:, :, a] = -np.einsum("jab,jb->ja", R, F(hx * e, z, Om) - F(-hx * e, z, Om)) / (2 * hx)
            C_fd[:, :, a] = -np.einsum("jab,jb->ja", R, F(z, hv * e, Om) - F(z, -hv * e, Om)) / (2 * hv)
        rot = lambda A: R @ A @ R.transpose(0, 2, 1)  # noqa: E731
        for A, B, atol in ((wt.K, K_fd, 5.0), (wt.C, C_fd, 1e-3)):
            np.testing.assert_allclose(rot(A), B, rtol=1e-6, atol=atol)
        # the terms named in the docstring are there: tangential stiffness N/r, circulatory -mu N/r
        r = np.hypot(u, v)
        np.testing.assert_allclose(rot(wt.K)[:, 1, 1], wt.N / r, rtol=1e-9)  # round-off of the rotation: eps k_c
        np.testing.assert_allclose(rot(wt.K)[:, 0, 1], -wt.mu * wt.N / r, rtol=1e-9)
        assert np.all(wt.N / r > 2e5)


def test_mu_slope_is_the_derivative_of_eq_4_and_negative_beyond_its_peak():
    """d mu/dv of :func:`mu_and_slope` against central differences of eq. 4 (step 1e-7 m/s, error
    O(h^2 mu''') < 1e-8; v != 0), 1/v_r at v = 0, and negative beyond the peak speed
    2 v_r mu_d / (xi (1 - xi)) of the velocity-weakening law."""
    from drillstring.model.contact import mu, mu_and_slope

    mu_s, mu_d, v_r = 0.3, 0.225, 0.01
    v = np.concatenate([-np.logspace(-4, 1, 30), [0.0], np.logspace(-4, 1, 30)])
    m, dm = mu_and_slope(v, mu_s, mu_d, v_r)
    np.testing.assert_allclose(m, mu(v, mu_s, mu_d, v_r), rtol=1e-14, atol=0)
    h = 1e-7
    fd = (mu(v + h, mu_s, mu_d, v_r) - mu(v - h, mu_s, mu_d, v_r)) / (2 * h)
    off0 = v != 0  # at v = 0 mu'' jumps (mu has |v| in it): central differences are O(h) there
    np.testing.assert_allclose(dm[off0], fd[off0], rtol=1e-6, atol=1e-8)
    assert dm[30] == pytest.approx(1 / v_r, rel=1e-14)
    xi = np.sqrt(1 - mu_d / mu_s)
    v_peak = 2 * v_r * mu_d / (xi * (1 - xi))
    assert np.all(dm[np.abs(v) > 1.01 * v_peak] < 0) and np.all(dm[np.abs(v) < 0.99 * v_peak] > 0)
    # no friction (mu_s = 0) and no weakening (mu_d = mu_s: mu rises to mu_s monotonically)
    assert not np.any(mu_and_slope(v, 0.0, 0.0, v_r)[0])
    assert np.all(mu_and_slope(v, 0.3, 0.3, v_r)[1] > 0)


def test_transient_reading_without_friction_and_contact_damping_is_the_tangent_reading():
    """The wall term of contact_model "transient" with mu_s = 0 and c_c = 0 adds nothing to the
    "tangent" K_b but the offset of the shifted static law (model/contact.py): K_w = -(k_c /
    (pi^2 lam_k) / r) t t^T exactly, and C_w = 0; with friction and damping it adds both."""
    from dataclasses import replace

    from drillstring.model.contact import off_contact_offset
    from drillstring.model.linearize import wall_term

    mesh = tube_mesh(4, r_hole=0.07)
    mesh = replace(mesh, mu_s=np.full(mesh.n_nodes, 0.3), mu_d=np.full(mesh.n_nodes, 0.2))
    delta = np.zeros(mesh.n_dofs)
    nodes = np.array([1, 2, 3])
    j0 = mesh.clearance[nodes]
    ang = np.array([0.3, 2.0, -2.5])
    delta[6 * nodes], delta[6 * nodes + 1] = (j0 + 2e-5) * np.cos(ang), (j0 + 2e-5) * np.sin(ang)
    free = np.arange(6, mesh.n_dofs)  # the first node held
    law = ContactLaw(k_c=1e9, lam_k=7e9, c_c=1e5, lam_c=7e9, v_r=0.01)
    Kb_t = contact_stiffness(mesh, delta, nodes, law, "tangent")
    assert (contact_stiffness(mesh, delta, nodes, law, "transient") != Kb_t).nnz == 0
    dry = replace(mesh, mu_s=np.zeros(mesh.n_nodes), mu_d=np.zeros(mesh.n_nodes))
    w0 = wall_term(dry, delta, nodes, replace(law, c_c=0.0), free)
    K, C = w0.blocks(3.0)
    r = np.hypot(w0.u, w0.v)
    t = np.stack([-w0.v, w0.u], axis=1) / r[:, None]
    expect = np.zeros((3, 3, 3))
    expect[:, :2, :2] = -(off_contact_offset(law) / r)[:, None, None] * t[:, :, None] * t[:, None, :]
    np.testing.assert_allclose(K, expect, rtol=1e-6, atol=1e-9)
    assert not C.any()
    K1, C1 = wall_term(mesh, delta, nodes, law, free).blocks(3.0)
    assert np.abs(K1).max() > 1e8 and np.abs(C1).max() > 1e4  # mu k_c, c_c
    # the sparse matrices put the blocks on (u, v, theta_z) of each node in the free numbering
    Kw, Cw = wall_term(mesh, delta, nodes, law, free).matrices(3.0)
    i = 6 * nodes[1] - 6 + np.array([0, 1, 5])
    np.testing.assert_array_equal(Kw.toarray()[np.ix_(i, i)], K1[1])
    np.testing.assert_array_equal(Cw.toarray()[np.ix_(i, i)], C1[1])
    assert Kw.nnz <= 9 * nodes.size
