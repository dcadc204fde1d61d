"""Static and quasi-static equilibrium of the string in the well (paper §3.1, eqs. 5-8).

Solves ``(K_a + K_GF(F_a)) delta = F_s + F_cs(delta)`` on the free dofs by Newton-Raphson with
the exact nodal contact Jacobian and a backtracking line search on the residual norm. ``F_a`` is
the element axial force of the solution itself (stress stiffening, on by default; the paper's
eq. 5 has ``K_a`` alone, ``StaticProblem.stiffening = False``), found by a fixed point on
``F_a`` around the Newton solves.

Why the stress stiffening: without it the lateral stiffness of a string in tension is its
bending stiffness alone. A vertical stretch of length ``L`` then has a lowest lateral
stiffness ``~ E I (pi/L)^4 L`` (1e-5 N/m for 1000 m of 5 in pipe), the lateral loads it feels
(1e-3 N from the bend below) move it across the hole, every node of it touches the wall and the
Newton iterations stall on this nearly singular system (the corpus wells with a vertical
section > ~1 km did not converge). The tension ``F_a`` of such a stretch adds ``F_a / l`` per
node (1e5 N/m): the taut string stays centred, as it does in a real well.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from threadpoolctl import threadpool_limits

from .assembly import assemble, elastic_stiffness, rotation_triads
from .contact import ContactLaw, friction_direction, static_contact
from .elements import geometric_axial
from .errors import ConvergenceError  # noqa: F401  (raised here; re-exported)
from .loads import bit_loads, element_to_nodal_rotations, gravity_load
from .mesh import Mesh, dofs


@dataclass(frozen=True)
class StaticSettings:
    """Newton controls.

    eps0 : tolerance on ``|d delta| / |delta|`` (paper §3.1); rtol : on the residual relative to
    the load scale; max_iter : iterations of the final stage; k_start, k_factor : first stop
    stiffness (fraction of k_c) and the factor between continuation stages; stage_rtol,
    stage_iter : looser tolerance and iteration cap of intermediate stages; axial_rtol :
    tolerance of the axial-force fixed point (stress stiffening), ``max |F_a(delta) - F_a| <=
    axial_rtol * max |F_a|``; axial_iter : its largest number of final-stage re-solves;
    start_springs : start from ``(K + k_start k_c P)^-1 F_s`` (``P`` the lateral dofs of the stop
    nodes: a centred start of the first stage) instead of ``K^-1 F_s``, which in a long
    unsupported (compressed or untensioned) stretch is metres off the axis. Defaults measured on
    the 27-well corpus (tests/corpus.py) and the examples: with springs and ``k_start = 1e-6``
    the 2 km-vertical wells take 22-42 Newton iterations instead of 62-100, the others 14-28.
    """

    eps0: float = 1e-9
    rtol: float = 1e-8
    max_iter: int = 60
    k_start: float = 1e-6
    k_factor: float = 30.0
    stage_rtol: float = 1e-6
    stage_iter: int = 30
    axial_rtol: float = 1e-6
    axial_iter: int = 6
    start_springs: bool = True


@dataclass(frozen=True, eq=False)
class StaticState:
    """Quasi-static state (SI units, nodal frames).

    delta : (n_dofs,) displacements [m, rad]; Omega : rotary speed used for friction [rad/s];
    friction : whether static friction (mu_s) was applied.
    Node fields (n_nodes,): radial_displacement r [m], normal_force f(G) [N] (contact.normal_force_magnitude, positive in
    contact, exactly 0 at nodes without a stop), friction_force |mu_s K_c G| [N],
    friction_torque about the string axis [N m] (negative: against a positive rotation),
    in_contact (r > j0).
    Element fields (n_el,): axial_force [N] (tension positive), torque [N m] (torque transmitted
    from the string above to the string below, positive in the sense of the rotation: ``G I_p /
    l (theta_z1 - theta_z2)``; the paper's T_a with its bit-upward numbering).
    hook_load [N]: axial force the top support carries (positive when holding the string up);
    surface_torque [N m]: torque the top support applies about the string axis.
    converged, iterations, residual (relative), history: per Newton iteration (residual, step, alpha,
    n_contact, stop-stiffness fraction of the continuation stage).
    """

    delta: np.ndarray
    Omega: float
    friction: bool
    radial_displacement: np.ndarray
    normal_force: np.ndarray
    friction_force: np.ndarray
    friction_torque: np.ndarray
    in_contact: np.ndarray
    axial_force: np.ndarray
    torque: np.ndarray
    hook_load: float
    surface_torque: float
    converged: bool
    iterations: int
    residual: float
    history: tuple = field(default_factory=tuple)

    @property
    def element_twist(self) -> np.ndarray:
        """Axis-convention element torque ``G I_p / l (theta_z2 - theta_z1)`` = ``-torque`` [N m]."""
        return -self.torque


@dataclass(frozen=True)
class StaticProblem:
    """Everything the Newton loop needs, on the full dof set (fixed dofs kept at 0)."""

    mesh: Mesh
    K: sp.csr_matrix  # (n_dofs, n_dofs)
    F_s: np.ndarray  # (n_dofs,)
    free: np.ndarray
    fixed: np.ndarray
    law: ContactLaw
    nodes: np.ndarray  # indices of the nodes with a stop
    sense: float  # sign of Omega when friction is on (+1 at Omega = 0 with a trip speed), else 0
    Omega: float
    reading: str = "paper"  # rotation reading of K, F_s and the reported torque (assembly.rotation_triads)
    stiffening: bool = False  # add K_GF of the state's own axial force
    trip_speed: float = 0.0  # axial speed of the string, + downhole [m/s]; friction: contact.friction_direction


def contact_forces(p: StaticProblem, delta: np.ndarray):
    """Global contact force vector and its sparse Jacobian ``dF_cs/d delta`` (eqs. 7-8)."""
    F, c = _contact_vector(p, delta)
    rows, cols = _jacobian_pattern(p.nodes)
    J = sp.csr_matrix((_jacobian_values(c).ravel(), (rows.ravel(), cols.ravel())), shape=(p.mesh.n_dofs,) * 2)
    return F, J, c


def _stop_data(p: StaticProblem):
    """What :func:`_contact_vector` needs of the stop nodes, fixed within one Newton solve:
    ``(ix, clearance, contact radius, mu_s, c_t, c_a)``, ``ix`` the (n_stops, 4) global indices of
    their u, v, w, theta_z."""
    n = p.nodes
    m = p.mesh
    c_t, c_a = friction_direction(p.sense, p.Omega, p.trip_speed, m.contact_radius[n])
    return dofs(n, ("u", "v", "w", "theta_z")), m.clearance[n], m.contact_radius[n], m.mu_s[n], c_t, c_a


def _contact_vector(p: StaticProblem, delta: np.ndarray, stops=None):
    """Global contact force vector ``F_cs(delta)`` [N, N m] and the nodal contact (with its Jacobian);
    ``stops``: :func:`_stop_data` of ``p`` (made here when not given)."""
    ix, j0, r_c, mu, c_t, c_a = _stop_data(p) if stops is None else stops
    m = p.mesh
    c = static_contact(delta[ix[:, 0]], delta[ix[:, 1]], j0, r_c, mu, p.law, c_t, c_a)
    F = np.zeros(m.n_dofs)
    F[ix[:, 0]], F[ix[:, 1]], F[ix[:, 2]], F[ix[:, 3]] = c.F[:, 0], c.F[:, 1], c.F_z, c.T
    return F, c


def _jacobian_pattern(n: np.ndarray):
    """Rows (dofs u, v, w, theta_z) and columns (u, v) of the contact Jacobian, each (m, 4, 2)."""
    ix = dofs(n, ("u", "v", "w", "theta_z"))
    return np.broadcast_to(ix[:, :, None], (ix.shape[0], 4, 2)), np.broadcast_to(ix[:, None, :2], (ix.shape[0], 4, 2))


def _jacobian_values(c) -> np.ndarray:
    """Values (m, 4, 2) of the contact Jacobian on :func:`_jacobian_pattern`."""
    return np.concatenate([c.J[:, :2], c.J_z[:, None], c.J[:, 2:]], axis=1)


def solve_static(
    problem: StaticProblem, settings: StaticSettings = StaticSettings(), delta0: np.ndarray | None = None,
    stalled=None, stiffening=None,
) -> StaticState:
    """Newton-Raphson on ``R(delta) = K delta - F_s - F_cs(delta) = 0`` (free dofs).

    Start ``delta0 = (K + k_start k_c P)^-1 F_s`` (``settings.start_springs``; the paper's §3.1
    ``K^-1 F_s`` without) unless given. Each Newton step
    ``d delta = -(K - dF_cs/d delta)^-1 R`` uses the exact nodal Jacobian and a backtracking
    (halving) line search on ``|R|``. Robustness for real wells comes from continuation in the
    stop stiffness: a node sliding along the wall by ``s`` in a linear step lands ``s^2/(2r)``
    outside it, a spurious force ``k_c s^2/(2r)`` that stalls Newton when ``k_c`` is large. The
    solve therefore walks ``k_c`` up from ``settings.k_start * k_c`` by ``settings.k_factor``
    per stage, each stage starting from the previous solution; a stage that fails is retried
    with a smaller factor. Converged when ``|d delta|/|delta| < eps0`` and ``|R| < rtol * scale``
    (scale = ``|F_s|`` + sum of contact force magnitudes) at the nominal ``k_c``.

    ``stalled(problem, delta, residuals)`` (optional): asked after each Newton iteration of a stage
    that has not converged yet, with the stage's problem, its iterate and the relative residuals of
    its iterations so far; True ends the stage as not converged before its iteration cap, and the
    continuation goes on as after any failed stage (a smaller stiffness increment from the last
    converged stage, or the ConvergenceError). A failed stage's iterate is discarded, so a
    ``stalled`` that only ends stages that would fail anyway leaves the path and the result of the
    solve as they are and only saves the iterations (``model.tnd.lockup_stalled``).
    ``stiffening`` (optional): the :func:`axial_stiffening` of the problem's mesh and reading,
    made once for many problems on one mesh (it depends on the mesh and the reading only).

    Raises
    ------
    ConvergenceError
        when a stage does not converge even with the smallest stiffness increment, or the final
        stage misses the tolerances in ``max_iter`` iterations.
    """
    with threadpool_limits(limits=1):  # small banded solves: BLAS threads only cost time on 2 cores
        return _solve_static(problem, settings, delta0, stalled, stiffening)


def _solve_static(problem: StaticProblem, settings: StaticSettings, delta0, stalled=None, stiffening=None):
    p0 = problem
    F_a = None
    if p0.stiffening:  # K_GF of the start's own axial force (a warm start), else of the loads alone
        F_a = (axial_force_estimate(p0) if delta0 is None
               else element_axial_torque(p0.mesh, np.asarray(delta0).reshape(-1, 6), p0.reading)[0])
    with_axial = ((stiffening.bind(p0) if stiffening is not None else _AxialStiffening(p0))
                  if p0.stiffening else None)
    p = with_axial(F_a) if with_axial else p0
    free = p.free
    delta = np.zeros(p.mesh.n_dofs)
    if delta0 is None:
        delta[free] = _band_system_solve(_start_matrix(p, settings)[free][:, free].tocsc(), p.F_s[free])
    else:
        delta[free] = delta0[free]
    history: list = []
    axial_passes = 0
    k_nom = p.law.k_c
    log_k = np.log10(min(settings.k_start, 1.0))
    log_step = np.log10(settings.k_factor)
    while True:
        log_target = min(log_k + log_step, 0.0) if log_k < 0.0 else 0.0
        if delta0 is not None and not history:
            log_target = 0.0  # a given start is taken as close: go straight to the nominal law
        final = log_target == 0.0
        law = replace(p.law, k_c=k_nom * 10.0**log_target)
        ok, d_new, c, R, _ = _newton(
            replace(p, law=law), delta, settings.rtol if final else settings.stage_rtol, settings.eps0 if final else np.inf,
            settings.max_iter if final else settings.stage_iter, history, 10.0**log_target, stalled,
        )
        if ok:
            delta, log_k = d_new, log_target
            if p0.stiffening:  # fixed point on the axial force: K_GF of this state's own F_a
                F_new = element_axial_torque(p.mesh, delta.reshape(-1, 6), p.reading)[0]
                moved = np.max(np.abs(F_new - F_a)) > settings.axial_rtol * max(np.max(np.abs(F_a)), 1.0)
                F_a = F_new
                p = with_axial(F_a)
                if final and moved and axial_passes < settings.axial_iter:
                    axial_passes += 1
                    continue
            if final:
                return _state(p, delta, R, c, len(history), history)
            log_step = min(log_step * 1.5, np.log10(settings.k_factor))
            continue
        if log_step < 0.25 or (final and log_k == 0.0):
            last = history[-1]
            err = ConvergenceError(
                f"static solve did not converge after {len(history)} Newton iterations "
                f"(stop stiffness {law.k_c:.3g} N/m of {k_nom:.3g}): relative residual {last[0]:.3e} "
                f"(tolerance {settings.rtol:.1e}), relative step {last[1]:.3e} (tolerance {settings.eps0:.1e})"
            )
            err.axial_force = element_axial_torque(p.mesh, d_new.reshape(-1, 6), p.reading)[0]  # of the last iterate, for a diagnosis
            raise err
        # retry halfway: from the remaining gap when the step already reached the nominal law
        # (halving a step larger than the gap would retry the same target)
        log_step = 0.5 * (min(log_step, -log_k) if log_k < 0.0 else log_step)


#: Round-off floor of the residual: ``|R| <= ROUNDOFF eps |(|K| |delta| + |F_s| + |F_cs|)|`` counts as
#: zero. Measured on the pinned tube (academic-2) refined from 100 to 6400 elements, the residual
#: at which Newton stalls is 0.23-0.25 of ``eps |(|K| |delta| + ...)|`` at every mesh size.
ROUNDOFF = 2.0


def _newton(p: StaticProblem, delta, rtol, eps0, max_iter, history, stage, stalled=None):
    """Newton iterations at one stop stiffness. Returns (converged, delta, contact, R, iterations).

    Converged when the relative step is below ``eps0`` and the residual below ``rtol`` times the
    load scale OR below the round-off floor of its own evaluation, ``ROUNDOFF eps
    |(|K| |delta| + |F_s| + |F_cs|)_free|``: ``K delta`` sums terms of size ``E I / l^3 |delta|``
    that cancel down to the loads, so the floor relative to the loads grows like ``N^2`` to
    ``N^3`` with the number of elements (a fine pinned tube of 6400 elements stalls at 7.5e-9 of
    the load scale, next to the 1e-8 tolerance; 25 600 elements could not meet it).
    """
    free = p.free
    K = p.K
    eps = np.finfo(float).eps
    solve = _BandSystem(K, p, free)
    abs_K = None
    stops = _stop_data(p)

    def residual(d):
        F, c = _contact_vector(p, d, stops)
        return K @ d - p.F_s - F, c

    K_fro = float(np.linalg.norm(K.data))  # |K|_F bounds |(|K| |d|)| and |K d| by |K|_F |d|
    F_norm = float(np.linalg.norm(p.F_s))

    def floor(d, R):  # round-off level of R = K d - F_s - F_cs (F_cs = K d - F_s - R)
        nonlocal abs_K
        r = np.linalg.norm(R[free])
        if r > 1.01 * ROUNDOFF * eps * (2.0 * K_fro * np.linalg.norm(d) + 2.0 * F_norm + r):
            return 0.0  # above a bound of the floor (triangle inequality): r <= floor is False either way
        if abs_K is None:
            abs_K = abs(K)
        Kd = K @ d
        return ROUNDOFF * eps * np.linalg.norm((abs_K @ np.abs(d) + np.abs(p.F_s) + np.abs(Kd - p.F_s - R))[free])

    R, c = residual(delta)
    f_scale = np.linalg.norm(p.F_s) + 1.0
    for it in range(1, max_iter + 1):
        step = np.zeros_like(delta)
        step[free] = -solve(c, R[free])
        r0 = np.linalg.norm(R[free])
        alpha = 1.0
        while True:
            trial = delta + alpha * step
            R_t, c_t = residual(trial)
            if np.linalg.norm(R_t[free]) <= (1.0 - 1e-4 * alpha) * r0 or alpha <= 1.0 / 64:
                break
            alpha *= 0.5
        delta, R, c = trial, R_t, c_t
        res = float(np.linalg.norm(R[free]) / (f_scale + np.abs(c.f).sum()))
        rel_step = float(alpha * np.linalg.norm(step) / max(np.linalg.norm(delta), 1e-300))
        history.append((res, rel_step, alpha, int(np.count_nonzero(c.r > p.mesh.clearance[p.nodes])), stage))
        if rel_step < eps0 and (res < rtol or np.linalg.norm(R[free]) <= floor(delta, R)):
            return True, delta, c, R, it
        if not np.isfinite(res):
            break
        if stalled is not None and stalled(p, delta, [h[0] for h in history[len(history) - it:]]):
            break
    return False, delta, c, R, max_iter


class _BandSystem:
    """Newton matrix ``A = K_ff - dF_cs/d delta`` in LAPACK band storage, solved by banded LU.

    The band of ``K_ff`` (``K`` on the free dofs, fixed within one Newton solve) is laid out once
    from ``K``'s CSR entries by :class:`_BandLayout` (no sparse slicing; the layout is kept for
    every matrix of the same pattern, free dofs and stop nodes); each solve copies it and
    subtracts the contact Jacobian's entries in place (the same ``K_ij - J_ij`` as the sparse
    difference, without building a sparse matrix), then :func:`_band_lu_solve`.
    """

    def __init__(self, K: sp.csr_matrix, p: StaticProblem, free: np.ndarray):
        self.K, self.free, self.n_dofs = K, free, p.mesh.n_dofs
        lay = _BandLayout.of(K, free, p.nodes, p.mesh.n_dofs)
        self.lay = lay
        self.kl, self.ku = lay.kl, lay.ku
        ab0 = np.zeros(lay.n_rows * lay.nf)
        ab0[lay.k_flat] = K.data[lay.k_keep]  # canonical: one entry per (row, col)
        self.ab0 = ab0.reshape((lay.n_rows, lay.nf), order="F")  # LAPACK's order: factorised in place
        self.ab = np.empty_like(self.ab0, order="F")
        self.ab_flat = self.ab.reshape(-1, order="F")  # a view (both Fortran-ordered)

    def __call__(self, c, b: np.ndarray) -> np.ndarray:
        lay = self.lay
        vals = _jacobian_values(c).ravel()[lay.keep]
        ab = self.ab
        np.copyto(ab, self.ab0)
        self.ab_flat[lay.b_flat] -= vals  # one entry per (row, col): each node's own dofs
        x = _band_lu_solve(ab, self.kl, self.ku, b)
        if x is not None:
            return x
        J = sp.csr_matrix((vals, (lay.rows[lay.keep], lay.cols[lay.keep])), shape=(self.n_dofs,) * 2)
        A = (self.K[self.free][:, self.free] - J[self.free][:, self.free]).tocsc()
        return spla.splu(A, permc_spec="NATURAL").solve(b)


class _BandLayout:
    """Where the entries of a canonical CSR ``K`` on the free dofs and of the contact Jacobian
    go in LAPACK band storage ``ab`` (``n_rows = 2 kl + ku + 1`` by ``nf``, Fortran order, as flat
    indices): ``ab[k_flat] = K.data[k_keep]`` and ``ab[b_flat] -= J`` (``keep`` of the
    Jacobian's entries on free dofs); ``kl``, ``ku`` the band widths of both patterns. One layout per (pattern, free dofs, stop nodes), cached on the last ones used."""

    _last: list = []

    def __init__(self, K: sp.csr_matrix, free: np.ndarray, nodes: np.ndarray, n_dofs: int):
        if not K.has_canonical_format:
            K.sum_duplicates()  # in place: a no-op on an assembled or summed matrix
        self.indptr, self.indices, self.free, self.nodes = K.indptr, K.indices, free, nodes
        nf = free.size
        pos = np.full(n_dofs, -1)
        pos[free] = np.arange(nf)
        rows, cols = _jacobian_pattern(nodes)
        self.rows, self.cols = rows.ravel(), cols.ravel()
        rf, cf = pos[self.rows], pos[self.cols]
        self.keep = (rf >= 0) & (cf >= 0)
        rf, cf = rf[self.keep], cf[self.keep]
        kr = pos[np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))]
        kc = pos[K.indices]
        self.k_keep = np.flatnonzero((kr >= 0) & (kc >= 0))
        kr, kc = kr[self.k_keep], kc[self.k_keep]
        off = kr - kc
        j_off = rf - cf
        self.nf = nf
        self.kl = int(max(off.max(initial=0), j_off.max(initial=0), 0))
        self.ku = int(max(-off.min(initial=0), -j_off.min(initial=0), 0))
        self.n_rows = 2 * self.kl + self.ku + 1
        self.k_flat = (self.kl + self.ku + off) + self.n_rows * kc  # Fortran order of (n_rows, nf)
        self.b_flat = (self.kl + self.ku + j_off) + self.n_rows * cf

    @classmethod
    def of(cls, K: sp.csr_matrix, free: np.ndarray, nodes: np.ndarray, n_dofs: int) -> "_BandLayout":
        def same(a, b):
            return a is b or (a.shape == b.shape and np.array_equal(a, b))

        for lay in cls._last:  # e.g. the pattern shared by K_a + K_GF(F_a) for every F_a
            if (same(lay.indptr, K.indptr) and same(lay.indices, K.indices) and same(lay.free, free)
                    and same(lay.nodes, nodes)):
                return lay
        lay = cls(K, free, nodes, n_dofs)
        cls._last[:] = [lay] + cls._last[:1]
        return lay


