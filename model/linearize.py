"""Linearisation of the string around its quasi-static state (paper §3, §3.2; notes §4).

The modes in rotation solve ``(r^2 M + r C(Omega) + K(Omega)) X = 0`` (eq. 9) with

.. math::

    M = M_a + M_{fi} + M_{fe}, \\qquad
    C(\\Omega) = C_{ad} + \\Omega\\,(C_{ac}^T - C_{ac} + C_{fe}), \\qquad
    K(\\Omega) = K_a + K_{GF} + K_{GT} + K_b + \\Omega^2 K_{fe},

``C_ad = c_M M_a + c_K (K_a + K_GF + K_GT)`` (Rayleigh, §2.1). Everything is restricted to the
free dofs and kept as separate sparse matrices so that the Omega dependence stays explicit.

Permanent contact stiffness ``K_b`` (our choice, documented in docs/campbell.md). The paper
keeps the static contact nodes "in permanent contact" and adds K_b "to reduce the lateral
displacements of these nodes" without writing it. Two readings are offered:

- ``"isotropic"`` (default, the paper's): ``K_b^{node} = f'(r) I_2`` on ``(u, v)``, the radial
  contact stiffness ``f'(r) = K_c + K_c' G`` (= k_c to 1e-6 in contact) in both lateral
  directions: the node is held on the wall in both directions. Evidence that the paper does
  this: its academic case 2 keeps degenerate forward/backward mode *pairs* with contacts
  (Figs. 7-8), which an anisotropic K_b would split.
- ``"tangent"``: the consistent tangent of the normal law of eq. (2) about the static state,
  ``f'(r) n n^T + (f(r)/r)(I - n n^T)`` with ``n = (u, v)/r``: radially the same, tangentially
  only the wall-curvature term ``f/r`` (the contact force turns with a node sliding along the
  circular wall), so the node is nearly free along the wall.

- ``"transient"``: the consistent linearisation of the transient wall law (eqs. 2-4 as the FMU
  cores integrate them: unilateral normal law, contact damping, kinetic friction mu(v_g) of
  eq. 4) about the static state, the string turning at each speed Omega of the diagram
  (:func:`drillstring.model.contact.transient_wall_tangent`). K_b is the ``"tangent"`` one (it
  builds the modal basis); the rest, :class:`WallTerm`, depends on Omega through mu(Omega R_e)
  and mu'(Omega R_e) and enters ``C(Omega)``, ``K(Omega)``: a circulatory stiffness of size
  mu k_c and a wall damping ``N mu'``, negative for velocity weakening.

The first two are symmetric positive semi-definite. There the static friction (mu_s) is not
linearised into K_b: during rotation the friction is kinetic, and its tangent adds the
circulatory term of size mu k_c that the paper's K_b does not contain (``"transient"`` has it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import assembly, elements
from .assembly import restrict
from .contact import ContactLaw, contact_law, normal_force_magnitude, transient_wall_tangent
from .mesh import Mesh, by_node, dof, dofs

CLASSES = ("F", "T", "L")
#: Element-frame dofs of each class, per node.
CLASS_DOFS = {"F": ("u", "v", "theta_x", "theta_y"), "T": ("theta_z",), "L": ("w",)}


@dataclass(frozen=True)
class FluidMean:
    """Means over the annuli (§3.2): density ``rho_f`` [kg/m^3], kinematic viscosity ``eta``
    [m^2/s], pipe outer radius ``R_fi`` and hole radius ``R_fe`` [m]."""

    rho_f: float
    eta: float
    R_fi: float
    R_fe: float

    @property
    def m_a(self) -> float:
        """Added mass per length ``rho_f pi R_fi^2 (R_fi^2 + R_fe^2)/(R_fe^2 - R_fi^2)`` [kg/m]."""
        a, b = self.R_fi**2, self.R_fe**2
        return self.rho_f * np.pi * a * (a + b) / (b - a)


@dataclass(frozen=True, eq=False)
class WallTerm:
    """The speed-dependent part of the ``"transient"`` contact reading (module docstring).

    ``idx (m, 3)`` free-dof positions of (u, v, theta_z) at the static contact nodes (-1: held);
    ``u, v, j0, R_e, mu_s, mu_d (m,)`` their static displacements, clearances, contact radii [m]
    and friction coefficients; ``law`` the contact law; ``K_b (m, 2, 2)`` the blocks already in
    ``LinearModel.K_b`` (``"tangent"``), subtracted so that ``K_b + K_w(Omega)`` is the whole
    transient tangent; ``n`` the size of the free-dof system.
    """

    idx: np.ndarray
    u: np.ndarray
    v: np.ndarray
    j0: np.ndarray
    R_e: np.ndarray
    mu_s: np.ndarray
    mu_d: np.ndarray
    law: ContactLaw
    K_b: np.ndarray
    n: int

    def blocks(self, Omega: float) -> tuple[np.ndarray, np.ndarray]:
        """``(K_w, C_w)``, each ``(m, 3, 3)`` on (u, v, theta_z) of each node, at speed Omega [rad/s]:
        the transient wall tangent minus ``K_b``."""
        wt = transient_wall_tangent(self.u, self.v, self.j0, self.R_e, self.mu_s, self.mu_d, self.law, Omega)
        K = wt.K.copy()
        K[:, :2, :2] -= self.K_b
        return K, wt.C

    def matrices(self, Omega: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """``(K_w, C_w)`` as sparse ``(n, n)`` matrices on the free dofs at speed Omega [rad/s]."""
        K, C = self.blocks(Omega)
        rows = np.repeat(self.idx[:, :, None], 3, axis=2)
        cols = np.repeat(self.idx[:, None, :], 3, axis=1)
        keep = (rows >= 0) & (cols >= 0)
        make = lambda B: sp.csr_matrix((B[keep], (rows[keep], cols[keep])), shape=(self.n, self.n))  # noqa: E731
        return make(K), make(C)


@dataclass(frozen=True, eq=False)
class LinearModel:
    """Linear model on the free dofs (all matrices ``(n_free, n_free)`` CSR, SI units).

    ``M`` [kg], ``M_a`` structural mass, ``K_a`` elastic stiffness [N/m], ``C_ad`` Rayleigh
    damping [N s/m], ``G`` Omega-coefficient of C (``C_ac^T - C_ac + C_fe``) [N s^2/m],
    ``K_geo`` = K_GF + K_GT, ``K_b`` permanent contact stiffness, ``K_fe`` Omega^2-coefficient of
    K [N s^2/m]. ``M_class``, ``K_class``: the F, T, L parts of M_a and K_a (element-frame
    sub-blocks of eq. 11, assembled) used by the classification; they sum to M_a and K_a on a
    straight string. ``Omega0`` the static speed [rad/s]; ``free`` (n_free,) global dof indices;
    ``mesh`` and ``static`` may be None for constructed systems; ``fluid_mean`` None when dry.
    ``lateral_l2``: (n_free, n_free) diagonal, ``X^T lateral_l2 X = int_annulus (u^2 + v^2) dz``
    (lumped), used by the modal fluid damping c_eta. ``contact_model`` the K_b reading;
    ``wall`` its speed-dependent part (:class:`WallTerm`, ``"transient"`` only, else None),
    added to ``C(Omega)`` and ``K(Omega)`` (not to ``K0``, which builds the modal basis).
    """

    M: sp.csr_matrix
    M_a: sp.csr_matrix
    K_a: sp.csr_matrix
    C_ad: sp.csr_matrix
    G: sp.csr_matrix
    K_geo: sp.csr_matrix
    K_b: sp.csr_matrix
    K_fe: sp.csr_matrix
    M_class: tuple
    K_class: tuple
    Omega0: float
    free: np.ndarray
    mesh: Mesh | None = None
    static: object | None = None
    fluid_mean: FluidMean | None = None
    lateral_l2: sp.csr_matrix | None = None
    contact_model: str = "isotropic"
    wall: WallTerm | None = None

    @property
    def n(self) -> int:
        return int(self.M.shape[0])

    def C(self, Omega: float) -> sp.csr_matrix:
        """Damping ``C_ad + Omega G (+ C_w(Omega))`` at speed Omega [rad/s]."""
        C = self.C_ad + Omega * self.G
        return (C if self.wall is None else C + self.wall.matrices(Omega)[1]).tocsr()

    def K0(self) -> sp.csr_matrix:
        """Omega-independent stiffness ``K_a + K_geo + K_b``."""
        return (self.K_a + self.K_geo + self.K_b).tocsr()

    def K(self, Omega: float) -> sp.csr_matrix:
        """Stiffness ``K_a + K_geo + K_b + Omega^2 K_fe (+ K_w(Omega))`` at speed Omega [rad/s]."""
        K = self.K0() + Omega**2 * self.K_fe
        return (K if self.wall is None else K + self.wall.matrices(Omega)[0]).tocsr()


CONTACT_MODELS = ("isotropic", "tangent", "transient")


def _check_contact_model(model: str) -> None:
    if model not in CONTACT_MODELS:
        raise ValueError(f"contact_model: got {model!r}; expected one of {', '.join(CONTACT_MODELS)}")


def _kb_blocks(mesh: Mesh, delta: np.ndarray, nodes: np.ndarray, law: ContactLaw, model: str) -> np.ndarray:
    """The (m, 2, 2) K_b blocks on (u, v) at ``nodes`` (:func:`contact_stiffness`)."""
    u, v = delta[dof(nodes, "u")], delta[dof(nodes, "v")]
    r = np.hypot(u, v)
    f, df = normal_force_magnitude(r, mesh.clearance[nodes], law)
    rs = np.where(r > 0, r, 1.0)
    n = np.stack([u / rs, v / rs], axis=1)
    nn = n[:, :, None] * n[:, None, :]
    tang = df if model == "isotropic" else np.where(r > 0, f / rs, 0.0)
    return df[:, None, None] * nn + tang[:, None, None] * (np.eye(2) - nn)


def wall_term(mesh: Mesh, delta: np.ndarray, nodes: np.ndarray, law: ContactLaw, free) -> WallTerm:
    """The :class:`WallTerm` of the ``"transient"`` reading at the static contact ``nodes``.

    Parameters
    ----------
    mesh : Mesh (clearance, contact_radius, mu_s, mu_d per node); delta : (n_dofs,) static
    displacements [m]; nodes : (m,) int; law : ContactLaw; free : (n_free,) free global dofs.
    """
    nodes = np.asarray(nodes, int)
    free = np.asarray(free)
    pos = np.full(mesh.n_dofs, -1)
    pos[free] = np.arange(free.size)
    return WallTerm(
        idx=pos[dofs(nodes, ("u", "v", "theta_z"))], u=delta[dof(nodes, "u")], v=delta[dof(nodes, "v")],
        j0=mesh.clearance[nodes], R_e=mesh.contact_radius[nodes], mu_s=mesh.mu_s[nodes], mu_d=mesh.mu_d[nodes],
        law=law, K_b=_kb_blocks(mesh, delta, nodes, law, "tangent"), n=int(free.size))


def contact_stiffness(mesh: Mesh, delta: np.ndarray, nodes: np.ndarray, law: ContactLaw,
                      model: str = "isotropic") -> sp.csr_matrix:
    """Permanent contact stiffness ``K_b`` (n_dofs, n_dofs) at ``nodes`` (module docstring).

    Parameters
    ----------
    mesh : Mesh; delta : (n_dofs,) static displacements in nodal frames [m];
    nodes : (m,) int, nodes in contact; law : ContactLaw (k_c [N/m], lam_k [1/m]);
    model : "isotropic", "tangent" or "transient" (whose K_b is the "tangent" one).
    """
    _check_contact_model(model)
    nodes = np.asarray(nodes, int)
    blocks = _kb_blocks(mesh, delta, nodes, law, "isotropic" if model == "isotropic" else "tangent")
    idx = dofs(nodes, ("u", "v"))
    rows = np.repeat(idx[:, :, None], 2, axis=2)
    cols = np.repeat(idx[:, None, :], 2, axis=1)
    return sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(mesh.n_dofs, mesh.n_dofs))


def lateral_l2(mesh: Mesh) -> sp.csr_matrix:
    """Diagonal (n_dofs, n_dofs) with half the length of each annulus element on the u and v dofs
    of its two nodes: ``X^T D X`` approximates ``int_annulus (u^2 + v^2) dz`` (lumped, O(h^2))."""
    w = np.zeros(mesh.n_nodes)
    half = 0.5 * mesh.length * (mesh.rho_f_out > 0)
    np.add.at(w, np.arange(mesh.n_el), half)
    np.add.at(w, np.arange(mesh.n_el) + 1, half)
    d = np.zeros(mesh.n_dofs)
    all_nodes = np.arange(mesh.n_nodes)
    d[dof(all_nodes, "u")] = d[dof(all_nodes, "v")] = w
    return sp.diags(d).tocsr()


def fluid_mean(mesh: Mesh, eta: float) -> FluidMean | None:
    """Length-weighted means over the annulus elements (``rho_f_out > 0``); None when dry."""
    wet = mesh.rho_f_out > 0
    if not wet.any():
        return None
    l = mesh.length[wet]
    mean = lambda a: float(np.sum(a[wet] * l) / np.sum(l))  # noqa: E731
    return FluidMean(rho_f=mean(mesh.rho_f_out), eta=float(eta), R_fi=mean(mesh.r_out), R_fe=mean(mesh.r_hole))


def class_blocks(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F, T, L principal sub-blocks of element matrices ``(n_el, 12, 12)`` (others zeroed)."""
    out = []
    for c in CLASSES:
        d = dofs((0, 1), CLASS_DOFS[c]).ravel()  # element dofs of both end nodes
        mask = np.zeros((12, 12))
        mask[np.ix_(d, d)] = 1.0
        out.append(blocks * mask)
    return tuple(out)


