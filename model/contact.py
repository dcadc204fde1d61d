"""Radial elastic stops and smoothed Coulomb friction (paper §2.2, eqs. 2-4; notes §3).

All functions are vectorised over contact nodes. Quantities are in the nodal frame of each node:
``u, v`` the lateral displacements (m), ``r = sqrt(u^2 + v^2)``, ``G = r - j0`` the penetration.

The quasi-static normal force (:func:`normal_force_magnitude`) is eq. 2 without its off-contact
offset: ``f(G) = K_c(G) G + k_c / (pi^2 lam_k)``. Eq. 2 alone tends to ``-k_c / (pi^2 lam_k)``
(-0.0145 N for ``k_c = 1e9 N/m``, ``lam_k = 7e9 1/m``) at every node off the wall, and to
``k_c G - k_c / (pi^2 lam_k)`` in contact: a constant pull towards the wall, whatever the
distance. Summed along a taut vertical stretch it is a lateral load (0.011 N/m on 1.3 m
elements) that bowed 2 km of drill pipe, hung from the hole centre and held at the wall at the
kick-off, by 10-18 mm onto the wall, where a row of tool joints then grazed it at 0.03-3 N; with
friction the pulls also carried friction forces and torques, and Newton stalled on that row in
the 2 km kick-off wells of the corpus (bench/bench_static_corpus.py, docs/outputs.md). Shifted, ``f`` is smooth, increasing (``f' = K_c + K_c' G`` in
``[0, k_c]``), ``f(-inf) = 0`` (``f = O(k_c / (lam_k^3 G^2))`` off the wall: 1e-20 N at 3 cm),
and in contact the two laws differ by 0.0145 N, a penetration of ``1 / (pi^2 lam_k)`` = 1.4e-11 m.
The transient contact of the FMU (``fmu/c``) keeps eq. 2 as printed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of the regularised radial stop (eq. 2) and the friction law (eq. 4).

    k_c [N/m], lam_k [1/m], c_c [N s/m], lam_c [1/m], v_r [m/s].
    """

    k_c: float
    lam_k: float
    c_c: float = 0.0
    lam_c: float = 0.0
    v_r: float = 1e-3


def K_c(G, k_c, lam_k):
    """Contact stiffness function ``k_c/2 [(2/pi) arctan(pi lam_k G) + 1]`` [N/m]."""
    return 0.5 * k_c * ((2.0 / np.pi) * np.arctan(np.pi * lam_k * G) + 1.0)


def dK_c(G, k_c, lam_k):
    """Derivative d K_c / d G [N/m^2]."""
    x = np.pi * lam_k * G
    return k_c * lam_k / (1.0 + x * x)


def C_c(G, c_c, lam_c):
    """Contact damping function ``c_c/2 [(2/pi) arctan(pi lam_c G) + 1]`` [N s/m]."""
    return 0.5 * c_c * ((2.0 / np.pi) * np.arctan(np.pi * lam_c * G) + 1.0)


def mu(v, mu_s, mu_d, v_r):
    """Regularised friction coefficient mu(v_g) of eq. (4) [-].

    ``mu(0) = 0``, slope ``1/v_r`` at 0, maximum exactly ``mu_s`` at
    ``|v| = 2 v_r mu_d / (xi (1 - xi))`` with ``xi = sqrt(1 - mu_d/mu_s)``, and ``mu -> mu_d`` as
    ``|v| -> inf``. Requires ``0 < mu_d < mu_s``.
    """
    xi = np.sqrt(1.0 - mu_d / mu_s)
    a = 1.0 + (1.0 - xi) / (2.0 * v_r * mu_d) * np.abs(v)
    return v / (2.0 * v_r) * ((1.0 - xi) / a + (1.0 + xi) / (a * a))


def off_contact_offset(law: ContactLaw) -> float:
    """``-lim_{G -> -inf} K_c(G) G = k_c / (pi^2 lam_k)`` [N]: the pull of eq. 2 off the wall."""
    return law.k_c / (np.pi**2 * law.lam_k)