def _band_system_solve(A: sp.spmatrix, b: np.ndarray) -> np.ndarray:
    """``A^-1 b`` for a matrix banded along the string: banded LU, SuperLU on a zero pivot."""
    A = sp.csc_matrix(A)
    A.sum_duplicates()  # a no-op on a canonical matrix
    C = A.tocoo()
    off = C.row - C.col
    kl, ku = int(max(off.max(initial=0), 0)), int(max(-off.min(initial=0), 0))
    ab = np.zeros((2 * kl + ku + 1, A.shape[0]))
    ab[kl + ku + off, C.col] = C.data
    x = _band_lu_solve(ab, kl, ku, b)
    return x if x is not None else spla.splu(A.tocsc(), permc_spec="NATURAL").solve(b)


def _band_lu_solve(ab: np.ndarray, kl: int, ku: int, b: np.ndarray):
    """``x`` of the banded system (LAPACK storage ``ab`` with ``kl`` extra rows, overwritten) by
    dgbtrf/dgbtrs, or None when the LU reports a zero pivot."""
    lub, piv, info = sla.lapack.dgbtrf(ab, kl, ku, overwrite_ab=True)
    if info == 0:
        x, info = sla.lapack.dgbtrs(lub, kl, ku, b, piv)
        if info == 0:
            return x
    return None


