"""Linear stability of the transient equations about an equilibrium (docs/fmu-validation.md §7).

About an equilibrium ``x_e`` at constant speed ``Omega`` (:func:`..full_order.equilibrium`, the
FMUs' ``init_equilibrium``) the transient of ``fmu/transient.py`` linearises to

.. math::

    M \\ddot y + C_e \\dot y + K_e y = 0, \\qquad
    C_e = s_d C_0 + \\Omega G - J_v, \\qquad K_e = K_0 + \\Omega^2 K_2 - J_x

with ``J_x = d f_nl / d x``, ``J_v = d f_nl / d xdot`` the tangents of the wall law (eqs. 2-4: the
normal stiffness ``dN/dG`` and contact damping of the closed stops, the friction forces' dependence
on N and on the slip speed) and of the bit-rock law (``..full_order._local_jacobians``); the speed
is held (``dOmega/dt = 0``: the top drive's speed loop is stiff). Solutions ``y = phi e^{lambda t}``,
``lambda = 2 pi (alpha + j f)``: growth rate ``alpha`` [1/s / 2pi, "Hz"] and frequency ``f`` [Hz],
from the first-order pencil

.. math::

    \\begin{bmatrix} 0 & I \\\\ -K_e & -C_e \\end{bmatrix} z = \\lambda
    \\begin{bmatrix} I & 0 \\\\ 0 & M \\end{bmatrix} z, \\qquad z = (\\phi, \\lambda \\phi).

Dense systems (a reduced model, n of a few hundred) are solved whole (``scipy.linalg.eig``). A
sparse (full-order) system is never made dense: shift-invert Arnoldi (``scipy.sparse.linalg.eigs``
with complex shifts ``s_k = 2 pi (alpha_s + j f_k)`` along the band of frequencies asked); each shift
returns its ``k`` nearest eigenvalues, so every eigenvalue inside the disc ``|lambda - s_k| <= r_k``
(``r_k`` the distance of the farthest one returned) is found. :attr:`Spectrum.complete` is the band of
growth rates the union of the discs covers at every frequency: every eigenvalue with its growth
rate in that band and ``0 <= f <= f_max`` is in the result.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from drillstring.model.mesh import DOF, N_DOF_NODE

from ..transient import TransientSystem
from .full_order import _local_jacobians
from .reference import Params

__all__ = ["Spectrum", "linearise", "spectrum", "mode_character", "compare_roots", "ALPHA_TOL", "FREQ_TOL",
           "TORSION_TOL"]

#: Tolerances of :func:`compare_roots` (docs/fmu-validation.md §7.1): growth rate [Hz], relative
#: frequency (with a floor of ``ALPHA_TOL`` Hz for real and near-real roots) and torsional energy fraction.
ALPHA_TOL = 0.02
FREQ_TOL = 0.05
TORSION_TOL = 0.25


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Eigenvalues ``lam (k,)`` [1/s] with ``Im lam >= 0``, sorted by decreasing real part, and the
    displacement parts ``X (n, k)`` of their eigenvectors (normalised to ``X^H M X = 1`` column by
    column); ``complete = (a_lo, a_hi)`` [Hz]: every eigenvalue with ``a_lo <= alpha <= a_hi`` and
    ``0 <= f <= f_max`` is listed (``(-inf, inf)`` for a dense solve: all are)."""

    lam: np.ndarray
    X: np.ndarray
    f_max: float
    complete: tuple

    @property
    def alpha(self) -> np.ndarray:
        """Growth rates ``Re lam / 2 pi`` [Hz] (> 0: unstable)."""
        return self.lam.real / (2 * np.pi)

    @property
    def freq(self) -> np.ndarray:
        """Frequencies ``Im lam / 2 pi`` [Hz]."""
        return self.lam.imag / (2 * np.pi)


def linearise(ts: TransientSystem, p: Params, x, Om: float):
    """``(M, C_e, K_e)`` of the module docstring at the equilibrium ``x`` and speed ``Om`` [rad/s]
    (sparse for a sparse system, dense otherwise)."""
    Jx, Jv = _local_jacobians(ts, p, np.asarray(x, float), np.zeros(ts.n), Om)
    K = ts.K0 + Om**2 * ts.K2 - Jx
    C = p.damping_scale * ts.C0 + Om * ts.G - Jv
    if ts.sparse:
        return sp.csr_matrix(ts.M), sp.csr_matrix(C), sp.csr_matrix(K)
    return np.asarray(ts.M), np.asarray(C), np.asarray(K)


