"""Python reference of the reduced equations integrated by the C core (same laws, docs/fmu.md).

Used to check the FMU's integrator against ``scipy.integrate.solve_ivp`` and in the benchmark.
State ``y = (q (n), qd (n), Omega)``:

.. math::

    m \\ddot q + (s_d c_0 + \\Omega g)\\dot q + (k_0 + \\Omega^2 k_2) q + r_\\theta \\dot\\Omega
        = f_{bias} + \\sum_j P_j^T F_j + P_{bit}^T F_{bit}, \\qquad
    \\dot\\Omega = \\varphi(q, \\Omega)

with the wall law of eqs. (2)-(4) at each candidate and the bit-rock law of docs/fmu.md.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from drillstring.model.contact import mu_and_slope

from ..export import defaults_of
from ..reduced import ReducedModel
from ..variables import variable_table

BIT_EPS = 1e-7


@dataclass(frozen=True)
class Params:
    """Parameters and inputs of the FMU (names and defaults of the variable table)."""

    omega_td_set: float = 0.0
    torque_motor: float = 0.0
    wob_set: float = 0.0
    drive_mode: int = 0
    tau_td: float = 0.05
    J_td: float = 1000.0
    mu_scale: float = 1.0
    damping_scale: float = 1.0
    contact_damping_scale: float = 1.0
    bit_law: int = 0
    mu_bs: float = 0.8
    mu_bd: float = 0.5
    v_rb: float = 0.005
    cut_eps: float = 60e6
    cut_zeta: float = 0.6
    cut_mu_gamma: float = 0.6
    rop: float = 0.005
    omega_reg: float = 0.05
    k_bit: float = 1e8
    c_bit: float = 1e5


def default_params(rm: ReducedModel, **changes) -> Params:
    """The FMU's start values for ``rm`` (variable table), with ``changes`` applied."""

    starts = {v.name: v.start for v in variable_table(rm.n, rm.n_out, defaults_of(rm)) if v.start is not None}
    kw = {k: starts[k] for k in Params.__dataclass_fields__ if k in starts}
    return replace(Params(**kw), **changes)


def mu_law(v, mu_s, mu_d, v_r):
    """Eq. (4): regularised Coulomb coefficient, odd in v, peak mu_s, limit mu_d; ``mu_d`` clipped
    to ``mu_s`` and 0 without friction, as in the C cores (:func:`drillstring.model.contact.mu_and_slope`)."""
    v, mu_s, mu_d, v_r = np.broadcast_arrays(*(np.asarray(x, float) for x in (v, mu_s, mu_d, v_r)))
    return mu_and_slope(v, mu_s, mu_d, v_r)[0]


def reg_step(c, lam, G):
    """``c/2 [(2/pi) arctan(pi lam G) + 1]`` (K_c, C_c of eq. 2)."""
    return 0.5 * c * ((2 / np.pi) * np.arctan(np.pi * lam * G) + 1)


def wall_forces(rm: ReducedModel, p: Params, y3, yd3, Om):
    """Local wall forces ``(nc, 3)`` = (F_x, F_y, T_z) and normal forces N (nc,), gaps G (nc,)."""
    u = rm.c_static[:, 0] + y3[:, 0]
    v = rm.c_static[:, 1] + y3[:, 1]
    ud, vd, thd = yd3[:, 0], yd3[:, 1], yd3[:, 2]
    r = np.maximum(np.hypot(u, v), 1e-15)
    nx, ny = u / r, v / r
    G = r - rm.j0
    Gd = (u * ud + v * vd) / r
    N = reg_step(rm.k_c, rm.lam_k, G) * G + reg_step(p.contact_damping_scale * rm.c_c, rm.lam_c, G) * Gd
    vg = (u * vd - v * ud) / r + (Om + thd) * rm.R_e
    mu = mu_law(vg, p.mu_scale * rm.mu_s, p.mu_scale * rm.mu_d, rm.v_r)
    F = np.stack([-N * nx + mu * N * ny, -N * ny - mu * N * nx, -mu * N * rm.R_e], axis=1)
    return F, N, G


