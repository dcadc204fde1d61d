"""Mesh of the drillstring along the well centreline.

Nodes run from the surface (node 0) to the bit (node n-1); element ``e`` joins nodes ``e`` and
``e+1``. See ``docs/architecture.md`` for the frame and dof conventions.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence, get_args

import numpy as np

from drillstring.model.units import CaseError

#: Name of a nodal dof (translations u, v, w [m]; rotations theta_x, theta_y, theta_z [rad]).
DofName = Literal["u", "v", "w", "theta_x", "theta_y", "theta_z"]
#: Dofs per node, in order. Global dof index of node ``i``, dof ``k`` is ``dof(i, DOF[k])``.
DOF: tuple[str, ...] = get_args(DofName)
N_DOF_NODE = len(DOF)


def dof(node, name: str):
    """Global index ``N_DOF_NODE * node + DOF.index(name)`` of dof ``name`` at ``node``.

    ``node`` an int (returns an int) or an int array (returns an array of the same shape).

    Raises
    ------
    ValueError
        On a name not in ``DOF``.
    """
    if name not in DOF:
        raise ValueError(f"dof name: got {name!r}; expected one of {', '.join(DOF)}")
    k = DOF.index(name)
    if np.ndim(node) == 0:
        return N_DOF_NODE * int(node) + k
    return N_DOF_NODE * np.asarray(node, dtype=int) + k


def dofs(nodes, names: Sequence[str]) -> np.ndarray:
    """Global indices ``(len(nodes), len(names))`` of the dofs ``names`` at each of ``nodes`` (the
    vectorised :func:`dof`; row ``j`` belongs to ``nodes[j]``)."""
    nodes = np.asarray(nodes, dtype=int).reshape(-1)
    return np.stack([dof(nodes, n) for n in names], axis=1) if len(names) else np.zeros((nodes.size, 0), int)


def by_node(delta) -> np.ndarray:
    """View of a global dof vector ``(n_dofs,)`` (or ``(n_dofs, m)``) as ``(n_nodes, N_DOF_NODE)``
    (``(n_nodes, N_DOF_NODE, m)``): entry ``[i, k]`` is dof ``DOF[k]`` of node ``i``."""
    d = np.asarray(delta)
    return d.reshape((-1, N_DOF_NODE) + d.shape[1:])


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
    # optional extras (added by build_mesh; None when a Mesh is built by hand)
    tool_joint: np.ndarray | None = None  # (n_el,) bool: element is a tool joint
    blade: np.ndarray | None = None  # (n_nodes,) bool: in-gauge blade node (bit or stabiliser)
    node_section: np.ndarray | None = None  # (n_nodes,) int index into section_names
    element_section: np.ndarray | None = None  # (n_el,) int index into section_names
    section_names: tuple[str, ...] = ()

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


# --------------------------------------------------------------------------- building
def _pieces(case) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Uniform pieces of the string from the top down, and the blade radius at piece boundaries.

    A piece is a stretch of one cross-section between two forced nodes: a tool joint, a body,
    or a body part above/below a blade node. Returns per-piece arrays ``length, r_out, r_in,
    comp, tj, h`` and ``blade_r`` of shape ``(n_pieces + 1,)`` (0 where no blade).
    """
    rows: list[tuple[float, float, float, int, bool, float]] = []
    blade_at: dict[int, float] = {}  # boundary index -> blade radius
    h_default = case.mesh.max_element_length
    for ci in range(len(case.string) - 1, -1, -1):  # top component first
        c = case.string[ci]
        h = c.max_element_length or h_default
        body = (c.outer_diameter / 2, c.inner_diameter / 2, ci, False, h)
        for _ in range(c.count):
            if c.tool_joint is not None:
                tj = c.tool_joint
                rows.append((tj.length, tj.outer_diameter / 2, tj.inner_diameter / 2, ci, True, h))
            off = c.blade_offset
            if off is None:
                rows.append((c.length, *body))
                continue
            if c.length - off > 0:
                rows.append((c.length - off, *body))
            blade_at[len(rows)] = c.blade_diameter / 2
            if off > 0:
                rows.append((off, *body))
    cols = list(zip(*rows))
    names = ("length", "r_out", "r_in", "comp", "tj", "h")
    pieces = {k: np.array(v) for k, v in zip(names, cols)}
    blade_r = np.zeros(len(rows) + 1)
    for b, r in blade_at.items():
        blade_r[b] = r
    return pieces, blade_r


