"""Static loads (paper §3.1, F_s): buoyed self-weight, weight on bit, torque on bit.

Vectors are global (``n_dofs``) in nodal frames, dof order of ``model.mesh.DOF``.
"""
from __future__ import annotations

import numpy as np

from .assembly import rotation_triads
from .mesh import Mesh, dof


def element_to_nodal_rotations(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``R_a, R_b (n_el, 3, 3)`` taking nodal-frame vectors of the element's first and
    second node into the element frame (``v_elem = R @ v_nodal``)."""
    R_a = mesh.frames @ np.transpose(mesh.node_frames[:-1], (0, 2, 1))
    R_b = mesh.frames @ np.transpose(mesh.node_frames[1:], (0, 2, 1))
    return R_a, R_b


def buoyed_weight_per_length(mesh: Mesh) -> np.ndarray:
    """Effective (buoyed) linear density ``rho S + rho_fi pi r_in^2 - rho_fo pi r_out^2`` [kg/m]
    per element: steel, plus inner fluid, minus the annulus fluid displaced by the outer area."""
    S = np.pi * (mesh.r_out**2 - mesh.r_in**2)
    return mesh.rho * S + mesh.rho_f_in * np.pi * mesh.r_in**2 - mesh.rho_f_out * np.pi * mesh.r_out**2


def gravity_load(mesh: Mesh, g: float, reading: str = "paper") -> np.ndarray:
    """Consistent nodal loads of the buoyed self-weight, gravity ``g`` along global +Z [N, N m].

    Per element in its frame, with ``q`` the load per length: axial ``q_z l/2`` at each node;
    lateral ``q_x l/2`` and moments ``theta_y: +q_x l^2/12, -q_x l^2/12`` (``u' = theta_y``);
    ``q_y l/2`` and ``theta_x: -q_y l^2/12, +q_y l^2/12`` (``v' = -theta_x``). The moments go to
    the nodal frames by the rotation triads of ``reading`` (``model.assembly.rotation_triads``).
    """
    l = mesh.length
    q = buoyed_weight_per_length(mesh)[:, None] * (mesh.frames @ np.array([0.0, 0.0, g]))  # (n_el, 3)
    f = np.zeros((mesh.n_el, 2, 6))
    f[:, 0, 0:3] = q * l[:, None] / 2
    f[:, 1, 0:3] = q * l[:, None] / 2
    m = l**2 / 12
    f[:, 0, 4], f[:, 1, 4] = q[:, 0] * m, -q[:, 0] * m
    f[:, 0, 3], f[:, 1, 3] = -q[:, 1] * m, q[:, 1] * m
    return _assemble_element_vectors(mesh, f, reading)


def _assemble_element_vectors(mesh: Mesh, f: np.ndarray, reading: str = "paper") -> np.ndarray:
    """Rotate element-frame nodal vectors ``f (n_el, 2, 6)`` to nodal frames and sum them."""
    R_a, R_b = element_to_nodal_rotations(mesh)
    Q_a, Q_b = rotation_triads(mesh, reading)
    out = np.zeros((mesh.n_nodes, 6))
    for node, R, Q in ((0, R_a, Q_a), (1, R_b, Q_b)):
        # nodal = R^T @ element (R orthonormal) for the forces, Q^T for the moments
        fn = np.concatenate(
            [np.einsum("eji,ej->ei", R, f[:, node, 0:3]), np.einsum("eji,ej->ei", Q, f[:, node, 3:6])], axis=1
        )
        np.add.at(out, np.arange(mesh.n_el) + node, fn)
    return out.ravel()


def bit_loads(mesh: Mesh, wob: float, tob: float, sense: float) -> np.ndarray:
    """WOB along the string axis towards the surface (-z) and TOB against the rotation at the bit.

    ``sense`` is the sign of the rotary speed (+1 when it is zero: TOB as given resists a
    positive rotation).
    """
    F = np.zeros(mesh.n_dofs)
    bit = mesh.n_nodes - 1
    F[dof(bit, "w")] = -wob
    F[dof(bit, "theta_z")] = -(sense if sense != 0 else 1.0) * tob
    return F
