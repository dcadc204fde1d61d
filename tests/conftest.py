"""Shared test helpers: a straight uniform tube built directly from the ``Mesh`` dataclass."""
from __future__ import annotations

import numpy as np
import pytest

from drillstring.model.mesh import Mesh

#: Academic tube of paper §4 (SI units).
TUBE = dict(length=11.0, r_out=0.06, r_in=0.04, rho=7860.0, E=2.1e11, nu=0.3)


def rotation_about(axis, angle) -> np.ndarray:
    """Rotation matrix (Rodrigues) of ``angle`` [rad] about the unit vector ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def tube_mesh(n_el, length=11.0, r_out=0.06, r_in=0.04, rho=7860.0, E=2.1e11, nu=0.3, *,
              rotation=None, twist=None, rho_f_in=0.0, rho_f_out=0.0, r_hole=0.07,
              f_f=0.0) -> Mesh:
    """Straight uniform tube of ``n_el`` equal elements.

    Default orientation: horizontal along global X (element z_e = X), x_e = up (-Z, the high
    side), y_e = z_e x x_e = Y. ``rotation`` (3x3, global) turns the whole tube; ``twist``
    (n_el,) turns each element frame about its own axis by that angle [rad], so that nodal
    frames differ from element frames (R_a != I) while the physics is unchanged.
    """
    base = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # rows x_e, y_e, z_e
    Q = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    frames = np.repeat((base @ Q.T)[None], n_el, axis=0)
    if twist is not None:
        Rz = np.array([rotation_about((0, 0, 1), t) for t in np.broadcast_to(twist, (n_el,))])
        frames = Rz @ frames  # local-axes rotation about z_e
    node_frames = frames[np.r_[0, np.arange(n_el)]]
    md = np.linspace(0.0, length, n_el + 1)
    xyz = md[:, None] * frames[0, 2][None, :]
    n = n_el + 1
    e = np.ones(n_el)
    return Mesh(
        md=md, xyz=xyz, node_frames=node_frames, clearance=np.full(n, r_hole - r_out),
        contact_radius=np.full(n, r_out), hole_radius=np.full(n, r_hole), mu_s=np.zeros(n),
        mu_d=np.zeros(n), can_contact=np.zeros(n, dtype=bool),
        length=np.full(n_el, length / n_el), frames=frames, r_out=r_out * e, r_in=r_in * e,
        rho=rho * e, E=E * e, nu=nu * e, r_hole=r_hole * e, rho_f_in=rho_f_in * e,
        rho_f_out=rho_f_out * e, f_f=f_f * e, component=np.zeros(n_el, dtype=int),
        component_names=("tube",),
    )


@pytest.fixture
def make_tube():
    """The ``tube_mesh`` builder, for tests that prefer a fixture to an import."""
    return tube_mesh


def spectral_peaks(t, x, n_peaks, floor=0.0) -> np.ndarray:
    """Strongest spectral peaks of ``x(t)`` [Hz] (Hann window, 8x zero padding, parabolic
    interpolation of the log amplitude), each more than 4/T from a stronger one so that window side
    lobes are not taken for modes; peaks below ``floor`` times the strongest are dropped. An
    independent frequency estimate for the FMU free-response tests."""
    x = x - x.mean()
    T = t[-1] - t[0]
    X = np.abs(np.fft.rfft(x * np.hanning(x.size), 8 * x.size))
    f = np.fft.rfftfreq(8 * x.size, t[1] - t[0])
    idx = [i for i in range(1, X.size - 1) if X[i] > X[i - 1] and X[i] >= X[i + 1]]
    out = []
    for i in sorted(idx, key=lambda i: -X[i]):
        if X[i] < floor * X[idx].max() or len(out) == n_peaks:
            break
        a, b, c = np.log(X[i - 1]), np.log(X[i]), np.log(X[i + 1])
        fi = f[i] + 0.5 * (a - c) / (a - 2 * b + c) * (f[1] - f[0])
        if all(abs(fi - g) > 4 / T for g in out):
            out.append(fi)
    return np.array(out)
