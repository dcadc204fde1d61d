"""Element matrices of the 6-dof shear-deformable (Timoshenko) beam, vectorised over elements.

Every function takes ``(n_el,)`` arrays (or scalars) in SI units and returns ``(n_el, 12, 12)``
arrays in the ELEMENT frame (``z`` along the element from its node 1 to its node 2).

Dof order and bending convention (the one place they are written; ``model.mesh.DOF``)
-------------------------------------------------------------------------------------
Element dofs ``[u1, v1, w1, theta_x1, theta_y1, theta_z1, u2, v2, w2, theta_x2, theta_y2, theta_z2]``
(index ``6*node + k`` with ``k`` in ``DOF = (u, v, w, theta_x, theta_y, theta_z)``).
Bending planes: ``u' = theta_y`` (x-z plane) and ``v' = -theta_x`` (y-z plane), so a rigid
rotation ``alpha`` about ``+x`` is ``theta_x = alpha, v = -alpha z``, one about ``+y`` is
``theta_y = beta, u = beta z``. The string spins at ``Omega > 0`` about ``+z``.

Interpolation (the choice documented here)
------------------------------------------
Axial ``w`` and torsion ``theta_z``: linear ``N5 = 1 - xi``, ``N6 = xi`` (``xi = z/l``).
Bending: the interdependent (exact static) Timoshenko interpolation of Friedman & Kosmatka
(Computers & Structures 47, 1993, 473-481), with the shear parameter
``Phi = 12 E I / (kappa G S l^2)`` (the ``a`` of notes §1). For ``Phi = 0`` it is the Hermite
cubic ``N1..N4`` of paper eq. (1) with ``theta = w'``. Stiffness, mass (translation + rotary
inertia) and gyroscopic matrices are all integrated with it, so

- ``stiffness`` equals the shear-corrected Hermite matrix of notes §1 (Lalanne & Ferraris);
- ``mass`` and ``gyroscopic`` reduce to ``rho S l/420 [156, 22l, 54, -13l; ...]``,
  ``rho I/(30 l) [36, 3l, -36, 3l; ...]`` and ``2 rho I/(30 l)`` skew of notes §1 when
  ``Phi = 0``; for ``Phi > 0`` they are the Timoshenko-consistent matrices, which makes the
  element converge to the Timoshenko beam (rotating or not), not to a mixed model. Frequency
  errors fall as ``h^4`` while elements are longer than the shear length
  (``Phi < 1``, the usual drill-string meshes) and as ``h^2`` (small constant: the shear share
  of the strain energy times ``(kh)^2/24``) once ``Phi >> 1`` (tests/test_assembly.py).
- ``geometric_axial`` and ``geometric_torque`` use the Hermite cubic (``Phi = 0``) as in the
  notes and the published forms they cite.
- The fluid matrices take ``phi`` (default 0, Hermite); ``model.assembly`` passes the element's
  ``Phi`` so that ``X_M = (m_a / (rho S))`` times the translational part of ``mass``.

Integrals are evaluated exactly by 4-point Gauss quadrature (integrands of degree <= 6).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# element-dof indices of the two bending planes: (w1, slope1, w2, slope2)
_U = np.array([0, 4, 6, 10])  # u1, theta_y1, u2, theta_y2
_V = np.array([1, 3, 7, 9])  # v1, theta_x1, v2, theta_x2
_SIGN_V = np.array([1.0, -1.0, 1.0, -1.0])  # psi = -theta_x is the slope of v
_W = np.array([2, 8])
_TZ = np.array([5, 11])

_XG, _WG = np.polynomial.legendre.leggauss(4)
_XI = 0.5 * (_XG + 1.0)  # Gauss points on [0, 1]
_WXI = 0.5 * _WG


@dataclass(frozen=True)
class Section:
    """Tube cross-section (arrays of shape ``(n_el,)``).

    Attributes
    ----------
    S : area ``pi (R_o^2 - R_i^2)`` [m^2]
    I : second moment of area ``pi/4 (R_o^4 - R_i^4)`` [m^4]
    Ip : polar moment ``2 I`` [m^4]
    kappa : Cowper's shear factor of a tube [-]
    """

    S: np.ndarray
    I: np.ndarray
    Ip: np.ndarray
    kappa: np.ndarray


def _arr(name, value, low=None, high=None, low_open=True, what=None):
    """Float array of ``value``, checked finite and inside the bounds (one-line ValueError)."""
    a = np.atleast_1d(np.asarray(value, dtype=float))
    bad = ~np.isfinite(a)
    if low is not None:
        bad |= (a <= low) if low_open else (a < low)
    if high is not None:
        bad |= a >= high
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: got {float(a[i])!r} (index {i}); expected {what or 'a finite number'}")
    return a


def section_properties(r_out, r_in, nu) -> Section:
    """Area, inertias and Cowper's shear factor of a tube.

    ``kappa = 6 (1 + nu)(1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2)``,
    ``m = R_i / R_o`` (Cowper 1966; 0.564 for R_o = 0.06 m, R_i = 0.04 m, nu = 0.3).

    Parameters
    ----------
    r_out, r_in : (n_el,) outer and inner radius [m], ``0 <= r_in < r_out``
    nu : (n_el,) Poisson's ratio [-], ``-1 < nu < 0.5``

    Raises
    ------
    ValueError
        If a radius or ``nu`` is out of range or not finite.
    """
    r_out = _arr("r_out", r_out, 0.0, what="a finite radius > 0 m")
    r_in = _arr("r_in", r_in, 0.0, low_open=False, what="a finite radius >= 0 m")
    nu = _arr("nu", nu, -1.0, 0.5, what="a Poisson ratio in (-1, 0.5)")
    r_out, r_in, nu = np.broadcast_arrays(r_out, r_in, nu)
    if (r_in >= r_out).any():
        i = int(np.flatnonzero(r_in >= r_out)[0])
        raise ValueError(f"r_in: got {float(r_in[i])!r} (index {i}); expected < r_out = {float(r_out[i])!r}")
    S = np.pi * (r_out**2 - r_in**2)
    I = 0.25 * np.pi * (r_out**4 - r_in**4)
    m2 = (r_in / r_out) ** 2
    kappa = 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)
    return Section(S=S, I=I, Ip=2.0 * I, kappa=kappa)


def shear_parameter(l, r_out, r_in, E, nu) -> np.ndarray:
    """``Phi = 12 E I / (kappa G S l^2)`` with ``G = E / (2 (1 + nu))`` [-], shape ``(n_el,)``."""
    l = _arr("length", l, 0.0, what="an element length > 0 m")
    E = _arr("E", E, 0.0, what="a Young's modulus > 0 Pa")
    sec = section_properties(r_out, r_in, nu)
    G = E / (2.0 * (1.0 + np.asarray(nu, dtype=float)))
    return 12.0 * E * sec.I / (sec.kappa * G * sec.S * l**2)


def _bending_functions(l, phi):
    """Values at the Gauss points of the Friedman-Kosmatka functions, each ``(n_el, 4, 4)``.

    Returns ``Nw, dNw, Nt, dNt``: displacement functions, their z-derivatives, rotation
    (slope) functions and their z-derivatives, for the plane dofs ``(w1, slope1, w2, slope2)``.
    """
    x = _XI[None, :]
    L = l[:, None]
    p = phi[:, None]
    c = 1.0 / (1.0 + p)
    Nw = np.stack([
        c * (2 * x**3 - 3 * x**2 - p * x + 1 + p),
        c * L * (x**3 - (2 + p / 2) * x**2 + (1 + p / 2) * x),
        -c * (2 * x**3 - 3 * x**2 - p * x),
        c * L * (x**3 - (1 - p / 2) * x**2 - (p / 2) * x),
    ], axis=-1)
    dNw = np.stack([
        c * (6 * x**2 - 6 * x - p) / L,
        c * (3 * x**2 - (4 + p) * x + 1 + p / 2),
        -c * (6 * x**2 - 6 * x - p) / L,
        c * (3 * x**2 - (2 - p) * x - p / 2),
    ], axis=-1)
    Nt = np.stack([
        c * 6 * (x**2 - x) / L,
        c * (3 * x**2 - (4 + p) * x + 1 + p),
        -c * 6 * (x**2 - x) / L,
        c * (3 * x**2 - (2 - p) * x),
    ], axis=-1)
    dNt = np.stack([
        c * 6 * (2 * x - 1) / L**2,
        c * (6 * x - 4 - p) / L,
        -c * 6 * (2 * x - 1) / L**2,
        c * (6 * x - 2 + p) / L,
    ], axis=-1)
    return Nw, dNw, Nt, dNt


def _rows(l, phi):
    """Interpolation of every field at the Gauss points, as ``(dof indices, values)`` pairs.

    ``values`` has shape ``(n_el, n_gauss, k)`` for the ``k`` element dofs in ``indices`` (the
    other dofs do not enter that field). Keys: ``u, v, w`` (displacements), ``tx, ty, tz``
    (rotations), and ``du, dv, dw, dtx, dty, dtz`` (their z-derivatives).
    """
    Nw, dNw, Nt, dNt = _bending_functions(l, phi)
    lin = np.broadcast_to(np.stack([1.0 - _XI, _XI], axis=-1)[None], (l.shape[0], _XI.size, 2))
    dlin = np.broadcast_to(np.array([-1.0, 1.0])[None, None, :] / l[:, None, None], lin.shape)
    return {
        "u": (_U, Nw), "du": (_U, dNw), "ty": (_U, Nt), "dty": (_U, dNt),
        "v": (_V, Nw * _SIGN_V), "dv": (_V, dNw * _SIGN_V),
        "tx": (_V, -Nt * _SIGN_V), "dtx": (_V, -dNt * _SIGN_V),  # theta_x = -psi
        "w": (_W, lin), "dw": (_W, dlin), "tz": (_TZ, lin), "dtz": (_TZ, dlin),
    }


def _integrate(l, *terms):
    """``sum_k coef_k * integral_0^l A_k^T B_k dz`` -> ``(n_el, 12, 12)``.

    Each term is ``(coef, A, B)`` with ``A, B`` fields of ``_rows`` and ``coef`` ``(n_el,)``.
    """
    out = np.zeros((l.shape[0], 12, 12))
    for coef, (ia, A), (ib, B) in terms:
        w = _WXI[None, :, None] * (np.asarray(coef, dtype=float) * l)[:, None, None]
        out[:, ia[:, None], ib[None, :]] += np.matmul(np.transpose(A * w, (0, 2, 1)), B)
    return out


def _common(l, r_out, r_in, E, nu):
    l = _arr("length", l, 0.0, what="an element length > 0 m")
    sec = section_properties(r_out, r_in, nu)
    phi = shear_parameter(l, r_out, r_in, E, nu)
    l, phi = np.broadcast_arrays(l, phi)
    return l, sec, phi


def mass(l, r_out, r_in, rho, E, nu) -> np.ndarray:
    """Consistent mass matrix ``M_a^e`` (translation + rotary inertia) [kg, kg m, kg m^2].

    ``M = int rho S (N_u^T N_u + N_v^T N_v + N_w^T N_w) + rho I (N_tx^T N_tx + N_ty^T N_ty)
    + rho I_p N_tz^T N_tz dz``; axial block ``rho S l/6 [[2,1],[1,2]]``, torsion
    ``rho I_p l/6 [[2,1],[1,2]]``; bending as in the module docstring.

    Parameters
    ----------
    l : (n_el,) element length [m]
    r_out, r_in : (n_el,) radii [m]
    rho : (n_el,) density [kg/m^3]
    E : (n_el,) Young's modulus [Pa]
    nu : (n_el,) Poisson's ratio [-]
    """
    l, sec, phi = _common(l, r_out, r_in, E, nu)
    rho = _arr("rho", rho, 0.0, what="a density > 0 kg/m^3")
    f = _rows(l, phi)
    rS, rI = rho * sec.S, rho * sec.I
    return _integrate(l, *[(c, f[k], f[k]) for c, k in
                           ((rS, "u"), (rS, "v"), (rS, "w"), (rI, "tx"), (rI, "ty"), (2.0 * rI, "tz"))])


def stiffness(l, r_out, r_in, E, nu) -> np.ndarray:
    """Elastic stiffness ``K_a^e`` [N/m, N, N m].

    Bending per plane ``(w1, slope1, w2, slope2)`` with ``a = Phi = 12 E I/(kappa G S l^2)``:
    ``E I/((1+a) l^3) [[12, 6l, -12, 6l], [6l, (4+a) l^2, -6l, (2-a) l^2], ...]``
    (obtained here as ``int E I N_t'^T N_t' + kappa G S (N_w' - N_t)^T (N_w' - N_t) dz``);
    axial ``E S/l [[1,-1],[-1,1]]``; torsion ``G I_p/l [[1,-1],[-1,1]]``.
    """
    l, sec, phi = _common(l, r_out, r_in, E, nu)
    E = _arr("E", E, 0.0, what="a Young's modulus > 0 Pa")
    G = E / (2.0 * (1.0 + np.asarray(nu, dtype=float)))
    f = _rows(l, phi)
    kGS = sec.kappa * G * sec.S
    gx = (_U, f["du"][1] - f["ty"][1])  # shear strain u' - theta_y
    gy = (_V, f["dv"][1] + f["tx"][1])  # shear strain v' + theta_x
    EI = E * sec.I
    return _integrate(l, (EI, f["dty"], f["dty"]), (EI, f["dtx"], f["dtx"]), (kGS, gx, gx),
                      (kGS, gy, gy), (E * sec.S, f["dw"], f["dw"]), (G * sec.Ip, f["dtz"], f["dtz"]))


def gyroscopic(l, r_out, r_in, rho, E, nu) -> np.ndarray:
    """Skew gyroscopic matrix ``G_e = C_ac^T - C_ac`` [kg m^2]; velocity term ``Omega G_e``.

    From the kinetic energy term ``rho I_p Omega theta_x' theta_y`` (spin ``Omega > 0`` about
    ``+z``): ``G_e = rho I_p int (N_tx^T N_ty - N_ty^T N_tx) dz``, so that the equations read
    ``rho I theta_x'' + Omega rho I_p theta_y' = ...`` and ``rho I theta_y'' - Omega rho I_p theta_x' = ...``
    (forward whirl stiffened). For ``Phi = 0`` it is ``2 rho I/(30 l)`` times the 36/3l pattern.
    """
    l, sec, phi = _common(l, r_out, r_in, E, nu)
    rho = _arr("rho", rho, 0.0, what="a density > 0 kg/m^3")
    f = _rows(l, phi)
    A = _integrate(l, (rho * sec.Ip, f["tx"], f["ty"]))
    return A - np.transpose(A, (0, 2, 1))


def geometric_axial(l, F) -> np.ndarray:
    """Geometric stiffness ``K_GF^e`` of the axial force ``F`` (tension positive) [N/m, N, N m].

    ``F int (N_u'^T N_u' + N_v'^T N_v') dz`` with Hermite cubics: per plane
    ``F/(30 l) [[36, 3l, -36, 3l], [3l, 4l^2, -3l, -l^2], [-36, -3l, 36, -3l], [3l, -l^2, -3l, 4l^2]]``
    (notes §1; the slope-dof signs of the y-z plane follow ``v' = -theta_x``).

    Parameters
    ----------
    l : (n_el,) element length [m]
    F : (n_el,) axial force [N], tension positive
    """
    l = _arr("length", l, 0.0, what="an element length > 0 m")
    F = _arr("axial_force", F, what="a finite force in N")
    l, F = np.broadcast_arrays(l, F)
    f = _rows(l, np.zeros_like(l))
    return _integrate(l, (F, f["du"], f["du"]), (F, f["dv"], f["dv"]))


def geometric_torque(l, T) -> np.ndarray:
    """Geometric stiffness ``K_GT^e`` of the torque ``T`` (semi-tangential moments, symmetric).

    The torque terms of the 12x12 geometric stiffness of Yang & McGuire (J. Struct. Eng. 112,
    1986, 853-877), as printed in McGuire, Gallagher & Ziemian, *Matrix Structural Analysis*,
    2nd ed. (2000), eq. 9.18, mapped from their axes (x axial) to ours (z axial) by the cyclic
    permutation x->z, y->x, z->y. With ``c = T/l``, the nonzero upper entries are
    ``(u1,tx1) = c, (u1,tx2) = -c, (v1,ty1) = c, (v1,ty2) = -c, (tx1,u2) = -c, (ty1,v2) = -c,
    (u2,tx2) = c, (v2,ty2) = c, (tx1,ty2) = T/2, (ty1,tx2) = -T/2``.
    It equals the Hermite discretisation of ``(T/2) int (u'' v' - u' v'') dz``: a positive
    torque softens right-handed helical shapes (Greenhill's buckling helix).

    Parameters
    ----------
    l : (n_el,) element length [m]
    T : (n_el,) element torque ``T_a = G I_p/l (theta_z2 - theta_z1)`` [N m]
    """
    l = _arr("length", l, 0.0, what="an element length > 0 m")
    T = _arr("torque", T, what="a finite torque in N m")
    l, T = np.broadcast_arrays(l, T)
    K = np.zeros((l.shape[0], 12, 12))
    c = T / l
    h = 0.5 * T
    for (i, j), val in {(0, 3): c, (0, 9): -c, (1, 4): c, (1, 10): -c, (3, 6): -c, (4, 7): -c,
                        (6, 9): c, (7, 10): c, (3, 10): h, (4, 9): -h}.items():
        K[:, i, j] = val
        K[:, j, i] = val
    return K


def _lateral(l, coef, phi, skew):
    l = _arr("length", l, 0.0, what="an element length > 0 m")
    phi = _arr("phi", phi, 0.0, low_open=False, what="a shear parameter >= 0")
    l, coef, phi = np.broadcast_arrays(l, np.asarray(coef, dtype=float), phi)
    f = _rows(l, phi)
    if skew:
        A = _integrate(l, (coef, f["u"], f["v"]))
        return A - np.transpose(A, (0, 2, 1))
    return _integrate(l, (coef, f["u"], f["u"]), (coef, f["v"], f["v"]))


def fluid_xm(l, m_a, phi=0.0) -> np.ndarray:
    """Outer-fluid inertia matrix ``X_M = m_a int (N_u^T N_u + N_v^T N_v) dz`` [kg, kg m, kg m^2].

    For ``phi = 0`` each bending plane is ``m_a l/420 [[156, 22l, 54, -13l], ...]`` (notes §2).

    Parameters
    ----------
    l : (n_el,) element length [m]
    m_a : (n_el,) added mass per length [kg/m] (see ``added_mass``)
    phi : (n_el,) shear parameter of the interpolation (0: Hermite)
    """
    return _lateral(l, _arr("m_a", m_a, 0.0, low_open=False, what="a mass per length >= 0"), phi, False)


def fluid_xc(l, m_a, phi=0.0) -> np.ndarray:
    """Skew outer-fluid coupling ``X_C = m_a int (N_u^T N_v - N_v^T N_u) dz`` [kg, kg m, kg m^2].

    With ``M_fe = X_M``, ``C_fe = X_C + gamma X_M``, ``K_fe = (gamma/2) X_C - X_M/4`` it gives for
    a rigid translation ``z = u + i v`` the force of notes §2:
    ``m_a (d/dt - i Omega/2)^2 z + m_a gamma Omega (d/dt - i Omega/2) z``.
    """
    return _lateral(l, _arr("m_a", m_a, 0.0, low_open=False, what="a mass per length >= 0"), phi, True)


def inner_fluid_mass(l, m_i, phi=0.0) -> np.ndarray:
    """Inner-fluid mass ``M_fi^e = m_i int (N_u^T N_u + N_v^T N_v) dz``, ``m_i = rho_f pi R_int^2``.

    Lateral translation only: the inner mud column is not bonded to the pipe axially (it
    slides and is carried by its pressure) and does not spin or tilt with the section, so it
    adds no axial, torsional or rotary inertia.

    Parameters
    ----------
    l : (n_el,) element length [m]
    m_i : (n_el,) inner fluid mass per length [kg/m]
    phi : (n_el,) shear parameter of the interpolation (0: Hermite)
    """
    return _lateral(l, _arr("m_i", m_i, 0.0, low_open=False, what="a mass per length >= 0"), phi, False)


def added_mass(rho_f, R_fi, R_fe) -> np.ndarray:
    """Added mass per length of the annulus ``m_a = rho_f pi R_fi^2 (R_fi^2 + R_fe^2)/(R_fe^2 - R_fi^2)``.

    Zero where ``rho_f == 0`` (no outer fluid), whatever the radii.

    Parameters
    ----------
    rho_f : (n_el,) annulus fluid density [kg/m^3], >= 0
    R_fi : (n_el,) pipe outer radius [m]
    R_fe : (n_el,) hole (casing inner) radius [m], > R_fi where ``rho_f > 0``
    """
    rho_f = _arr("rho_f_out", rho_f, 0.0, low_open=False, what="a density >= 0 kg/m^3")
    R_fi = _arr("r_out", R_fi, 0.0, what="a radius > 0 m")
    R_fe = _arr("r_hole", R_fe, 0.0, what="a radius > 0 m")
    rho_f, R_fi, R_fe = np.broadcast_arrays(rho_f, R_fi, R_fe)
    wet = rho_f > 0
    _check_annulus(R_fi, R_fe, wet)
    out = np.zeros_like(rho_f)
    a2, b2 = R_fi[wet] ** 2, R_fe[wet] ** 2
    out[wet] = rho_f[wet] * np.pi * a2 * (a2 + b2) / (b2 - a2)
    return out


def fluid_gamma(f_f, R_fi, R_fe) -> np.ndarray:
    """Fluid friction factor ``gamma = f_f (R_fe + R_fi) / (2 (R_fe - R_fi))`` [-].

    Zero where ``f_f == 0``.

    Parameters
    ----------
    f_f : (n_el,) tangential friction coefficient of the annulus fluid [-], >= 0
    R_fi, R_fe : (n_el,) pipe outer and hole radii [m], ``R_fe > R_fi`` where ``f_f > 0``
    """
    f_f = _arr("f_f", f_f, 0.0, low_open=False, what="a friction coefficient >= 0")
    R_fi = _arr("r_out", R_fi, 0.0, what="a radius > 0 m")
    R_fe = _arr("r_hole", R_fe, 0.0, what="a radius > 0 m")
    f_f, R_fi, R_fe = np.broadcast_arrays(f_f, R_fi, R_fe)
    wet = f_f > 0
    _check_annulus(R_fi, R_fe, wet)
    out = np.zeros_like(f_f)
    out[wet] = f_f[wet] * (R_fe[wet] + R_fi[wet]) / (2.0 * (R_fe[wet] - R_fi[wet]))
    return out


def _check_annulus(R_fi, R_fe, wet):
    bad = wet & (R_fe <= R_fi)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"r_hole: got {float(R_fe[i])!r} (element {i}); expected > r_out = {float(R_fi[i])!r}")
