"""Assembled matrices against exact answers (notes §2 and §7).

Tube of paper §4: L = 11 m, R_o = 0.06 m, R_i = 0.04 m, rho = 7860 kg/m^3, E = 2.1e11 Pa,
nu = 0.3. Reference values are closed forms; FE tolerances follow from the known discretisation
error of the element (rates 4 for the cubic bending interpolation with consistent mass, 2 for
the linear axial/torsion one), stated next to each assertion.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from conftest import TUBE, rotation_about, tube_mesh
from drillstring.model import elements as el
from drillstring.model.assembly import (Dofs, assemble, assemble_model, dof_selector, dofs_from_held,
                                        element_rotations, free_index, geometric_stiffness, restrict)
from drillstring.model.mesh import DOF, N_DOF_NODE, by_node, dof, dofs
from drillstring.model.pipeline import build_model, global_displacements

L, RO, RI, RHO, E, NU = (TUBE[k] for k in ("length", "r_out", "r_in", "rho", "E", "nu"))
G_SH = E / (2 * (1 + NU))
SEC = el.section_properties(RO, RI, NU)
S, I, IP, KAPPA = SEC.S[0], SEC.I[0], SEC.Ip[0], SEC.kappa[0]
Q_INCLINED = rotation_about((0.3, -0.5, 0.8), 1.1)  # frames not aligned with global axes


def _dofs(n_nodes, kinds, held):
    """Free = dofs of the given kinds (indices into DOF) minus ``held`` ((node, kind) pairs)."""
    keep = np.zeros(N_DOF_NODE * n_nodes, dtype=bool)
    for k in kinds:
        keep[dof(np.arange(n_nodes), DOF[k])] = True
    for node, k in held:
        keep[dof(node % n_nodes, DOF[k])] = False
    return Dofs(free=np.flatnonzero(keep), fixed=np.flatnonzero(~keep))


def _freqs(K, M, dofs, k):
    """Lowest k natural frequencies [Hz] of the restricted pencil (small meshes: dense)."""
    lam = sla.eigh(restrict(K, dofs.free).toarray(), restrict(M, dofs.free).toarray(), eigvals_only=True,
                   subset_by_index=[0, k - 1])
    return np.sqrt(lam) / (2 * np.pi)


def _slopes(ns, errs):
    return np.diff(np.log(errs), axis=0) / -np.diff(np.log(ns))[:, None]


def _timoshenko_pinned(n, Omega=0.0, whirl=+1, kappa=KAPPA):
    """Pinned-pinned rotating Timoshenko tube, mode n, forward (+1) or backward (-1) [rad/s].

    w = W sin(kz) e^{i w t}, psi = P cos(kz) e^{i w t}, k = n pi / L:
    (kGS k^2 - rho S w^2)(EI k^2 + kGS - rho I w^2 + whirl rho Ip Omega w) - (kGS k)^2 = 0.
    Omega = 0: the Timoshenko equation of notes §7; kappa -> inf: the rotating Rayleigh beam
    (rho S + rho I k^2) w^2 -/+ 2 rho I k^2 Omega w - EI k^4 = 0 of notes §7 (both tested).
    Returns the lower (flexural) positive root.
    """
    k = n * np.pi / L
    kGS = kappa * G_SH * S
    P = np.polynomial.Polynomial
    g = P([E * I * k * k, whirl * RHO * IP * Omega, -RHO * I])  # EI k^2 + rho Ip W w - rho I w^2
    w2 = P([0.0, 0.0, RHO * S])  # rho S w^2
    f = k * k * g - w2 - w2 * g / kGS  # the determinant divided by kGS (well scaled)
    r = f.roots()
    r = r[np.abs(r.imag) < 1e-9 * np.abs(r)].real
    r = r[r > 0].min()
    for _ in range(3):  # Newton polish of the companion-matrix root
        r -= f(r) / f.deriv()(r)
    return r


def _rayleigh(n, Omega, whirl):
    k = n * np.pi / L
    a, b, c = RHO * S + RHO * I * k * k, -whirl * 2 * RHO * I * k * k * Omega, -E * I * k**4
    return (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)


def test_assembly_matches_element_by_element_reference():
    rng = np.random.default_rng(1)
    mesh = tube_mesh(3, rotation=Q_INCLINED, twist=rng.uniform(-3, 3, 3))
    blocks = rng.standard_normal((3, 12, 12))
    ref = np.zeros((mesh.n_dofs, mesh.n_dofs))
    T = element_rotations(mesh)
    for e in range(3):
        ref[6 * e:6 * e + 12, 6 * e:6 * e + 12] += T[e].T @ blocks[e] @ T[e]
    assert np.abs(assemble(mesh, blocks).toarray() - ref).max() < 1e-13
    # T_e maps nodal components of a global vector to its element-frame components
    g = rng.standard_normal(3)
    nodal = np.einsum("nij,j->ni", mesh.node_frames, g)
    for e in range(3):
        d = np.r_[nodal[e], nodal[e], nodal[e + 1], nodal[e + 1]]
        assert np.allclose(T[e] @ d, np.tile(mesh.frames[e] @ g, 4), atol=1e-14)
    with pytest.raises(ValueError, match=r"^blocks: got shape \(2, 12, 12\); expected"):
        assemble(mesh, blocks[:2])


def _rigid_field(mesh, translation=(0, 0, 0), rotation=(0, 0, 0)):
    """Nodal-frame dofs of a global rigid motion (translation t, small rotation r about node 0)."""
    t, r = np.asarray(translation, float), np.asarray(rotation, float)
    disp = t + np.cross(r, mesh.xyz - mesh.xyz[0])
    d = np.zeros((mesh.n_nodes, 6))
    d[:, :3] = np.einsum("nij,nj->ni", mesh.node_frames, disp)
    d[:, 3:] = np.einsum("nij,j->ni", mesh.node_frames, r)
    return d.ravel()


def test_total_mass_per_direction_and_rigid_modes():
    rho_fi, rho_fe, R_fe = 1200.0, 1300.0, 0.1
    mesh = tube_mesh(7, rotation=Q_INCLINED, twist=np.linspace(0, 2, 7), rho_f_in=rho_fi,
                     rho_f_out=rho_fe, r_hole=R_fe, f_f=0.03)
    mat = assemble_model(mesh)
    m_i = rho_fi * np.pi * RI**2
    m_a = rho_fe * np.pi * RO**2 * (RO**2 + R_fe**2) / (R_fe**2 - RO**2)
    axis = mesh.frames[0, 2]
    for g in np.eye(3):
        d = _rigid_field(mesh, translation=g)
        lat2 = 1 - (g @ axis) ** 2  # squared lateral part of the unit direction
        assert d @ mat.M_a @ d == pytest.approx(RHO * S * L, rel=1e-12)
        assert d @ mat.M_fi @ d == pytest.approx(m_i * L * lat2, rel=1e-12, abs=1e-9)
        assert d @ mat.M_fe @ d == pytest.approx(m_a * L * lat2, rel=1e-12, abs=1e-9)
    spin = _rigid_field(mesh, rotation=axis)
    assert spin @ mat.M_a @ spin == pytest.approx(RHO * IP * L, rel=1e-12)
    assert abs(spin @ mat.M_fi @ spin) < 1e-12
    tilt = _rigid_field(mesh, rotation=mesh.frames[0, 0])
    assert tilt @ mat.M_a @ tilt == pytest.approx(RHO * S * L**3 / 3 + RHO * I * L, rel=1e-12)
    # six rigid-body modes of the free assembled string (null space of K_a)
    Kd = mat.K_a.toarray()
    rigid = [_rigid_field(mesh, translation=g) for g in np.eye(3)]
    rigid += [_rigid_field(mesh, rotation=g) for g in np.eye(3)]
    assert max(np.abs(Kd @ r).max() for r in rigid) < 1e-8 * np.abs(Kd).max()
    lam = np.linalg.eigvalsh(Kd)
    assert (np.abs(lam) < 1e-9 * lam.max()).sum() == 6


@pytest.mark.parametrize("plane", ["u", "v"])
def test_cantilever_tip_load_is_exact(plane):
    # Timoshenko cantilever: w_tip = P L^3/(3EI) + P L/(kappa G S), section rotation P L^2/(2EI),
    # exact for this element at any mesh (its interpolation solves the static equations)
    n, P = 6, 1.0e3
    mesh = tube_mesh(n, rotation=Q_INCLINED, twist=np.linspace(0.0, 1.0, n))
    K = assemble_model(mesh).K_a
    dofs = dofs_from_held(mesh.n_nodes, top=("u", "v", "w", "theta_x", "theta_y", "theta_z"))
    k = {"u": 0, "v": 1}[plane]
    f = np.zeros(mesh.n_dofs)
    f[dof(n, plane)] = P
    d = np.zeros(mesh.n_dofs)
    d[dofs.free] = spla.spsolve(restrict(K, dofs.free).tocsc(), f[dofs.free])
    tip = P * L**3 / (3 * E * I) + P * L / (KAPPA * G_SH * S)
    assert d[dof(n, plane)] == pytest.approx(tip, rel=1e-10)
    slope = P * L**2 / (2 * E * I)
    # u' = theta_y, v' = -theta_x
    assert d[dof(n, "theta_y" if plane == "u" else "theta_x")] == pytest.approx(slope if plane == "u" else -slope,
                                                                   rel=1e-10)
    # in global coordinates, the tip moves along the loaded nodal axis
    g = global_displacements(mesh, d)[-1]
    assert np.allclose(g, tip * mesh.node_frames[-1][k], rtol=1e-10, atol=1e-12 * tip)


def _pinned_bending(n):
    mesh = tube_mesh(n)
    mat = assemble_model(mesh)
    dofs = _dofs(mesh.n_nodes, kinds=(0, 4), held=[(0, 0), (-1, 0)])  # x-z plane: u, theta_y
    return _freqs(mat.K_a, mat.M_a, dofs, 3)


def test_the_notes_euler_bernoulli_values_are_the_academic_tube_and_its_fe_frequencies():
    """notes §7: the 11 m tube's pinned-pinned Euler-Bernoulli frequencies are 2.419, 9.678,
    21.774 Hz (given to 3 decimals: rounding 5e-4 Hz).

    (1) The academic-1 case as the project loads and meshes it (its length, radii, rho, E and the
    section S, I of ``model.elements``) gives these values by ``f_n = (n pi/L)^2 sqrt(EI/(rho S))/(2 pi)``
    to the notes' rounding. (2) The project's assembled 100-element Timoshenko tube gives them
    lowered by the exact ratio f_T/f_EB of the notes' Timoshenko equation (shear and rotary
    inertia: -0.03 % to -0.27 %), to the same rounding plus the FE error (below 2e-6 relative at
    100 elements, test_pinned_tube_timoshenko_frequencies_converge_at_rate_4_then_2)."""
    notes = np.array([2.419, 9.678, 21.774])
    n = np.arange(1, 4)
    mesh = build_model("academic-1").mesh
    sec = el.section_properties(mesh.r_out, mesh.r_in, mesh.nu)
    assert np.ptp(sec.I) == 0 and np.ptp(mesh.E) == 0 and np.ptp(mesh.rho) == 0  # a uniform tube
    k = n * np.pi / (mesh.md[-1] - mesh.md[0])
    f_case = k**2 * np.sqrt(mesh.E[0] * sec.I[0] / (mesh.rho[0] * sec.S[0])) / (2 * np.pi)
    assert np.all(np.abs(f_case - notes) <= 5e-4), f_case - notes
    k = n * np.pi / L
    eb = k**2 * np.sqrt(E * I / (RHO * S)) / (2 * np.pi)
    ratio = np.array([_timoshenko_pinned(i) for i in n]) / (2 * np.pi) / eb
    assert np.all((ratio < 1) & (ratio > 0.997)), ratio
    f_fe = _pinned_bending(100)
    assert np.all(np.abs(f_fe - notes * ratio) <= 5e-4 * ratio + 2e-6 * f_fe), f_fe - notes * ratio


def _bending_error_bound(modes, n_el):
    """A priori relative frequency error of the pinned tube with n_el elements.

    (kh)^4/1440 is the leading error of the consistent-mass Hermite beam (rate 4); once elements
    are shorter than the shear length (Phi = 12EI/(kappa G S h^2) > 1) the interdependent
    interpolation of w degenerates to quadratic and the shear energy (share
    s = (k r_g)^2 E/(kappa G) of the mode's strain energy) converges like a linear element,
    (kh)^2/24 (rate 2, as the axial test). The bound doubles the second constant.
    """
    k = np.asarray(modes) * np.pi / L
    h = L / n_el
    return (k * h) ** 4 / 1440 + (k * h) ** 2 / 12 * (k * k * I / S) * E / (KAPPA * G_SH)


def test_pinned_tube_timoshenko_frequencies_converge_at_rate_4_then_2():
    modes = np.arange(1, 4)
    ref = np.array([_timoshenko_pinned(n) for n in modes]) / (2 * np.pi)
    err = {n: np.abs(_pinned_bending(n) / ref - 1) for n in (4, 8, 64, 128)}
    # slender elements (Phi <= 0.04 at n = 4, 8): the rate-4 Hermite regime
    slope = np.log2(err[4] / err[8])
    assert np.all((slope > 3.5) & (slope < 4.3)), slope
    # elements shorter than the shear length (Phi >= 2.4 at n = 64, 128): rate 2
    # (mode 1 left out: its error, 2e-8 at n = 128, nears the eigensolver's round-off)
    slope = np.log2(err[64][1:] / err[128][1:])
    assert np.all((slope > 1.8) & (slope < 2.3)), slope
    # 100 elements (the paper's mesh): within the a priori bound
    err100 = np.abs(_pinned_bending(100) / ref - 1)
    assert np.all(err100 < _bending_error_bound(modes, 100)), err100
    assert np.all(err100 < 2e-6)
    # the Timoshenko values lie below Euler-Bernoulli by the shear + rotary-inertia correction
    eb = (modes * np.pi / L) ** 2 * np.sqrt(E * I / (RHO * S)) / (2 * np.pi)
    assert np.all(ref < eb) and np.all(eb / ref - 1 < 6e-3)


def test_slender_tube_euler_bernoulli_frequencies_converge_at_rate_4():
    # L = 1100 m: shear and rotary inertia shift f1 by ~(k r_g)^2 (1 + E/(kappa G)) ~ 6e-8,
    # below the discretisation error (pi/n)^4/1440 >= 1e-6 of the meshes used (n <= 16)
    Ls = 1100.0
    eb = (np.pi / Ls) ** 2 * np.sqrt(E * I / (RHO * S)) / (2 * np.pi)
    ns = np.array([4, 8, 16])
    errs = []
    for n in ns:
        mesh = tube_mesh(n, length=Ls)
        mat = assemble_model(mesh)
        dofs = _dofs(mesh.n_nodes, kinds=(1, 3), held=[(0, 1), (-1, 1)])  # y-z plane this time
        errs.append([abs(_freqs(mat.K_a, mat.M_a, dofs, 1)[0] / eb - 1)])
    assert np.all((_slopes(ns, np.array(errs)) > 3.7) & (_slopes(ns, np.array(errs)) < 4.3))


@pytest.mark.parametrize("kind, c", [(2, np.sqrt(E / RHO)), (5, np.sqrt(G_SH / RHO))])
def test_fixed_free_axial_and_torsional_frequencies_converge_at_rate_2(kind, c):
    modes = np.arange(1, 4)
    ref = (2 * modes - 1) * c / (4 * L)

    def f(n):
        mat = assemble_model(tube_mesh(n))
        return _freqs(mat.K_a, mat.M_a, _dofs(n + 1, kinds=(kind,), held=[(0, kind)]), 3)

    ns = np.array([10, 20, 40])
    errs = np.array([np.abs(f(n) / ref - 1) for n in ns])
    assert np.all((_slopes(ns, errs) > 1.9) & (_slopes(ns, errs) < 2.1)), _slopes(ns, errs)
    # linear elements, consistent mass: relative error (kh)^2/24 at leading order; bound x2
    kh = (2 * modes - 1) * np.pi / 2 / 100
    assert np.all(np.abs(f(100) / ref - 1) < kh**2 / 12)


def _quadratic_eig(M, C, K):
    """Eigenpairs of (s^2 M + s C + K) x = 0 (dense, small), sorted by Im(s) > 0."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    s, X = np.linalg.eig(A)
    keep = s.imag > 1e-6
    order = np.argsort(s.imag[keep])
    return s[keep][order], X[:n, keep][:, order]


def _pinned_lateral(mesh, Omega, fluid=False):
    mat = assemble_model(mesh)
    dofs = _dofs(mesh.n_nodes, kinds=(0, 1, 3, 4), held=[(0, 0), (0, 1), (-1, 0), (-1, 1)])
    r = lambda A: restrict(A, dofs.free).toarray()  # noqa: E731
    M, C, K = r(mat.M_a), Omega * r(mat.G), r(mat.K_a)
    if fluid:
        M, C, K = M + r(mat.M_fe) + r(mat.M_fi), C + Omega * r(mat.C_fe), K + Omega**2 * r(mat.K_fe)
    return _quadratic_eig(M, C, K), dofs


def test_rotating_pinned_tube_forward_whirl_above_backward():
    Omega, n_el = 1000.0, 40
    mesh = tube_mesh(n_el)
    (s, X), dofs = _pinned_lateral(mesh, Omega)
    w = s[:6].imag  # b1, f1, b2, f2, b3, f3
    assert np.all(np.abs(s[:6].real) < 1e-8 * w)  # undamped gyroscopic system: pure imaginary
    for n in (1, 2, 3):
        wb, wf = w[2 * n - 2], w[2 * n - 1]
        # exact rotating Timoshenko beam, within the a priori discretisation bound
        tol = _bending_error_bound(n, n_el)
        assert wf == pytest.approx(_timoshenko_pinned(n, Omega, +1), rel=tol)
        assert wb == pytest.approx(_timoshenko_pinned(n, Omega, -1), rel=tol)
        # the split is the Rayleigh split of notes §7 up to the shear effect on it (< 1e-2)
        split_ray = _rayleigh(n, Omega, +1) - _rayleigh(n, Omega, -1)
        assert (wf - wb) == pytest.approx(split_ray, rel=1e-2)
        assert wf - wb > 5e-3 * wf  # visible: about Omega r_g / c ~ 0.7 %
    # whirl direction from the mode shape: forward means X_v = -i X_u (rotation from x to y,
    # like the spin about +z); backward X_v = +i X_u
    iu = np.flatnonzero(dofs.free % 6 == 0)
    iv = np.flatnonzero(dofs.free % 6 == 1)
    for j, sign in zip(range(6), [+1, -1] * 3):
        ratio = (X[iv, j] @ X[iu, j].conj()) / (X[iu, j] @ X[iu, j].conj())
        assert ratio == pytest.approx(sign * 1j, abs=1e-6)


def test_closed_form_reduces_to_the_notes_limits():
    # guards the reference used above: Omega = 0 -> notes' Timoshenko quadratic in w^2,
    # kappa -> inf -> notes' rotating Rayleigh beam
    for n in (1, 2, 3):
        k = n * np.pi / L
        kGS = KAPPA * G_SH * S
        a = RHO**2 * I * S
        b = RHO * I * kGS * k * k + RHO * S * (E * I * k * k + kGS)
        c = E * I * kGS * k**4
        w2 = 2 * c / (b + np.sqrt(b * b - 4 * a * c))  # lower root, without cancellation
        assert _timoshenko_pinned(n) == pytest.approx(np.sqrt(w2), rel=1e-10)
        for whirl in (+1, -1):
            assert _timoshenko_pinned(n, 1000.0, whirl, kappa=1e12) == pytest.approx(
                _rayleigh(n, 1000.0, whirl), rel=1e-10)


def test_inclined_twisted_tube_has_the_same_rotating_spectrum():
    n, Omega = 12, 300.0
    fluid = dict(rho_f_in=1000.0, rho_f_out=1200.0, r_hole=0.09, f_f=0.05)
    (s0, _), _ = _pinned_lateral(tube_mesh(n, **fluid), Omega, fluid=True)
    twisted = tube_mesh(n, rotation=Q_INCLINED, twist=np.random.default_rng(3).uniform(-3, 3, n),
                        **fluid)
    (s1, _), _ = _pinned_lateral(twisted, Omega, fluid=True)
    assert np.abs(s1[:12] - s0[:12]).max() < 1e-9 * np.abs(s0[:12]).max()
    # and the full 6-dof problem (axial + torsion included) at rest
    held = [(0, 0), (0, 1), (0, 2), (0, 5), (-1, 0), (-1, 1)]
    f_ref, f = (_freqs(m.K_a, m.M_a, _dofs(n + 1, range(6), held), 10)
                for m in (assemble_model(tube_mesh(n)), assemble_model(twisted)))
    assert np.allclose(f, f_ref, rtol=1e-10)


def test_spectrum_does_not_depend_on_the_nodal_frames():
    # any orthonormal nodal frames are a change of basis T (block-orthogonal): with both ends
    # fully clamped (a frame-independent condition) the rotating spectrum must not change
    n, Omega = 10, 500.0
    fluid = dict(rho_f_in=1000.0, rho_f_out=1200.0, r_hole=0.09, f_f=0.05)
    base = tube_mesh(n, rotation=Q_INCLINED, **fluid)
    rng = np.random.default_rng(7)
    frames = np.array([rotation_about(rng.standard_normal(3), rng.uniform(0, np.pi))
                       for _ in range(n + 1)])
    other = dataclasses.replace(base, node_frames=frames)
    held = [(0, j) for j in range(6)] + [(-1, j) for j in range(6)]
    spectra = []
    for mesh in (base, other):
        mat = assemble_model(mesh)
        r = lambda A: restrict(A, _dofs(n + 1, range(6), held).free).toarray()  # noqa: E731
        s, _ = _quadratic_eig(r(mat.M_a) + r(mat.M_fi) + r(mat.M_fe),
                              Omega * (r(mat.G) + r(mat.C_fe)), r(mat.K_a) + Omega**2 * r(mat.K_fe))
        spectra.append(s[:20])
    assert np.abs(spectra[1] - spectra[0]).max() < 1e-9 * np.abs(spectra[0]).max()


@pytest.mark.parametrize("twisted", [False, True])
def test_one_node_fluid_model_of_notes_is_reproduced(twisted):
    # Rigid lateral translation z = u + i v of the whole tube (one "node" of mass m = rho S L)
    # on a spring k: m z'' + k z + m_a (d/dt - i W/2)^2 z + m_a g W (d/dt - i W/2) z = 0,
    # i.e. (m + m_a) s^2 + m_a W (g - i) s + k - m_a W^2/4 - i m_a g W^2/2 = 0 (notes §2).
    rho_f, R_fe, f_f, Omega = 1200.0, 0.08, 0.05, 100.0
    n = 5
    kw = dict(rotation=Q_INCLINED, twist=np.linspace(0.3, 2.5, n)) if twisted else {}
    mesh = tube_mesh(n, rho_f_out=rho_f, r_hole=R_fe, f_f=f_f, **kw)
    mat = assemble_model(mesh)
    B = np.column_stack([_rigid_field(mesh, translation=mesh.frames[0, j]) for j in (0, 1)])
    m = RHO * S * L
    m_a = el.added_mass(rho_f, RO, R_fe)[0] * L
    gam = f_f * (R_fe + RO) / (2 * (R_fe - RO))
    k = m * 20.0**2
    M2 = B.T @ (mat.M_a + mat.M_fe) @ B
    C2 = Omega * B.T @ mat.C_fe @ B
    K2 = k * np.eye(2) + Omega**2 * B.T @ mat.K_fe @ B
    assert np.allclose(M2, (m + m_a) * np.eye(2), rtol=1e-12)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M2, K2), -np.linalg.solve(M2, C2)]])
    s_fe, X = np.linalg.eig(A)
    roots = np.roots([m + m_a, m_a * Omega * (gam - 1j), k - m_a * Omega**2 / 4 - 0.5j * m_a * gam * Omega**2])
    # eigenvalues alone cannot fix the sign (the mirrored system v -> -v has the same ones):
    # a mode with X_v = -i X_u is a pure z = u + i v motion and must be a root of the z
    # equation; X_v = +i X_u is its mirror image, a root of the conjugate equation
    n_z = 0
    for j in range(4):
        r = X[1, j] / X[0, j]
        expected = roots if abs(r + 1j) < 1e-8 else roots.conj()
        assert abs(r + 1j) < 1e-8 or abs(r - 1j) < 1e-8
        assert np.abs(expected - s_fe[j]).min() < 1e-10 * np.abs(roots).max()
        n_z += abs(r + 1j) < 1e-8
    assert n_z == 2
    # the fluid destabilises the forward whirl (z-root with Re s > 0 here, as in notes §2)
    assert roots.real.max() > 0