def normal_force_magnitude(r, j0, law: ContactLaw):
    """Return ``f = K_c(G) G + k_c / (pi^2 lam_k)`` and ``df/dr`` for ``G = r - j0`` [N], [N/m].

    Eq. 2 shifted by its off-contact offset (module docstring): ``f >= 0``, ``f -> 0`` off the
    wall, ``f = k_c G`` deep in contact; ``df/dr = K_c(G) + K_c'(G) G``, in ``[0, k_c]``.
    """
    G = np.asarray(r - j0, dtype=float)
    kc = K_c(G, law.k_c, law.lam_k)
    f_in, df_in = kc * G + off_contact_offset(law), kc + dK_c(G, law.k_c, law.lam_k) * G
    # off the wall (G < 0), with y = -1 / (pi lam_k G) and arctan(x) + pi/2 = arctan(y):
    # f = (k_c / pi) |G| (y - arctan y), df/dr = (k_c / pi) (arctan y - y / (1 + y^2)), free of the
    # cancellation of K_c(G) G against the offset; for y < 0.1 (|G| > 4.5e-10 m) by the series
    # sum_k (-1)^(k+1) y^(2k+1) / (2k+1) and sum_k (-1)^(k+1) 2k y^(2k+1) / (2k+1), k = 1 .. 9
    # (the next term is 1e-19 of the first)
    x = np.pi * law.lam_k * G
    off = x < 0.0
    y = -1.0 / np.where(off, x, -1.0)
    a = np.arctan(y)
    y2 = y * y
    s_f = s_d = 0.0
    for k in range(9, 0, -1):  # Horner in y^2
        s_f = (-1) ** (k + 1) / (2 * k + 1) + y2 * s_f
        s_d = (-1) ** (k + 1) * 2 * k / (2 * k + 1) + y2 * s_d
    small = y < 0.1
    s_f = np.where(small, y * y2 * s_f, y - a)
    s_d = np.where(small, y * y2 * s_d, a - y / (1.0 + y2))
    c = law.k_c / np.pi
    return np.where(off, c * (-G) * s_f, f_in), np.where(off, c * s_d, df_in)


@dataclass(frozen=True)
class NodalContact:
    """Static contact forces at the contact nodes, in their nodal frames.

    ``F (m, 2)`` lateral force (normal + friction) on the string [N], ``T (m,)`` friction torque
    about the string axis [N m], ``J (m, 3, 2)`` derivatives of (F_x, F_y, T) with respect to
    (u, v), ``f (m,)`` normal force (:func:`normal_force_magnitude`, >= 0, ~0 off contact) [N], ``r (m,)`` [m],
    ``F_z (m,)`` axial friction force along the nodal z axis (downhole) [N] and ``J_z (m, 2)`` its
    derivatives with respect to (u, v) [N/m].
    """

    F: np.ndarray
    T: np.ndarray
    J: np.ndarray
    f: np.ndarray
    r: np.ndarray
    F_z: np.ndarray | float = 0.0
    J_z: np.ndarray | float = 0.0


def friction_direction(sense, Omega, trip_speed, R_e):
    """Components of the unit sliding direction at the contact: ``(c_t, c_a)``, each ``(m,)`` [-].

    The contact point of a string turning at ``Omega`` [rad/s] about +z and moving axially at
    ``trip_speed`` [m/s] (along +z, downhole positive) slides on the wall with velocity
    ``v = (v_a, v_t) = (trip_speed, Omega R_e)`` (axial, circumferential along ``t = z x n``).
    Coulomb friction of magnitude ``mu f`` acts against it (the established torque-and-drag
    practice for rotation while tripping):

    ``F_friction = -mu f (c_a z + c_t t)``, ``c_a = v_a / |v|``, ``c_t = v_t / |v|``.

    ``sense = 0`` means no friction (``(0, 0)``). With ``trip_speed = 0`` this is
    ``(sign(Omega), 0)``: the quasi-static state of paper §3.1. At ``|v| = 0`` with friction on
    the circumferential component is ``sense`` (the paper's limit of a slow rotation).

    Parameters
    ----------
    sense : float, 0 = no friction; Omega : rad/s; trip_speed : m/s; R_e : (m,) contact radius [m].
    """
    R_e = np.asarray(R_e, dtype=float)
    if sense == 0:
        z = np.zeros_like(R_e)
        return z, z
    v_t = Omega * R_e
    v_a = np.full_like(R_e, float(trip_speed))
    speed = np.hypot(v_t, v_a)
    moving = speed > 0.0
    safe = np.where(moving, speed, 1.0)
    return np.where(moving, v_t / safe, float(sense)), np.where(moving, v_a / safe, 0.0)