def linearize(case, mesh: Mesh, matrices, dofs, static, contact_model: str = "isotropic") -> LinearModel:
    """Linear model around the quasi-static state ``static`` (paper §3, eq. 9).

    Parameters
    ----------
    case : Case (damping c_M [1/s], c_K [s]; contact law; fluid kinematic viscosity [m^2/s];
        loads.Omega [rad/s]).
    mesh : Mesh; matrices : Matrices (M_a, K_a, G, M_fi, M_fe, C_fe, K_fe, all dofs);
    dofs : Dofs (``free``); static : StaticState (delta, in_contact, axial_force, torque).

    Returns
    -------
    LinearModel
        restricted to ``dofs.free``; K_geo from the static element axial forces and torques,
        K_b at the static contact nodes.
    """
    return linear_model(mesh, matrices, dofs.free, static, contact_law(case), c_M=case.damping.c_M,
                        c_K=case.damping.c_K, eta=fluid_viscosity(case), Omega0=case.loads.Omega,
                        contact_model=contact_model)


def linear_model(mesh: Mesh, matrices, free, static=None, law: ContactLaw | None = None, *, c_M: float = 0.0,
                 c_K: float = 0.0, eta: float = 0.0, Omega0: float = 0.0,
                 contact_model: str = "isotropic") -> LinearModel:
    """:func:`linearize` from explicit data. ``static=None``: unloaded string (no K_geo, no K_b).

    Parameters
    ----------
    free : (n_free,) int free global dofs; law : contact law (needed when ``static`` has
    contacts); c_M [1/s], c_K [s] Rayleigh coefficients; eta [m^2/s] annulus kinematic
    viscosity (c_eta); Omega0 [rad/s] the speed of the static state; contact_model: K_b reading
    ("isotropic", "tangent" or "transient", module docstring).
    """
    _check_contact_model(contact_model)
    free = np.asarray(free)
    n = mesh.n_dofs
    wall = None
    if static is None:
        K_geo_full = sp.csr_matrix((n, n))
        K_b_full = sp.csr_matrix((n, n))
    else:
        # K_GT takes the axis-convention torque G I_p / l (theta_z2 - theta_z1) = static.element_twist
        K_geo_full = assembly.geometric_stiffness(mesh, static.axial_force, static.element_twist)
        nodes = np.flatnonzero(np.asarray(static.in_contact) & mesh.can_contact)
        K_b_full = contact_stiffness(mesh, static.delta, nodes, law, contact_model) if nodes.size else sp.csr_matrix((n, n))
        if contact_model == "transient" and nodes.size:
            wall = wall_term(mesh, static.delta, nodes, law, free)
    M_a, K_a = restrict(matrices.M_a, free), restrict(matrices.K_a, free)
    K_geo = restrict(K_geo_full, free)
    Me = elements.mass(mesh.length, mesh.r_out, mesh.r_in, mesh.rho, mesh.E, mesh.nu)
    Ke = elements.stiffness(mesh.length, mesh.r_out, mesh.r_in, mesh.E, mesh.nu)
    M_cls = tuple(restrict(assembly.assemble(mesh, b), free) for b in class_blocks(Me))
    K_cls = tuple(restrict(assembly.assemble(mesh, b), free) for b in class_blocks(Ke))
    return LinearModel(
        M=restrict(matrices.M_a + matrices.M_fi + matrices.M_fe, free),
        M_a=M_a,
        K_a=K_a,
        C_ad=(c_M * M_a + c_K * (K_a + K_geo)).tocsr(),
        G=restrict(matrices.G + matrices.C_fe, free),
        K_geo=K_geo,
        K_b=restrict(K_b_full, free),
        K_fe=restrict(matrices.K_fe, free),
        M_class=M_cls,
        K_class=K_cls,
        Omega0=float(Omega0),
        free=free,
        mesh=mesh,
        static=static,
        fluid_mean=fluid_mean(mesh, eta),
        lateral_l2=restrict(lateral_l2(mesh), free),
        contact_model=contact_model,
        wall=wall,
    )