def test_tension_raises_bending_frequencies_like_a_string():
    # pinned beam under tension F: w^2 = (EI k^4 + F k^2)/(rho S) (Euler-Bernoulli); the
    # FE increase w_F^2 - w_0^2 equals F k^2/(rho S) up to the rotary-inertia factor
    # 1/(1 + (k r_g)^2) (~1e-3 for mode 3) and the O(h^4) discretisation error
    n, F = 40, 2.0e5
    mesh = tube_mesh(n)
    mat = assemble_model(mesh)
    Kg = geometric_stiffness(mesh, np.full(n, F), np.zeros(n))
    dofs = _dofs(mesh.n_nodes, kinds=(0, 4), held=[(0, 0), (-1, 0)])
    w0 = 2 * np.pi * _freqs(mat.K_a, mat.M_a, dofs, 3)
    wF = 2 * np.pi * _freqs(mat.K_a + Kg, mat.M_a, dofs, 3)
    k = np.arange(1, 4) * np.pi / L
    assert np.allclose((wF**2 - w0**2) * RHO * S / (F * k**2), 1.0, atol=2e-3)


def test_clamped_tube_buckles_at_greenhill_torque():
    # Greenhill, clamped-clamped: T_cr = x EI/L with x/2 = tan(x/2), x = 8.98682 (end rotations
    # held, so the torque type does not matter). On a 110 m tube shear lowers it by
    # (x r_g/L)^2 E/(kappa G) ~ 4e-5 and 40 Hermite elements add ~(x/40)^4/1440 ~ 2e-6
    n, Lg = 40, 110.0
    mesh = tube_mesh(n, length=Lg)
    K = assemble_model(mesh).K_a
    KT = geometric_stiffness(mesh, np.zeros(n), np.ones(n))
    held = [(0, j) for j in (0, 1, 3, 4)] + [(-1, j) for j in (0, 1, 3, 4)]
    dofs = _dofs(mesh.n_nodes, kinds=(0, 1, 3, 4), held=held)
    mu = sla.eigh(restrict(KT, dofs.free).toarray(), restrict(K, dofs.free).toarray(), eigvals_only=True)
    assert 1.0 / mu.max() == pytest.approx(8.986818916 * E * I / Lg, rel=1e-4)
    assert -1.0 / mu.min() == pytest.approx(1.0 / mu.max(), rel=1e-10)  # either sense of torque