def static_contact(u, v, j0, R_e, mu_s, law: ContactLaw, sense, axial=0.0) -> NodalContact:
    """Quasi-static contact forces (paper §3.1) and their exact Jacobian (eq. 7).

    ``F_cns = -f n``, ``F_cts = -sense mu_s f t``, ``T_cts = -sense mu_s f R_e``,
    ``F_z = -axial mu_s f`` with ``f`` the normal force of :func:`normal_force_magnitude` (eq. 2
    without its off-contact offset), ``n = (u, v)/r``, ``t = (-v, u)/r``; ``sense`` = sign of
    the rotary speed (0: no friction, the static case) or, with an axial motion, the components
    ``(sense, axial) = (c_t, c_a)`` of the unit sliding direction (:func:`friction_direction`).

    Parameters
    ----------
    u, v : (m,) lateral displacements [m]; j0, R_e : (m,) clearance and outer radius [m];
    mu_s : (m,) static friction coefficient; law : ContactLaw; sense : -1, 0, +1 or (m,) c_t;
    axial : 0 or (m,) c_a.
    """
    r = np.hypot(u, v)
    r_safe = np.where(r > 0.0, r, 1.0)
    f, df = normal_force_magnitude(r, j0, law)
    nx = np.where(r > 0.0, u / r_safe, 0.0)
    ny = np.where(r > 0.0, v / r_safe, 0.0)
    g = np.where(r > 0.0, f / r_safe, 0.0)  # f / r
    dg = np.where(r > 0.0, (df - g) / r_safe, 0.0)  # d(f/r)/dr
    m = sense * mu_s
    # F = -g (u, v) - m g (-v, u)
    Fx = -g * u + m * g * v
    Fy = -g * v - m * g * u
    T = -m * f * R_e
    J = np.empty(u.shape + (3, 2))
    # d(g)/du = dg nx, d(g)/dv = dg ny
    J[..., 0, 0] = -(dg * nx * u + g) + m * dg * nx * v
    J[..., 0, 1] = -dg * ny * u + m * (dg * ny * v + g)
    J[..., 1, 0] = -dg * nx * v - m * (dg * nx * u + g)
    J[..., 1, 1] = -(dg * ny * v + g) - m * dg * ny * u
    J[..., 2, 0] = -m * df * nx * R_e
    J[..., 2, 1] = -m * df * ny * R_e
    a = axial * mu_s
    J_z = np.stack([-a * df * nx, -a * df * ny], axis=-1)
    return NodalContact(F=np.stack([Fx, Fy], axis=-1), T=T, J=J, f=f, r=r, F_z=-a * f, J_z=J_z)


def contact_law(case) -> ContactLaw:
    """The wall contact law of a case (``case.contact``: k_c, lambda_k, c_c, lambda_c, v_r)."""
    c = case.contact
    return ContactLaw(k_c=c.k_c, lam_k=c.lambda_k, c_c=c.c_c, lam_c=c.lambda_c, v_r=c.v_r)


def mu_and_slope(v, mu_s, mu_d, v_r):
    """Eq. (4) ``mu(v)`` [-] and its slope ``d mu / d v`` [s/m], elementwise, safe for no friction.

    As :func:`mu` with ``mu_d`` clipped to ``mu_s`` (``xi = 0``: no weakening) and ``mu = 0``
    where ``mu_s``, ``mu_d`` or ``v_r`` is not positive (the transient cores' convention). With
    ``a = 1 + b |v|``, ``b = (1 - xi) / (2 v_r mu_d)``:

    .. math::

        \\frac{d\\mu}{dv} = \\frac{1}{2 v_r}\\Big[\\frac{1-\\xi}{a} + \\frac{1+\\xi}{a^2}
            - b|v|\\Big(\\frac{1-\\xi}{a^2} + \\frac{2(1+\\xi)}{a^3}\\Big)\\Big],

    ``1/v_r`` at ``v = 0``, negative beyond the peak of ``mu`` (velocity weakening) and ``O(1/v^2)``
    as ``|v| -> inf``.
    """
    v = np.asarray(v, float)
    mu_s = np.broadcast_to(np.asarray(mu_s, float), v.shape)
    mu_d = np.minimum(np.broadcast_to(np.asarray(mu_d, float), v.shape), mu_s)
    v_r = np.broadcast_to(np.asarray(v_r, float), v.shape)
    ok = (mu_s > 0) & (mu_d > 0) & (v_r > 0)
    s = np.where(ok, mu_s, 1.0)
    d = np.where(ok, mu_d, 1.0)
    vr = np.where(ok, v_r, 1.0)
    xi = np.sqrt(1.0 - d / s)
    b = (1.0 - xi) / (2.0 * vr * d)
    av = np.abs(v)
    a = 1.0 + b * av
    m = v / (2.0 * vr) * ((1.0 - xi) / a + (1.0 + xi) / (a * a))
    dm = ((1.0 - xi) / a + (1.0 + xi) / a**2 - b * av * ((1.0 - xi) / a**2 + 2.0 * (1.0 + xi) / a**3)) / (2.0 * vr)
    return np.where(ok, m, 0.0), np.where(ok, dm, 0.0)


