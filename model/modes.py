"""Modal basis, modal reduction and the full-order quadratic eigenproblem (paper §3.2).

The basis ``Phi`` holds the ``n`` lowest undamped modes of the non-rotating pencil
``(K_s, M)``, ``K_s = sym(K_a + K_geo + K_b)`` (the symmetric part: K_GT may be slightly
non-symmetric; the full K(Omega) is projected afterwards), computed by sparse shift-invert
(``eigsh`` with a negative shift ``sigma`` so that rigid-body modes do not make the shifted
matrix singular). ``Phi`` is mass-normalised (``Phi^T M Phi = I``).

Reduced matrices (eq. 10): ``m = Phi^T M Phi``, ``c(Omega) = Phi^T C(Omega) Phi + c_eta``,
``k(Omega) = Phi^T K(Omega) Phi``, with the modal viscous fluid damping (§3.2, refs 28-29)

.. math::  c_{\\eta,j} = \\tilde m_a \\sqrt{2 \\tilde\\eta \\omega_j} / (\\tilde R_{fe} - \\tilde R_{fi})
           \\int_{annulus} (u_j^2 + v_j^2)\\,dz

(the paper writes ``Phi_j^T Phi_j m_a sqrt(2 eta omega_j / (R_fe - R_fi)^2)``; we read the product
``Phi_j^T Phi_j m_a`` as the added fluid mass of mode j over the annuli, which makes c_eta a
modal damping in N s/m per unit modal coordinate; means over the annuli, ``lateral_l2`` lumped).
"""
from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .linearize import LinearModel


def single_blas():
    """Context with one BLAS thread when ``threadpoolctl`` is installed (else a no-op).

    The eigen-solves here are many small dense problems and ARPACK's short vector operations,
    for which OpenBLAS thread start-up costs more than it saves (paper-3d basis: 0.9 s with two
    threads, 0.08 s with one)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return nullcontext()
    return threadpool_limits(1, "blas")


@dataclass(frozen=True, eq=False)
class ModalBasis:
    """``Phi (n_free, n)`` mass-normalised modes, ``omega (n,)`` their circular frequencies
    [rad/s] at Omega = 0 without damping, ``sigma`` the shift used [rad^2/s^2]."""

    Phi: np.ndarray
    omega: np.ndarray
    sigma: float

    @property
    def n(self) -> int:
        return int(self.omega.size)


@dataclass(frozen=True, eq=False)
class Reduced:
    """Reduced pieces, all ``(n, n)``: ``m``, ``c0 = Phi^T C_ad Phi + c_eta``, ``g = Phi^T G Phi``,
    ``k0 = Phi^T (K_a + K_geo + K_b) Phi``, ``k_fe = Phi^T K_fe Phi``; ``c_eta (n,)`` diagonal;
    ``m_class``, ``k_class``: (3, n, n) F, T, L parts of ``Phi^T M_a Phi``, ``Phi^T K_a Phi``."""

    m: np.ndarray
    c0: np.ndarray
    g: np.ndarray
    k0: np.ndarray
    k_fe: np.ndarray
    c_eta: np.ndarray
    m_class: np.ndarray
    k_class: np.ndarray

    def at(self, Omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(m, c(Omega), k(Omega))`` at speed Omega [rad/s]."""
        return self.m, self.c0 + Omega * self.g, self.k0 + Omega**2 * self.k_fe


