"""Mode tracking across rotary speeds (paper §3.3; notes §4).

The paper tracks its Campbell branches with the NC²O criterion of its ref. 34, which it does not
define. This module uses a normalised complex cross-orthogonality weighted by the reduced mass
``W`` (``W = I`` gives the MAC):

.. math::  \\mathrm{NCO}(a, b) = \\frac{|a^H W b|^2}{(a^H W a)(b^H W b)} \\in [0, 1],

a one-to-one assignment between consecutive speeds (:func:`linear_assignment`) that
maximises the sum of NCO plus a small predictor term (linear extrapolation of each branch's
eigenvalue from its two previous points), and a recursive halving of the speed step wherever a
match is ambiguous (best NCO below ``nco_min`` or the runner-up within ``margin`` of it) or where
two branches exchange their frequency order. The last rule tells a crossing from a veering that
a coarse step hides: at a true crossing (no coupling) the shapes stay put however fine the step,
and the crossing survives refinement; across a veering, fine steps reveal the shape turning
from one branch to the other, and each branch keeps its frequency order.

Near-degenerate modes (relative eigenvalue gap below ``degenerate_tol``, e.g. the forward and
backward modes of a pipe at Omega = 0) are treated as one subspace: a vector is compared with the
subspace through its W-orthogonal projection, and the choice inside the subspace is left to the
predictor. The predictor also decides between modes of (nearly) the same shape at one speed
(NCO between them above ``1 - margin``): with a rotating annulus fluid the two roots of one
circular whirl mode share their shape and differ only by their eigenvalue. A branch that
reaches f = 0 continues as the conjugate root (shape compared with the conjugate shape). The consequence, stated plainly: two branches whose gap never exceeds
``degenerate_tol`` are followed as crossing (by the predictor); a veering with a larger gap is
resolved by step refinement and each branch keeps its shape continuity (it does not jump to the
other branch).

A :class:`ModeSet` may hold more roots than branches (``n_sel``): the per-speed choice of one root
per branch first, then roots near the real axis whose branch that choice cannot tell (two real
roots of two branches that meet and leave the axis as one conjugate pair). The assignment is then
rectangular: each branch takes the root continuity points to, a root outside the per-speed choice
costing ``w_extra``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np


@dataclass(frozen=True, eq=False)
class ModeSet:
    """Eigen-solution at one speed: ``lam (p,)`` complex eigenvalues [rad/s], ``Q (n, p)`` reduced
    mode shapes (columns). The first ``n_sel`` (None: all ``p``) are the per-speed choice of one
    root per branch, sorted by increasing imaginary part; the others are candidates a branch may
    continue on instead (:func:`drillstring.model.modes.qep_modes` ``extra_low_f``: roots near the
    real axis, whose branch the per-speed rule cannot tell). :func:`track` starts on the per-speed
    choice and then assigns every branch by continuity, a candidate outside the choice costing
    :attr:`TrackSettings.w_extra` in the score."""

    Omega: float
    lam: np.ndarray
    Q: np.ndarray
    n_sel: int | None = None


@dataclass(frozen=True, eq=False)
class TrackSettings:
    """``nco_min``: weakest acceptable best match; ``margin``: least gap to the runner-up;
    ``max_depth``: halvings of an ambiguous step (up to ``2**max_depth`` sub-steps);
    ``degenerate_tol``: relative eigenvalue gap under which modes form one subspace;
    ``w_pred``: weight of the predictor term (relative eigenvalue mismatch) in the score;
    ``low_f``: a branch with ``Im(lam) < low_f |lam|`` (near zero frequency) may continue as the
    conjugate root; ``w_extra``: score cost of a root outside the per-speed choice
    (:class:`ModeSet` ``n_sel``), below ``w_pred`` so that a predictor that points to it wins, and
    the tie-break where nothing else decides (a conjugate pair splitting into two real roots of equal
    shape: the per-speed choice, the least damped one, is kept)."""

    nco_min: float = 0.8
    margin: float = 0.2
    max_depth: int = 8
    degenerate_tol: float = 1e-4
    w_pred: float = 0.05
    low_f: float = 0.3
    w_extra: float = 0.01


@dataclass(frozen=True, eq=False)
class Tracking:
    """Result of :func:`track` on the user grid of ``K`` speeds and ``n_b`` branches.

    order : (K, n_b) int, ``order[k, b]`` = column of ``sets[k]`` that belongs to branch ``b``;
    nco : (K, n_b) worst NCO of the matches that led to point ``k`` of each branch (1 at k = 0);
    refined : (m,) speeds [rad/s] inserted by refinement; ambiguous : (K,) bool, an ambiguity
    between speeds k-1 and k that refinement could not resolve.
    """

    sets: tuple
    order: np.ndarray
    nco: np.ndarray
    refined: np.ndarray
    ambiguous: np.ndarray


def linear_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost one-to-one assignment of the rows of ``cost`` (n, m) to its columns: ``(rows,
    cols)``, :func:`scipy.optimize.linear_sum_assignment` itself (:func:`_scipy_lsap`)."""
    return _scipy_lsap()(cost)