def _normalise(X, M):
    nrm = np.sqrt(np.abs(np.einsum("ij,ij->j", X.conj(), M @ X)))
    return X / np.where(nrm > 0, nrm, 1.0)


def spectrum(ts: TransientSystem, p: Params, x, Om: float, *, f_max: float = 5.0, n_shifts: int | None = None,
             k: int = 30, alpha_shift: float = 0.2) -> Spectrum:
    """Eigenvalues of the system linearised about ``x`` at ``Om`` (module docstring) with
    ``0 <= f <= f_max`` [Hz].

    Parameters
    ----------
    ts, p : the system and its parameters (laws, ``wob_set``, scales)
    x : (n,) the equilibrium; Om : the speed [rad/s]
    f_max : largest frequency of interest [Hz]
    n_shifts, k, alpha_shift : sparse systems only: shifts at ``2 pi (alpha_shift + j f_k)``, ``f_k``
        equally spaced on ``[0, f_max]`` (default ``max(4, 2 f_max)`` of them), ``k`` eigenvalues each

    Returns
    -------
    Spectrum
    """
    M, C, K = linearise(ts, p, x, Om)
    n = ts.n
    if not ts.sparse:
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -C]])
        B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), M]])
        lam, Z = sla.eig(A, B)
        ok = np.isfinite(lam) & (lam.imag >= -1e-9) & (lam.imag <= 2 * np.pi * f_max)
        lam, X = lam[ok], Z[:n, ok]
        o = np.argsort(-lam.real)
        return Spectrum(lam=lam[o], X=_normalise(X[:, o], M), f_max=f_max, complete=(-np.inf, np.inf))
    A = sp.bmat([[None, sp.eye(n)], [-K, -C]], format="csc")
    B = sp.bmat([[sp.eye(n), None], [None, M]], format="csc")
    ns = n_shifts or max(4, int(np.ceil(2 * f_max)) + 1)
    shifts = 2 * np.pi * (alpha_shift + 1j * np.linspace(0.0, f_max, ns))
    lams, Xs, radii = [], [], []
    v0 = np.random.default_rng(0).standard_normal(2 * n)  # reproducible
    for s in shifts:
        lam, Z = spla.eigs(A, k=min(k, 2 * n - 2), M=B, sigma=s, which="LM", v0=v0)
        radii.append(np.abs(lam - s).max())
        # an eigenvalue already returned by an earlier shift is dropped, one for one (a double root
        # found twice by each of two shifts stays double)
        prev = np.concatenate(lams) if lams else np.zeros(0, complex)
        used = np.zeros(prev.size, bool)
        new = []
        for i, li in enumerate(lam):
            hit = np.flatnonzero(~used & (np.abs(prev - li) <= 1e-7 * (1 + abs(li))))
            if hit.size:
                used[hit[0]] = True
            else:
                new.append(i)
        lams.append(lam[new])
        Xs.append(Z[:n, new])
    lam = np.concatenate(lams)
    X = np.concatenate(Xs, axis=1)
    ok = (lam.imag >= -1e-9) & (lam.imag <= 2 * np.pi * f_max)
    o = np.argsort(-lam[ok].real)
    lam, X = lam[ok][o], X[:, ok][:, o]
    # all shifts have the real part sigma: at the frequency w the discs cover the growth rates
    # sigma -+ h(w), h(w) = max_k sqrt(r_k^2 - (w - Im s_k)^2); complete in [sigma - h_min, sigma + h_min]
    h = np.zeros(400)
    for i, w in enumerate(2 * np.pi * np.linspace(0.0, f_max, h.size)):
        d2 = np.asarray(radii) ** 2 - (w - shifts.imag) ** 2
        h[i] = np.sqrt(d2.max()) if d2.max() > 0 else 0.0
    sigma = shifts[0].real
    band = ((sigma - h.min()) / (2 * np.pi), (sigma + h.min()) / (2 * np.pi))
    return Spectrum(lam=lam, X=_normalise(X, M), f_max=f_max, complete=band)