def test_dof_helpers_index_node_times_six_plus_the_dof_position():
    assert DOF == ("u", "v", "w", "theta_x", "theta_y", "theta_z") and N_DOF_NODE == 6
    assert dof(3, "w") == 20 and isinstance(dof(3, "w"), int)
    np.testing.assert_array_equal(dof(np.array([0, 2]), "theta_z"), [5, 17])
    np.testing.assert_array_equal(dofs([0, 2], ("u", "theta_z")), [[0, 5], [12, 17]])
    x = np.arange(18.0)
    assert by_node(x)[2, 4] == x[16] and by_node(x).base is x  # a view, node-major
    with pytest.raises(ValueError, match="dof name: got 'tz'"):
        dof(0, "tz")
    pos = free_index(18, np.array([1, 4, 7]))
    assert pos[[1, 4, 7]].tolist() == [0, 1, 2] and np.count_nonzero(pos < 0) == 15
    S = dof_selector(18, np.array([1, 4, 7]), [0, 1], ("v", "w")).toarray()  # rows (0,v) (0,w) (1,v) (1,w)
    np.testing.assert_array_equal(S, [[1, 0, 0], [0, 0, 0], [0, 0, 1], [0, 0, 0]])


def test_dofs_from_held_and_restrict():
    d = dofs_from_held(3, top=("u", "v", "w"), bottom=("theta_z", "u"))
    assert d.fixed.tolist() == [0, 1, 2, 12, 17]
    assert np.union1d(d.free, d.fixed).tolist() == list(range(18))
    mat = assemble_model(tube_mesh(2))
    A = restrict(mat.K_a, d.free)
    assert A.shape == (13, 13)
    assert np.allclose(A.toarray(), mat.K_a.toarray()[np.ix_(d.free, d.free)])
    with pytest.raises(ValueError, match=r"^bottom: got 'tz'; expected one of u, v, w"):
        dofs_from_held(3, bottom=("tz",))


def test_geometric_stiffness_rejects_wrong_shapes():
    mesh = tube_mesh(4)
    with pytest.raises(ValueError, match=r"^axial_force: got shape \(3,\); expected \(4,\)"):
        geometric_stiffness(mesh, np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match=r"^r_hole: got 0.05 .*expected > r_out"):
        assemble_model(tube_mesh(4, rho_f_out=1000.0, r_hole=0.05))
