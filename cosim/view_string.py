"""The whole string rebuilt from the FMU's modal coordinates and its ``profile.npz``.

The drillstring FMU outputs five profile nodes, but its modal coordinates ``q`` (and ``qd``) with
the shapes of ``resources/profile.npz`` (:func:`drillstring.fmu.reduce.profile_data`) give every
node: the nodal displacement ``u = delta_static + shapes q`` [m, rad] (nodal frames, rows e1, e2,
t of ``node_frames``), the lateral displacement ``(u_1, u_2)`` and its radius ``r = |(u_1, u_2)|``
[m], the element axial force ``N = N_s + A q`` [N] (tension +) and torque ``T = T_s + B q``
[N m], and at the contact candidates the wall normal force of the FMU's law (docs/fmu.md, eqs. 2-4)

    G = r - j0,  Gd = (u ud + v vd) / r,  s(x) = (2/pi) atan(x) + 1,
    N_c = k_c/2 s(pi lam_k G) G + c_c/2 s(pi lam_c G) Gd,  clipped at 0,

with ``(u, v) = c_static + P_c q``, ``(ud, vd) = P_c qd`` (the candidate rows). Nodes that are not
candidates carry no wall force in the reduced model.
"""
from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class StringShape:
    """The arrays of ``profile.npz`` that the view needs (names and units as there)."""

    md: np.ndarray
    xyz: np.ndarray
    frames: np.ndarray
    clearance: np.ndarray
    hole_radius: np.ndarray
    delta_uv: np.ndarray
    shapes_uv: np.ndarray
    axial_static: np.ndarray
    torque_static: np.ndarray
    axial_modal: np.ndarray
    torque_modal: np.ndarray
    cand_nodes: np.ndarray
    cand_P: np.ndarray
    cand_static: np.ndarray
    cand_law: np.ndarray  # (5, nc): j0, k_c, lam_k, c_c, lam_c
    out_nodes: np.ndarray

    @property
    def n_modes(self) -> int:
        return int(self.shapes_uv.shape[2])

    @property
    def md_el(self) -> np.ndarray:
        """Element mid MDs [m]."""
        return 0.5 * (self.md[1:] + self.md[:-1])


NEEDED = ("md", "xyz", "node_frames", "clearance", "hole_radius", "delta_static", "shapes", "axial_static",
          "torque_static", "axial_modal", "torque_modal", "cand_nodes", "cand_P", "cand_static", "cand_j0",
          "cand_k_c", "cand_lam_k", "cand_c_c", "cand_lam_c", "out_nodes")


def load_shape(source) -> StringShape | None:
    """A :class:`StringShape` from a ``profile.npz`` path or its bytes; None when the file is from an
    older export without the arrays the view needs."""
    f = io.BytesIO(source) if isinstance(source, (bytes, bytearray)) else source
    with np.load(f) as d:
        if not set(NEEDED) <= set(d.files):
            return None
        a = {k: np.asarray(d[k]) for k in NEEDED}
    return StringShape(md=a["md"].astype(float), xyz=a["xyz"].astype(float), frames=a["node_frames"].astype(float),
                       clearance=a["clearance"].astype(float), hole_radius=a["hole_radius"].astype(float),
                       delta_uv=a["delta_static"][:, :2].astype(float), shapes_uv=a["shapes"][:, :2, :].astype(float),
                       axial_static=a["axial_static"].astype(float), torque_static=a["torque_static"].astype(float),
                       axial_modal=a["axial_modal"].astype(float), torque_modal=a["torque_modal"].astype(float),
                       cand_nodes=a["cand_nodes"].astype(int), cand_P=a["cand_P"][:, :2, :].astype(float),
                       cand_static=a["cand_static"][:, :2].astype(float),
                       cand_law=np.array([a[k] for k in ("cand_j0", "cand_k_c", "cand_lam_k", "cand_c_c",
                                                         "cand_lam_c")], float),
                       out_nodes=a["out_nodes"].astype(int))


@dataclass(frozen=True)
class StringState:
    """The string at one time: ``uv`` (n_nodes, 2) lateral displacement [m] in the nodal frame,
    ``lateral`` (n_nodes,) its radius [m], ``contact_force`` (n_nodes,) wall normal force [N],
    ``axial_force`` and ``torque`` (n_el,) [N, N m]."""

    uv: np.ndarray
    lateral: np.ndarray
    contact_force: np.ndarray
    axial_force: np.ndarray
    torque: np.ndarray


def _s(x):
    return (2.0 / np.pi) * np.arctan(x) + 1.0


def string_state(shape: StringShape, q, qd) -> StringState:
    """The string at modal coordinates ``q`` and velocities ``qd`` (module docstring)."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    uv = shape.delta_uv + shape.shapes_uv @ q
    cu = shape.cand_static + shape.cand_P @ q
    cv = shape.cand_P @ qd
    r = np.maximum(np.hypot(cu[:, 0], cu[:, 1]), 1e-15)
    j0, kc, lk, cc, lc = shape.cand_law
    G = r - j0
    Gd = (cu[:, 0] * cv[:, 0] + cu[:, 1] * cv[:, 1]) / r
    N = 0.5 * kc * _s(np.pi * lk * G) * G + 0.5 * cc * _s(np.pi * lc * G) * Gd
    f = np.zeros(len(shape.md))
    np.maximum.at(f, shape.cand_nodes, np.maximum(N, 0.0))
    return StringState(uv=uv, lateral=np.hypot(uv[:, 0], uv[:, 1]), contact_force=f,
                       axial_force=shape.axial_static + shape.axial_modal @ q,
                       torque=shape.torque_static + shape.torque_modal @ q)


def centreline(shape: StringShape, uv: np.ndarray, magnify: float) -> np.ndarray:
    """Global positions [m] of the displaced centreline with the lateral displacement magnified:
    ``xyz + magnify (u e1 + v e2)``."""
    return shape.xyz + magnify * (uv[:, :1] * shape.frames[:, 0] + uv[:, 1:2] * shape.frames[:, 1])


def magnification(shape: StringShape) -> float:
    """A round lateral magnification (1, 2 or 5 x 10^k) that draws the largest clearance at about
    1/40 of the string's extent (median clearance), so that whirl inside the hole is visible at the scale of the well."""
    extent = float(np.ptp(shape.xyz, axis=0).max()) or 1.0
    j = float(np.median(shape.clearance)) if np.median(shape.clearance) > 0 else 0.01
    raw = max(extent / 40.0 / j, 1.0)
    e = 10.0 ** np.floor(np.log10(raw))
    return float(max(m * e for m in (1.0, 2.0, 5.0) if m * e <= raw))
