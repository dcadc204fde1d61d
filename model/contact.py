"""Radial elastic stops and smoothed Coulomb friction (paper §2.2, eqs. 2-4; notes §3).

All functions are vectorised over contact nodes. Quantities are in the nodal frame of each node:
``u, v`` the lateral displacements (m), ``r = sqrt(u^2 + v^2)``, ``G = r - j0`` the penetration.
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


def normal_force_magnitude(r, j0, law: ContactLaw):
    """Return ``f = K_c(G) G`` and ``df/dr`` for ``G = r - j0`` [N], [N/m]."""
    G = r - j0
    kc = K_c(G, law.k_c, law.lam_k)
    return kc * G, kc + dK_c(G, law.k_c, law.lam_k) * G


@dataclass(frozen=True)
class NodalContact:
    """Static contact forces at the contact nodes, in their nodal frames.

    ``F (m, 2)`` lateral force (normal + friction) on the string [N], ``T (m,)`` friction torque
    about the string axis [N m], ``J (m, 3, 2)`` derivatives of (F_x, F_y, T) with respect to
    (u, v), ``f (m,)`` normal force ``K_c(G) G`` (positive in contact) [N], ``r (m,)`` [m],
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

    ``F_cns = -K_c(G) G n``, ``F_cts = -sense mu_s K_c(G) G t``, ``T_cts = -sense mu_s K_c(G) G R_e``,
    ``F_z = -axial mu_s K_c(G) G`` with ``n = (u, v)/r``, ``t = (-v, u)/r``; ``sense`` = sign of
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
