"""Element matrices: invariants and closed forms (notes §1-2).

Exact answers only: symmetry/skewness, positive mass, rigid-body modes, the notes' closed-form
patterns, energies of rigid motions, Greenhill's torque-buckling helix. Tolerances are round-off
(1e-12 relative) unless a comment says otherwise.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sym

from drillstring.model import elements as el

L_EL = np.array([0.11, 0.5, 2.0])  # short (Phi ~ 6), medium and long elements
RO, RI, RHO, E, NU = 0.06, 0.04, 7860.0, 2.1e11, 0.3
ONE = np.ones(3)
U, V, W, TX, TY, TZ = range(6)


def _all(l=L_EL):
    args = (l, RO * ONE, RI * ONE)
    return {
        "M": el.mass(*args, RHO, E, NU),
        "K": el.stiffness(*args, E, NU),
        "G": el.gyroscopic(*args, RHO, E, NU),
        "KGF": el.geometric_axial(l, 1.0e5),
        "KGT": el.geometric_torque(l, 2.0e4),
        "XM": el.fluid_xm(l, 30.0, el.shear_parameter(*args, E, NU)),
        "XC": el.fluid_xc(l, 30.0, el.shear_parameter(*args, E, NU)),
        "MFI": el.inner_fluid_mass(l, 10.0),
    }


def _pattern(l, a, b, c, d, e, f):
    """Symmetric 4x4 pattern [[a, b l, c, -d l], [., e l^2, d l, -f l^2], ...] of a plane."""
    return np.array([[a, b * l, c, -d * l], [b * l, e * l * l, d * l, -f * l * l],
                     [c, d * l, a, -b * l], [-d * l, -f * l * l, -b * l, e * l * l]])


def _plane(A, e, plane):
    idx = el._U if plane == "x" else el._V
    s = np.ones(4) if plane == "x" else el._SIGN_V
    return A[e][np.ix_(idx, idx)] * np.outer(s, s)


def test_cowper_shear_factor_of_academic_tube_is_0_564():
    # notes §1 quotes 0.564 (3 digits); solid and thin-walled limits are Cowper's own formulas
    assert el.section_properties(RO, RI, NU).kappa[0] == pytest.approx(0.564, abs=5e-4)
    assert el.section_properties(1.0, 0.0, NU).kappa[0] == pytest.approx(6 * 1.3 / (7 + 1.8))
    thin = el.section_properties(1.0, 1.0 - 1e-7, NU).kappa[0]
    assert thin == pytest.approx(2 * 1.3 / (4 + 0.9), rel=1e-6)


def test_section_properties_of_tube():
    s = el.section_properties(RO, RI, NU)
    assert s.S[0] == pytest.approx(np.pi * (RO**2 - RI**2), rel=1e-14)
    assert s.I[0] == pytest.approx(np.pi / 4 * (RO**4 - RI**4), rel=1e-14)
    assert s.Ip[0] == pytest.approx(2 * s.I[0], rel=1e-14)


@pytest.mark.parametrize("name", ["M", "K", "KGF", "KGT", "XM", "MFI"])
def test_element_matrices_are_symmetric(name):
    A = _all()[name]
    assert np.abs(A - np.transpose(A, (0, 2, 1))).max() <= 1e-12 * np.abs(A).max()


@pytest.mark.parametrize("name", ["G", "XC"])
def test_gyroscopic_and_fluid_coupling_are_skew(name):
    A = _all()[name]
    assert np.abs(A).max() > 0
    assert np.abs(A + np.transpose(A, (0, 2, 1))).max() <= 1e-12 * np.abs(A).max()


def test_mass_is_positive_definite():
    lam = np.linalg.eigvalsh(_all()["M"])
    assert (lam > 0).all()


def _rigid_modes(l):
    """Six rigid-body motions of an element of length l (origin at node 1), dof convention."""
    R = np.zeros((6, 12))
    for k in (U, V, W):
        R[k, [k, 6 + k]] = 1.0
    R[3, [TX, 6 + TX]] = 1.0  # rotation alpha about +x: theta_x = alpha, v = -alpha z
    R[3, 6 + V] = -l
    R[4, [TY, 6 + TY]] = 1.0  # rotation beta about +y: theta_y = beta, u = beta z
    R[4, 6 + U] = l
    R[5, [TZ, 6 + TZ]] = 1.0
    return R


def test_free_element_has_exactly_six_rigid_body_modes():
    K = _all()["K"]
    for e, l in enumerate(L_EL):
        lam = np.linalg.eigvalsh(K[e])
        assert (np.abs(lam) < 1e-10 * lam.max()).sum() == 6
        assert np.abs(K[e] @ _rigid_modes(l).T).max() < 1e-10 * lam.max()
    # the opposite sign of the v-theta_x coupling is NOT rigid: a convention check
    bad = _rigid_modes(L_EL[1])[3].copy()
    bad[6 + V] = +L_EL[1]
    assert np.linalg.norm(K[1] @ bad) > 1e-3 * np.linalg.norm(K[1])


def test_mass_gives_exact_rigid_body_kinetic_energy():
    M = _all()["M"]
    s = el.section_properties(RO, RI, NU)
    S, I = s.S[0], s.I[0]
    for e, l in enumerate(L_EL):
        R = _rigid_modes(l)
        m = RHO * S * l
        for k in (U, V, W):
            assert R[k] @ M[e] @ R[k] == pytest.approx(m, rel=1e-12)
        # about an axis through node 1: rho S l^3/3 + rho I l (section rotary inertia)
        for k in (3, 4):
            assert R[k] @ M[e] @ R[k] == pytest.approx(m * l * l / 3 + RHO * I * l, rel=1e-12)
        assert R[5] @ M[e] @ R[5] == pytest.approx(RHO * 2 * I * l, rel=1e-12)


def test_stiffness_equals_shear_corrected_hermite_of_notes():
    K = _all()["K"]
    s = el.section_properties(RO, RI, NU)
    G = E / (2 * (1 + NU))
    for e, l in enumerate(L_EL):
        a = 12 * E * s.I[0] / (s.kappa[0] * G * s.S[0] * l**2)
        ref = E * s.I[0] / ((1 + a) * l**3) * np.array(
            [[12, 6 * l, -12, 6 * l], [6 * l, (4 + a) * l * l, -6 * l, (2 - a) * l * l],
             [-12, -6 * l, 12, -6 * l], [6 * l, (2 - a) * l * l, -6 * l, (4 + a) * l * l]])
        for plane in "xy":
            assert np.abs(_plane(K, e, plane) - ref).max() <= 1e-12 * np.abs(ref).max()
        ax = E * s.S[0] / l * np.array([[1, -1], [-1, 1]])
        tor = G * s.Ip[0] / l * np.array([[1, -1], [-1, 1]])
        assert np.allclose(K[e][np.ix_([W, 6 + W], [W, 6 + W])], ax, rtol=1e-12, atol=0)
        assert np.allclose(K[e][np.ix_([TZ, 6 + TZ], [TZ, 6 + TZ])], tor, rtol=1e-12, atol=0)


def test_hermite_patterns_of_notes_at_zero_shear():
    l = L_EL[1]
    XM = el.fluid_xm(l, 1.0)
    ref = l / 420 * _pattern(l, 156, 22, 54, 13, 4, 3)
    for plane in "xy":
        assert np.abs(_plane(XM, 0, plane) - ref).max() <= 1e-14
    KGF = el.geometric_axial(l, 1.0)
    ref = 1 / (30 * l) * np.array([[36, 3 * l, -36, 3 * l], [3 * l, 4 * l * l, -3 * l, -l * l],
                                   [-36, -3 * l, 36, -3 * l], [3 * l, -l * l, -3 * l, 4 * l * l]])
    for plane in "xy":
        assert np.abs(_plane(KGF, 0, plane) - ref).max() <= 1e-14
    assert np.abs(KGF[0][[W, TZ, 6 + W, 6 + TZ]]).max() == 0.0


def test_axial_and_torsion_mass_blocks():
    M = _all()["M"]
    s = el.section_properties(RO, RI, NU)
    for e, l in enumerate(L_EL):
        B = np.array([[2, 1], [1, 2]]) / 6 * l
        assert np.allclose(M[e][np.ix_([W, 6 + W], [W, 6 + W])], RHO * s.S[0] * B, rtol=1e-12)
        assert np.allclose(M[e][np.ix_([TZ, 6 + TZ], [TZ, 6 + TZ])], RHO * s.Ip[0] * B, rtol=1e-12)


def test_fluid_matrices_on_rigid_translations():
    # a rigid lateral translation carries the whole added mass m_a l; X_C couples u to v by +m_a l
    A = _all()
    for e, l in enumerate(L_EL):
        R = _rigid_modes(l)
        for X in (A["XM"], A["MFI"]):
            m = 30.0 if X is A["XM"] else 10.0
            assert R[U] @ X[e] @ R[U] == pytest.approx(m * l, rel=1e-12)
            assert R[V] @ X[e] @ R[V] == pytest.approx(m * l, rel=1e-12)
            assert abs(R[U] @ X[e] @ R[V]) <= 1e-12 * m * l
        assert R[U] @ A["XC"][e] @ R[V] == pytest.approx(30.0 * l, rel=1e-12)
    lat = np.r_[el._U, el._V]
    for X in (A["XM"], A["XC"], A["MFI"]):  # lateral (u, v, theta_x, theta_y) dofs only
        assert np.abs(np.delete(X, lat, 1)).max() == 0.0
        assert np.abs(np.delete(X, lat, 2)).max() == 0.0


def test_gyroscopic_couples_uniform_tilts_like_a_spinning_disk():
    # uniform tilt rates: G gives rho Ip l (a_x b_y - a_y b_x) (kinetic term rho Ip Omega tx' ty)
    G = _all()["G"]
    s = el.section_properties(RO, RI, NU)
    for e, l in enumerate(L_EL):
        a, b = _rigid_modes(l)[3], _rigid_modes(l)[4]
        assert a @ G[e] @ b == pytest.approx(RHO * s.Ip[0] * l, rel=1e-12)
        assert np.abs(G[e][[U, V, W, TZ, 6 + U, 6 + V, 6 + W, 6 + TZ]][:, [W, TZ, 6 + W, 6 + TZ]]).max() == 0


def test_geometric_torque_is_hermite_form_of_torque_energy():
    # K_GT (published pattern) against an independent symbolic integration of
    # (T/2) int (u'' v' - u' v'') dz with Hermite cubics and our convention (v' = -theta_x)
    z, l = sym.symbols("z l", positive=True)
    N = [1 - 3 * z**2 / l**2 + 2 * z**3 / l**3, z - 2 * z**2 / l + z**3 / l**2,
         3 * z**2 / l**2 - 2 * z**3 / l**3, -z**2 / l + z**3 / l**2]
    q = sym.symbols("q0:12")
    u = N[0] * q[0] + N[1] * q[4] + N[2] * q[6] + N[3] * q[10]
    v = N[0] * q[1] - N[1] * q[3] + N[2] * q[7] - N[3] * q[9]
    energy = sym.Rational(1, 2) * sym.integrate(
        sym.diff(u, z, 2) * sym.diff(v, z) - sym.diff(u, z) * sym.diff(v, z, 2), (z, 0, l))
    H = sym.lambdify(l, sym.hessian(energy, q))
    for lv in L_EL:
        ref = np.array(H(lv), dtype=float)
        assert np.abs(el.geometric_torque(lv, 1.0)[0] - ref).max() <= 1e-12 * np.abs(ref).max()


def test_positive_torque_softens_right_handed_helix():
    # Kirchhoff rod: EI t x t'' + T t' = 0 has the right-handed helix k = T/EI for T > 0, so
    # the torque work must be negative on (u, v) = (cos kz, sin kz) and positive on its mirror
    n, Lh = 40, 4.0
    k = 2 * np.pi / Lh
    zn = np.linspace(0, Lh, n + 1)
    d = np.zeros(6 * (n + 1))
    d[0::6], d[1::6] = np.cos(k * zn), np.sin(k * zn)
    d[4::6] = -k * np.sin(k * zn)  # theta_y = u'
    d[3::6] = -k * np.cos(k * zn)  # theta_x = -v'
    K = el.geometric_torque(np.full(n, Lh / n), 1.0)
    work = sum(d[6 * e:6 * e + 12] @ K[e] @ d[6 * e:6 * e + 12] for e in range(n))
    # continuum: (1/2) int (u''v' - u'v'') dz * 2 (quadratic form) = -k^3 Lh; Hermite O(h^4)
    assert work == pytest.approx(-k**3 * Lh, rel=1e-4)
    d[1::6] *= -1
    d[3::6] *= -1
    work_mirror = sum(d[6 * e:6 * e + 12] @ K[e] @ d[6 * e:6 * e + 12] for e in range(n))
    assert work_mirror == pytest.approx(k**3 * Lh, rel=1e-4)


def test_added_mass_tends_to_displaced_fluid_mass_in_open_water():
    # potential flow around a cylinder in unbounded fluid: m_a = rho_f pi R^2
    assert el.added_mass(1000.0, 0.06, 6e3)[0] == pytest.approx(1000 * np.pi * 0.06**2, rel=1e-8)
    # thin annulus: m_a ~ rho_f pi R^3 / gap (confinement); gamma = f_f (2R)/(2 gap)
    R, gap = 0.06, 1e-4
    assert el.added_mass(1000.0, R, R + gap)[0] == pytest.approx(1000 * np.pi * R**3 / gap, rel=2e-3)
    assert el.fluid_gamma(0.02, R, R + gap)[0] == pytest.approx(0.02 * R / gap, rel=1e-3)
    # no fluid: zero whatever the radii
    assert el.added_mass(0.0, 0.06, 0.06)[0] == 0.0
    assert el.fluid_gamma(0.0, 0.06, 0.01)[0] == 0.0


@pytest.mark.parametrize("call, field", [
    (lambda: el.section_properties(0.04, 0.06, NU), "r_in"),
    (lambda: el.section_properties(0.06, 0.04, 0.7), "nu"),
    (lambda: el.mass(-1.0, RO, RI, RHO, E, NU), "length"),
    (lambda: el.mass(1.0, RO, RI, np.nan, E, NU), "rho"),
    (lambda: el.stiffness(1.0, RO, RI, 0.0, NU), "E"),
    (lambda: el.added_mass(1000.0, 0.06, 0.05), "r_hole"),
    (lambda: el.geometric_axial(1.0, np.inf), "axial_force"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=rf"^{field}: got .*; expected .*") as info:
        call()
    assert "\n" not in str(info.value)