def _start_matrix(p: StaticProblem, settings: StaticSettings) -> sp.csr_matrix:
    """``K`` plus, when ``settings.start_springs``, a lateral spring of the first continuation
    stiffness ``k_start k_c`` at every stop node (a centred, well-posed linear start)."""
    if not settings.start_springs:
        return p.K
    k = p.law.k_c * min(settings.k_start, 1.0)
    d = np.zeros(p.mesh.n_dofs)
    d[dofs(p.nodes, ("u", "v"))] = k
    return (p.K + sp.diags(d)).tocsr()


def axial_force_estimate(p: StaticProblem) -> np.ndarray:
    """Element axial force [N] (tension positive) from the loads alone (no contact forces): the
    element carries the sum of the external forces on the string below it projected on its axis,
    ``F_a^e = z_e . sum_{k > e} f_k`` (``f_k`` the global force of ``F_s`` at node ``k``; the
    soft-string value, the start of the axial fixed point)."""
    m = p.mesh
    f = np.einsum("nji,nj->ni", m.node_frames, p.F_s.reshape(-1, 6)[:, 0:3])  # global nodal forces
    below = np.cumsum(f[::-1], axis=0)[::-1][1:]  # (n_el, 3): sum over nodes e+1 .. n-1
    return np.einsum("ei,ei->e", m.frames[:, 2, :], below)