def modal_basis(lm: LinearModel, n: int, sigma: float = -1.0) -> ModalBasis:
    """Lowest ``n`` modes of ``(sym(K_a + K_geo + K_b), M)`` by shift-invert about ``sigma``.

    Raises
    ------
    ValueError
        if ``n`` is not in ``1 .. n_free - 1``.
    """
    if not (1 <= n < lm.n):
        raise ValueError(f"n_modes: got {n}; expected an integer in 1..{lm.n - 1}")
    K0 = lm.K0()
    Ks = (0.5 * (K0 + K0.T)).tocsc()
    M = sp.csc_matrix(lm.M)
    if lm.n <= 200:  # small constructed systems: dense is exact and cheaper
        w, V = sla.eigh(Ks.toarray(), M.toarray())
        w, V = w[:n], V[:, :n]
    else:
        with single_blas():
            v0 = np.random.default_rng(0).standard_normal(lm.n)  # reproducible runs
            w, V = spla.eigsh(Ks, k=n, M=M, sigma=sigma, which="LM", v0=v0)
        idx = np.argsort(w)
        w, V = w[idx], V[:, idx]
    V = V / np.sqrt(np.einsum("ij,ij->j", V, M @ V))
    return ModalBasis(Phi=V, omega=np.sqrt(np.maximum(w, 0.0)), sigma=float(sigma))


def _project(A, Phi):
    return Phi.T @ (A @ Phi)


def modal_fluid_damping(lm: LinearModel, basis: ModalBasis) -> np.ndarray:
    """Diagonal ``c_eta (n,)`` [N s/m per modal unit] (module docstring); zeros when dry."""
    fm = lm.fluid_mean
    if fm is None or lm.lateral_l2 is None or fm.eta <= 0:
        return np.zeros(basis.n)
    l2 = np.einsum("ij,ij->j", basis.Phi, lm.lateral_l2 @ basis.Phi)
    return fm.m_a * np.sqrt(2.0 * fm.eta * basis.omega) / (fm.R_fe - fm.R_fi) * l2


def reduce_model(lm: LinearModel, basis: ModalBasis) -> Reduced:
    """Project the linear model once on ``basis`` (O(nnz n + n_free n^2))."""
    P = basis.Phi
    c_eta = modal_fluid_damping(lm, basis)
    return Reduced(
        m=_project(lm.M, P),
        c0=_project(lm.C_ad, P) + np.diag(c_eta),
        g=_project(lm.G, P),
        k0=_project(lm.K0(), P),
        k_fe=_project(lm.K_fe, P),
        c_eta=c_eta,
        m_class=np.array([_project(A, P) for A in lm.M_class]),
        k_class=np.array([_project(A, P) for A in lm.K_class]),
    )


