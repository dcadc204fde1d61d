"""Campbell diagram: reduced modes in rotation per speed, F/T/L classification, whirl, tracking,
critical and unstable speeds (paper §3.2-3.3; notes §4).

Per speed Omega the reduced quadratic eigenproblem ``(r^2 m + r c + k) q = 0`` is solved as a
linear 2n problem (dense, n = basis size): ``r = 2 pi (alpha + j f)``, ``f > 0`` kept,
``X = Phi q``.

Classification (eq. 11). With the F, T, L sub-blocks of the element matrices in the element
frame (F = u, v, theta_x, theta_y; T = theta_z; L = w) assembled into ``M_i``, ``K_i``,

.. math::  S_i = \\frac{X^H M_i X}{\\sum_j X^H M_j X} + \\frac{X^H K_i X}{\\sum_j X^H K_j X},

which is eq. (11) summed over elements (each element term is a non-negative Hermitian form, so
the absolute values of eq. 11 change nothing, and the factor |r|^2 of the kinetic energies
cancels). ``S_F + S_T + S_L = 2`` by construction. All of it is done on the reduced pieces
``Phi^T M_i Phi``: n x n work per mode.

Whirl: for node ``p`` with lateral amplitudes ``U_p, V_p`` (nodal frame, ``x = Re(X e^{j 2 pi f t})``),
the orbit's signed area is ``pi Im(U_p conj(V_p))``, positive when the node turns from u to v,
the sense of Omega > 0. The whirl index ``sum_p w_p Im(U_p conj V_p) / sum_p w_p (|U_p|^2 +
|V_p|^2)/2`` (``w_p`` tributary length) is in [-1, 1]: amplitude-weighted, so nodes near nodal
points count little and a mode with nodal points is labelled by where it moves. Forward if > 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .linearize import CLASSES, LinearModel, WallTerm
from .mesh import by_node
from .modes import ModalBasis, Reduced, full_order_eigs, modal_basis, qep_modes, reduce_model, single_blas
from .tracking import (ModeSet, Tracking, TrackSettings, _subspace_nco, degenerate_groups, linear_assignment, nco,
                       track)
from .units import RAD_PER_S_PER_RPM

@dataclass(frozen=True)
class CriticalSpeed:
    """Crossing of ``branch`` with the excitation line ``f = order * rpm / 60``."""

    branch: int
    order: int
    rpm: float
    f_hz: float
    type: str


@dataclass(frozen=True)
class UnstableRange:
    """Speeds [rpm] where ``alpha > 0`` on ``branch`` (ends interpolated where alpha = 0)."""

    branch: int
    from_rpm: float
    to_rpm: float


@dataclass(frozen=True, eq=False)
class FullOrderCheck:
    """Reduced vs full-order modes at ``rpm``: ``f_full``, ``f_reduced`` [Hz], ``alpha_full``,
    ``alpha_reduced`` [1/s / 2 pi], ``rel_error`` = |f_red - f_full| / f_full, ``mac`` (mass-weighted
    NCO between the full-order shape and the matched reduced shape Phi q)."""

    rpm: float
    f_full: np.ndarray
    f_reduced: np.ndarray
    alpha_full: np.ndarray
    alpha_reduced: np.ndarray
    rel_error: np.ndarray
    mac: np.ndarray


@dataclass(frozen=True, eq=False)
class CampbellResult:
    """Tracked Campbell diagram on ``K`` speeds and ``n_b`` branches.

    speeds_rpm (K,); f_hz, alpha (n_b, K) with eigenvalue ``2 pi (alpha + j f)`` [Hz];
    S (n_b, K, 3) indicators S_F, S_T, S_L; type (n_b, K) 'F'/'T'/'L'; whirl_index (n_b, K) in
    [-1, 1] (> 0 forward); Q (n_b, K, n) reduced shapes (X = basis.Phi @ q); nco (n_b, K) worst
    tracking match into each point; critical_speeds, unstable_ranges; basis, reduced;
    refined_rpm: speeds inserted by the tracking refinement; ambiguous_rpm: upper ends of steps
    left ambiguous; full_order: tuple of FullOrderCheck.
    """

    speeds_rpm: np.ndarray
    f_hz: np.ndarray
    alpha: np.ndarray
    S: np.ndarray
    type: np.ndarray
    whirl_index: np.ndarray
    Q: np.ndarray
    nco: np.ndarray
    critical_speeds: tuple
    unstable_ranges: tuple
    basis: ModalBasis
    reduced: Reduced
    orders: tuple
    refined_rpm: np.ndarray
    ambiguous_rpm: np.ndarray
    full_order: tuple = field(default_factory=tuple)

    @property
    def whirl(self) -> np.ndarray:
        """(n_b, K) 'forward' / 'backward', or 'none' for modes with ``S_F < 0.2`` (less than a
        tenth of their energy flexural: torsional or axial)."""
        w = np.where(self.whirl_index >= 0, "forward", "backward")
        return np.where(self.S[:, :, 0] < 0.2, "none", w)


def classify(red: Reduced, Q: np.ndarray) -> np.ndarray:
    """Indicators ``S (p, 3)`` = (S_F, S_T, S_L) of reduced shapes ``Q (n, p)`` (eq. 11)."""
    em = np.real(np.einsum("ip,cij,jp->pc", Q.conj(), red.m_class, Q))
    ek = np.real(np.einsum("ip,cij,jp->pc", Q.conj(), red.k_class, Q))
    em, ek = np.maximum(em, 0.0), np.maximum(ek, 0.0)
    return em / np.maximum(em.sum(1, keepdims=True), 1e-300) + ek / np.maximum(ek.sum(1, keepdims=True), 1e-300)


@dataclass(frozen=True, eq=False)
class WhirlMap:
    """Reduced whirl forms (n, n): ``area = Pv^T W Pu`` and ``amp = (Pu^T W Pu + Pv^T W Pv)/2``,
    with ``Pu, Pv`` the rows of Phi at the u and v dofs of each node and ``W`` the nodes'
    tributary lengths, so that ``sum_p w_p Im(U_p conj V_p) = Im(q^H area q)``."""

    area: np.ndarray
    amp: np.ndarray


def whirl_map(lm: LinearModel, basis: ModalBasis) -> WhirlMap:
    """Precompute the whirl forms (no mesh: dofs taken in pairs (u, v) with unit weights)."""
    n = basis.n
    if lm.mesh is None:
        m = basis.Phi.shape[0] // 2
        Pu, Pv, w = basis.Phi[0:2 * m:2], basis.Phi[1:2 * m:2], np.ones(m)
    else:
        nn = lm.mesh.n_nodes
        full = np.zeros((lm.mesh.n_dofs, n))
        full[lm.free] = basis.Phi
        full = by_node(full)
        Pu, Pv = full[:, 0], full[:, 1]
        dl = np.diff(lm.mesh.md)
        w = np.zeros(nn)
        w[:-1] += 0.5 * dl
        w[1:] += 0.5 * dl
    return WhirlMap(area=Pv.T @ (w[:, None] * Pu), amp=0.5 * (Pu.T @ (w[:, None] * Pu) + Pv.T @ (w[:, None] * Pv)))


def whirl_index(wm: WhirlMap, Q: np.ndarray) -> np.ndarray:
    """Amplitude-weighted whirl index (p,) of reduced shapes ``Q (n, p)`` (module docstring)."""
    area = np.imag(np.einsum("ip,ij,jp->p", Q.conj(), wm.area, Q))
    amp = np.real(np.einsum("ip,ij,jp->p", Q.conj(), wm.amp, Q))
    return np.where(amp > 0, area / np.maximum(amp, 1e-300), 0.0)


def critical_speeds(speeds_rpm, f_hz, types, orders) -> tuple:
    """Crossings of each branch ``f_hz (n_b, K)`` with ``f = k rpm / 60``, linear on the branch."""
    out = []
    for k in orders:
        g = f_hz - k * speeds_rpm[None, :] / 60.0
        for b in range(f_hz.shape[0]):
            s = np.sign(g[b])
            for i in np.flatnonzero(s[:-1] * s[1:] < 0):
                t = g[b, i] / (g[b, i] - g[b, i + 1])
                rpm = speeds_rpm[i] + t * (speeds_rpm[i + 1] - speeds_rpm[i])
                out.append(CriticalSpeed(b, int(k), float(rpm), float(k * rpm / 60.0), str(types[b, i + (t > 0.5)])))
            for i in np.flatnonzero(g[b] == 0.0):
                if speeds_rpm[i] > 0:
                    out.append(CriticalSpeed(b, int(k), float(speeds_rpm[i]), float(f_hz[b, i]), str(types[b, i])))
    return tuple(sorted(out, key=lambda c: (c.rpm, c.branch)))


#: A root counts as unstable when its damping ratio ``zeta = -alpha / |lambda|`` (``|lambda| =
#: sqrt(alpha^2 + f^2)`` in Hz) is below ``-ALPHA_REL``, i.e. ``alpha > ALPHA_REL |lambda|``. The
#: dense eigensolver's round-off on an undamped conservative system leaves ``|alpha| ~ 1e-15 |lambda|``;
#: 1e-8 is seven orders above it and far below any physical damping (``|zeta| >= 1e-4``).
ALPHA_REL = 1e-8


def unstable_mask(f_hz, alpha) -> np.ndarray:
    """``alpha > ALPHA_REL sqrt(alpha^2 + f^2)`` elementwise (see :data:`ALPHA_REL`)."""
    f_hz, alpha = np.asarray(f_hz, float), np.asarray(alpha, float)
    return alpha > ALPHA_REL * np.hypot(alpha, f_hz)


def unstable_ranges(speeds_rpm, alpha, f_hz=None) -> tuple:
    """Runs of unstable roots per branch (:func:`unstable_mask`; ``f_hz`` None: ``alpha > 0``),
    ends interpolated where ``alpha`` crosses the threshold (clipped to the grid)."""
    out = []
    f_hz = np.zeros_like(alpha) if f_hz is None else np.asarray(f_hz, float)
    for b in range(alpha.shape[0]):
        a = alpha[b] - ALPHA_REL * np.hypot(alpha[b], f_hz[b])  # > 0 where unstable
        pos = a > 0
        if not pos.any():
            continue
        edges = np.diff(np.concatenate([[0], pos.astype(int), [0]]))
        for i0, i1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1):
            lo = speeds_rpm[i0]
            if i0 > 0:
                lo = speeds_rpm[i0 - 1] + a[i0 - 1] / (a[i0 - 1] - a[i0]) * (speeds_rpm[i0] - speeds_rpm[i0 - 1])
            hi = speeds_rpm[i1]
            if i1 < a.size - 1:
                hi = speeds_rpm[i1] + a[i1] / (a[i1] - a[i1 + 1]) * (speeds_rpm[i1 + 1] - speeds_rpm[i1])
            out.append(UnstableRange(b, float(lo), float(hi)))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class ReducedWall:
    """The speed-dependent wall term of the ``"transient"`` reading on a modal basis:
    ``P (m, 3, n)`` the rows of Phi at (u, v, theta_z) of each contact node (zero where held), so
    that ``Phi^T K_w(Omega) Phi = sum_j P_j^T K_j(Omega) P_j`` (O(m n^2) per speed, no n_free matrix)."""

    wall: WallTerm
    P: np.ndarray

    def at(self, Omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Reduced ``(k_w, c_w)`` (n, n) at speed Omega [rad/s]."""
        K, C = self.wall.blocks(Omega)
        P2 = self.P.reshape(-1, self.P.shape[2])  # (3 m, n)
        proj = lambda B: P2.T @ np.einsum("jab,jbn->jan", B, self.P).reshape(P2.shape)  # noqa: E731
        return proj(K), proj(C)


