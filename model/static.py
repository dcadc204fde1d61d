"""Static and quasi-static equilibrium of the string in the well (paper §3.1, eqs. 5-8).

Solves ``K_a delta = F_s + F_cs(delta)`` on the free dofs by Newton-Raphson with the exact nodal
contact Jacobian and a backtracking line search on the residual norm.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .contact import ContactLaw, friction_direction, static_contact
from .errors import ConvergenceError  # noqa: F401  (raised here; re-exported)
from .loads import bit_loads, element_to_nodal_rotations, gravity_load
from .mesh import Mesh


@dataclass(frozen=True)
class StaticSettings:
    """Newton controls.

    eps0 : tolerance on ``|d delta| / |delta|`` (paper §3.1); rtol : on the residual relative to
    the load scale; max_iter : iterations of the final stage; k_start, k_factor : first stop
    stiffness (fraction of k_c) and the factor between continuation stages; stage_rtol,
    stage_iter : looser tolerance and iteration cap of intermediate stages.
    """

    eps0: float = 1e-9
    rtol: float = 1e-8
    max_iter: int = 60
    k_start: float = 1e-7
    k_factor: float = 30.0
    stage_rtol: float = 1e-6
    stage_iter: int = 30


@dataclass(frozen=True, eq=False)
class StaticState:
    """Quasi-static state (SI units, nodal frames).

    delta : (n_dofs,) displacements [m, rad]; Omega : rotary speed used for friction [rad/s];
    friction : whether static friction (mu_s) was applied.
    Node fields (n_nodes,): radial_displacement r [m], normal_force K_c(G) G [N] (positive in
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
    trip_speed: float = 0.0  # axial speed of the string, + downhole [m/s]; friction: contact.friction_direction


def contact_forces(p: StaticProblem, delta: np.ndarray):
    """Global contact force vector and its sparse Jacobian ``dF_cs/d delta`` (eqs. 7-8)."""
    n = p.nodes
    m = p.mesh
    c_t, c_a = friction_direction(p.sense, p.Omega, p.trip_speed, m.contact_radius[n])
    c = static_contact(delta[6 * n], delta[6 * n + 1], m.clearance[n], m.contact_radius[n], m.mu_s[n], p.law, c_t, c_a)
    F = np.zeros(m.n_dofs)
    F[6 * n] = c.F[:, 0]
    F[6 * n + 1] = c.F[:, 1]
    F[6 * n + 2] = c.F_z
    F[6 * n + 5] = c.T
    Jn = np.concatenate([c.J[:, :2], c.J_z[:, None], c.J[:, 2:]], axis=1)  # rows (u, v, w, theta_z)
    rows = (6 * n[:, None, None] + np.array([0, 1, 2, 5])[None, :, None]) * np.ones((1, 1, 2), int)
    cols = (6 * n[:, None, None] + np.array([0, 1])[None, None, :]) * np.ones((1, 4, 1), int)
    J = sp.csr_matrix((Jn.ravel(), (rows.ravel(), cols.ravel())), shape=(m.n_dofs, m.n_dofs))
    return F, J, c


def solve_static(
    problem: StaticProblem, settings: StaticSettings = StaticSettings(), delta0: np.ndarray | None = None
) -> StaticState:
    """Newton-Raphson on ``R(delta) = K delta - F_s - F_cs(delta) = 0`` (free dofs).

    Start ``delta0 = K^-1 F_s`` (paper §3.1) unless given. Each Newton step
    ``d delta = -(K - dF_cs/d delta)^-1 R`` uses the exact nodal Jacobian and a backtracking
    (halving) line search on ``|R|``. Robustness for real wells comes from continuation in the
    stop stiffness: a node sliding along the wall by ``s`` in a linear step lands ``s^2/(2r)``
    outside it, a spurious force ``k_c s^2/(2r)`` that stalls Newton when ``k_c`` is large. The
    solve therefore walks ``k_c`` up from ``settings.k_start * k_c`` by ``settings.k_factor``
    per stage, each stage starting from the previous solution; a stage that fails is retried
    with a smaller factor. Converged when ``|d delta|/|delta| < eps0`` and ``|R| < rtol * scale``
    (scale = ``|F_s|`` + sum of contact force magnitudes) at the nominal ``k_c``.

    Raises
    ------
    ConvergenceError
        when a stage does not converge even with the smallest stiffness increment, or the final
        stage misses the tolerances in ``max_iter`` iterations.
    """
    p = problem
    free = p.free
    delta = np.zeros(p.mesh.n_dofs)
    if delta0 is None:
        delta[free] = spla.spsolve(p.K[free][:, free].tocsc(), p.F_s[free])
    else:
        delta[free] = delta0[free]
    history: list = []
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
            settings.max_iter if final else settings.stage_iter, history, 10.0**log_target,
        )
        if ok:
            delta, log_k = d_new, log_target
            if final:
                return _state(p, delta, R, c, len(history), history)
            log_step = min(log_step * 1.5, np.log10(settings.k_factor))
            continue
        if log_step < 0.25 or (final and log_k == 0.0):
            last = history[-1]
            raise ConvergenceError(
                f"static solve did not converge after {len(history)} Newton iterations "
                f"(stop stiffness {law.k_c:.3g} N/m of {k_nom:.3g}): relative residual {last[0]:.3e} "
                f"(tolerance {settings.rtol:.1e}), relative step {last[1]:.3e} (tolerance {settings.eps0:.1e})"
            )
        log_step *= 0.5