def fluid_viscosity(case) -> float:
    """Kinematic viscosity of the annulus fluid [m^2/s] (0 when the case has none)."""
    fl = getattr(case, "fluid", None)
    if fl is None or not getattr(fl, "annulus", True):
        return 0.0
    return float(getattr(fl, "kinematic_viscosity", 0.0) or 0.0)


def constructed(M, K, C_ad=None, G=None, K_fe=None, K_b=None, M_class=None, K_class=None) -> LinearModel:
    """A LinearModel from given sparse matrices (tests and small systems; no mesh).

    Missing matrices are zero; ``M_class``/``K_class`` default to all-flexural (F = M, K).
    """
    M, K = sp.csr_matrix(M), sp.csr_matrix(K)
    n = M.shape[0]
    Z = sp.csr_matrix((n, n))
    f = lambda A: Z if A is None else sp.csr_matrix(A)  # noqa: E731
    return LinearModel(
        M=M, M_a=M, K_a=K, C_ad=f(C_ad), G=f(G), K_geo=Z, K_b=f(K_b), K_fe=f(K_fe),
        M_class=tuple(M_class) if M_class is not None else (M, Z, Z),
        K_class=tuple(K_class) if K_class is not None else (K, Z, Z),
        Omega0=0.0, free=np.arange(n),
    )
