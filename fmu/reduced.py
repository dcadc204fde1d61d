"""Reduced-model data of the drillstring FMU and its binary resource file.

:class:`ReducedModel` holds everything the C core needs (docs/fmu.md gives the equations);
:func:`write_resources` writes it to ``resources/drillstring.bin`` and :func:`read_resources`
reads it back.  File layout (little endian)::

    char[8]  magic "DSFMUBIN"
    uint32   format version (1)
    uint32   n_int
    uint64   n_dbl
    int32    ints[n_int]   = n, nc, n_out, m_identity, k0_diagonal, 0, 0, 0, out_idx[n_out]
    float64  dbls[n_dbl]   = scalars[16], m, c0, g, k0, k2 (n*n each, row major),
                             r_theta, f_bias, T_row, H_row (n each), P_bit (4*n), bit_static (4),
                             P_c (3*nc*n), c_static (3*nc), j0, R_e, k_c, lam_k, c_c, lam_c,
                             mu_s, mu_d, v_r (nc each)
    uint64   FNV-1a 64 checksum of all preceding bytes

scalars = Omega0, T_s, H_s, WOB_s, TOB_s, R_b, k_bit, c_bit, c_ax, q_ref, 0 x 6.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAGIC = b"DSFMUBIN"
FORMAT_VERSION = 1
N_SCALARS = 16
N_INT_FIXED = 8
_SCALARS = ("Omega0", "T_s", "H_s", "WOB_s", "TOB_s", "R_b", "k_bit", "c_bit", "c_ax", "q_ref")
_CAND = ("j0", "R_e", "k_c", "lam_k", "c_c", "lam_c", "mu_s", "mu_d", "v_r")


#: Default size of the modal basis of an export (paper-3d: n = 42 coordinates; lowest 10 frequencies
#: as with 24 modes, docs/fmu.md).
DEFAULT_MODES = 16


@dataclass(frozen=True, eq=False, kw_only=True)
class TransientData:
    """What the transient equations share in any coordinates (modal: :class:`ReducedModel`;
    physical, sparse: :class:`drillstring.fmu.validation.full_order.TransientSystem`): the top-drive inertial load, the
    constant loads, the top reactions, the bit and candidate rows' static values, the wall and
    bit-rock laws and the static scalars (units in :class:`ReducedModel`)."""

    r_theta: np.ndarray
    f_bias: np.ndarray
    T_row: np.ndarray
    H_row: np.ndarray
    P_bit: np.ndarray
    bit_static: np.ndarray
    c_static: np.ndarray
    j0: np.ndarray
    R_e: np.ndarray
    k_c: np.ndarray
    lam_k: np.ndarray
    c_c: np.ndarray
    lam_c: np.ndarray
    mu_s: np.ndarray
    mu_d: np.ndarray
    v_r: np.ndarray
    out_idx: np.ndarray
    Omega0: float
    T_s: float
    H_s: float
    WOB_s: float
    TOB_s: float
    R_b: float
    k_bit: float
    c_bit: float
    c_ax: float
    q_ref: float
    cand_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    @property
    def nc(self) -> int:
        """Number of contact candidates (the wall-law arrays' length)."""
        return int(self.j0.shape[0])

    @property
    def n_out(self) -> int:
        """Number of output nodes."""
        return int(self.out_idx.shape[0])


@dataclass(frozen=True, eq=False, kw_only=True)
class ReducedModel(TransientData):
    """Reduced transient model in modal coordinates q (n) about the quasi-static state.

    ``m qdd + (c0 + Omega g) qd + (k0 + Omega^2 k2) q + r_theta dOmega/dt = f_bias + f_nl`` with
    the wall contacts at the ``nc`` candidate nodes (rows ``P_c[j] = (u, v, theta_z)`` of the
    basis at node j, nodal frame, static values ``c_static[j]``) and the bit-rock forces on the
    bit rows ``P_bit = (u, v, w, theta_z)``.

    Matrices ``m, c0, g, k0, k2`` (n, n) [kg-normalised modal units]; ``r_theta`` (n,) = T^T M 1_theta;
    ``f_bias`` (n,) the constant loads minus the static internal forces (gravity, buoyancy);
    ``T_row``/``H_row`` (n,) with ``T_td = T_s + T_row q`` [N m] and ``hook = H_s + H_row q`` [N];
    per-candidate wall data ``j0`` [m], ``R_e`` [m], ``k_c`` [N/m], ``lam_k`` [1/m], ``c_c`` [N s/m],
    ``lam_c`` [1/m], ``mu_s``, ``mu_d`` [-], ``v_r`` [m/s]; ``out_idx`` indices into the candidates
    of the output nodes; scalars ``Omega0`` [rad/s] (static speed), ``T_s`` surface torque [N m],
    ``H_s`` hook load [N], ``WOB_s`` [N], ``TOB_s`` [N m], ``R_b`` bit radius [m], ``k_bit`` [N/m],
    ``c_bit`` [N s/m] default bit-rock contact, ``c_ax`` axial static compliance at the bit [m/N],
    ``q_ref`` absolute scale of the modal coordinates for the error control.
    """

    m: np.ndarray
    c0: np.ndarray
    g: np.ndarray
    k0: np.ndarray
    k2: np.ndarray
    P_c: np.ndarray
    name: str = "drillstring"
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.m.shape[0])

    def __post_init__(self) -> None:
        n, nc = self.n, self.nc
        shapes = {"m": (n, n), "c0": (n, n), "g": (n, n), "k0": (n, n), "k2": (n, n), "r_theta": (n,),
                  "f_bias": (n,), "T_row": (n,), "H_row": (n,), "P_bit": (4, n), "bit_static": (4,),
                  "P_c": (nc, 3, n), "c_static": (nc, 3), **{k: (nc,) for k in _CAND}}
        for key, shape in shapes.items():
            a = np.asarray(getattr(self, key))
            if a.shape != shape:
                raise ValueError(f"ReducedModel.{key}: got shape {a.shape}; expected {shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"ReducedModel.{key}: got non-finite values; expected finite numbers")
        if np.any((self.out_idx < 0) | (self.out_idx >= max(nc, 1))) and self.n_out:
            raise ValueError(f"ReducedModel.out_idx: got {self.out_idx}; expected indices in 0..{nc - 1}")
        for key in ("R_b", "q_ref"):
            if not getattr(self, key) > 0:
                raise ValueError(f"ReducedModel.{key}: got {getattr(self, key)}; expected > 0")


def _fnv1a_fast(data: bytes) -> int:
    h = 1469598103934665603
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def to_bytes(rm: ReducedModel) -> bytes:
    """Serialise ``rm`` in the resource layout (module docstring)."""
    n, nc = rm.n, rm.nc
    m_identity = int(np.array_equal(rm.m, np.eye(n)))
    k0_diag = int(np.count_nonzero(rm.k0 - np.diag(np.diag(rm.k0))) == 0)
    ints = np.array([n, nc, rm.n_out, m_identity, k0_diag, 0, 0, 0, *rm.out_idx.tolist()], dtype="<i4")
    scal = np.zeros(N_SCALARS)
    scal[: len(_SCALARS)] = [float(getattr(rm, k)) for k in _SCALARS]
    parts = [scal] + [np.asarray(getattr(rm, k), float).ravel() for k in
                      ("m", "c0", "g", "k0", "k2", "r_theta", "f_bias", "T_row", "H_row", "P_bit",
                       "bit_static", "P_c", "c_static", *_CAND)]
    dbl = np.concatenate(parts).astype("<f8")
    body = MAGIC + struct.pack("<IIQ", FORMAT_VERSION, ints.size, dbl.size) + ints.tobytes() + dbl.tobytes()
    return body + struct.pack("<Q", checksum(body))


def checksum(data: bytes) -> int:
    """FNV-1a 64 of ``data`` (same as the C core)."""
    # process 8 bytes at a time would change the hash; FNV is byte-serial. Pure-Python loop is
    # ~10 MB/s, fine for resource files of a few MB.
    return _fnv1a_fast(data)


def write_resources(rm: ReducedModel, directory: str | Path) -> Path:
    """Write ``directory/drillstring.bin`` and return its path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "drillstring.bin"
    path.write_bytes(to_bytes(rm))
    return path


def read_resources(path: str | Path) -> ReducedModel:
    """Read a resource file written by :func:`write_resources`.

    Raises
    ------
    ValueError
        Bad magic, version, sizes or checksum, naming what was found and what was expected.
    """
    data = Path(path).read_bytes()
    if len(data) < 32 or data[:8] != MAGIC:
        raise ValueError(f"{path}: got magic {data[:8]!r}; expected {MAGIC!r}")
    version, n_int, n_dbl = struct.unpack_from("<IIQ", data, 8)
    if version != FORMAT_VERSION:
        raise ValueError(f"{path}: format version got {version}; expected {FORMAT_VERSION}")
    need = 24 + 4 * n_int + 8 * n_dbl + 8
    if len(data) != need:
        raise ValueError(f"{path}: size got {len(data)} bytes; expected {need}")
    (stored,) = struct.unpack_from("<Q", data, need - 8)
    if checksum(data[: need - 8]) != stored:
        raise ValueError(f"{path}: checksum mismatch; expected {stored:#x}")
    ints = np.frombuffer(data, "<i4", n_int, 24)
    dbl = np.frombuffer(data, "<f8", n_dbl, 24 + 4 * n_int).copy()
    n, nc, nout = (int(x) for x in ints[:3])
    pos = N_SCALARS
    kw = {k: float(dbl[i]) for i, k in enumerate(_SCALARS)}

    def take(shape):
        nonlocal pos
        size = int(np.prod(shape))
        out = dbl[pos: pos + size].reshape(shape)
        pos += size
        return out

    for k in ("m", "c0", "g", "k0", "k2"):
        kw[k] = take((n, n))
    for k in ("r_theta", "f_bias", "T_row", "H_row"):
        kw[k] = take((n,))
    kw["P_bit"] = take((4, n))
    kw["bit_static"] = take((4,))
    kw["P_c"] = take((nc, 3, n))
    kw["c_static"] = take((nc, 3))
    for k in _CAND:
        kw[k] = take((nc,))
    kw["out_idx"] = np.array(ints[N_INT_FIXED: N_INT_FIXED + nout], dtype=int)
    return ReducedModel(**kw)