def bit_forces(rm: ReducedModel, p: Params, w, wd, om_bit):
    """(WOB, TOB) of the bit-rock law (docs/fmu.md)."""
    k, c = p.k_bit, p.contact_damping_scale * p.c_bit
    if k <= 0:
        return 0.0, 0.0
    w_rock = rm.bit_static[2] - rm.WOB_s / k - (p.wob_set - rm.WOB_s) * (rm.c_ax + 1 / k)
    pen = w - w_rock
    F = k * 0.5 * (pen + np.sqrt(pen**2 + BIT_EPS**2)) + c * wd * 0.5 * (1 + pen / np.sqrt(pen**2 + BIT_EPS**2))
    F = max(F, 0.0)
    Rb = rm.R_b
    if p.bit_law == 1:
        dmax = F / (Rb * p.cut_zeta * p.cut_eps)
        deff = 2 * np.pi * p.rop * dmax / (abs(om_bit) * dmax + 2 * np.pi * p.rop + 1e-300)
        Wc = Rb * p.cut_zeta * p.cut_eps * deff
        T = (0.5 * Rb**2 * p.cut_eps * deff + 0.5 * Rb * p.cut_mu_gamma * (F - Wc)) * om_bit / np.hypot(om_bit, p.omega_reg)
    else:
        T = F * Rb * float(mu_law(om_bit * Rb, p.mu_bs, p.mu_bd, p.v_rb))
    return F, T


def nonlinear_force(rm: ReducedModel, p: Params, q, qd, Om) -> np.ndarray:
    """``f_bias + sum_j P_j^T F_j + P_bit^T F_bit`` (n,)."""
    f = rm.f_bias.copy()
    if rm.nc:
        y3 = rm.P_c @ q
        yd3 = rm.P_c @ qd
        F, _, _ = wall_forces(rm, p, y3, yd3, Om)
        f += np.einsum("jan,ja->n", rm.P_c, F)
    bq, bv = rm.P_bit @ q, rm.P_bit @ qd
    WOB, TOB = bit_forces(rm, p, rm.bit_static[2] + bq[2], bv[2], Om + bv[3])
    f += rm.P_bit[2] * (-WOB) + rm.P_bit[3] * (-TOB)
    return f


def phi(rm: ReducedModel, p: Params, q, Om) -> float:
    """Top-drive equation dOmega/dt."""
    if p.drive_mode == 1:
        return (p.torque_motor - (rm.T_s + rm.T_row @ q)) / p.J_td
    return (p.omega_td_set - Om) / p.tau_td


def rhs(rm: ReducedModel, p: Params):
    """``f(t, y)`` for ``solve_ivp`` with ``y = (q, qd, Omega)``."""
    n = rm.n
    m_inv = np.linalg.inv(rm.m)

    def f(t, y):
        q, qd, Om = y[:n], y[n:2 * n], y[2 * n]
        omd = phi(rm, p, q, Om)
        lin = (p.damping_scale * rm.c0 + Om * rm.g) @ qd + (rm.k0 + Om**2 * rm.k2) @ q
        a = m_inv @ (nonlinear_force(rm, p, q, qd, Om) - lin - rm.r_theta * omd)
        return np.concatenate([qd, a, [omd]])

    return f


def equilibrium_bias(rm: ReducedModel, p: Params) -> np.ndarray:
    """``f_bias`` that makes q = 0 an equilibrium at Omega0 with the laws and parameters ``p``:
    ``-(f_nl(0, 0, Omega0) - f_bias)``."""
    z = np.zeros(rm.n)
    return -(nonlinear_force(rm, p, z, z, rm.Omega0) - rm.f_bias)


def linear_jacobian(rm: ReducedModel, p: Params, q0, Om, eps: float = 1e-7) -> np.ndarray:
    """First-order state matrix ``A (2n, 2n)`` of the reduced equations about (q0, qd = 0) at
    constant speed Omega (central differences of the nonlinear force, step ``eps`` scaled)."""
    n = rm.n
    z = np.zeros(n)
    Kt = np.zeros((n, n))
    Ct = np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        h = eps * (1 + abs(q0[i]))
        e[i] = h
        Kt[:, i] = -(nonlinear_force(rm, p, q0 + e, z, Om) - nonlinear_force(rm, p, q0 - e, z, Om)) / (2 * h)
        Ct[:, i] = -(nonlinear_force(rm, p, q0, e, Om) - nonlinear_force(rm, p, q0, -e, Om)) / (2 * h)
    K = rm.k0 + Om**2 * rm.k2 + Kt
    C = p.damping_scale * rm.c0 + Om * rm.g + Ct
    m_inv = np.linalg.inv(rm.m)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-m_inv @ K, -m_inv @ C]])
