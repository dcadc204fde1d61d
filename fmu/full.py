"""Full-order transient of the drillstring FMU: the FE model on its free dofs in band storage
(docs/fmu.md, "The full-order model").

:func:`full_system` builds the unreduced equations of :func:`drillstring.fmu.reduce.transient_system`
with EVERY node that has a stop as a contact candidate (nonlinear wall law of eqs. 2-4 at each,
no permanent-contact springs ``K_b`` anywhere); :class:`FullModel` holds them with the matrices
as row bands, the data of the C core ``fmu/c/full_model.c``; :func:`to_bytes` writes
``resources/drillstring.bin``. File layout (little endian)::

    char[8]  magic "DSFULBIN"
    uint32   format version (2)
    uint32   n_int
    uint64   n_dbl
    int32    ints[n_int]  = n, nc, n_out, bw, 0 x 4, out_idx[n_out], cand_dofs[3 nc], bit_dofs[4]
    float64  dbls[n_dbl]  = scalars[16], M, C0, G, K0, K2 (n (2 bw + 1) each, row bands),
                            r_theta, f_bias, T_row, H_row (n each), bit_static (4), c_static (3 nc),
                            j0, R_e, k_c, lam_k, c_c, lam_c, mu_s, mu_d, v_r, cand_md (nc each)
    uint64   checksum of all preceding bytes (:func:`checksum`: FNV-1a 64 over 64-bit words)

scalars = Omega0, T_s, H_s, WOB_s, TOB_s, R_b, k_bit, c_bit, c_ax, q_ref, alpha, 0 x 5. A row band
``B (n, 2 bw + 1)`` holds ``B[i, j - i + bw] = A[i, j]`` (zero outside the matrix). ``cand_dofs``
are the free-dof indices of (u, v, theta_z) at each candidate, ``bit_dofs`` of (u, v, w, theta_z)
at the bit, -1 where the dof is held.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .reduce import transient_system, wall_stiffness
from .reduced import TransientData
from .transient import TransientSystem

MAGIC = b"DSFULBIN"
FORMAT_VERSION = 2
N_SCALARS = 16
N_INT_FIXED = 8
_SCALARS = ("Omega0", "T_s", "H_s", "WOB_s", "TOB_s", "R_b", "k_bit", "c_bit", "c_ax", "q_ref", "alpha")
_CAND = ("j0", "R_e", "k_c", "lam_k", "c_c", "lam_c", "mu_s", "mu_d", "v_r")
_BANDS = ("M", "C0", "G", "K0", "K2")
#: Default HHT-alpha parameter of a full-order export: 0, the trapezoidal rule of the reduced core
#: and of the Python reference (no numerical damping: the energy test holds to the Newton tolerance).
DEFAULT_ALPHA = 0.0


def bandwidth(*mats) -> int:
    """Largest ``|i - j|`` over the nonzeros of the sparse matrices ``mats``."""
    bw = 0
    for A in mats:
        A = sp.coo_matrix(A)
        nz = A.data != 0
        if nz.any():
            bw = max(bw, int(np.abs(A.row[nz] - A.col[nz]).max()))
    return bw


def to_band(A, bw: int) -> np.ndarray:
    """Row band ``B (n, 2 bw + 1)``, ``B[i, j - i + bw] = A[i, j]`` (module docstring).

    Raises
    ------
    ValueError
        a nonzero of ``A`` lies outside the band.
    """
    A = sp.coo_matrix(A)
    n = A.shape[0]
    off = A.col - A.row
    if np.any(np.abs(off[A.data != 0]) > bw):
        raise ValueError(f"to_band: a nonzero at |i - j| = {np.abs(off).max()}; expected <= bw = {bw}")
    B = np.zeros((n, 2 * bw + 1))
    np.add.at(B, (A.row, off + bw), A.data)
    return B


def from_band(B: np.ndarray) -> sp.csr_matrix:
    """The sparse matrix of a row band (inverse of :func:`to_band`)."""
    n, W = B.shape
    bw = (W - 1) // 2
    i, k = np.nonzero(B)
    return sp.csr_matrix((B[i, k], (i, i + k - bw)), shape=(n, n))


@dataclass(frozen=True, eq=False, kw_only=True)
class FullModel(TransientData):
    """The full-order transient (:func:`full_system`) in the layout of the C core.

    ``bands``: dict ``M, C0, G, K0, K2`` -> row band ``(n, 2 bw + 1)`` [kg, N s/m, N s/m, N/m, N s^2/m];
    ``cand_dofs`` (nc, 3) and ``bit_dofs`` (4,) free-dof indices (-1 held); ``cand_md`` (nc,) the
    measured depth of each node with a stop [m] (outputs ``*_md``); ``alpha`` the HHT-alpha
    parameter in [-1/3, 0]; other fields as :class:`drillstring.fmu.reduced.TransientData`
    (``q_ref`` [kg^0.5 m] the absolute scale of the M-norm error control).
    """

    n: int
    bw: int
    bands: dict
    cand_dofs: np.ndarray
    bit_dofs: np.ndarray
    cand_md: np.ndarray
    alpha: float = DEFAULT_ALPHA
    name: str = "drillstring"
    info: dict = field(default_factory=dict)


def _row_dofs(P, rows_per: int) -> np.ndarray:
    """Column of the single 1 in each row of the selector ``P`` (-1 for a zero row), shaped (-1, rows_per)."""
    P = sp.csr_matrix(P)
    out = np.full(P.shape[0], -1, dtype=int)
    lens = np.diff(P.indptr)
    out[lens > 0] = P.indices[P.indptr[:-1][lens > 0]]
    return out.reshape(-1, rows_per)


def full_system(case, lm, *, static_problem=None, K_a_full=None, n_out: int = 5, k_bit: float = 1e8,
                c_bit: float = 1e5) -> TransientSystem:
    """The unreduced transient with every node that has a stop as a contact candidate.

    :func:`drillstring.fmu.reduce.transient_system` with an unlimited margin and candidate count:
    ``K_t = K_a + K_geo`` (no ``K_b``), ``f_bias = -(F_cs(all stops) + F_bit,s)``. ``c_ax`` is the
    axial static compliance at the bit of ``K_t + K_w``, ``K_w`` the wall law's frictionless
    stiffness at the quasi-static state (:func:`wall_stiffness`: the stops that hold the string
    there hold it in the transient) [m/N].
    """
    ts = transient_system(case, lm, static_problem=static_problem, K_a_full=K_a_full, margin=np.inf,
                          max_candidates=np.iinfo(np.int64).max, n_out=n_out, k_bit=k_bit, c_bit=c_bit)
    bit_w = ts.P_bit[2].toarray().ravel()
    c_ax = 0.0
    if bit_w.any():
        c_ax = float(bit_w @ spla.splu((ts.K0 + wall_stiffness(ts)).tocsc()).solve(bit_w))
    return replace(ts, c_ax=c_ax)


def full_model(ts: TransientSystem, cand_md, *, alpha: float = DEFAULT_ALPHA, name: str = "drillstring") -> FullModel:
    """:class:`FullModel` of the sparse system ``ts`` (free dofs ordered node by node); ``cand_md``
    the measured depth of each of its candidates (``mesh.md[ts.cand_nodes]``) [m]."""
    cand_md = np.asarray(cand_md, float)
    if cand_md.shape != (ts.nc,):
        raise ValueError(f"cand_md: got shape {cand_md.shape}; expected ({ts.nc},), one depth per candidate")
    if not -1.0 / 3.0 <= alpha <= 0.0:
        raise ValueError(f"alpha: got {alpha}; expected a number in [-1/3, 0]")
    mats = {k: getattr(ts, k) for k in _BANDS}
    bw = bandwidth(*mats.values())
    kw = {f: getattr(ts, f) for f in TransientData.__dataclass_fields__}
    return FullModel(
        **kw, n=ts.n, bw=bw, bands={k: to_band(A, bw) for k, A in mats.items()},
        cand_dofs=_row_dofs(ts.P_c, 3), bit_dofs=_row_dofs(ts.P_bit, 4).ravel(), cand_md=cand_md,
        alpha=float(alpha), name=name,
        info={"free": ts.free, "out_nodes": ts.out_nodes})


def checksum(data: bytes) -> int:
    """FNV-1a 64 over the little-endian 64-bit words of ``data`` (zero-padded to a multiple of 8):
    ``h = (h ^ w) * 1099511628211 mod 2^64`` from ``h = 1469598103934665603``. The reduced core's
    byte-serial FNV-1a runs at ~1 MB/s in Python; the full-order resources are ~10 MB (paper-3d),
    so the full-order core (``fmu/c/full_model.c``) checks this word-wise variant (8x fewer steps)."""
    pad = (-len(data)) % 8
    h = 1469598103934665603
    for w in np.frombuffer(data + b"\0" * pad, "<u8").tolist():
        h = ((h ^ w) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def to_bytes(fm: FullModel) -> bytes:
    """Serialise ``fm`` in the resource layout (module docstring)."""
    ints = np.array([fm.n, fm.nc, fm.n_out, fm.bw, 0, 0, 0, 0, *np.asarray(fm.out_idx, int).tolist(),
                     *np.asarray(fm.cand_dofs, int).ravel().tolist(), *np.asarray(fm.bit_dofs, int).tolist()],
                    dtype="<i4")
    scal = np.zeros(N_SCALARS)
    scal[: len(_SCALARS)] = [float(getattr(fm, k)) for k in _SCALARS]
    parts = [scal] + [np.asarray(fm.bands[k], float).ravel() for k in _BANDS] + [
        np.asarray(getattr(fm, k), float).ravel() for k in ("r_theta", "f_bias", "T_row", "H_row", "bit_static",
                                                            "c_static", *_CAND, "cand_md")]
    dbl = np.concatenate(parts).astype("<f8")
    body = MAGIC + struct.pack("<IIQ", FORMAT_VERSION, ints.size, dbl.size) + ints.tobytes() + dbl.tobytes()
    return body + struct.pack("<Q", checksum(body))


def coarser_case(case, element_length: float):
    """The case with a coarser transient mesh of the same string: every element-length limit
    (``mesh.max_element_length`` and each component's own) raised to at least ``element_length`` [m].
    The components and their forced nodes (tool joints, blades, stops) are those of the case, so
    the string is the same; its frequencies are those of the coarser mesh (recompute the Campbell
    diagram on it: ``drillstring campbell`` of the returned case).

    Raises
    ------
    CaseError
        ``element_length`` not a positive number.
    """
    from drillstring.model.errors import CaseError
    if not (np.isfinite(element_length) and element_length > 0):
        raise CaseError("element_length", element_length, "expected a length > 0 m")
    string = tuple(c.model_copy(update={"max_element_length": max(c.max_element_length, element_length)})
                   if c.max_element_length is not None else c for c in case.string)
    mesh = case.mesh.model_copy(update={"max_element_length": max(case.mesh.max_element_length, element_length)})
    return case.model_copy(update={"string": string, "mesh": mesh})


def full_case(case, *, alpha: float = DEFAULT_ALPHA, element_length: float | None = None, n_out: int = 5,
              k_bit: float = 1e8, c_bit: float = 1e5):
    """The whole chain for a case (Case, path or example name): ``(FullModel, TransientSystem, profile)``.

    ``element_length`` [m]: a coarser transient mesh (:func:`coarser_case`); ``profile`` the mesh
    arrays of ``resources/profile.npz`` (``md``, ``xyz``, ``node_frames``, ``clearance``,
    ``hole_radius``, ``contact_radius``, ``delta_static`` (n_nodes, 6), ``free`` the free global
    dofs, ``cand_nodes``, ``out_nodes``).
    """
    from drillstring.model.case_load import load_case
    from drillstring.model.mesh import by_node
    from drillstring.model.pipeline import case_linear_model

    if not hasattr(case, "string"):
        case = load_case(case)
    if element_length is not None:
        case = coarser_case(case, element_length)
    chain = case_linear_model(case)
    lm = chain.linear
    ts = full_system(chain.model.case, lm, static_problem=chain.problem,
                     K_a_full=sp.csr_matrix(chain.model.matrices.K_a), n_out=n_out, k_bit=k_bit, c_bit=c_bit)
    mesh = lm.mesh
    fm = full_model(ts, mesh.md[ts.cand_nodes], alpha=alpha, name=getattr(case, "name", "drillstring") or "drillstring")
    profile = {"md": mesh.md, "xyz": mesh.xyz, "node_frames": mesh.node_frames, "clearance": mesh.clearance,
               "hole_radius": mesh.hole_radius, "contact_radius": mesh.contact_radius,
               "delta_static": by_node(lm.static.delta), "free": ts.free, "cand_nodes": ts.cand_nodes,
               "out_nodes": ts.out_nodes}
    return fm, ts, profile