@lru_cache(maxsize=1)
def _scipy_lsap() -> Callable:
    """scipy's ``linear_sum_assignment`` (its compiled ``scipy.optimize._lsap``) without importing
    the ``scipy.optimize`` package, whose ``__init__`` imports every optimiser (a fifth of a
    second, a tenth of the Campbell command's time): the extension file is loaded on its own. The
    function is the one ``scipy.optimize`` exports; where the file is not found or does not load
    (another scipy layout), the package is imported after all."""
    import sys

    if "scipy.optimize" not in sys.modules:
        try:
            import importlib.machinery
            import importlib.util
            from pathlib import Path

            import scipy

            folder = Path(scipy.__file__).parent / "optimize"
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = folder / f"_lsap{suffix}"
                if path.is_file():
                    spec = importlib.util.spec_from_file_location("scipy.optimize._lsap", path)
                    module = importlib.util.module_from_spec(spec)
                    spec.loader.exec_module(module)
                    return module.linear_sum_assignment
        except (ImportError, OSError, AttributeError):
            pass
    from scipy.optimize import linear_sum_assignment

    return linear_sum_assignment


def nco(A: np.ndarray, B: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Matrix of normalised complex cross-orthogonalities ``NCO(A[:, i], B[:, j])`` (n_a, n_b)."""
    WB = W @ B
    num = np.abs(A.conj().T @ WB) ** 2
    na = np.real(np.einsum("ij,ij->j", A.conj(), W @ A))
    nb = np.real(np.einsum("ij,ij->j", B.conj(), WB))
    return num / np.maximum(np.outer(na, nb), 1e-300)


def degenerate_groups(lam: np.ndarray, tol: float) -> np.ndarray:
    """Group label per eigenvalue: consecutive (sorted by frequency) eigenvalues whose relative
    gap ``|lam_i - lam_j| / |lam_i|`` is below ``tol`` share a label."""
    lab = np.zeros(lam.size, int)
    for i in range(1, lam.size):
        gap = abs(lam[i] - lam[i - 1]) / max(abs(lam[i]), 1e-300)
        lab[i] = lab[i - 1] if gap < tol else lab[i - 1] + 1
    return lab


def _subspace_nco(A: np.ndarray, B: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``a^H W P_B a / a^H W a`` for each column a of A, P_B the W-orthogonal projector on span(B)."""
    G = B.conj().T @ W @ B
    C = B.conj().T @ (W @ A)
    proj = np.real(np.einsum("ij,ij->j", C.conj(), np.linalg.solve(G, C)))
    na = np.real(np.einsum("ij,ij->j", A.conj(), W @ A))
    return proj / np.maximum(na, 1e-300)


def _score(A, lam_a, B, lam_b, W, tol):
    """Shape score matrix (n_a, n_b) with degenerate groups on either side taken as subspaces."""
    S = nco(A, B, W)
    ga, gb = degenerate_groups_unsorted(lam_a, tol), degenerate_groups_unsorted(lam_b, tol)
    for g in _shared(gb):
        cols = np.flatnonzero(gb == g)
        S[:, cols] = np.maximum(S[:, cols], _subspace_nco(A, B[:, cols], W)[:, None])
    for g in _shared(ga):
        rows = np.flatnonzero(ga == g)
        S[rows, :] = np.maximum(S[rows, :], _subspace_nco(B, A[:, rows], W)[None, :])
    return np.clip(S, 0.0, 1.0), ga, gb


def _shared(labels: np.ndarray) -> np.ndarray:
    """The labels that occur more than once, increasing."""
    values, counts = np.unique(labels, return_counts=True)
    return values[counts > 1]


def degenerate_groups_unsorted(lam: np.ndarray, tol: float) -> np.ndarray:
    """:func:`degenerate_groups` for eigenvalues in any order (branch order)."""
    idx = np.argsort(lam.imag, kind="stable")
    lab = np.empty(lam.size, int)
    lab[idx] = degenerate_groups(lam[idx], tol)
    return lab


def _same_shape(Q, lam, W, thr, low_f) -> np.ndarray:
    """Pairs of modes of one speed with NCO above ``thr`` (or, if one is near f = 0, whose
    conjugate shapes have it: the conjugate continuation makes them rivals of each other)."""
    same = nco(Q, Q, W) > thr
    low = lam.imag < low_f * np.abs(lam)
    if not low.any():  # no mode near f = 0: no conjugate rivals
        return same
    near0 = low[:, None] | low[None, :]
    return same | (near0 & (nco(Q.conj(), Q, W) > thr))


def _components(labels: np.ndarray, linked: np.ndarray) -> np.ndarray:
    """Connected components of the union of "same label" and the boolean adjacency ``linked``."""
    R = (linked | linked.T | (labels[:, None] == labels[None, :])).astype(np.int64)
    while True:  # transitive closure by squaring (n is the basis size: tiny)
        R2 = ((R @ R) > 0).astype(np.int64)
        if np.array_equal(R2, R):
            return np.argmax(R > 0, axis=1)  # label = smallest index in the component
        R = R2


@dataclass(frozen=True, eq=False)
class _State:
    Omega: float
    lam: np.ndarray  # (n_b,) in branch order
    Q: np.ndarray  # (n, n_b) in branch order
    lam_prev: np.ndarray | None  # at the previous tracked point (predictor)
    Omega_prev: float | None


def _match(state: _State, new: ModeSet, W, s: TrackSettings):
    """Assignment branch -> column of ``new``. Returns ``perm`` (column per branch), ``best``
    (NCO per branch), ``ambiguous`` (a weak or contested match) and ``crossing`` (two branches
    exchange their frequency order)."""
    lam_pred = state.lam
    if state.lam_prev is not None and state.Omega != state.Omega_prev:
        slope = (state.lam - state.lam_prev) / (state.Omega - state.Omega_prev)
        lam_pred = state.lam + slope * (new.Omega - state.Omega)
    S, ga, gb = _score(state.Q, state.lam, new.Q, new.lam, W, s.degenerate_tol)
    # a branch reaching f = 0 comes back as the conjugate root (f > 0 kept): allow the match with
    # the conjugate shape for branches near zero frequency (not elsewhere: conj of a forward
    # mode of a symmetric rotor is its backward partner)
    low = (lam_pred.imag < s.low_f * np.abs(lam_pred)) | (state.lam.imag < s.low_f * np.abs(state.lam))
    if low.any():
        S[low] = np.maximum(S[low], nco(state.Q[:, low].conj(), new.Q, W))
        lam_pred = np.where(low, lam_pred.real + 1j * np.abs(lam_pred.imag), lam_pred)
    pred = np.abs(new.lam[None, :] - lam_pred[:, None]) / np.maximum(np.abs(lam_pred)[:, None], 1e-300)
    score = S - s.w_pred * np.minimum(pred, 1.0)
    if new.n_sel is not None:
        score[:, new.n_sel:] -= s.w_extra
    rows, perm = linear_assignment(-score)
    perm = perm[np.argsort(rows)]
    best = S[np.arange(perm.size), perm]
    # tie groups: degenerate subspaces and modes of the same shape at one speed (e.g. the two
    # roots of one fluid-coupled circular mode); inside them the predictor decides
    thr = 1.0 - s.margin
    ga = _components(ga, _same_shape(state.Q, state.lam, W, thr, s.low_f))
    gb = _components(gb, _same_shape(new.Q, new.lam, W, thr, s.low_f))
    row_group_of_col = np.full(new.lam.size, -1)  # group of the branch each column went to (-1: none)
    row_group_of_col[perm] = ga
    # runner-ups in the same subspace (on either side) are not rivals: rival[b, j] for branch b
    rival = (gb[None, :] != gb[perm][:, None]) & (row_group_of_col[None, :] != ga[:, None])
    second = np.where(rival.any(axis=1), np.where(rival, S, -np.inf).max(axis=1), 0.0)
    ambiguous = bool(np.any((best < s.nco_min) | (best - second < s.margin)))
    return perm, best, ambiguous, _swaps(state.lam.imag, new.lam[perm].imag, s.degenerate_tol)


def _swaps(f_old: np.ndarray, f_new: np.ndarray, tol: float) -> bool:
    """True when the assignment makes two branches exchange their frequency order (an apparent
    crossing), both gaps being above the degeneracy tolerance."""
    d_old = f_old[:, None] - f_old[None, :]
    d_new = f_new[:, None] - f_new[None, :]
    sep_old = np.abs(d_old) > tol * np.abs(f_old)[:, None]
    sep_new = np.abs(d_new) > tol * np.abs(f_new)[:, None]
    return bool(np.any((d_old * d_new < 0) & sep_old & sep_new))


def _advance(state: _State, new: ModeSet, perm) -> _State:
    return _State(new.Omega, new.lam[perm], new.Q[:, perm], state.lam, state.Omega)


def _step(state, new, solve, W, s, depth, refined):
    """Track from ``state`` to ``new``, halving the step while ambiguous. Returns (state at
    ``new``, column of ``new`` per branch, worst nco per branch, unresolved flag)."""
    perm, best, ambiguous, crossing = _match(state, new, W, s)
    if (ambiguous or crossing) and depth < s.max_depth:
        mid = 0.5 * (state.Omega + new.Omega)
        refined.append(mid)
        st_mid, _, w1, u1 = _step(state, solve(mid), solve, W, s, depth + 1, refined)
        st_new, perm, w2, u2 = _step(st_mid, new, solve, W, s, depth + 1, refined)
        return st_new, perm, np.minimum(w1, w2), u1 or u2
    return _advance(state, new, perm), perm, best, ambiguous


def track(
    solve: Callable[[float], ModeSet], speeds: np.ndarray, W: np.ndarray, settings: TrackSettings = TrackSettings()
) -> Tracking:
    """Follow the modes of ``solve(Omega)`` over ``speeds`` [rad/s] (increasing).

    Parameters
    ----------
    solve : callable returning a :class:`ModeSet` with the same number of modes at every speed.
    speeds : (K,) rotary speeds [rad/s], strictly increasing.
    W : (n, n) Hermitian positive definite weight (reduced mass).

    Returns
    -------
    Tracking
        with the branch order on the user grid; refined speeds are solved and used for the
        assignment but not stored.
    """
    speeds = np.asarray(speeds, float)
    if speeds.ndim != 1 or speeds.size < 1 or np.any(np.diff(speeds) <= 0):
        raise ValueError(f"speeds: got {speeds!r}; expected a strictly increasing 1-D array")
    sets = [solve(O) for O in speeds]
    n_b = sets[0].lam.size if sets[0].n_sel is None else sets[0].n_sel
    if any((m.lam.size if m.n_sel is None else m.n_sel) != n_b for m in sets):
        raise ValueError(f"solve: got mode counts {[m.lam.size if m.n_sel is None else m.n_sel for m in sets]}; "
                         f"expected the same count at every speed")
    K = speeds.size
    order = np.zeros((K, n_b), int)
    order[0] = np.arange(n_b)
    qual = np.ones((K, n_b))
    amb = np.zeros(K, bool)
    refined: list[float] = []
    state = _State(speeds[0], sets[0].lam[:n_b], sets[0].Q[:, :n_b], None, None)
    for k in range(1, K):
        new = sets[k]
        state, order[k], qual[k], amb[k] = _step(state, new, solve, W, settings, 0, refined)
    return Tracking(tuple(sets), order, qual, np.array(sorted(refined)), amb)