def reduce(lm: LinearModel, basis: ModalBasis, Omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reduced ``(m, c, k)`` at speed Omega [rad/s] (eq. 10)."""
    return reduce_model(lm, basis).at(Omega)


def qep_modes(m: np.ndarray, c: np.ndarray, k: np.ndarray, n_keep: int | None = None, extra_low_f: float | None = None):
    """Eigenpairs of ``(r^2 m + r c + k) q = 0`` with ``Im r > 0``, as the linear 2n problem.

    ``A = [[0, I], [-m^-1 k, -m^-1 c]]``; eigenvalues ``r = 2 pi (alpha + j f)``. Returns
    ``lam (p,)`` sorted by increasing ``Im`` and ``Q (n, p)`` normalised to ``q^H m q = 1``, the
    largest component real. Without ``n_keep``: the roots with ``f > 0`` only. With ``n_keep``
    (``<= n``): exactly ``n_keep`` roots, those with ``f > 0`` completed by the least damped real
    roots (``f = 0``: a branch that has reached zero frequency, or a rigid-body mode), so that
    the count stays fixed across speeds; real roots come first in the order.

    With ``n_keep`` and ``extra_low_f``, the ``n_keep`` roots are followed by the other roots a
    branch near zero frequency may continue on (the mode tracker chooses among them,
    :class:`drillstring.model.tracking.ModeSet` ``n_sel``): the real roots not kept, and the
    conjugates (``f < 0``) of the kept roots with ``0 < Im r < extra_low_f |r|``. The per-speed rule
    alone cannot tell which branches a root near the real axis belongs to: where two real roots of
    two branches meet and leave the axis as a conjugate pair ``alpha +- j eps``, it keeps one of them
    as one branch and drops a real root of another branch in exchange (a jump of that branch's
    ``alpha``, e.g. short-3d in the transient reading at 182 rpm).
    """
    n = m.shape[0]
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -np.linalg.solve(m, k)
    A[n:, n:] = -np.linalg.solve(m, c)
    lam, Z = sla.eig(A)
    cplx = np.flatnonzero(lam.imag > 0)
    cplx = cplx[np.argsort(lam[cplx].imag)]
    extra = np.zeros(0, int)
    if n_keep is not None:
        real = np.flatnonzero(lam.imag == 0)
        real = real[np.argsort(-lam[real].real, kind="stable")]
        n_real = max(0, n_keep - cplx.size)
        kept = np.concatenate([real[:n_real], cplx])[:n_keep]
        if extra_low_f is not None:
            low = kept[(lam[kept].imag > 0) & (lam[kept].imag < extra_low_f * np.abs(lam[kept]))]
            conj = np.array([int(np.argmin(np.abs(lam - np.conj(lam[i])))) for i in low], int)
            extra = np.concatenate([real[n_real:], conj])
        cplx = kept
    cplx = np.concatenate([cplx, extra])
    lam, Q = lam[cplx], Z[:n, cplx]
    Q = Q / np.sqrt(np.real(np.einsum("ij,ij->j", Q.conj(), m @ Q)))
    big = Q[np.argmax(np.abs(Q), axis=0), np.arange(Q.shape[1])]
    return lam, Q * (np.abs(big) / big)


def full_order_eigs(lm: LinearModel, Omega: float, n: int, sigma: complex | None = None):
    """Lowest ``n`` modes in rotation of the unreduced problem (eq. 9) at speed Omega [rad/s].

    Shift-invert on the companion pencil ``A z = r B z``, ``A = [[0, I], [-K, -C]]``,
    ``B = diag(I, M)``: ``(A - sigma B)^-1 B`` is applied with one sparse LU of
    ``P(sigma) = K + sigma C + sigma^2 M`` (n_free x n_free, complex), never a 2N matrix:
    ``(A - s B)[a; b] = [x; y]`` gives ``P(s) a = -(y + (C + s M) x)``, ``b = x + s a``.

    Parameters
    ----------
    sigma : shift [rad/s]; default ``-1 + 0j`` (just left of the origin, so the lowest |r|
        come first; a negative real part keeps P(sigma) regular with rigid-body modes).

    Returns
    -------
    lam (n,) complex [rad/s] sorted by Im (Im > 0 only), X (n_free, n) complex shapes with
    ``X^H M X = 1``.
    """
    s = complex(-1.0 if sigma is None else sigma)
    M = sp.csc_matrix(lm.M, dtype=complex)
    C = sp.csc_matrix(lm.C(Omega), dtype=complex)
    K = sp.csc_matrix(lm.K(Omega), dtype=complex)
    N = lm.n
    lu = spla.splu((K + s * C + s * s * M).tocsc())
    CsM = (C + s * M).tocsr()

    def op(z):
        x, y = z[:N], M @ z[N:]
        a = lu.solve(-(y + CsM @ x))
        return np.concatenate([a, x + s * a])

    L = spla.LinearOperator((2 * N, 2 * N), matvec=op, dtype=complex)
    k = min(2 * n + 6, 2 * N - 2)
    v0 = np.random.default_rng(0).standard_normal(2 * N).astype(complex)  # reproducible runs
    with single_blas():
        mu, Z = spla.eigs(L, k=k, which="LM", tol=1e-12, v0=v0)
    lam = s + 1.0 / mu
    keep = lam.imag > 0
    lam, X = lam[keep], Z[:N, keep]
    idx = np.argsort(lam.imag)[:n]
    lam, X = lam[idx], X[:, idx]
    X = X / np.sqrt(np.real(np.einsum("ij,ij->j", X.conj(), M @ X)))
    return lam, X