def axial_stiffening(p: StaticProblem) -> "_AxialStiffening":
    """The map ``F_a -> `` the problem with stiffness ``K_a + K_GF(F_a)`` of ``p`` (its mesh and
    reading), to be given to :func:`solve_static` for other problems on the same mesh and reading
    (``_AxialStiffening.bind``): e.g. the operations and friction factors of one bit depth."""
    return _AxialStiffening(p)


class _AxialStiffening:
    """The problem whose stiffness is ``K_a + K_GF(F_a)``, for many ``F_a`` on one problem
    (``p.K`` is ``K_a``): ``K_GF`` is linear in ``F_a``, and each
    entry of its block-tridiagonal pattern (6x6 node blocks) receives at most one even and one odd
    element (block ``(i, i)`` from elements ``i - 1`` and ``i``, ``(i, i +- 1)`` from one). Two
    assemblies with ``F_a`` = 1 on the even and on the odd elements give the entries per unit force,
    ``K_GF(F_a).data = d_even F_a[e_even] + d_odd F_a[e_odd]`` (``e_*`` the element of that parity
    at each entry), without assembling again. When ``K_a`` has that same CSR pattern (as
    ``model.assembly`` builds it), ``K_a + K_GF`` is the entrywise sum on it with the entries
    that cancel to 0 removed: the same matrix (values, pattern, order) as the sparse sum, without
    its pattern merge."""

    def __init__(self, p: StaticProblem):
        m = p.mesh
        self.p = p
        n_el = m.n_el
        parity = np.arange(n_el) % 2
        unit = geometric_axial(m.length, np.ones(n_el))
        K_e = assemble(m, unit * (parity == 0)[:, None, None], p.reading).tocsr()
        K_o = assemble(m, unit * (parity == 1)[:, None, None], p.reading).tocsr()
        if not (np.array_equal(K_e.indptr, K_o.indptr) and np.array_equal(K_e.indices, K_o.indices)):
            raise AssertionError("assemble: the pattern depends on the values")  # bsr -> csr keeps the blocks
        self.indptr, self.indices = K_e.indptr, K_e.indices
        row = np.repeat(np.arange(m.n_dofs), np.diff(K_e.indptr)) // 6
        col = K_e.indices // 6
        low = np.minimum(row, col)  # the element of an off-diagonal block; i - 1 or i on the diagonal
        e_even = np.where(row == col, np.where(row % 2 == 0, row, row - 1), low)
        e_odd = np.where(row == col, np.where(row % 2 == 1, row, row - 1), low)
        self.e_even, self.e_odd = np.clip(e_even, 0, n_el - 1), np.clip(e_odd, 0, n_el - 1)
        self.d_even, self.d_odd = K_e.data, K_o.data
        self._bind_K(p.K)

    def _bind_K(self, K) -> None:
        K = sp.csr_matrix(K)
        self.K_data = None
        if K.has_canonical_format and np.array_equal(K.indptr, self.indptr) and np.array_equal(K.indices, self.indices):
            self.K_data = K.data

    def bind(self, p: StaticProblem) -> "_AxialStiffening":
        """This map for another problem on the same mesh and reading (its ``K`` is ``K_a``)."""
        out = object.__new__(_AxialStiffening)
        out.__dict__.update(self.__dict__)
        out.p = p
        out._bind_K(p.K)
        return out

    def __call__(self, F_a) -> StaticProblem:
        F_a = np.asarray(F_a, dtype=float)
        data = self.d_even * F_a[self.e_even] + self.d_odd * F_a[self.e_odd]
        if self.K_data is not None:
            total = self.K_data + data
            if total.all():
                K = sp.csr_matrix((total, self.indices, self.indptr), shape=self.p.K.shape)
            else:  # as the sparse sum: the entries that cancel dropped (and with them band width)
                K = sp.csr_matrix((total, self.indices.copy(), self.indptr.copy()), shape=self.p.K.shape)
                K.eliminate_zeros()
            K.has_canonical_format = True
        else:
            K_gf = sp.csr_matrix((data, self.indices, self.indptr), shape=self.p.K.shape)
            K = (self.p.K + K_gf).tocsr()
        return replace(self.p, K=K, stiffening=False)