@dataclass(frozen=True)
class WallTangent:
    """Consistent linearisation of the transient wall law (eqs. 2-4 as the FMU cores integrate
    them) at the nodes ``(m,)``, about the static positions ``(u, v)`` with the string turning at
    ``Omega`` (:func:`transient_wall_tangent`).

    ``K (m, 3, 3)`` = ``-d(F_x, F_y, T_z)/d(u, v, theta_z)`` [N/m, N, N m/m] (the theta_z column
    is zero), ``C (m, 3, 3)`` = ``-d(F_x, F_y, T_z)/d(u_dot, v_dot, theta_z_dot)`` [N s/m ...];
    ``N (m,)`` the normal force ``K_c(G) G`` [N], ``mu``, ``dmu`` (m,) the friction coefficient
    and its slope at the sliding speed ``v_g = Omega R_e`` [-], [s/m].
    """

    K: np.ndarray
    C: np.ndarray
    N: np.ndarray
    mu: np.ndarray
    dmu: np.ndarray


def transient_wall_tangent(u, v, j0, R_e, mu_s, mu_d, law: ContactLaw, Omega: float) -> WallTangent:
    """Jacobian of the transient wall forces about ``(u, v)`` at rest in the frame turning at ``Omega``.

    The transient law (``fmu/validation/reference.py`` ``wall_forces``, the C cores): with
    ``r = |(u, v)|``, ``n = (u, v)/r``, ``t = (-n_y, n_x)``, ``G = r - j0``, ``G_dot = n . x_dot``,

    .. math::

        N = K_c(G) G + C_c(G) \\dot G, \\qquad
        v_g = t \\cdot \\dot x + (\\Omega + \\dot\\theta_z) R_e, \\qquad
        F = -N (n + \\mu(v_g) t), \\qquad T_z = -\\mu(v_g) N R_e.

    About ``x_dot = 0``, ``theta_z_dot = 0`` (rigid rotation: ``v_g = Omega R_e``), with
    ``k_n = dN/dG = K_c + K_c' G``, ``c_n = C_c(G)``, ``mu' = dmu/dv`` at ``v_g``, and
    ``dn = t t^T dx / r``, ``dt = -n t^T dx / r``:

    .. math::

        K_{xx} = k_n (n + \\mu t) n^T + \\frac{N}{r}(t t^T - \\mu\\, n t^T), \\qquad
        K_{Tx} = \\mu R_e k_n n^T,

        C_{xx} = c_n (n + \\mu t) n^T + N \\mu' t t^T, \\quad C_{x\\theta} = N \\mu' R_e t, \\quad
        C_{Tx} = R_e (\\mu c_n n^T + N \\mu' t^T), \\quad C_{T\\theta} = N \\mu' R_e^2.

    The friction terms are the circulatory stiffness ``mu k_n t n^T - mu (N/r) n t^T`` (not
    symmetric: friction-induced whirl) and the damping ``N mu'`` along the wall and in torsion,
    negative for a velocity-weakening law (``mu' < 0`` beyond the peak of eq. 4). Without
    friction and contact damping it is the ``"tangent"`` K_b of ``model.linearize`` with ``N``
    in place of the shifted ``f`` (they differ by ``k_c / (pi^2 lam_k)``, 0.0145 N at k_c = 1e9 N/m).

    Parameters
    ----------
    u, v, j0, R_e, mu_s, mu_d : (m,) static displacements [m], clearance [m], contact radius [m],
        friction coefficients [-]; law : ContactLaw (k_c, lam_k, c_c, lam_c, v_r);
    Omega : rotary speed [rad/s].
    """
    u, v = np.asarray(u, float), np.asarray(v, float)
    R_e = np.asarray(R_e, float)
    r = np.maximum(np.hypot(u, v), 1e-15)  # the cores' guard
    n = np.stack([u / r, v / r], axis=-1)
    t = np.stack([-n[:, 1], n[:, 0]], axis=-1)
    G = r - np.asarray(j0, float)
    Kc = K_c(G, law.k_c, law.lam_k)
    N = Kc * G
    kn = Kc + dK_c(G, law.k_c, law.lam_k) * G
    cn = C_c(G, law.c_c, law.lam_c)
    m, dm = mu_and_slope(Omega * R_e, mu_s, mu_d, law.v_r)
    outer = lambda a, b: a[:, :, None] * b[:, None, :]  # noqa: E731
    nm = n + m[:, None] * t
    K = np.zeros(u.shape + (3, 3))
    K[:, :2, :2] = kn[:, None, None] * outer(nm, n) + (N / r)[:, None, None] * (outer(t, t) - m[:, None, None] * outer(n, t))
    K[:, 2, :2] = (m * R_e * kn)[:, None] * n
    C = np.zeros(u.shape + (3, 3))
    Nd = N * dm
    C[:, :2, :2] = cn[:, None, None] * outer(nm, n) + Nd[:, None, None] * outer(t, t)
    C[:, :2, 2] = (Nd * R_e)[:, None] * t
    C[:, 2, :2] = R_e[:, None] * ((m * cn)[:, None] * n + Nd[:, None] * t)
    C[:, 2, 2] = Nd * R_e**2
    return WallTangent(K=K, C=C, N=N, mu=m, dmu=dm)
