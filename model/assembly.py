"""Sparse assembly of the element matrices in nodal frames, boundary conditions by condensation.

Global dofs are ``dof(i, name) = 6*i + k`` (``name = DOF[k]``, ``model.mesh``), in the NODAL frame of node
``i`` (the frame of element ``i-1``; node 0 uses element 0's frame, see docs/architecture.md).
Element ``e`` joins nodes ``e`` and ``e+1``; its dofs in its own frame are ``T_e`` times the
nodal dofs, ``T_e = blockdiag(R_a, R_a, R_b, R_b)`` with ``R_a = frames[e] @ node_frames[e].T``
and ``R_b = frames[e] @ node_frames[e+1].T`` (the identity for the standard node frames). The
global matrix is ``sum_e P_e^T T_e^T A_e T_e P_e``, built for all elements at once in
block-sparse (6x6 node blocks) form and converted to CSR once.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from drillstring.model import elements as el
from drillstring.model.mesh import DOF, N_DOF_NODE, Mesh, dof, dofs


#: Readings of the nodal rotation dofs at a bend (docs/outputs.md, "Torque along the bend").
ROTATION_READINGS = ("bend", "paper")


def rotation_triads(mesh: Mesh, reading: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """Nodal-to-element maps ``(Q_a, Q_b)`` ``(n_el, 3, 3)`` of the ROTATION (and moment) triads.

    ``"paper"``: a nodal rotation is a global vector, so it is rotated like a translation,
    ``Q = R = frames[e] @ node_frames.T``; at a bend of angle beta the twist ``theta_z`` of one
    element is seen by the next as ``theta_z cos(beta)`` plus a bending rotation
    ``theta_z sin(beta)``, and the torque partly turns into bending moment (paper §5, Fig. 14).
    ``"bend"``: the rotation vector is carried through the bend by the same minimal rotation
    (parallel transport) that builds the frames, so its nodal components ARE its components in
    the next element frame, ``Q = I``: the twist about the string axis stays twist and the torque
    follows the bend, ``dT/ds = -m_t`` (the Kirchhoff-rod result for an isotropic section). The
    translations are always global vectors (``R``), so the axial force still turns at a bend.
    """
    if reading not in ROTATION_READINGS:
        raise ValueError(f"rotation reading: got {reading!r}; expected one of {', '.join(ROTATION_READINGS)}")
    if reading == "bend":
        eye = np.broadcast_to(np.eye(3), (mesh.n_el, 3, 3))
        return eye, eye
    Ra = mesh.frames @ np.transpose(mesh.node_frames[:-1], (0, 2, 1))
    Rb = mesh.frames @ np.transpose(mesh.node_frames[1:], (0, 2, 1))
    return Ra, Rb


@lru_cache(maxsize=4)
def _element_rotations_cached(mesh: Mesh, reading: str) -> np.ndarray:
    T = element_rotations(mesh, reading)
    T.flags.writeable = False
    return T


def element_rotations(mesh: Mesh, reading: str = "paper") -> np.ndarray:
    """Nodal-to-element rotations ``T_e`` ``(n_el, 12, 12)``: element dofs = ``T_e`` @ nodal dofs.

    ``T_e = blockdiag(R_a, Q_a, R_b, Q_b)``: translations by the frame rotations ``R``, rotations
    by :func:`rotation_triads` of ``reading`` (``"paper"``: ``Q = R``).
    """
    Ra = mesh.frames @ np.transpose(mesh.node_frames[:-1], (0, 2, 1))
    Rb = mesh.frames @ np.transpose(mesh.node_frames[1:], (0, 2, 1))
    Qa, Qb = rotation_triads(mesh, reading)
    T = np.zeros((mesh.n_el, 12, 12))
    for k, R in enumerate((Ra, Qa, Rb, Qb)):
        T[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3] = R
    return T


@lru_cache(maxsize=8)
def _block_pattern(n_nodes: int):
    """Block-tridiagonal (6x6 blocks) BSR structure of a chain of nodes.

    Row ``i`` holds the blocks of columns ``i-1, i, i+1`` (those that exist). Returns
    ``indices``, ``indptr`` and the positions of the diagonal, upper and lower blocks.
    """
    counts = np.full(n_nodes, 3)
    counts[[0, -1]] = 2
    indptr = np.r_[0, np.cumsum(counts)].astype(np.int32)
    i = np.arange(n_nodes)
    diag = indptr[:-1] + (i > 0)
    upper, lower = diag[:-1] + 1, indptr[1:-1]  # blocks (e, e+1) and (e+1, e)
    indices = np.empty(indptr[-1], dtype=np.int32)
    indices[diag], indices[upper], indices[lower] = i, i[1:], i[:-1]
    out = (indices, indptr, diag, upper, lower)
    for arr in out:
        arr.flags.writeable = False
    return out


def _assemble(T: np.ndarray, blocks: np.ndarray) -> sp.csr_matrix:
    """Rotate to nodal frames and sum the element blocks (block-tridiagonal BSR -> CSR)."""
    glob = np.transpose(T, (0, 2, 1)) @ blocks @ T
    n_nodes = blocks.shape[0] + 1
    indices, indptr, diag, upper, lower = _block_pattern(n_nodes)
    data = np.zeros((indptr[-1], N_DOF_NODE, N_DOF_NODE))
    data[diag[:-1]] += glob[:, :6, :6]
    data[diag[1:]] += glob[:, 6:, 6:]
    data[upper] = glob[:, :6, 6:]
    data[lower] = glob[:, 6:, :6]
    n = N_DOF_NODE * n_nodes
    return sp.bsr_matrix((data, indices.copy(), indptr.copy()), shape=(n, n)).tocsr()


def assemble(mesh: Mesh, blocks: np.ndarray, reading: str = "paper") -> sp.csr_matrix:
    """Assemble element blocks (element frames) into a global CSR matrix in nodal frames.

    ``A = sum_e P_e^T T_e^T A_e T_e P_e`` (``P_e`` picks the dofs ``6e .. 6e+11``), summed for
    all elements at once: element ``e`` adds its four 6x6 blocks to the node blocks
    ``(e, e), (e, e+1), (e+1, e), (e+1, e+1)`` of a block-tridiagonal BSR matrix, converted to
    CSR once (the block form of COO -> CSR; no loop over elements).

    Parameters
    ----------
    mesh : Mesh
        Provides ``frames``, ``node_frames`` and the sizes.
    blocks : (n_el, 12, 12) array
        Element matrices in the element frames (any of ``model.elements``).
    reading : "paper" or "bend"
        How nodal rotations enter the element (:func:`rotation_triads`).

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n_dofs, n_dofs)

    Raises
    ------
    ValueError
        If ``blocks`` does not have shape ``(n_el, 12, 12)``.
    """
    blocks = np.asarray(blocks, dtype=float)
    if blocks.shape != (mesh.n_el, 12, 12):
        raise ValueError(f"blocks: got shape {blocks.shape}; expected {(mesh.n_el, 12, 12)}")
    return _assemble(_element_rotations_cached(mesh, reading), blocks)


@dataclass(frozen=True, eq=False)
class Matrices:
    """Global matrices (scipy.sparse CSR, ``n_dofs x n_dofs``, nodal frames, SI units).

    Attributes
    ----------
    M_a : structural mass (translation + rotary inertia) [kg, kg m, kg m^2]
    K_a : elastic stiffness [N/m, N, N m]
    G : skew gyroscopic matrix ``C_ac^T - C_ac``; the velocity term is ``Omega G`` [kg m^2]
    M_fi : inner-fluid mass (lateral) [kg]
    M_fe : outer-fluid mass ``X_M``
    C_fe : outer-fluid damping ``X_C + gamma X_M``; enters as ``Omega C_fe``
    K_fe : outer-fluid stiffness ``(gamma/2) X_C - X_M/4``; enters as ``Omega^2 K_fe``
    """

    M_a: sp.csr_matrix
    K_a: sp.csr_matrix
    G: sp.csr_matrix
    M_fi: sp.csr_matrix
    M_fe: sp.csr_matrix
    C_fe: sp.csr_matrix
    K_fe: sp.csr_matrix

    @property
    def n_dofs(self) -> int:
        return int(self.M_a.shape[0])


def assemble_model(mesh: Mesh) -> Matrices:
    """Element matrices of the whole string, assembled once (see ``Matrices``).

    Per element: ``m_i = rho_f_in pi r_in^2``, ``m_a = added_mass(rho_f_out, r_out, r_hole)``,
    ``gamma = fluid_gamma(f_f, r_out, r_hole)``; ``C_fe^e = X_C + gamma X_M`` and
    ``K_fe^e = (gamma/2) X_C - X_M/4`` are formed per element before assembling, so they vanish
    where there is no fluid. The fluid matrices use the element's Timoshenko interpolation.

    Raises
    ------
    ValueError
        On non-physical element data (naming the field, value and expected range).
    """
    l, ro, ri = mesh.length, mesh.r_out, mesh.r_in
    phi = el.shear_parameter(l, ro, ri, mesh.E, mesh.nu)
    rho_fi = np.asarray(mesh.rho_f_in, dtype=float)
    if not (np.isfinite(rho_fi) & (rho_fi >= 0)).all():
        i = int(np.flatnonzero(~(np.isfinite(rho_fi) & (rho_fi >= 0)))[0])
        raise ValueError(f"rho_f_in: got {float(rho_fi[i])!r} (element {i}); expected a density >= 0 kg/m^3")
    m_i = np.pi * ri**2 * rho_fi
    m_a = el.added_mass(mesh.rho_f_out, ro, mesh.r_hole)
    gamma = el.fluid_gamma(mesh.f_f, ro, mesh.r_hole)
    XM = el.fluid_xm(l, m_a, phi)
    XC = el.fluid_xc(l, m_a, phi)
    g = gamma[:, None, None]
    T = element_rotations(mesh)
    return Matrices(
        M_a=_assemble(T, el.mass(l, ro, ri, mesh.rho, mesh.E, mesh.nu)),
        K_a=_assemble(T, el.stiffness(l, ro, ri, mesh.E, mesh.nu)),
        G=_assemble(T, el.gyroscopic(l, ro, ri, mesh.rho, mesh.E, mesh.nu)),
        M_fi=_assemble(T, el.inner_fluid_mass(l, m_i, phi)),
        M_fe=_assemble(T, XM),
        C_fe=_assemble(T, XC + g * XM),
        K_fe=_assemble(T, 0.5 * g * XC - 0.25 * XM),
    )


def geometric_stiffness(mesh: Mesh, axial_force, torque, reading: str = "paper") -> sp.csr_matrix:
    """``K_GF + K_GT`` from element axial forces (tension positive) [N] and torques [N m].

    Parameters
    ----------
    mesh : Mesh
    axial_force, torque : (n_el,) arrays
    reading : "paper" or "bend", how nodal rotations enter the element (:func:`rotation_triads`)

    Raises
    ------
    ValueError
        If an array does not have shape ``(n_el,)`` or is not finite.
    """
    F = np.asarray(axial_force, dtype=float)
    T = np.asarray(torque, dtype=float)
    for name, a in (("axial_force", F), ("torque", T)):
        if a.shape != (mesh.n_el,):
            raise ValueError(f"{name}: got shape {a.shape}; expected ({mesh.n_el},)")
    return assemble(mesh, el.geometric_axial(mesh.length, F) + el.geometric_torque(mesh.length, T), reading)


def elastic_stiffness(mesh: Mesh, reading: str = "paper") -> sp.csr_matrix:
    """``K_a`` assembled with the rotation ``reading`` (``"paper"``: ``Matrices.K_a``)."""
    return _assemble(element_rotations(mesh, reading), el.stiffness(mesh.length, mesh.r_out, mesh.r_in, mesh.E, mesh.nu))


@dataclass(frozen=True, eq=False)
class Dofs:
    """Partition of the global dofs: ``free`` and ``fixed`` sorted int arrays."""

    free: np.ndarray
    fixed: np.ndarray


def dofs_from_held(n_nodes: int, top: Sequence[str] = (), bottom: Sequence[str] = ()) -> Dofs:
    """Dofs held at the string top (node 0) and bottom (node ``n_nodes - 1``).

    Parameters
    ----------
    n_nodes : number of nodes (>= 2)
    top, bottom : names from ``model.mesh.DOF`` held (fixed) at node 0 and node n-1

    Raises
    ------
    ValueError
        On an unknown dof name or ``n_nodes < 2``.
    """
    if int(n_nodes) < 2:
        raise ValueError(f"n_nodes: got {n_nodes!r}; expected an integer >= 2")
    fixed = []
    for where, node, names in (("top", 0, top), ("bottom", int(n_nodes) - 1, bottom)):
        for name in names:
            if name not in DOF:
                raise ValueError(f"{where}: got {name!r}; expected one of {', '.join(DOF)}")
            fixed.append(dof(node, name))
    fixed = np.unique(np.asarray(fixed, dtype=int))
    free = np.setdiff1d(np.arange(N_DOF_NODE * int(n_nodes)), fixed)
    return Dofs(free=free, fixed=fixed)


def restrict(A, free) -> sp.csr_matrix:
    """The ``free x free`` block ``A[free][:, free]`` of a global sparse matrix (condensation of the
    held dofs); ``free``: (n_free,) int global dof indices (e.g. ``Dofs.free``)."""
    A = sp.csr_matrix(A)
    return A[free][:, free].tocsr()


def free_index(n_dofs: int, free) -> np.ndarray:
    """Position of each global dof in ``free`` ``(n_dofs,)`` int: ``pos[free[j]] = j``, -1 at held dofs."""
    free = np.asarray(free, dtype=int)
    pos = -np.ones(int(n_dofs), int)
    pos[free] = np.arange(free.size)
    return pos


def dof_selector(n_dofs: int, free, nodes, names: Sequence[str]) -> sp.csr_matrix:
    """Sparse 0/1 selector ``(len(nodes) len(names), n_free)`` of the dofs ``names`` at ``nodes`` on
    the free dofs: row ``j len(names) + k`` picks ``dof(nodes[j], names[k])`` (a zero row where that
    dof is held)."""
    pos = free_index(n_dofs, free)
    p = pos[dofs(nodes, names)].ravel()
    rows = np.flatnonzero(p >= 0)
    return sp.csr_matrix((np.ones(rows.size), (rows, p[rows])), shape=(p.size, len(free)))
