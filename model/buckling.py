"""Buckling of the string in its well: closed-form critical loads and the stability of a static state.

Two checks (docs/outputs.md, "Buckling"):

1. Closed forms per element, with ``E I`` the bending stiffness [N m^2], ``w`` the buoyed weight
   per length [N/m], ``alpha`` the element inclination and ``r_c = r_hole - r_out`` the radial
   clearance [m]:

   - sinusoidal, Dawson & Paslay (SPE 11167, 1984): ``F_DP = 2 sqrt(E I w sin(alpha) / r_c)``;
   - helical, Chen, Lin & Cheatham (SPE Drilling Eng. 5, 1990): ``F_hel = 2 sqrt(2) sqrt(E I w sin(alpha) / r_c)``;
   - near vertical both vanish; there the first buckling of the heavy string under its own
     weight is the floor: a long string hanging in tension whose free lower end carries the
     compression ``W`` buckles at ``W = |a'_1| (E I w^2)^(1/3)``, ``a'_1 = -1.018793`` the first
     zero of the Airy derivative ``Ai'`` (``E I phi'' + (W - w s) phi = 0``, ``phi = y'``,
     ``phi'(0) = 0``: ``phi = Ai((w s - W) / (w m))``, ``m = (E I / w)^(1/3)``); the helical floor
     is Wu & Juvkam-Wold's ``5.55 (E I w^2)^(1/3)`` (SPE 25773, 1993).

   ``F_sin = max(F_DP, 1.0188 (E I w^2)^(1/3))``, ``F_hel = max(2 sqrt(2) ..., 5.55 (E I w^2)^(1/3))``
   [N, compression]. The compression of an element is its largest, at its lower end,
   ``C = max(-F_a + w cos(alpha) l / 2, 0)`` (``F_a`` the element axial force, tension positive,
   the value at its middle); the buckling margin is ``F_sin - C`` [N].

2. Stability of a found static state: the tangent stiffness of its conservative part on the
   free dofs, ``K_t = K_a + K_GF(F_a) + K_GT(T) + K_n``, ``K_n`` the tangent of the normal wall
   law at the nodes in contact (``f' n n^T + (f / r)(I - n n^T)``; the friction, circulatory,
   is left out), is factorised once by SuperLU in the string's natural (banded) order without
   pivoting, ``K_t = L U``, ``U = D L^T``: by Sylvester's law of inertia the number of negative
   pivots is the number of negative eigenvalues. When there are any, ARPACK in shift-invert
   mode about 0 gives the lowest eigenpairs (sparse, never dense); the MD span where the lowest
   mode's lateral amplitude exceeds 10 % of its peak names the place.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .assembly import assemble
from .contact import normal_force_magnitude
from .elements import geometric_axial, geometric_torque
from .loads import buoyed_weight_per_length
from .mesh import Mesh, dofs
from .static import ConvergenceError

#: ``|a'_1|``, the first zero of Ai' (scipy.special.ai_zeros(1)[1]): vertical heavy-string buckling.
AIRY_DERIVATIVE_ZERO = 1.0187929716474710
#: Wu & Juvkam-Wold's helical buckling coefficient of a vertical string [-].
VERTICAL_HELICAL = 5.55


class BucklingError(ConvergenceError):
    """No stable static equilibrium; the one-line message names the cause, MD span and numbers."""


@dataclass(frozen=True)
class BucklingLoads:
    """Closed-form critical compressions per element (module docstring), all ``(n_el,)`` [N].

    ``sinusoidal``, ``helical`` critical loads; ``dawson_paslay`` the inclined-hole term alone;
    ``vertical`` the heavy-string floor ``|a'_1| (E I w^2)^(1/3)``; ``compression`` the largest
    compression of the element, at its lower end, ``max(-F_a + w cos(alpha) l / 2, 0)``;
    ``margin`` = ``sinusoidal - compression`` (negative: buckled by the closed form).
    """

    sinusoidal: np.ndarray
    helical: np.ndarray
    dawson_paslay: np.ndarray
    vertical: np.ndarray
    compression: np.ndarray
    margin: np.ndarray


def buckling_loads(mesh: Mesh, g: float, axial_force: np.ndarray) -> BucklingLoads:
    """Closed-form sinusoidal and helical critical loads of every element (module docstring).

    Parameters
    ----------
    mesh : Mesh (radii, E, hole radius, frames); g : gravity [m/s^2];
    axial_force : (n_el,) element axial force [N], tension positive.
    """
    EI = mesh.E * np.pi / 4 * (mesh.r_out**4 - mesh.r_in**4)
    w = np.maximum(buoyed_weight_per_length(mesh) * g, 0.0)
    sin_inc = np.sqrt(np.clip(1.0 - mesh.frames[:, 2, 2] ** 2, 0.0, 1.0))
    r_c = np.maximum(mesh.r_hole - mesh.r_out, 1e-6)
    dp = 2.0 * np.sqrt(EI * w * sin_inc / r_c)
    cube = np.cbrt(EI * w**2)
    vertical = AIRY_DERIVATIVE_ZERO * cube
    sinusoidal = np.maximum(dp, vertical)
    helical = np.maximum(np.sqrt(2.0) * dp, VERTICAL_HELICAL * cube)
    compression = np.maximum(-np.asarray(axial_force, float) + 0.5 * w * mesh.frames[:, 2, 2] * mesh.length, 0.0)
    return BucklingLoads(sinusoidal=sinusoidal, helical=helical, dawson_paslay=dp, vertical=vertical,
                         compression=compression, margin=sinusoidal - compression)


@dataclass(frozen=True)
class Stability:
    """Inertia of the tangent stiffness of a static state (module docstring).

    ``n_negative`` negative eigenvalues of ``K_t``; ``lowest`` its lowest eigenvalue [N/m]
    (computed only when ``n_negative > 0``, else NaN); ``md_span`` (2,) MD range [m] of the
    lowest mode (NaN when stable).
    """

    n_negative: int
    lowest: float
    md_span: np.ndarray

    @property
    def stable(self) -> bool:
        return self.n_negative == 0


def tangent_stiffness(problem, state) -> sp.csr_matrix:
    """Conservative tangent ``K_a + K_GF + K_GT + K_n`` on the free dofs of a ``StaticProblem``
    (its ``K`` is ``K_a`` in its rotation reading) at ``state`` (a ``StaticState``)."""
    m = problem.mesh
    K = problem.K + assemble(m, geometric_axial(m.length, state.axial_force)
                             + geometric_torque(m.length, state.element_twist), problem.reading)
    nodes = np.flatnonzero(state.in_contact & m.can_contact)
    if nodes.size:
        ix = dofs(nodes, ("u", "v"))  # (n_contact, 2) global indices
        u, v = state.delta[ix[:, 0]], state.delta[ix[:, 1]]
        r = np.hypot(u, v)
        f, df = normal_force_magnitude(r, m.clearance[nodes], problem.law)
        n = np.stack([u, v], axis=1) / r[:, None]
        blk = df[:, None, None] * n[:, :, None] * n[:, None, :] + (np.maximum(f, 0.0) / r)[:, None, None] * (
            np.eye(2) - n[:, :, None] * n[:, None, :])
        rows = np.broadcast_to(ix[:, :, None], blk.shape)
        cols = np.broadcast_to(ix[:, None, :], blk.shape)
        K = K + sp.csr_matrix((blk.ravel(), (rows.ravel(), cols.ravel())), shape=K.shape)
    free = problem.free
    return sp.csr_matrix(K)[free][:, free].tocsc()


def _negative_pivots(K: sp.csc_matrix, sigma: float) -> tuple[int, object]:
    """Number of negative pivots of the no-pivoting LU (``L D L^T``) of ``K - sigma I`` and the LU."""
    A = (K - sigma * sp.identity(K.shape[0], format="csc")).tocsc() if sigma else K
    lu = spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return int(np.count_nonzero(lu.U.diagonal() < 0.0)), lu


def stability(problem, state) -> Stability:
    """Number of negative eigenvalues of :func:`tangent_stiffness`, the lowest one and its MD span.

    Inertia of ``K_t`` from one no-pivoting LU; when negative, the shift ``sigma = -1, -10, ...``
    N/m is lowered until ``K_t - sigma I`` has none (so every eigenvalue is above sigma), and
    ARPACK's shift-invert about that sigma returns the nearest eigenvalue, the lowest. A lowest
    eigenvalue found >= 0 (a spurious negative pivot of the unpivoted LU) counts as stable.
    """
    K_t = tangent_stiffness(problem, state)
    K_t = (0.5 * (K_t + K_t.T)).tocsc()
    n_neg, _ = _negative_pivots(K_t, 0.0)
    if n_neg == 0:
        return Stability(0, float("nan"), np.full(2, np.nan))
    sigma = -1.0
    while True:
        below, lu = _negative_pivots(K_t, sigma)
        if below == 0 or sigma < -1e15:
            break
        sigma *= 10.0
    vals, vecs = spla.eigsh(K_t, k=1, sigma=sigma, which="LM", OPinv=_inverse(lu))
    if vals[0] >= 0.0:
        return Stability(0, float("nan"), np.full(2, np.nan))
    mode = np.zeros(problem.mesh.n_dofs)
    mode[problem.free] = vecs[:, 0]
    amp = np.hypot(mode[0::6], mode[1::6])
    md = problem.mesh.md[amp >= 0.1 * amp.max()]
    return Stability(n_neg, float(vals[0]), np.array([md.min(), md.max()]))


def _inverse(lu) -> spla.LinearOperator:
    n = lu.shape[0]
    return spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)


def check_stable(problem, state, g: float) -> Stability:
    """Raise :class:`BucklingError` when ``state`` is not a stable equilibrium, else its Stability.

    The message names the cause (closed-form sinusoidal or helical buckling when the compression
    in the lowest mode's span exceeds the critical load there, else an unstable equilibrium), the
    MD span, the largest compression and the critical loads in it, and the lowest eigenvalue.
    """
    st = stability(problem, state)
    if st.stable:
        return st
    m = problem.mesh
    b = buckling_loads(m, g, state.axial_force)
    mid = 0.5 * (m.md[:-1] + m.md[1:])
    span = (mid >= st.md_span[0] - 1e-9) & (mid <= st.md_span[1] + 1e-9)
    if not span.any():
        span = np.abs(mid - st.md_span.mean()) == np.min(np.abs(mid - st.md_span.mean()))
    e = np.flatnonzero(span)[int(np.argmax(b.compression[span] - b.sinusoidal[span]))]
    raise BucklingError(_message("no stable static equilibrium (the state found is unstable)", b, e, st.md_span,
                                 f"lowest tangent-stiffness eigenvalue {st.lowest:.3g} N/m, {st.n_negative} negative"))


def diagnose_failure(problem, axial_force: np.ndarray, g: float, reason: str) -> str | None:
    """One-line buckling diagnosis of a failed solve from the element axial forces, or None when
    the closed forms do not predict buckling anywhere."""
    m = problem.mesh
    b = buckling_loads(m, g, axial_force)
    over = np.flatnonzero(b.margin < 0)
    if over.size == 0:
        return None
    e = over[int(np.argmin(b.margin[over]))]
    return _message(reason, b, e, np.array([m.md[over].min(), m.md[over + 1].max()]), None)


def _message(reason, b: BucklingLoads, e: int, span, extra) -> str:
    c = b.compression[e]
    if c > b.helical[e]:
        cause = f"helical buckling: compression {c / 1e3:.4g} kN > helical critical {b.helical[e] / 1e3:.4g} kN"
    elif c > b.sinusoidal[e]:
        which = "Dawson-Paslay" if b.dawson_paslay[e] >= b.vertical[e] else "vertical heavy-string"
        cause = f"sinusoidal buckling: compression {c / 1e3:.4g} kN > {which} critical {b.sinusoidal[e] / 1e3:.4g} kN"
    else:
        cause = (f"no closed-form buckling (compression {c / 1e3:.4g} kN <= sinusoidal critical "
                 f"{b.sinusoidal[e] / 1e3:.4g} kN)")
    line = f"{reason}: {cause} at MD {span[0]:.1f}-{span[1]:.1f} m"
    return line + (f"; {extra}" if extra else "")
