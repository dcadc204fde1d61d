"""Reduction of the linearised drillstring to the data of the transient FMU (docs/fmu.md).

The transient is written in ``delta = delta_s + T q`` about the quasi-static state. The basis
``T (n_free, n)`` is built from

1. the ``n_modes`` lowest modes of ``(K_a + K_geo + K_b, M)`` (contacts closed, as in Campbell;
   as shapes only: ``K_b`` is not in the transient; ``shape_stiffness="wall"`` takes the wall law's
   frictionless tangent ``K_w`` instead of ``K_b`` here and in 2, 5 and ``c_ax``, :data:`SHAPE_STIFFNESS`),
2. the ``n_torsion`` lowest torsional modes (theta_z dofs only) and ``n_axial`` axial modes
   (w dofs only), so that the top drive, stick-slip and bit bounce are represented whatever the
   lateral mode count,
3. static correction (attachment) modes ``(K_a + K_geo)^-1 e`` for unit loads on the bit u, v, w,
   theta_z and the inertial spin-up load ``M 1_theta``,
4. the ``n_static`` lowest-frequency vectors of the attachment space of the contact candidates
   (u and v unit loads at every candidate, M-orthogonalised against 1-3): lift-off shapes, with
   which contact nodes leave and re-join the wall,
5. two contact-zone vectors per zone (:func:`contact_zones`, ``zone_length``):
   ``(K_a + K_geo + K_b + omega_z^2 M)^-1 w_z`` for the unit distributed load ``w_z`` over the zone
   along the static normals and perpendicular to them (:func:`zone_loads`), ``omega_z = 2 pi
   zone_frequency``: they move each zone with about its physical effective mass
   (docs/fmu-validation.md §6),

(``basis="modes"``, the default :data:`BASIS`), or, with ``basis="interface"``, a Craig-Bampton
basis with the normal displacement of the stops in static contact as the interface
(:func:`_interface_vectors`: fixed-interface modes up to :data:`INTERFACE_FREQUENCY`, one
constraint mode per stop, the torsional and axial modes and the static corrections of 2-3 with the
interface held; docs/fmu.md, "Reduced basis"; docs/fmu-validation.md §7), ``c_ax`` then with the
wall law's frictionless tangent as the full order's; either basis is
then M-orthonormalised and diagonalised on ``K_a + K_geo`` (so ``m = I`` and ``k0`` is diagonal
when ``K_geo`` is symmetric). The transient stiffness is ``K(Omega) = K_a + K_geo + Omega^2 K_fe``:
no node is held by a linear (bilateral) spring. The damping is ``C(Omega) = C_ad + Omega G`` plus
the modal fluid damping ``c_eta`` of §3.2 (computed with the basis frequencies).

Contact candidates: every node with a wall stop whose static gap ``G_s = r_s - j0 > -margin j0``
(``MARGIN``), plus the output nodes; each carries the nonlinear law of eqs. 2-4. ``f_bias =
-T^T (F_cs(candidates) + F_bit,s)`` removes the static contact forces of the candidates (without
the static law's off-contact offset, so that the transient law reproduces them at q = 0) and the
static bit loads, which the FMU's own laws carry in the transient.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from drillstring.model.assembly import dof_selector, free_index
from drillstring.model.contact import contact_law, off_contact_offset
from drillstring.model.loads import bit_loads
from drillstring.model.mesh import by_node, dof, dofs
from drillstring.model.modes import ModalBasis, modal_basis, modal_fluid_damping
from drillstring.model.pipeline import case_linear_model
from drillstring.model.static import contact_forces, element_axial_torque

from .reduced import ReducedModel
from .transient import TransientSystem

__all__ = ["ReducedModel", "reduce_for_transient", "reduce_case", "select_candidates", "contact_zones",
           "zone_loads", "transient_system", "transient_basis", "wall_stiffness", "project", "MARGIN", "ZONE_LENGTH",
           "BASIS", "INTERFACE_MARGIN", "INTERFACE_FREQUENCY"]

#: Candidate margin: a node with a stop is a contact candidate when its static gap
#: ``G_s > -MARGIN j0`` (docs/fmu.md, "Contact candidates and zones").
MARGIN = 0.3
#: Largest MD extent of a contact zone [m] (two basis vectors per zone; docs/fmu.md).
ZONE_LENGTH = 30.0
#: Stiffness of the basis shapes (lowest modes, torsional/axial modes, zone vectors, the axial
#: compliance ``c_ax``): ``"wall"`` = ``K_a + K_geo + K_w``, ``K_w`` the frictionless tangent of the
#: wall law at the static state (:func:`wall_stiffness`: the normal stiffness ``dN/dG`` of the stops
#: in contact, ``N/r`` around the wall), what the transient laws linearise to; ``"K_b"`` the
#: permanent-contact stiffness of the Campbell model (isotropic: it also holds the string around
#: the wall, so the low modes of pipe rolling on the wall are missing; docs/fmu-validation.md §7).
SHAPE_STIFFNESS = "K_b"
#: Frequency shift of the zone vectors [Hz]: ``(K_a + K_geo + K_b + (2 pi f_z)^2 M)^-1 w_z`` (docs/fmu.md:
#: the unshifted static response swings the soft pipe spans between tool joints, 1e2-1e4 times the
#: zone's effective mass; the shift confines it to the zone).
ZONE_FREQUENCY = 100.0
#: Basis construction: ``"modes"`` (the lowest modes, lift-off and zone vectors of the module
#: docstring) or ``"interface"`` (:func:`_interface_vectors`: fixed-interface modes with the normal
#: displacement of every near candidate held, and one constraint mode per near candidate).
BASIS = "modes"
#: ``"interface"`` basis: the interface is every candidate with static gap ``G_s > -INTERFACE_MARGIN j0``
#: (0: the stops in static contact; None: the candidate margin).
INTERFACE_MARGIN = 0.0
#: ``"interface"`` basis: every fixed-interface mode below this frequency [Hz] is kept (at least
#: ``n_modes``): the full order's least-stable roots lie below 2.5 Hz on short-3d and paper-3d
#: (docs/fmu-validation.md §7.1), the rolling modes there need the fixed-interface modes up to it.
INTERFACE_FREQUENCY = 3.0


def select_candidates(mesh, static, margin: float, max_candidates: int | None = None):
    """Candidate nodes: every node with a wall stop whose static gap ``G_s = r_s - j0 > -margin j0``.

    ``max_candidates`` (None: no limit, the default) is the older grouped selection, kept for
    callers that want it: beyond that many, the candidates are split in runs of consecutive nodes
    and each run is represented by its node closest to the wall.

    Returns
    -------
    nodes : (nc,) int, candidate nodes (mesh node indices, increasing MD)
    weight : (nc,) float, number of mesh nodes each candidate stands for (1 without grouping)
    """
    G = static.radial_displacement - mesh.clearance
    near = np.flatnonzero(mesh.can_contact & (G > -margin * mesh.clearance))
    if max_candidates is None or near.size <= max_candidates:
        return near, np.ones(near.size)
    groups = np.array_split(near, max_candidates)
    reps = np.array([g[np.argmax(G[g])] for g in groups])
    return reps, np.array([float(g.size) for g in groups])


def contact_zones(md: np.ndarray, cand: np.ndarray, zone_length: float) -> list[np.ndarray]:
    """Contact zones: clusters of candidate nodes (split where two successive candidates are more
    than ``zone_length`` apart in MD), each cluster split into the fewest pieces of at most
    ``zone_length`` [m] of MD (equal node counts). The candidates need not be consecutive mesh
    nodes (tool joints on the wall, pipe bodies between them off it).

    Parameters
    ----------
    md : (n_nodes,) measured depth of the nodes [m]; cand : (nc,) increasing candidate nodes;
    zone_length : float, largest MD extent of a zone [m] (> 0)

    Returns
    -------
    list of (n_z,) int arrays of node indices (mesh nodes), in MD order, covering ``cand``.
    """
    cand = np.asarray(cand, int)
    if cand.size == 0:
        return []
    runs = np.split(cand, np.flatnonzero(np.diff(md[cand]) > zone_length) + 1)
    zones = []
    for r in runs:
        ext = float(md[r[-1]] - md[r[0]])
        k = max(1, int(np.ceil(ext / zone_length - 1e-9)))
        zones.extend(z for z in np.array_split(r, min(k, r.size)) if z.size)
    return zones


def _subspace_modes(K, M, dofs, k):
    """``k`` lowest modes of the pencil restricted to ``dofs`` (embedded in the full vector)."""
    if dofs.size == 0 or k <= 0:
        return np.zeros((K.shape[0], 0))
    Ks, Ms = K[dofs][:, dofs], M[dofs][:, dofs]
    Ks = 0.5 * (Ks + Ks.T)
    k = min(k, dofs.size - 1)
    if dofs.size <= 300:
        w, V = sla.eigh(Ks.toarray(), Ms.toarray())
        V = V[:, :k]
    else:
        v0 = np.random.default_rng(0).standard_normal(dofs.size)  # reproducible exports
        w, V = spla.eigsh(Ks.tocsc(), k=k, M=Ms.tocsc(), sigma=-1.0, which="LM", v0=v0)
    out = np.zeros((K.shape[0], V.shape[1]))
    out[dofs] = V
    return out


def _m_orthonormal(V, M, K, tol=1e-10, tangential=None):
    """M-orthonormal basis of span(V), diagonalising sym(K): returns (T, omega^2), oriented by
    :func:`_orient` (``tangential``: its reference rows)."""
    Mr = V.T @ (M @ V)
    Mr = 0.5 * (Mr + Mr.T)
    lam, U = np.linalg.eigh(Mr)
    keep = lam > tol * lam.max()
    W = V @ (U[:, keep] / np.sqrt(lam[keep]))
    Kr = W.T @ (K @ W)
    Kr = 0.5 * (Kr + Kr.T)
    w2, Z = np.linalg.eigh(Kr)
    return _orient(W @ Z, w2, tangential), w2


def _orient(T: np.ndarray, w2: np.ndarray, tangential=None, rtol: float = 1e-9) -> np.ndarray:
    """The basis ``T`` with a deterministic orientation where the eigensolver's is arbitrary.

    Inside a cluster of equal ``omega^2`` (relative spread below ``rtol``: e.g. the u/v pair of
    an isotropic tube) ``eigh`` returns any rotation of the eigenspace, and which one depends on
    the BLAS kernel's round-off. The cluster ``T_c`` is rotated to the eigenvectors (ascending) of
    ``B = (L T_c)^T (L T_c)`` with ``L`` the ``tangential`` rows (the tangential displacement of
    each contact candidate, perpendicular to its static normal): the first vectors of a pair then
    move the candidates radially only, as the paper's contact law sees them. Where ``L`` does not
    tell the vectors apart (no candidate moves in the cluster), ``B = T_c^T D T_c`` with
    ``D = diag(1, 2, ..., n)``, a fixed weight per dof. Either rotation leaves ``T^T M T = I`` and
    ``T^T K T`` diagonal. Each column's sign is then fixed by its first entry above 1e-6 of its
    largest (positive).
    """
    T = T.copy()
    n, m = T.shape
    d = np.arange(1.0, n + 1.0)
    i = 0
    while i < m:
        j = i + 1
        while j < m and abs(w2[j] - w2[i]) <= rtol * max(abs(w2[i]), abs(w2[j])):
            j += 1
        if j - i > 1:
            C = T[:, i:j]
            LC = None if tangential is None else np.asarray(tangential @ C)
            B = None
            if LC is not None and LC.size:
                B = LC.T @ LC
                ev = np.linalg.eigvalsh(B)
                if ev[-1] <= 0 or np.min(np.diff(ev)) <= 1e-6 * ev[-1]:
                    B = None  # L does not separate the cluster's vectors
            if B is None:
                B = C.T @ (d[:, None] * C)
            _, R = np.linalg.eigh(0.5 * (B + B.T))
            T[:, i:j] = C @ R
        i = j
    for k in range(m):
        col = T[:, k]
        big = np.flatnonzero(np.abs(col) > 1e-6 * np.abs(col).max())
        if big.size and col[big[0]] < 0:
            T[:, k] = -col
    return T


def transient_system(case, lm, *, static_problem=None, K_a_full=None, margin: float = MARGIN,
                     max_candidates: int | None = None, n_out: int = 5, k_bit: float = 1e8, c_bit: float = 1e5):
    """The unreduced transient equations on the free dofs (sparse), before any basis is chosen.

    ``M xdd + (C_ad + Omega G) xd + (K_t + Omega^2 K_fe) x + M 1_theta dOmega/dt
    = f_bias + sum_j P_j^T F_j + P_bit^T F_bit`` with ``K_t = K_a + K_geo`` (no ``K_b``: the
    candidates carry the wall law), ``f_bias = -(F_cs(candidates) + F_bit,s)`` (``F_cs`` without the
    static law's off-contact offset); the contact candidates, output nodes and laws are those of :func:`reduce_for_transient` (same parameters). :func:`reduce_for_transient`
    projects exactly this system on its basis ``T``; ``fmu.full_order`` integrates it unreduced.

    Returns
    -------
    TransientSystem (fmu/validation/full_order.py), ``n = n_free``, ``P_c``/``P_bit`` sparse selectors.
    """


    mesh, st = lm.mesh, lm.static
    free = np.asarray(lm.free)
    nf = free.size
    pos = free_index(mesh.n_dofs, free)
    M = lm.M.tocsr()

    # candidates and output nodes
    cand, weight = select_candidates(mesh, st, margin, max_candidates)
    weight = np.ones(cand.size)
    contact_nodes = np.flatnonzero(mesh.can_contact)
    out_nodes = np.array([], int)
    if n_out and contact_nodes.size:
        pick = np.unique(np.linspace(0, contact_nodes.size - 1, n_out).round().astype(int))
        out_nodes = contact_nodes[pick]
    extra = np.setdiff1d(out_nodes, cand)
    cand = np.concatenate([cand, extra])
    weight = np.concatenate([weight, np.ones(extra.size)])
    order = np.argsort(cand)
    cand, weight = cand[order], weight[order]
    out_idx = np.searchsorted(cand, out_nodes)
    # no permanent-contact stiffness K_b anywhere: every node that can touch the wall in the run is
    # a candidate and carries the nonlinear law; the others are off the wall by more than the margin
    Kt = (lm.K_a + lm.K_geo).tocsr()

    def selector(nodes, names):
        return dof_selector(mesh.n_dofs, free, nodes, names)

    def free_pos(nodes, name):  # positions in the free dofs of dof ``name`` at the nodes not held
        p = pos[dof(nodes, name)]
        return p[p >= 0]

    bit = mesh.n_nodes - 1
    all_nodes = np.arange(mesh.n_nodes)
    one_theta = np.zeros(nf)
    one_theta[free_pos(all_nodes, "theta_z")] = 1.0
    d = by_node(st.delta)
    law = case.contact
    loads_c = case.loads
    # constant loads: f_bias = F_s - F_bit_s - K_a delta_s = -(F_cs + F_bit_s) on the free dofs
    sense = float(np.sign(lm.Omega0)) if lm.Omega0 != 0 else 1.0
    F_bit = bit_loads(mesh, loads_c.wob, loads_c.tob, sense)
    if static_problem is not None and K_a_full is not None:

        F_cs = contact_forces(static_problem, st.delta)[0]
        F_cand = np.zeros(mesh.n_dofs)
        idx = dofs(cand, ("u", "v", "theta_z"))
        F_cand[idx] = F_cs[idx]
        # the static law is eq. 2 shifted by its off-contact offset k_c/(pi^2 lam_k) (model/contact.py),
        # the transient law is eq. 2: remove the offset from the candidates' static normal forces so that
        # at q = 0 the transient law reproduces them exactly (q = 0 an equilibrium without friction)
        uv = d[cand][:, :2]
        r = np.linalg.norm(uv, axis=1)
        nrm = np.where(r[:, None] > 0, uv / np.maximum(r, 1e-300)[:, None], 0.0)
        iu, iv = dofs(cand, ("u", "v")).T
        off = off_contact_offset(contact_law(case))
        F_cand[iu] += off * nrm[:, 0]
        F_cand[iv] += off * nrm[:, 1]
        f_bias = -(F_cand + F_bit)[free]
        K_a_full = sp.csr_matrix(K_a_full)
        top_tz, top_w = dof(0, "theta_z"), dof(0, "w")
        T_row = K_a_full[top_tz][:, free].toarray().ravel() if pos[top_tz] < 0 else np.zeros(nf)
        H_row = -K_a_full[top_w][:, free].toarray().ravel() if pos[top_w] < 0 else np.zeros(nf)
    else:
        f_bias, T_row, H_row = np.zeros(nf), np.zeros(nf), np.zeros(nf)
    mass = float(np.sum(M.diagonal()[free_pos(all_nodes, "u")]))
    return TransientSystem(
        M=M, C0=lm.C_ad.tocsr(), G=lm.G.tocsr(), K0=Kt, K2=lm.K_fe.tocsr(), r_theta=M @ one_theta,
        f_bias=f_bias, T_row=T_row, H_row=H_row, P_bit=selector([bit], ("u", "v", "w", "theta_z")),
        bit_static=d[bit, [0, 1, 2, 5]].copy(), P_c=selector(cand, ("u", "v", "theta_z")),
        c_static=d[cand][:, [0, 1, 5]] if cand.size else np.zeros((0, 3)),
        j0=mesh.clearance[cand], R_e=mesh.contact_radius[cand], k_c=law.k_c * weight,
        lam_k=np.full(cand.size, law.lambda_k), c_c=law.c_c * weight, lam_c=np.full(cand.size, law.lambda_c),
        mu_s=mesh.mu_s[cand], mu_d=mesh.mu_d[cand], v_r=np.full(cand.size, law.v_r),
        out_idx=out_idx.astype(int), Omega0=float(lm.Omega0), T_s=float(st.surface_torque), H_s=float(st.hook_load),
        WOB_s=float(loads_c.wob), TOB_s=float(loads_c.tob), R_b=float(mesh.hole_radius[bit]), k_bit=k_bit,
        c_bit=c_bit, c_ax=0.0, q_ref=1e-4 * np.sqrt(max(mass, 1e-12)), cand_nodes=cand, out_nodes=out_nodes,
        weight=weight, free=free, one_theta=one_theta,
    )


def _static_wall_law(ts: TransientSystem):
    """The frictionless wall law (eq. 2) at the candidates' static positions ``c_static``: normals
    ``n (nc, 2)``, radii ``r`` [m] (at least 1e-15), ``dN/dG = K_c + G dK_c/dG`` [N/m] and ``N = K_c(G) G``
    [N], ``K_c = k_c/2 [(2/pi) atan(pi lam_k G) + 1]``, ``G = r - j0``."""
    uv = np.asarray(ts.c_static)[:, :2]
    r = np.maximum(np.linalg.norm(uv, axis=1), 1e-15)
    nrm = uv / r[:, None]
    G = r - ts.j0
    x = np.pi * ts.lam_k * G
    Kc = 0.5 * ts.k_c * ((2 / np.pi) * np.arctan(x) + 1)
    return nrm, r, Kc + G * ts.k_c * ts.lam_k / (1 + x**2), Kc * G


def wall_stiffness(ts: TransientSystem) -> sp.csr_matrix:
    """Frictionless stiffness of the wall law (eq. 2) at the static positions ``c_static`` of the
    candidates, on the free dofs: per node ``dN/dG n n^T + (N/r) (I - n n^T)`` on (u, v), with
    ``N = K_c(G) G``, ``dN/dG = K_c + G dK_c/dG``, ``K_c = k_c/2 [(2/pi) atan(pi lam_k G) + 1]``
    [N/m]."""
    nrm, r, kn, N = _static_wall_law(ts)
    blocks = kn[:, None, None] * nrm[:, :, None] * nrm[:, None, :] + (N / r)[:, None, None] * (
        np.eye(2)[None] - nrm[:, :, None] * nrm[:, None, :])
    S = sp.csr_matrix(ts.P_c)
    Suv = sp.vstack([S[0::3], S[1::3]], format="csr")  # rows: u of every candidate, then v
    nc = ts.nc
    rows = np.concatenate([np.arange(nc), np.arange(nc), nc + np.arange(nc), nc + np.arange(nc)])
    cols = np.concatenate([np.arange(nc), nc + np.arange(nc), np.arange(nc), nc + np.arange(nc)])
    vals = np.concatenate([blocks[:, 0, 0], blocks[:, 0, 1], blocks[:, 1, 0], blocks[:, 1, 1]])
    B = sp.csr_matrix((vals, (rows, cols)), shape=(2 * nc, 2 * nc))
    return (Suv.T @ B @ Suv).tocsr()


def reduce_for_transient(case, lm, n_modes: int = 24, *, static_problem=None, K_a_full=None,
                         zone_length: float = ZONE_LENGTH, zone_frequency: float = ZONE_FREQUENCY,
                         n_static: int = 16, n_torsion: int = 3, n_axial: int = 2,
                         margin: float = MARGIN, max_candidates: int | None = None, n_out: int = 5,
                         k_bit: float = 1e8, c_bit: float = 1e5, shape_stiffness: str = SHAPE_STIFFNESS,
                         full_order: bool = False, basis: str = BASIS,
                         interface_margin: float | None = INTERFACE_MARGIN,
                         interface_frequency: float = INTERFACE_FREQUENCY):
    """Reduce a LinearModel to a :class:`ReducedModel` and the profile data.

    The unreduced equations are :func:`transient_system`; this builds the basis ``T`` (module
    docstring) and projects them: ``m = T^T M T``, ``c0 = T^T C_ad T + c_eta``, ``g = T^T G T``,
    ``k0 = T^T K_t T``, ``k2 = T^T K_fe T``, ``P_c = S_c T``, ``P_bit = S_bit T``.

    Parameters
    ----------
    case : Case (contact law, loads)
    lm : LinearModel (with ``mesh`` and ``static``)
    n_modes : int, permanent-contact modes in the basis
    static_problem : StaticProblem giving ``F_s`` (gravity, buoyancy, WOB, TOB) [N]
    K_a_full : (n_dofs, n_dofs) elastic stiffness on all dofs (support reactions)
    n_static : int, lowest vectors of the candidates' static attachment space (lift-off shapes)
    zone_length : float, largest MD extent of a contact zone [m] (two basis vectors per zone)
    zone_frequency : float, shift of the zone vectors ``(K_a + K_geo + K_b + (2 pi f_z)^2 M)^-1 w_z`` [Hz]
    n_torsion, n_axial : int, basis enrichment (module docstring)
    margin : float, candidate gap margin as a fraction of the clearance
    max_candidates : int or None, largest number of contact candidates (grouping beyond; None:
        every node within the margin, the default)
    n_out : int, output nodes equally spaced along MD (added to the candidates)
    k_bit, c_bit : float, default axial bit-rock stiffness [N/m] and damping [N s/m]
    shape_stiffness : ``"wall"`` or ``"K_b"``, the stiffness of the basis shapes (:data:`SHAPE_STIFFNESS`)
    basis : ``"modes"`` (default) or ``"interface"`` (:data:`BASIS`, module docstring)
    interface_margin : float or None, ``"interface"``: the interface is every candidate with static gap
        ``G_s > -interface_margin j0`` (default 0: the stops in static contact; None: ``margin``)
    interface_frequency : float, ``"interface"``: every fixed-interface mode below it is kept [Hz]
    full_order : bool, use the identity basis on the free dofs (dense; small cases only), i.e.
        the same transient equations unreduced, to measure the reduction error (the sparse
        full-order integrator of ``fmu/validation/full_order.py`` is the fast way to do this)

    Returns
    -------
    (ReducedModel, dict) the reduced model and the profile arrays (``resources/profile.npz``).
    """
    ts = transient_system(case, lm, static_problem=static_problem, K_a_full=K_a_full, margin=margin,
                          max_candidates=max_candidates, n_out=n_out, k_bit=k_bit, c_bit=c_bit)
    T, w2, c_ax = transient_basis(lm, ts, n_modes, zone_length=zone_length, zone_frequency=zone_frequency,
                                  n_static=n_static, n_torsion=n_torsion, n_axial=n_axial, margin=margin,
                                  shape_stiffness=shape_stiffness, basis=basis,
                                  interface_margin=interface_margin, interface_frequency=interface_frequency)
    if full_order:  # identity basis on the free dofs: the same equations unreduced (validation)
        T = np.eye(ts.n)
        w2 = np.zeros(ts.n)
    rm = project(ts, T, w2, lm, c_ax=c_ax, name=getattr(case, "name", "drillstring") or "drillstring",
                 m_identity=not full_order)
    mesh = lm.mesh
    shapes = np.zeros((mesh.n_dofs, T.shape[1]))
    shapes[ts.free] = T
    return rm, profile_data(mesh, lm.static, by_node(shapes), ts, rm, w2, getattr(getattr(case, "static", None), "torque", "paper"))


def profile_data(mesh, static, shapes: np.ndarray, ts, rm: ReducedModel, w2: np.ndarray,
                 reading: str = "paper") -> dict:
    """The arrays of ``resources/profile.npz``: what a host needs to rebuild the string from ``q``.

    Mesh (n_nodes): ``md`` [m], ``xyz`` [m] (x north, y east, z down), ``node_frames`` (n_nodes, 3, 3)
    (rows: the lateral directions e1, e2 and the tangent of the nodal frame), ``clearance`` j0 [m],
    ``hole_radius`` [m], ``contact_radius`` R_e [m]; ``delta_static`` (n_nodes, 6) and ``shapes``
    (n_nodes, 6, n): the nodal displacement ``delta_static + shapes q`` [m, rad] (nodal frames).
    Elements (n_el): ``axial_static``/``torque_static`` [N, N m] and ``axial_modal``/``torque_modal``
    (n_el, n): the element axial force (tension +) and torque ``static + modal q``
    (:func:`drillstring.model.static.element_axial_torque` in the case's torque ``reading``). Candidates (nc): ``cand_nodes``,
    ``cand_P`` (nc, 3, n) and ``cand_static`` (nc, 3) (the rows P_c and c_static of
    :class:`ReducedModel`), ``cand_j0``, ``cand_k_c``, ``cand_lam_k``, ``cand_c_c``, ``cand_lam_c``
    (the wall law); ``out_nodes``, ``omega2`` (squared basis frequencies [1/s^2]).
    """
    ax_m, tq_m = element_axial_torque(mesh, shapes, reading)
    return {"md": mesh.md, "xyz": mesh.xyz, "node_frames": mesh.node_frames, "clearance": mesh.clearance,
            "hole_radius": mesh.hole_radius, "contact_radius": mesh.contact_radius,
            "delta_static": by_node(static.delta), "shapes": shapes,
            "axial_static": np.asarray(static.axial_force, float), "torque_static": np.asarray(static.torque, float),
            "axial_modal": ax_m, "torque_modal": tq_m,
            "cand_nodes": ts.cand_nodes, "cand_P": rm.P_c, "cand_static": rm.c_static, "cand_j0": rm.j0,
            "cand_k_c": rm.k_c, "cand_lam_k": rm.lam_k, "cand_c_c": rm.c_c, "cand_lam_c": rm.lam_c,
            "out_nodes": ts.out_nodes, "omega2": w2}


def transient_basis(lm, ts, n_modes: int, *, zone_length: float = ZONE_LENGTH,
                    zone_frequency: float = ZONE_FREQUENCY, n_static: int = 16, n_torsion: int = 3,
                    n_axial: int = 2, margin: float = MARGIN, shape_stiffness: str = SHAPE_STIFFNESS,
                    basis: str = BASIS, interface_margin: float | None = INTERFACE_MARGIN,
                    interface_frequency: float = INTERFACE_FREQUENCY):
    """The basis ``T (n_free, n)`` of the module docstring for the system ``ts``.

    Returns
    -------
    T : (n_free, n) M-orthonormal, diagonalising ``K_t``; w2 : (n,) its ``omega^2`` [rad^2/s^2];
    c_ax : axial static compliance at the bit w [m/N] with the contacts closed, ``(K_a + K_geo + K_b)^-1``
    (``"interface"`` basis or ``shape_stiffness="wall"``: ``(K_a + K_geo + K_w)^-1``, as the full order;
    0 when the bit w is held).
    """

    mesh = lm.mesh
    free = ts.free
    nf = free.size
    pos = free_index(mesh.n_dofs, free)
    M = ts.M
    Kt = ts.K0
    if shape_stiffness == "wall":
        Kb = (Kt + wall_stiffness(ts)).tocsr()
    elif shape_stiffness == "K_b":
        Kb = (lm.K_a + lm.K_geo + lm.K_b).tocsr()
    else:
        raise ValueError(f"shape_stiffness: got {shape_stiffness!r}; expected 'wall' or 'K_b'")

    def free_pos(nodes, name):  # positions in the free dofs of dof ``name`` at the nodes not held
        p = pos[dof(nodes, name)]
        return p[p >= 0]

    all_nodes = np.arange(mesh.n_nodes)
    if basis == "interface":
        V = _interface_vectors(lm, ts, n_modes, interface_frequency,
                               margin if interface_margin is None else interface_margin,
                               [_subspace_modes(Kb, M, free_pos(all_nodes, "theta_z"), n_torsion),
                                _subspace_modes(Kb, M, free_pos(all_nodes, "w"), n_axial)])
        # c_ax with the wall law's frictionless tangent, as the full order's (fmu.full.full_system)
        return _finish(lm, ts, V, (Kt + wall_stiffness(ts)).tocsr())
    if basis != "modes":
        raise ValueError(f"basis: got {basis!r}; expected 'modes' or 'interface'")
    Phi = (_lowest_modes(Kb, M, min(n_modes, nf - 1)) if shape_stiffness == "wall"
           else modal_basis(lm, min(n_modes, nf - 1)).Phi)
    parts = [Phi,
             _subspace_modes(Kb, M, free_pos(all_nodes, "theta_z"), n_torsion),
             _subspace_modes(Kb, M, free_pos(all_nodes, "w"), n_axial)]
    solve = _factor(Kt, Kb)
    parts.append(np.column_stack([solve(e) for e in _bit_loads(mesh, pos, nf, ts).T]))
    V = np.column_stack(parts)
    V, _ = _m_orthonormal(V, M, Kb)
    cand = ts.cand_nodes
    if n_static > 0 and cand.size:  # lift-off shapes: lowest vectors of the candidates' static attachment space
        E = np.zeros((nf, 2 * cand.size))
        p = pos[dofs(cand, ("u", "v"))]  # (nc, 2)
        j, a = np.nonzero(p >= 0)
        E[p[j, a], 2 * j + a] = 1.0
        X = solve(E[:, np.any(E != 0, axis=0)])
        X = X - V @ (V.T @ (M @ X))
        R, _ = _m_orthonormal(X, M, Kt)
        V = np.column_stack([V, R[:, :n_static]])
    G = lm.static.radial_displacement - mesh.clearance
    near = np.asarray(cand)[G[cand] > -margin * mesh.clearance[cand]]  # not the output nodes off the wall
    W = zone_loads(ts, mesh, pos, zone_length, near)
    if W.shape[1]:
        solve_b = spla.splu((Kb + (2.0 * np.pi * zone_frequency) ** 2 * M).tocsc()).solve
        X = solve_b(W)
        X = X - V @ (V.T @ (M @ X))
        X = X / np.sqrt(np.maximum(np.einsum("ij,ij->j", X, M @ X), 1e-300))  # M-norm 1 (scale-free rank test)
        V = np.column_stack([V, X])
    return _finish(lm, ts, V, Kb)


def _finish(lm, ts, V, Kb):
    """M-orthonormalise ``V`` on ``K_t`` and compute ``c_ax`` with the stiffness ``Kb`` (:func:`transient_basis`)."""
    mesh, M, Kt, nf = lm.mesh, ts.M, ts.K0, ts.n
    pos = free_index(mesh.n_dofs, ts.free)
    bit = mesh.n_nodes - 1
    T, w2 = _m_orthonormal(V, M, Kt, tangential=_tangential_rows(ts))
    # the quasi-static axial compliance at the bit with the contacts closed (K_b): the wall holds
    # the string laterally while the hook moves it (K_a + K_geo alone lets a curved string
    # straighten freely, a compliance many times larger that would put the bit off bottom)
    c_ax = 0.0
    bit_w = pos[dof(bit, "w")]
    if bit_w >= 0:
        e_w = np.zeros(nf)
        e_w[bit_w] = 1.0
        c_ax = float(spla.splu(Kb.tocsc()).solve(e_w)[bit_w])
    return T, w2, c_ax


def _interface_vectors(lm, ts, n_modes: int, f_cut: float, margin: float, more) -> np.ndarray:
    """The vectors of the ``"interface"`` basis (:data:`BASIS`; docs/fmu.md, "Reduced basis").

    The near candidates ``j`` (static gap ``G_s > -margin j0``, off the centre) with their static
    normals ``n_j`` (``c_static``) are the interface: ``C x = 0`` holds the normal displacement
    ``n_j^T (u_j, v_j)`` of every one of them, ``Z`` (sparse, ``C Z = 0``) keeps all other free dofs
    and the tangential direction ``t_j`` of each interface node. With ``K_s = K_a + K_geo + K_tan``,
    ``K_tan = sum_j (N_j / r_j) t_j t_j^T`` the wall's rolling stiffness at the static state
    (:func:`wall_stiffness` without its normal part):

    1. the fixed-interface modes: the lowest modes of ``(Z^T K_s Z, Z^T M Z)`` -- the string
       rolling along the wall, none moving a stop normally (Craig-Bampton) --, at least ``n_modes``
       and every one below ``f_cut`` [Hz];
    2. one constraint mode per interface node: unit normal displacement of ``j``, the others' zero,
       the rest statically condensed, ``psi_j = e_j - Z (Z^T K_s Z)^-1 Z^T K_s e_j``: the wall's normal
       stiffness k_c acts on these coordinates only, one stop each;
    3. the ``more`` vectors (torsional and axial modes, no lateral motion) and the static corrections
       for the bit loads (u, v, w, theta_z) and the spin-up load ``M 1_theta`` with the interface held,
       ``Z (Z^T K_s Z)^-1 Z^T e``.

    Returns
    -------
    (n_free, m) vectors (not orthonormal).
    """
    mesh, M, nf = lm.mesh, ts.M, ts.n
    pos = free_index(mesh.n_dofs, ts.free)
    cand = np.asarray(ts.cand_nodes)
    G = lm.static.radial_displacement - mesh.clearance
    uv = np.asarray(ts.c_static)[:, :2]
    r = np.linalg.norm(uv, axis=1)
    p_uv = pos[dofs(cand, ("u", "v"))] if cand.size else np.zeros((0, 2), int)
    inter = np.flatnonzero((G[cand] > -margin * mesh.clearance[cand]) & (r > 1e-3 * mesh.clearance[cand])
                           & np.all(p_uv >= 0, axis=1))
    nrm = uv[inter] / r[inter, None]
    tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    pu, pv = p_uv[inter, 0], p_uv[inter, 1]
    keep = np.setdiff1d(np.arange(nf), np.concatenate([pu, pv]))
    ni = inter.size
    Z = sp.csr_matrix((np.concatenate([np.ones(keep.size), tan[:, 0], tan[:, 1]]),
                       (np.concatenate([keep, pu, pv]),
                        np.concatenate([np.arange(keep.size), keep.size + np.arange(ni), keep.size + np.arange(ni)]))),
                      shape=(nf, keep.size + ni))
    # rolling stiffness N/r along the wall at the interface nodes
    _, r_s, _, N_s = _static_wall_law(ts)
    kt = np.maximum(N_s[inter], 0.0) / r_s[inter]
    Ktan = sp.csr_matrix((np.concatenate([kt * tan[:, 0] ** 2, kt * tan[:, 0] * tan[:, 1], kt * tan[:, 0] * tan[:, 1],
                                          kt * tan[:, 1] ** 2]),
                          (np.concatenate([pu, pu, pv, pv]), np.concatenate([pu, pv, pu, pv]))), shape=(nf, nf))
    Ks = (ts.K0 + Ktan).tocsr()
    Kz = (Z.T @ Ks @ Z).tocsc()
    Mz = (Z.T @ M @ Z).tocsc()
    k = min(max(n_modes, 1), Kz.shape[0] - 1)
    while True:
        Y = _lowest_modes(Kz, Mz, k)
        w2 = np.einsum("ij,ij->j", Y, Kz @ Y) / np.einsum("ij,ij->j", Y, Mz @ Y)
        if w2.max() >= (2 * np.pi * f_cut) ** 2 or k == Kz.shape[0] - 1:
            break
        k = min(2 * k, Kz.shape[0] - 1)
    Y = Y[:, (np.arange(Y.shape[1]) < n_modes) | (w2 < (2 * np.pi * f_cut) ** 2)]
    Phi = Z @ Y
    solve = spla.splu(Kz).solve
    E = np.zeros((nf, ni))
    E[pu, np.arange(ni)] = nrm[:, 0]
    E[pv, np.arange(ni)] = nrm[:, 1]
    Psi = E - Z @ solve(np.asarray(Z.T @ (Ks @ E))) if ni else E
    S = Z @ solve(np.asarray(Z.T @ _bit_loads(mesh, pos, nf, ts)))
    return np.column_stack([Phi, *more, S, Psi])


def _bit_loads(mesh, pos, nf: int, ts) -> np.ndarray:
    """The loads of the static corrections ``(nf, <= 5)``: unit loads on the bit's free u, v, w,
    theta_z dofs and the inertial spin-up load ``r_theta = M 1_theta`` (module docstring, 3)."""
    bit = mesh.n_nodes - 1
    loads = []
    for name in ("u", "v", "w", "theta_z"):
        if pos[dof(bit, name)] >= 0:
            e = np.zeros(nf)
            e[pos[dof(bit, name)]] = 1.0
            loads.append(e)
    loads.append(ts.r_theta)
    return np.column_stack(loads)


def _lowest_modes(K, M, k: int) -> np.ndarray:
    """The ``k`` lowest modes of ``(sym(K), M)`` (shift-invert about -1, as ``model.modes.modal_basis``)."""
    Ks = (0.5 * (K + K.T)).tocsc()
    if K.shape[0] <= 200:
        _, V = sla.eigh(Ks.toarray(), sp.csc_matrix(M).toarray())
        return V[:, :k]
    v0 = np.random.default_rng(0).standard_normal(K.shape[0])  # reproducible exports
    w, V = spla.eigsh(Ks, k=k, M=sp.csc_matrix(M), sigma=-1.0, which="LM", v0=v0)
    return V[:, np.argsort(w)]


def _factor(Kt, Kb):
    """``solve`` of ``K_t`` (sparse LU), or of ``K_b``-regularised ``K_a + K_geo + K_b`` when
    ``K_t`` is singular (a string held laterally by its contacts only)."""
    try:
        solve = spla.splu(Kt.tocsc()).solve
        if not np.all(np.isfinite(solve(np.ones(Kt.shape[0])))):
            raise RuntimeError
        return solve
    except Exception:  # singular without the contacts: regularise with K_b
        return spla.splu(Kb.tocsc()).solve


def zone_loads(ts, mesh, pos, zone_length: float, nodes=None) -> np.ndarray:
    """Unit distributed lateral loads over the contact zones, on the free dofs: ``(n_free, 2 n_z)``.

    Zone ``z`` (:func:`contact_zones` of the candidates ``nodes``, default all of ``ts``,
    ``zone_length`` [m]): column ``2z`` loads
    each zone node ``i`` along its static normal ``n_i = (u_s, v_s)/r_s`` (nodal frame), column
    ``2z + 1`` along ``t_i = (-n_y, n_x)``, each with ``1/n_z`` of a unit total load [N] (a
    candidate at the centre, ``r_s = 0``, gets the zone's mean normal).
    """
    cand = np.asarray(ts.cand_nodes, int)
    zones = contact_zones(mesh.md, cand if nodes is None else np.asarray(nodes, int), zone_length)
    W = np.zeros((ts.n, 2 * len(zones)))
    uv = np.asarray(ts.c_static)[:, :2]
    for z, nodes in enumerate(zones):
        j = np.searchsorted(cand, nodes)
        nrm = uv[j] / np.maximum(np.linalg.norm(uv[j], axis=1), 1e-300)[:, None]
        mean = nrm.sum(axis=0)
        mean = mean / np.linalg.norm(mean) if np.linalg.norm(mean) > 0 else np.array([1.0, 0.0])
        nrm[np.linalg.norm(uv[j], axis=1) == 0] = mean
        tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
        for k, d in enumerate(("u", "v")):
            p = pos[dof(nodes, d)]
            ok = p >= 0
            W[p[ok], 2 * z] = nrm[ok, k] / nodes.size
            W[p[ok], 2 * z + 1] = tan[ok, k] / nodes.size
    return W[:, np.any(W != 0, axis=0)] if W.size else W


def _tangential_rows(ts):
    """``(nc, n)`` rows: each candidate's lateral displacement perpendicular to its static normal
    (``c_static`` u, v); a candidate at the centre (no static normal) gives a zero row."""
    nc = ts.nc
    if nc == 0:
        return None
    uv = np.asarray(ts.c_static)[:, :2]
    r = np.linalg.norm(uv, axis=1)
    t = np.where(r[:, None] > 0, np.column_stack([-uv[:, 1], uv[:, 0]]) / np.maximum(r, 1e-300)[:, None], 0.0)
    P = ts.P_c.tocsr() if sp.issparse(ts.P_c) else sp.csr_matrix(ts.P_c)
    return sp.diags(t[:, 0]) @ P[0::3] + sp.diags(t[:, 1]) @ P[1::3]


def project(ts, T: np.ndarray, w2: np.ndarray, lm=None, *, c_ax: float | None = None, name: str = "drillstring",
            m_identity: bool = True) -> ReducedModel:
    """:class:`ReducedModel` of the system ``ts`` on the M-orthonormal basis ``T`` (``w2`` its
    ``omega^2``, for the modal fluid damping ``c_eta`` of §3.2 when ``lm`` has fluid data)."""

    n = T.shape[1]
    proj = lambda A: np.asarray(T.T @ (A @ T))  # noqa: E731
    k0 = proj(ts.K0)
    off = k0 - np.diag(np.diag(k0))
    if np.abs(off).max() < 1e-9 * np.abs(np.diag(k0)).max():
        k0 = np.diag(np.diag(k0))
    c_eta = np.zeros(n) if lm is None else modal_fluid_damping(
        lm, ModalBasis(Phi=T, omega=np.sqrt(np.maximum(w2, 0.0)), sigma=0.0))
    nc = ts.nc
    return ReducedModel(
        m=np.eye(n) if m_identity else proj(ts.M), c0=proj(ts.C0) + np.diag(c_eta), g=proj(ts.G), k0=k0,
        k2=proj(ts.K2), r_theta=T.T @ ts.r_theta, f_bias=T.T @ ts.f_bias, T_row=ts.T_row @ T, H_row=ts.H_row @ T,
        P_bit=np.asarray(ts.P_bit @ T), bit_static=ts.bit_static, P_c=np.asarray(ts.P_c @ T).reshape(nc, 3, n),
        c_static=ts.c_static, j0=ts.j0, R_e=ts.R_e, k_c=ts.k_c, lam_k=ts.lam_k, c_c=ts.c_c, lam_c=ts.lam_c,
        mu_s=ts.mu_s, mu_d=ts.mu_d, v_r=ts.v_r, out_idx=ts.out_idx, Omega0=ts.Omega0, T_s=ts.T_s, H_s=ts.H_s,
        WOB_s=ts.WOB_s, TOB_s=ts.TOB_s, R_b=ts.R_b, k_bit=ts.k_bit, c_bit=ts.c_bit,
        c_ax=ts.c_ax if c_ax is None else c_ax, q_ref=ts.q_ref, name=name, cand_nodes=ts.cand_nodes,
        info={"omega2": w2, "weight": ts.weight, "out_nodes": ts.out_nodes, "T": T},
    )


def reduce_case(case, n_modes: int = 24, *, contact_model: str = "isotropic", friction: bool = True, **kw):
    """The whole chain for a case (Case, path or example name): returns (ReducedModel, profile).

    ``contact_model``, ``friction``: see ``model.pipeline.case_linear_model`` (defaults: the FMU
    export's); ``kw`` go to :func:`reduce_for_transient`.
    """
    chain = case_linear_model(case, contact_model=contact_model, friction=friction)
    return reduce_for_transient(chain.model.case, chain.linear, n_modes, static_problem=chain.problem,
                                K_a_full=sp.csr_matrix(chain.model.matrices.K_a), **kw)