def _state(p: StaticProblem, delta, R, c, iterations, history) -> StaticState:
    m = p.mesh
    n = p.nodes
    f = np.zeros(m.n_nodes)
    f[n] = np.where(c.r > 0, c.f, 0.0)
    T = np.zeros(m.n_nodes)
    T[n] = c.T
    u = delta.reshape(-1, 6)
    r = np.hypot(u[:, 0], u[:, 1])
    axial, torque = element_axial_torque(m, u, p.reading)
    support = np.zeros(m.n_dofs)
    support[p.fixed] = R[p.fixed]  # K delta - F_s - F_c = force of the supports on the string
    return StaticState(
        delta=delta,
        Omega=p.Omega,
        friction=p.sense != 0,
        radial_displacement=r,
        normal_force=f,
        friction_force=np.hypot(*friction_direction(p.sense, p.Omega, p.trip_speed, m.contact_radius)) * m.mu_s * np.abs(f),
        friction_torque=T,
        in_contact=(r > m.clearance) & m.can_contact,
        axial_force=axial,
        torque=torque,
        hook_load=float(-support[2]),
        surface_torque=float(support[5]),
        converged=True,
        iterations=iterations,
        residual=history[-1][0],
        history=tuple(history),
    )


def element_axial_torque(m: Mesh, u: np.ndarray, reading: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """Element axial force and torque of the nodal displacements ``u``.

    From the element-frame end values ``d = R u`` (:func:`drillstring.model.loads.element_to_nodal_rotations`;
    the rotations by the ``reading``, ``"paper"`` or ``"bend"``, :func:`drillstring.model.assembly.rotation_triads`):
    ``N_e = E S / l (w_2 - w_1)`` [N] (tension positive) and ``T_e = G I_p / l (theta_z1 - theta_z2)``
    [N m] (the torque transmitted downhole), ``S = pi (r_o^2 - r_i^2)``, ``I_p = pi (r_o^4 - r_i^4) / 2``.

    Parameters
    ----------
    m : Mesh
    u : (n_nodes, 6) or (n_nodes, 6, k) array
        Nodal displacements in the nodal frames [m, rad]; a trailing axis gives k fields at once
        (e.g. the columns of a modal basis), the result is linear in ``u``.

    Returns
    -------
    (axial, torque) : arrays (n_el,) or (n_el, k)
    """
    R_a, R_b = element_to_nodal_rotations(m)
    Q_a, Q_b = rotation_triads(m, reading)
    w1 = np.einsum("ej,ej...->e...", R_a[:, 2, :], u[:-1, 0:3])
    w2 = np.einsum("ej,ej...->e...", R_b[:, 2, :], u[1:, 0:3])
    t1 = np.einsum("ej,ej...->e...", Q_a[:, 2, :], u[:-1, 3:6])
    t2 = np.einsum("ej,ej...->e...", Q_b[:, 2, :], u[1:, 3:6])
    S = np.pi * (m.r_out**2 - m.r_in**2)
    Ip = 0.5 * np.pi * (m.r_out**4 - m.r_in**4)
    ka, kt = m.E * S / m.length, m.G * Ip / m.length
    if u.ndim == 3:
        ka, kt = ka[:, None], kt[:, None]
    return ka * (w2 - w1), kt * (t1 - t2)


def static_problem(mesh: Mesh, K_a: sp.spmatrix | None, free, fixed, law: ContactLaw, g: float, wob: float,
                   tob: float, Omega: float, friction: bool = True, reading: str = "paper",
                   stiffening: bool = False, trip_speed: float = 0.0, K: sp.spmatrix | None = None) -> StaticProblem:
    """Build the static problem: buoyed weight, WOB/TOB at the bit, stops at ``mesh.can_contact``;
    friction against the sliding velocity (``Omega`` [rad/s], ``trip_speed`` [m/s], + downhole).

    ``reading``: how nodal rotations enter the elements and the loads (``"paper"`` or
    ``"bend"``, ``model.assembly.rotation_triads``); ``K_a`` is the elastic stiffness in the
    paper reading (``Matrices.K_a``), or None to assemble it; in the ``"bend"`` reading it is
    assembled unless ``K`` gives it (the elastic stiffness in the ``reading``, e.g. made once for
    many problems on one mesh). ``stiffening``: add ``K_GF`` of the state's axial force (module
    docstring).
    """
    sense = (float(np.sign(Omega)) or float(trip_speed != 0.0)) if friction else 0.0
    F_s = gravity_load(mesh, g, reading) + bit_loads(mesh, wob, tob, float(np.sign(Omega)))
    if K is None:
        K = elastic_stiffness(mesh, reading) if (K_a is None or reading != "paper") else sp.csr_matrix(K_a)
    return StaticProblem(
        mesh=mesh, K=K, F_s=F_s, free=np.asarray(free), fixed=np.asarray(fixed), law=law,
        nodes=np.flatnonzero(mesh.can_contact), sense=sense, Omega=float(Omega), reading=reading,
        stiffening=bool(stiffening), trip_speed=float(trip_speed),
    )