def mode_character(X, free, md, T=None, M=None):
    """Where and how modes move: for each column of ``X`` (displacements on the free dofs, or modal
    coordinates with ``T`` the basis) the kinetic-energy fractions ``(lateral, axial, torsional)``
    (dofs u, v, theta_x, theta_y / w / theta_z, weighted by the diagonal of ``M``, default 1) and the
    measured depth [m] of the node with the largest lateral amplitude ``|u|^2 + |v|^2``.

    Returns
    -------
    frac (k, 3), md_peak (k,)
    """
    X = np.asarray(X)
    if T is not None:
        X = np.asarray(T) @ X
    free = np.asarray(free)
    w = np.ones(free.size) if M is None else np.asarray(M.diagonal() if hasattr(M, "diagonal") else M, float)
    e = w[:, None] * np.abs(X) ** 2
    name = free % N_DOF_NODE
    node = free // N_DOF_NODE
    groups = ([DOF.index(d) for d in ("u", "v", "theta_x", "theta_y")], [DOF.index("w")], [DOF.index("theta_z")])
    frac = np.stack([e[np.isin(name, g)].sum(axis=0) for g in groups], axis=1)
    frac = frac / np.maximum(frac.sum(axis=1, keepdims=True), 1e-300)
    lat = np.isin(name, groups[0][:2])
    amp = np.zeros((int(node.max()) + 1, X.shape[1]))
    np.add.at(amp, node[lat], np.abs(X[lat]) ** 2)
    return frac, np.asarray(md)[np.argmax(amp, axis=0)]


def compare_roots(red, full, alpha_tol: float = ALPHA_TOL, freq_tol: float = FREQ_TOL,
                  torsion_tol: float = TORSION_TOL, complete=(-np.inf, np.inf)):
    """Does a reduced spectrum match the full-order one (docs/fmu-validation.md §7.1)?

    ``red``, ``full`` (k, 4): rows (alpha [Hz], f [Hz], torsional energy fraction, MD) per root, as
    :func:`mode_character` and :class:`Spectrum` give them. Two criteria:

    1. no spurious unstable root: every reduced root with ``alpha > alpha_tol`` (growing faster
       than the tolerance: a root within ``alpha_tol`` of neutral is neutral within the tolerance)
       has a full-order root with ``|Delta alpha| <= alpha_tol``, ``|Delta f| <= max(freq_tol f,
       alpha_tol)`` and torsional fractions within ``torsion_tol`` (the same kind of mode);
    2. the least-stable roots agree: ``|max alpha_red - max alpha_full| <= alpha_tol``.

    ``complete`` (:attr:`Spectrum.complete` of the full-order spectrum) [Hz]: a reduced root outside
    ``[a_lo + alpha_tol, a_hi - alpha_tol]`` without a partner is not counted as spurious (the
    full-order list need not hold its partner there) but reported as unchecked.

    Returns
    -------
    (ok, message) : bool and a one-line account (the largest growth rates, the spurious roots).
    """
    red, full = np.asarray(red, float), np.asarray(full, float)
    spurious, unchecked = [], 0
    lo, hi = complete[0] + alpha_tol, complete[1] - alpha_tol
    for a, f, tor, md in red[red[:, 0] > alpha_tol]:
        near = ((np.abs(full[:, 0] - a) <= alpha_tol) & (np.abs(full[:, 1] - f) <= max(freq_tol * f, alpha_tol))
                & (np.abs(full[:, 2] - tor) <= torsion_tol))
        if near.any():
            continue
        if lo <= a <= hi:
            spurious.append(f"{a:+.3f}/{f:.3f} tor {tor:.2f} MD {md:.0f}")
        else:
            unchecked += 1
    am_r, am_f = float(red[:, 0].max()), float(full[:, 0].max())
    lead = abs(am_r - am_f) <= alpha_tol
    msg = (f"largest growth rate reduced {am_r:+.3f} Hz, full {am_f:+.3f} Hz "
           f"({'within' if lead else 'beyond'} {alpha_tol:g} Hz); "
           + (f"{len(spurious)} spurious unstable root(s): " + "; ".join(spurious[:4]) if spurious
              else "no spurious unstable root")
           + (f"; {unchecked} unpartnered root(s) outside the full order's complete band "
              f"[{complete[0]:+.3f}, {complete[1]:+.3f}] Hz" if unchecked else ""))
    return (lead and not spurious), msg

