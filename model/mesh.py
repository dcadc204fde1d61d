"""Mesh of the drillstring along the well centreline.

Nodes run from the surface (node 0) to the bit (node n-1); element ``e`` joins nodes ``e`` and
``e+1``. See ``docs/architecture.md`` for the frame and dof conventions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Dofs per node, in order. Global dof index of node ``i``, dof ``k`` is ``6*i + k``.
DOF = ("u", "v", "w", "theta_x", "theta_y", "theta_z")
N_DOF_NODE = 6


@dataclass(frozen=True, eq=False)
class Mesh:
    """Nodes, elements, frames and wall data of the string in its well (SI units).

    Node arrays have shape ``(n_nodes,)`` (``xyz`` ``(n_nodes, 3)``, ``node_frames``
    ``(n_nodes, 3, 3)``); element arrays ``(n_el,)`` (``frames`` ``(n_el, 3, 3)``).
    A frame's rows are its unit vectors x, y, z in global coordinates.
    """

    # nodes
    md: np.ndarray  # measured depth [m]
    xyz: np.ndarray  # global position (X north, Y east, Z down) [m]
    node_frames: np.ndarray  # frame of the left element (node 0: element 0)
    clearance: np.ndarray  # radial clearance j0 [m]
    contact_radius: np.ndarray  # outer radius R_e used for the friction torque [m]
    hole_radius: np.ndarray  # wall radius at the node [m]
    mu_s: np.ndarray  # static friction coefficient with the wall [-]
    mu_d: np.ndarray  # dynamic friction coefficient with the wall [-]
    can_contact: np.ndarray  # bool: an elastic stop acts at this node
    # elements
    length: np.ndarray  # [m]
    frames: np.ndarray  # element frames
    r_out: np.ndarray  # outer radius [m]
    r_in: np.ndarray  # inner radius [m]
    rho: np.ndarray  # density [kg/m^3]
    E: np.ndarray  # Young's modulus [Pa]
    nu: np.ndarray  # Poisson's ratio [-]
    r_hole: np.ndarray  # annulus outer radius R_fe [m]
    rho_f_in: np.ndarray  # inner fluid density, 0 where none [kg/m^3]
    rho_f_out: np.ndarray  # annulus fluid density, 0 where none [kg/m^3]
    f_f: np.ndarray  # fluid tangential friction coefficient, 0 where no annulus fluid [-]
    component: np.ndarray  # int index into component_names
    component_names: tuple[str, ...] = ()

    @property
    def n_nodes(self) -> int:
        return int(self.md.shape[0])

    @property
    def n_el(self) -> int:
        return int(self.length.shape[0])

    @property
    def n_dofs(self) -> int:
        return N_DOF_NODE * self.n_nodes

    @property
    def G(self) -> np.ndarray:
        """Shear modulus per element [Pa]."""
        return self.E / (2.0 * (1.0 + self.nu))