def reduce_wall(lm: LinearModel, basis: ModalBasis) -> ReducedWall | None:
    """:class:`ReducedWall` of ``lm.wall`` on ``basis`` (None without a wall term)."""
    if lm.wall is None:
        return None
    idx = lm.wall.idx
    P = np.where((idx >= 0)[:, :, None], basis.Phi[np.maximum(idx, 0)], 0.0)
    return ReducedWall(lm.wall, P)


def reduced_at(red: Reduced, rw: ReducedWall | None, Omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reduced ``(m, c(Omega), k(Omega))`` with the wall term ``rw`` (None: ``red.at``)."""
    m, c, k = red.at(Omega)
    if rw is None:
        return m, c, k
    kw, cw = rw.at(Omega)
    return m, c + cw, k + kw


def _modes_at(red: Reduced, rw: ReducedWall | None = None, low_f: float = TrackSettings().low_f):
    """``solve(Omega)`` for :func:`track`: one root per mode, and the roots near the real axis
    (``Im r < low_f |r|``) a branch may continue on instead (:class:`ModeSet` ``n_sel``)."""
    n = red.m.shape[0]

    def solve(Omega: float) -> ModeSet:
        lam, Q = qep_modes(*reduced_at(red, rw, Omega), n_keep=n, extra_low_f=low_f)
        return ModeSet(Omega, lam, Q, n_sel=n)
    return solve


def campbell(
    lm: LinearModel,
    speeds_rpm,
    n_modes: int,
    orders=(1,),
    full_order_speeds=(),
    basis: ModalBasis | None = None,
    settings: TrackSettings = TrackSettings(),
) -> CampbellResult:
    """Campbell diagram of ``lm`` over ``speeds_rpm`` with an ``n_modes`` modal basis.

    Parameters
    ----------
    lm : LinearModel; speeds_rpm : (K,) increasing rotary speeds [rpm]; n_modes : basis size;
    orders : excitation orders k of the lines ``f = k Omega / 60``; full_order_speeds : speeds
    [rpm] where the unreduced problem is also solved for the lowest modes (reduction error).
    basis : a precomputed basis (else :func:`modal_basis`). With ``lm.wall`` (the
    ``"transient"`` reading) its reduced term :class:`ReducedWall` is added at every speed.

    Returns
    -------
    CampbellResult
        ``n_modes`` tracked branches (one root per mode: ``f > 0``, or ``f = 0`` where a branch
        has become overdamped, see :func:`drillstring.model.modes.qep_modes`).
    """
    speeds_rpm = np.asarray(speeds_rpm, float)
    if speeds_rpm.ndim != 1 or speeds_rpm.size < 2 or np.any(np.diff(speeds_rpm) <= 0):
        raise ValueError(f"speeds_rpm: got {speeds_rpm!r}; expected at least 2 strictly increasing speeds")
    if any(int(k) != k or k < 1 for k in orders):
        raise ValueError(f"orders: got {tuple(orders)!r}; expected positive integers")
    basis = basis if basis is not None else modal_basis(lm, n_modes)
    red = reduce_model(lm, basis)
    rw = reduce_wall(lm, basis)
    n_b = basis.n
    with single_blas():
        tr: Tracking = track(_modes_at(red, rw, settings.low_f), speeds_rpm * RAD_PER_S_PER_RPM, red.m, settings)
    K = speeds_rpm.size
    lam = np.array([tr.sets[k].lam[tr.order[k]] for k in range(K)]).T  # (n_b, K)
    Q = np.array([tr.sets[k].Q[:, tr.order[k]] for k in range(K)]).transpose(2, 0, 1)  # (n_b, K, n)
    flat = Q.reshape(-1, basis.n).T
    S = classify(red, flat).reshape(n_b, K, 3)
    wi = whirl_index(whirl_map(lm, basis), flat).reshape(n_b, K)
    types = np.array(CLASSES)[np.argmax(S, axis=2)]
    # a branch on the f < 0 member of a conjugate pair near the real axis (two branches' roots
    # that met there) is reported by |f|, as its partner
    f_hz, alpha = np.abs(lam.imag) / (2 * np.pi), lam.real / (2 * np.pi)
    checks = tuple(full_order_check(lm, basis, red, r) for r in full_order_speeds)
    return CampbellResult(
        speeds_rpm=speeds_rpm, f_hz=f_hz, alpha=alpha, S=S, type=types, whirl_index=wi, Q=Q,
        nco=tr.nco.T, critical_speeds=critical_speeds(speeds_rpm, f_hz, types, orders),
        unstable_ranges=unstable_ranges(speeds_rpm, alpha, f_hz), basis=basis, reduced=red,
        orders=tuple(int(k) for k in orders), refined_rpm=tr.refined / RAD_PER_S_PER_RPM,
        ambiguous_rpm=speeds_rpm[tr.ambiguous], full_order=checks,
    )


def full_order_check(lm: LinearModel, basis: ModalBasis, red: Reduced, rpm: float, n: int | None = None,
                     degenerate_tol: float = 1e-4) -> FullOrderCheck:
    """Compare the lowest ``n`` (default: half the basis) full-order modes at ``rpm`` with the
    reduced ones. Full-order and reduced modes are paired one to one minimising the relative
    eigenvalue distance plus ``1 - NCO`` (shapes alone do not separate two fluid-coupled modes of
    the same spatial shape and whirl sense); ``mac`` is the NCO of X with the span of that reduced mode and of those
    degenerate with it (relative gap < ``degenerate_tol``: a pair at rest has no unique shapes)."""
    n = n or max(1, basis.n // 2)
    lam_f, X = full_order_eigs(lm, rpm * RAD_PER_S_PER_RPM, n)
    lam_r, Qr = qep_modes(*reduced_at(red, reduce_wall(lm, basis), rpm * RAD_PER_S_PER_RPM))
    Xr = basis.Phi @ Qr
    A = nco(X, Xr, lm.M)
    dist = np.abs(lam_f[:, None] - lam_r[None, :]) / np.abs(lam_f)[:, None]
    rows, j = linear_assignment(dist + 1.0 - A)
    j = j[np.argsort(rows)]
    groups = degenerate_groups(lam_r, degenerate_tol)
    mac = np.array([_subspace_nco(X[:, [i]], Xr[:, groups == groups[j[i]]], lm.M)[0] for i in range(len(j))])
    f_full, f_red = lam_f.imag / (2 * np.pi), lam_r[j].imag / (2 * np.pi)
    return FullOrderCheck(
        rpm=float(rpm), f_full=f_full, f_reduced=f_red, alpha_full=lam_f.real / (2 * np.pi),
        alpha_reduced=lam_r[j].real / (2 * np.pi), rel_error=np.abs(f_red - f_full) / f_full, mac=mac,
    )