def _frames(xyz: np.ndarray) -> np.ndarray:
    """Element frames by parallel transport along the chords, shape ``(n_el, 3, 3)`` (rows x, y, z).

    ``z_e`` is the unit chord from node e to e+1. The first ``x`` is the high-side direction
    ``-(e_Z - (e_Z . z) z)/|.|`` (global X projected on the normal plane when the element is
    vertical). Each later ``x`` is the previous one carried by the minimal rotation taking
    ``z_e`` to ``z_(e+1)`` (double reflection: ``R v = v - (v . z_2)/(1 + z_1 . z_2) (z_1 + z_2)``
    for ``v`` normal to ``z_1``). To vectorise, ``x_e = cos(phi_e) h_e + sin(phi_e) b_e`` in a
    local reference pair ``(h_e, b_e)`` built from the global axis least aligned with ``z_e``;
    the transport of ``h_e`` seen in ``(h_(e+1), b_(e+1))`` gives the increment of ``phi``, whose
    cumulative sum is the whole transport. ``y = z x x``; rows are orthonormal to round-off.
    """
    d = np.diff(xyz, axis=0)
    z = d / np.linalg.norm(d, axis=1, keepdims=True)
    axis = np.argmin(np.abs(z), axis=1)
    p = np.zeros_like(z)
    p[np.arange(z.shape[0]), axis] = 1.0
    h = p - np.sum(p * z, axis=1, keepdims=True) * z
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    b = np.cross(z, h)
    z1, z2, h1 = z[:-1], z[1:], h[:-1]
    c = np.sum(z1 * z2, axis=1, keepdims=True)
    Rh = h1 - np.sum(h1 * z2, axis=1, keepdims=True) / (1.0 + c) * (z1 + z2)
    dphi = np.arctan2(np.sum(Rh * b[1:], axis=1), np.sum(Rh * h[1:], axis=1))
    up = np.array([0.0, 0.0, 1.0])
    x0 = -(up - z[0, 2] * z[0])
    if np.linalg.norm(x0) < 1e-9:  # vertical top element
        x0 = np.array([1.0, 0.0, 0.0]) - z[0, 0] * z[0]
    x0 /= np.linalg.norm(x0)
    phi = np.arctan2(x0 @ b[0], x0 @ h[0]) + np.concatenate([[0.0], np.cumsum(dphi)])
    x = np.cos(phi)[:, None] * h + np.sin(phi)[:, None] * b
    x -= np.sum(x * z, axis=1, keepdims=True) * z  # exact orthogonality to round-off
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def build_mesh(case, trajectory) -> Mesh:
    """Mesh of the string of ``case`` along the centreline of ``trajectory``.

    Nodes: MD 0 (string top, node 0) to the bit (last node); a node at every component boundary,
    tool-joint end and blade; each piece between such nodes is split uniformly into
    ``ceil(length / max_element_length)`` elements (the component's own
    ``max_element_length`` if set). ``xyz`` are on the centreline, frames as :func:`_frames`.

    Wall data per node: ``hole_radius`` of the section at the node's MD (at a section boundary the
    narrower of the two), ``contact_radius`` R_e = the largest outer radius of the elements
    touching the node (a tool joint's radius at both its end nodes; the blade radius at a blade
    node), ``clearance`` j0 = hole_radius - contact_radius, ``mu_s``, ``mu_d`` of that section.
    Element ``r_hole`` is the hole radius of the section containing the element midpoint.

    Parameters
    ----------
    case : model.case.Case
    trajectory : model.survey.Trajectory

    Raises
    ------
    CaseError
        A listed contact stop MD that is not at a node (within 1 % of the local element length).
    """
    pieces, blade_r = _pieces(case)
    n_sub = np.maximum(1, np.ceil(pieces["length"] / pieces["h"] - 1e-9).astype(int))
    top = np.concatenate([[0.0], np.cumsum(pieces["length"])])
    pe = np.repeat(np.arange(n_sub.size), n_sub)
    first = np.concatenate([[0], np.cumsum(n_sub)])
    k = np.arange(pe.size) - first[pe]
    md = np.concatenate([top[pe] + k * (pieces["length"] / n_sub)[pe], top[-1:]])
    length = np.diff(md)
    xyz = trajectory.position(md)
    frames = _frames(xyz)
    n_el = length.size

    r_out, r_in = pieces["r_out"][pe], pieces["r_in"][pe]
    padded = np.concatenate([[0.0], r_out, [0.0]])
    R_e = np.maximum(padded[:-1], padded[1:])
    blade = np.zeros(md.size, dtype=bool)
    blade[first[blade_r > 0]] = True
    R_e[first] = np.maximum(R_e[first], blade_r)

    sections = case.well.sections
    bottoms = np.array([s.bottom_md for s in sections])
    r_sec = np.array([s.inner_diameter / 2 for s in sections])
    last = bottoms.size - 1
    tol = 1e-9 * max(md[-1], 1.0)
    up = np.minimum(np.searchsorted(bottoms, md - tol, side="left"), last)
    down = np.minimum(np.searchsorted(bottoms, md + tol, side="left"), last)
    node_sec = np.where(r_sec[down] < r_sec[up], down, up)
    el_sec = np.minimum(np.searchsorted(bottoms, 0.5 * (md[:-1] + md[1:]), side="left"), last)
    hole = r_sec[node_sec]

    can = np.ones(md.size, dtype=bool)
    if case.contact.stops != "all":
        can[:] = False
        for j, s in enumerate(case.contact.stops):
            i = int(np.argmin(np.abs(md - s)))
            local = length[min(i, n_el - 1)] if i == 0 else length[i - 1]
            if abs(md[i] - s) > 0.01 * local + tol:
                raise CaseError(f"contact.stops[{j}]", s, f"the MD of a node within {0.01 * local:.3g} m "
                                f"(nearest node: MD {md[i]:.6g} m; refine [mesh] or move the stop)")
            can[i] = True

    fluid = case.fluid
    rho_f = fluid.density if fluid is not None else 0.0
    inside = fluid is not None and fluid.inside
    annulus = fluid is not None and fluid.annulus
    ones = np.ones(n_el)
    mat = case.material
    return Mesh(
        md=md, xyz=xyz,
        node_frames=frames[np.maximum(np.arange(md.size) - 1, 0)],
        clearance=hole - R_e, contact_radius=R_e, hole_radius=hole,
        mu_s=np.array([s.mu_s for s in sections])[node_sec],
        mu_d=np.array([s.mu_d for s in sections])[node_sec],
        can_contact=can,
        length=length, frames=frames, r_out=r_out, r_in=r_in,
        rho=mat.rho * ones, E=mat.E * ones, nu=mat.nu * ones,
        r_hole=r_sec[el_sec],
        rho_f_in=np.where((r_in > 0) & inside, rho_f, 0.0),
        rho_f_out=(rho_f if annulus else 0.0) * ones,
        f_f=(fluid.friction_coefficient if annulus else 0.0) * ones,
        component=pieces["comp"][pe].astype(int),
        component_names=tuple(c.label for c in case.string),
        tool_joint=pieces["tj"][pe].astype(bool),
        blade=blade, node_section=node_sec, element_section=el_sec,
        section_names=tuple(s.name or s.kind for s in sections),
    )
