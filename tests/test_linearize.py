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