def _newton(p: StaticProblem, delta, rtol, eps0, max_iter, history, stage):
    """Newton iterations at one stop stiffness. Returns (converged, delta, contact, R, iterations)."""
    free = p.free
    K = p.K

    def residual(d):
        F, J, c = contact_forces(p, d)
        return K @ d - p.F_s - F, J, c

    R, J, c = residual(delta)
    f_scale = np.linalg.norm(p.F_s) + 1.0
    for it in range(1, max_iter + 1):
        A = (K - J)[free][:, free].tocsc()
        step = np.zeros_like(delta)
        step[free] = -spla.splu(A, permc_spec="NATURAL").solve(R[free])  # banded along the string
        r0 = np.linalg.norm(R[free])
        alpha = 1.0
        while True:
            trial = delta + alpha * step
            R_t, J_t, c_t = residual(trial)
            if np.linalg.norm(R_t[free]) <= (1.0 - 1e-4 * alpha) * r0 or alpha <= 1.0 / 64:
                break
            alpha *= 0.5
        delta, R, J, c = trial, R_t, J_t, c_t
        res = float(np.linalg.norm(R[free]) / (f_scale + np.abs(c.f).sum()))
        rel_step = float(alpha * np.linalg.norm(step) / max(np.linalg.norm(delta), 1e-300))
        history.append((res, rel_step, alpha, int(np.count_nonzero(c.r > p.mesh.clearance[p.nodes])), stage))
        if rel_step < eps0 and res < rtol:
            return True, delta, c, R, it
        if not np.isfinite(res):
            break
    return False, delta, c, R, max_iter


def _state(p: StaticProblem, delta, R, c, iterations, history) -> StaticState:
    m = p.mesh
    n = p.nodes
    f = np.zeros(m.n_nodes)
    f[n] = np.where(c.r > 0, c.f, 0.0)
    T = np.zeros(m.n_nodes)
    T[n] = c.T
    u = delta.reshape(-1, 6)
    r = np.hypot(u[:, 0], u[:, 1])
    # element axial force and torque from element-frame end values
    R_a, R_b = element_to_nodal_rotations(m)
    d1 = np.einsum("eij,ej->ei", R_a, u[:-1, 0:3]), np.einsum("eij,ej->ei", R_a, u[:-1, 3:6])
    d2 = np.einsum("eij,ej->ei", R_b, u[1:, 0:3]), np.einsum("eij,ej->ei", R_b, u[1:, 3:6])
    S = np.pi * (m.r_out**2 - m.r_in**2)
    Ip = 0.5 * np.pi * (m.r_out**4 - m.r_in**4)
    axial = m.E * S / m.length * (d2[0][:, 2] - d1[0][:, 2])
    torque = m.G * Ip / m.length * (d1[1][:, 2] - d2[1][:, 2])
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


def static_problem(mesh: Mesh, K_a: sp.spmatrix, free, fixed, law: ContactLaw, g: float, wob: float,
                   tob: float, Omega: float, friction: bool = True, trip_speed: float = 0.0) -> StaticProblem:
    """Build the static problem: buoyed weight, WOB/TOB at the bit, stops at ``mesh.can_contact``;
    friction against the sliding velocity (``Omega`` [rad/s], ``trip_speed`` [m/s], + downhole)."""
    sense = (float(np.sign(Omega)) or float(trip_speed != 0.0)) if friction else 0.0
    F_s = gravity_load(mesh, g) + bit_loads(mesh, wob, tob, float(np.sign(Omega)))
    return StaticProblem(
        mesh=mesh, K=sp.csr_matrix(K_a), F_s=F_s, free=np.asarray(free), fixed=np.asarray(fixed), law=law,
        nodes=np.flatnonzero(mesh.can_contact), sense=sense, Omega=float(Omega), trip_speed=float(trip_speed),
    )
