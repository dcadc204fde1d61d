"""A small lumped drillstring written directly as a :class:`ReducedModel` (no FE chain).

``n_nodes`` point masses hang below a held top (node 0 of the chain is attached to the top drive)
with lateral (u, v), axial (w) and torsional (theta_z) chain springs; the full basis of the
undamped modes (M-orthonormal) is used, so the "reduction" is exact.  Used to test the FMU core,
the FMI layers and the integrator independently of the FE model, and as a documented vertical-well
stick-slip case (a long torsional pendulum with a velocity-weakening bit).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.linalg as sla

from ..reduced import ReducedModel
from .reference import default_params, equilibrium_bias


def lumped_matrices(n_nodes: int, m_node: float, J_node: float, k_lat: float, k_ax: float, k_t: float):
    """Full-order ``(M, K, ids)`` of the chain; dofs per node (u, v, w, theta_z), node-major.

    Each spring type joins consecutive nodes and node 0 to the held top.
    """
    nd = 4 * n_nodes
    M = np.zeros((nd, nd))
    K = np.zeros((nd, nd))
    kk = (k_lat, k_lat, k_ax, k_t)
    for i in range(n_nodes):
        for a in range(4):
            M[4 * i + a, 4 * i + a] = J_node if a == 3 else m_node
            if i == 0:  # spring to the held top
                K[a, a] += kk[a]
            if i + 1 < n_nodes:
                p, q = 4 * i + a, 4 * (i + 1) + a
                K[p, p] += kk[a]
                K[q, q] += kk[a]
                K[p, q] -= kk[a]
                K[q, p] -= kk[a]
    return M, K


def lumped_string(n_nodes: int = 5, m_node: float = 200.0, J_node: float = 2.0, k_lat: float = 2e5,
                  k_ax: float = 5e7, k_t: float = 2e3, j0: float = 0.02, k_c: float = 1e7, lam_k: float = 1e7,
                  c_c: float = 500.0, lam_c: float = 1e7, mu_s: float = 0.3, mu_d: float = 0.2, v_r: float = 0.01,
                  R_e: float = 0.08, contact_nodes: tuple[int, ...] = (2,), N_static: float = 2e3,
                  Omega0: float = 6.0, WOB_s: float = 5e4, R_b: float = 0.1, k_bit: float = 1e8, c_bit: float = 1e5,
                  c_M: float = 0.05, c_K: float = 1e-4, gyro: float = 1.0, m_fluid: float = 0.0,
                  n_out: int = 2) -> ReducedModel:
    """Build the lumped ReducedModel (SI units).

    Parameters
    ----------
    n_nodes : int
        Number of masses; the bit is the last.
    m_node, J_node : float
        Mass [kg] and polar inertia [kg m^2] per node.
    k_lat, k_ax, k_t : float
        Chain stiffness, lateral and axial [N/m], torsional [N m/rad].
    j0, k_c, lam_k, c_c, lam_c, mu_s, mu_d, v_r, R_e : float
        Wall clearance and contact/friction law of eqs. (2)-(4) at every node.
    contact_nodes : tuple of int
        Nodes pressed on the wall in the reference state with normal force ``N_static`` [N]
        (the others sit at 0.3 j0 from the centre).
    Omega0 : float
        Reference speed [rad/s]; q = 0 is an equilibrium at Omega0 with the default parameters.
    WOB_s, R_b, k_bit, c_bit : float
        Static WOB [N], bit radius [m], axial bit-rock stiffness [N/m] and damping [N s/m].
    c_M, c_K : float
        Rayleigh damping ``C = c_M M + c_K K``.
    gyro : float
        Skew u-v coupling per node [kg] (Omega-coefficient of C).
    m_fluid : float
        Fluid added mass per node [kg]: ``K_fe = -m_fluid/4 I`` on (u, v) (notes §2 with gamma = 0).
    """
    M, K = lumped_matrices(n_nodes, m_node, J_node, k_lat, k_ax, k_t)
    nd = 4 * n_nodes
    lam, T = sla.eigh(K, M)
    T = T / np.sqrt(np.einsum("ij,ij->j", T, M @ T))
    G = np.zeros((nd, nd))
    Kfe = np.zeros((nd, nd))
    for i in range(n_nodes):
        G[4 * i, 4 * i + 1] = -gyro
        G[4 * i + 1, 4 * i] = gyro
        Kfe[4 * i, 4 * i] = Kfe[4 * i + 1, 4 * i + 1] = -m_fluid / 4
    C = c_M * M + c_K * K
    one_theta = np.zeros(nd)
    one_theta[3::4] = 1.0
    nc = n_nodes
    P_c = np.stack([T[[4 * j, 4 * j + 1, 4 * j + 3]] for j in range(nc)])
    c_static = np.zeros((nc, 3))
    c_static[:, 0] = 0.3 * j0
    for j in contact_nodes:
        c_static[j, 0] = j0 + N_static / k_c
    b = 4 * (n_nodes - 1)
    P_bit = T[[b, b + 1, b + 2, b + 3]]
    bit_static = np.array([c_static[-1, 0], 0.0, 0.0, 0.0])
    # reactions of the held top: T_td = (K delta)_top = -k_t theta_z(node 0), hook = k_ax w(node 0)
    T_row = -k_t * T[3]
    H_row = k_ax * T[2]
    c_ax = float(np.linalg.inv(K)[b + 2, b + 2])
    ones = np.ones(nc)
    TOB_s = WOB_s * R_b * 0.5
    rm = ReducedModel(
        m=np.eye(nd), c0=T.T @ C @ T, g=T.T @ G @ T, k0=np.diag(lam), k2=T.T @ Kfe @ T,
        r_theta=T.T @ M @ one_theta, f_bias=np.zeros(nd), T_row=T_row, H_row=H_row,
        P_bit=P_bit, bit_static=bit_static, P_c=P_c, c_static=c_static,
        j0=j0 * ones, R_e=R_e * ones, k_c=k_c * ones, lam_k=lam_k * ones, c_c=c_c * ones, lam_c=lam_c * ones,
        mu_s=mu_s * ones, mu_d=mu_d * ones, v_r=v_r * ones,
        out_idx=np.linspace(0, nc - 1, n_out).round().astype(int) if n_out else np.zeros(0, int),
        Omega0=Omega0, T_s=TOB_s + len(contact_nodes) * mu_d * N_static * R_e, H_s=n_nodes * m_node * 9.81 - WOB_s,
        WOB_s=WOB_s, TOB_s=TOB_s, R_b=R_b, k_bit=k_bit, c_bit=c_bit, c_ax=c_ax,
        q_ref=1e-6 * np.sqrt(n_nodes * m_node), name=f"lumped-{n_nodes}", cand_nodes=np.arange(nc),
        info={"omega": np.sqrt(np.maximum(lam, 0)), "T": T, "M": M, "K": K, "C": C, "G": G, "K_fe": Kfe},
    )
    # q = 0 is an equilibrium at Omega0 with the default parameters

    return replace(rm, f_bias=equilibrium_bias(rm, default_params(rm)))
