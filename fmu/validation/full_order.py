"""Full-order reference transient of the drillstring FMU's equations (validation of the basis).

The FMU integrates ``delta = delta_s + T q`` (``fmu/reduce.py``). Here the same equations are
integrated with the identity basis on the free dofs, on the sparse matrices (docs/fmu.md,
docs/fmu-validation.md):

.. math::

    M \\ddot x + (s_d C_{ad} + \\Omega G)\\dot x + (K_t + \\Omega^2 K_{fe}) x + M 1_\\theta \\dot\\Omega
        = f_{bias} + S_c^T F_c(S_c x, S_c \\dot x, \\Omega) + S_{bit}^T F_{bit}

with ``x`` the displacements from the quasi-static state on the free dofs [m, rad], ``S_c``,
``S_bit`` the 0/1 selectors of (u, v, theta_z) at the contact candidates and (u, v, w, theta_z) at
the bit, and the wall and bit-rock laws of ``fmu/validation/reference.py`` (eqs. 2-4). The reduced model
is exactly this system projected on ``T`` (``reduce.project``), so reduced and full order differ
only by the basis. The modal fluid damping ``c_eta`` (§3.2) is defined per mode and has no
full-order counterpart: the full-order system has none (compare dry cases).

Integrator: HHT-alpha (``alpha = 0``: the trapezoidal rule / Newmark average acceleration of the
C core) with Newton on the accelerations; iteration matrix
``S = M + (1 + alpha) (gamma h (C - J_v) + beta h^2 (K - J_x))`` (``J`` the local
contact and bit Jacobians by central differences, assembled through the selectors), factorised
with ``scipy.sparse.linalg.splu`` (dense LU for a reduced system) and kept while the step size,
the speed and the set of closed contacts stay the same (modified Newton); refreshed when Newton
is slow. Step size: uniform sub-steps ``H/N`` inside each output interval ``H``, ``N`` adapted
with the Zienkiewicz-Xie estimate ``e = (beta - 1/6) h^2 (a_1 - a_0)`` in the mass norm,
``||e||_M <= rtol (||x||_M + x_ref)``. Top drive: ``drive_mode`` 0 only (speed loop).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from drillstring.model.assembly import dof_selector
from drillstring.model.contact import ContactLaw, transient_wall_tangent

from ..reduce import transient_system
from ..transient import TransientSystem
from .reference import Params, bit_forces, wall_forces

__all__ = ["TransientSystem", "Transient", "full_order_system", "reduced_system", "integrate", "equilibrium",
           "node_selector"]


def full_order_system(case, lm, **kw) -> TransientSystem:
    """Unreduced system of ``reduce.transient_system`` with the axial bit compliance ``c_ax``
    (``K_t^-1`` at the bit w [m/N]) filled in; ``kw`` as :func:`drillstring.fmu.reduce.transient_system`."""
    ts = transient_system(case, lm, **kw)
    bit_w = ts.P_bit[2].toarray().ravel()
    c_ax = 0.0
    if bit_w.any():
        K = ts.K0.tocsc()
        try:
            c_ax = float(bit_w @ spla.splu(K).solve(bit_w))
        except RuntimeError:  # singular without the contacts: as reduce.transient_basis
            c_ax = float(bit_w @ spla.splu((lm.K_a + lm.K_geo + lm.K_b).tocsc()).solve(bit_w))
    return replace(ts, c_ax=c_ax)


def reduced_system(rm) -> TransientSystem:
    """A :class:`drillstring.fmu.reduced.ReducedModel` as a (dense) :class:`TransientSystem`."""
    names = [f for f in TransientSystem.__dataclass_fields__ if hasattr(rm, f) and f not in ("out_nodes", "weight",
                                                                                          "free", "one_theta")]
    kw = {f: getattr(rm, f) for f in names if f not in ("M", "C0", "K0", "K2", "P_c")}
    return TransientSystem(M=rm.m, C0=rm.c0, G=rm.g, K0=rm.k0, K2=rm.k2, P_c=rm.P_c.reshape(3 * rm.nc, rm.n), **kw)


def node_selector(ts: TransientSystem, lm, nodes, names) -> sp.csr_matrix:
    """Sparse ``(len(nodes) len(names), n_free)`` selector of the dofs ``names`` (``model.mesh.DOF``)
    at ``nodes`` on the free dofs (zero rows for held dofs; ``model.assembly.dof_selector``). For a
    reduced system multiply by its basis ``T``."""
    return dof_selector(lm.mesh.n_dofs, lm.free, nodes, names)


@dataclass(frozen=True, eq=False)
class Transient:
    """Samples at ``t (K,)`` [s]: ``y (K, m)`` = observation matrix times x; ``N (K, nc)`` normal
    contact forces [N], ``gap (K, nc)`` penetrations G = r - j0 [m] at the candidates; ``omega``,
    ``omega_bit`` (K,) [rad/s]; ``substeps`` (K,) sub-steps per output interval; ``x``, ``v`` the final state; counters ``n_steps``, ``n_newton``,
    ``n_factor``, ``n_reject``."""

    t: np.ndarray
    y: np.ndarray
    N: np.ndarray
    gap: np.ndarray
    omega: np.ndarray
    omega_bit: np.ndarray
    substeps: np.ndarray
    x: np.ndarray
    v: np.ndarray
    n_steps: int
    n_newton: int
    n_factor: int
    n_reject: int


def _local_forces(ts: TransientSystem, p: Params, Y, Om):
    """Local laws at the candidates and the bit from ``Y = P [x, xd]`` (``P = [P_c; P_bit]``).

    Returns the local generalised forces ``(3 nc + 4,)`` (candidates' (F_x, F_y, T_z), then
    (0, 0, -WOB, -TOB) on the bit's (u, v, w, theta_z)), N, G (nc,), the bit's theta_z rate and
    the bit-rock penetration (-1 when the axial contact is off)."""
    nc3 = 3 * ts.nc
    F, N, G = wall_forces(ts, p, Y[:nc3, 0].reshape(-1, 3), Y[:nc3, 1].reshape(-1, 3), Om)
    b, bd = Y[nc3:, 0], Y[nc3:, 1]
    WOB, TOB = bit_forces(ts, p, ts.bit_static[2] + b[2], bd[2], Om + bd[3])
    pen = -1.0
    if p.k_bit > 0:
        pen = b[2] + ts.WOB_s / p.k_bit + (p.wob_set - ts.WOB_s) * (ts.c_ax + 1 / p.k_bit)
    return np.concatenate([F.ravel(), [0.0, 0.0, -WOB, -TOB]]), N, G, bd[3], pen


def _local_jacobians(ts: TransientSystem, p: Params, x, v, Om, du=1e-9, dv=1e-6):
    """``(J_x, J_v)`` of the nonlinear force by central differences of the local laws (the laws
    depend on (u, v) and (u_dot, v_dot, theta_z_dot) at each candidate and on (w, w_dot, theta_z_dot)
    at the bit), assembled as ``P^T D P`` (sparse or dense like the system)."""
    nc = ts.nc
    y3 = (ts.P_c @ x).reshape(-1, 3)
    yd3 = (ts.P_c @ v).reshape(-1, 3)
    Dx = np.zeros((nc, 3, 3))
    Dv = np.zeros((nc, 3, 3))
    for k in range(3):
        for D, base, other, h, is_x in ((Dx, y3, yd3, du, True), (Dv, yd3, y3, dv, False)):
            if is_x and k == 2:
                continue  # the laws do not depend on theta_z
            e = np.zeros(3)
            e[k] = h
            args_p = (base + e, other) if is_x else (other, base + e)
            args_m = (base - e, other) if is_x else (other, base - e)
            Fp = wall_forces(ts, p, *args_p, Om)[0]
            Fm = wall_forces(ts, p, *args_m, Om)[0]
            D[:, :, k] = (Fp - Fm) / (2 * h)
    b, bd = ts.P_bit @ x, ts.P_bit @ v
    Bx, Bv = np.zeros((4, 4)), np.zeros((4, 4))

    def fb(w, wd, th):
        W, T = bit_forces(ts, p, ts.bit_static[2] + w, wd, Om + th)
        return np.array([0.0, 0.0, -W, -T])

    hw = 1e-9
    Bx[:, 2] = (fb(b[2] + hw, bd[2], bd[3]) - fb(b[2] - hw, bd[2], bd[3])) / (2 * hw)
    Bv[:, 2] = (fb(b[2], bd[2] + dv, bd[3]) - fb(b[2], bd[2] - dv, bd[3])) / (2 * dv)
    Bv[:, 3] = (fb(b[2], bd[2], bd[3] + dv) - fb(b[2], bd[2], bd[3] - dv)) / (2 * dv)
    return _through_selectors(ts, Dx, Bx), _through_selectors(ts, Dv, Bv)


def _through_selectors(ts: TransientSystem, D, B):
    """``P_c^T blockdiag(D) P_c + P_bit^T B P_bit`` for the local tangents ``D (nc, 3, 3)``,
    ``B (4, 4)`` (sparse or dense like the system)."""
    if ts.sparse:
        return ts.P_c.T @ sp.block_diag(list(D), format="csr") @ ts.P_c + ts.P_bit.T @ sp.csr_matrix(B) @ ts.P_bit
    P = ts.P_c.reshape(ts.nc, 3, -1)
    return np.einsum("jan,jab,jbm->nm", P, D, P) + ts.P_bit.T @ B @ ts.P_bit


def _factor(A):
    if sp.issparse(A):
        return spla.splu(sp.csc_matrix(A)).solve
    lu = sla.lu_factor(A)
    return lambda b: sla.lu_solve(lu, b)


def integrate(ts: TransientSystem, p: Params, t_end: float, dt_out: float, *, x0=None, v0=None, obs=None,
              rtol: float = 1e-4, h_max: float = 1e-3, alpha: float = 0.0, newton_tol: float = 1e-9,
              max_newton: int = 25) -> Transient:
    """Integrate the transient from ``(x0, v0)`` (default 0) at ``Omega = p.omega_td_set`` to ``t_end``.

    Parameters
    ----------
    ts : TransientSystem; p : Params (laws, scales, inputs; ``drive_mode`` must be 0)
    t_end, dt_out : end time and output interval [s]
    x0, v0 : (n,) initial displacements / velocities about the quasi-static state
    obs : (m, n) observation matrix (sparse or dense): ``y = obs @ x`` is recorded
    rtol : relative tolerance of the local error estimate; h_max : largest sub-step [s]
    alpha : HHT-alpha parameter in [-1/3, 0]; 0 is the trapezoidal rule of the C core, < 0 damps
        the response at frequencies near 1/h (second order accurate; ``beta = (1 - alpha)^2/4``,
        ``gamma = 1/2 - alpha``)
    newton_tol : Newton stops when ``||dx||_M <= newton_tol (||x||_M + x_ref)``

    Returns
    -------
    Transient, samples at ``t = 0, dt_out, 2 dt_out, ...``.
    """
    if p.drive_mode != 0:
        raise ValueError(f"drive_mode: got {p.drive_mode}; expected 0 (imposed speed) in the reference integrator")
    if not (dt_out > 0 and t_end > 0):
        raise ValueError(f"dt_out, t_end: got {dt_out}, {t_end}; expected > 0")
    if not -1.0 / 3.0 <= alpha <= 0.0:
        raise ValueError(f"alpha: got {alpha}; expected a number in [-1/3, 0]")
    n = ts.n
    M = ts.M
    dense = not ts.sparse
    stack = np.vstack if dense else (lambda A: sp.vstack(A, format="csr"))
    hstack = np.hstack if dense else (lambda A: sp.hstack(A, format="csr"))
    P = stack([ts.P_c, ts.P_bit])
    PT = P.T if dense else P.T.tocsr()
    x = np.zeros(n) if x0 is None else np.array(x0, float)
    v = np.zeros(n) if v0 is None else np.array(v0, float)
    obs = sp.csr_matrix((0, n)) if obs is None else obs
    Om = float(p.omega_td_set)
    tau, w_set, sd, x_ref = p.tau_td, p.omega_td_set, p.damping_scale, ts.q_ref
    beta, gamma = (1 - alpha) ** 2 / 4, (1 - 2 * alpha) / 2
    c_err = beta - 1.0 / 6.0  # Zienkiewicz-Xie: e = h^2 (beta - 1/6) (a1 - a0)
    mats = {}

    def operators(Om):
        """``(K, C, H)`` at speed Om, ``H = [K, C]`` so that ``H [x; v] = K x + C v`` in one product."""
        key = round(Om, 9)  # Omega to 1e-9 rad/s: round-off does not rebuild or refactor
        if key not in mats:
            K = ts.K0 + Om**2 * ts.K2
            C = sd * ts.C0 + Om * ts.G
            mats.clear()
            mats[key] = (K, C, hstack([K, C]))
        return mats[key]

    def forces(x1, v1, Om1, Omd1):
        """``g = K x + C v + r_theta dOmega/dt - f_nl`` (the equations are ``M a + g = 0``) and
        the local law outputs."""
        loc, N, G, thb, pen = _local_forces(ts, p, P @ np.column_stack([x1, v1]), Om1)
        g = operators(Om1)[2] @ np.concatenate([x1, v1]) + ts.r_theta * Omd1 - ts.f_bias - PT @ loc
        return g, (N, G, thb, pen)

    g0, (N, G, thb, pen) = forces(x, v, Om, (w_set - Om) / tau)
    a = _factor(M)(-g0)
    K_out = int(round(t_end / dt_out))
    rec = {"y": [obs @ x], "N": [N], "G": [G], "om": [Om], "omb": [Om + thb], "sub": [0]}
    n_base = max(1, int(np.ceil(dt_out / h_max)))
    n_sub = n_base
    cache = {"key": None}
    counts = dict(steps=0, newton=0, factor=0, reject=0)

    def iteration_matrix(h, Om, x, v, active):
        key = (h, round(Om, 9), active)
        if cache["key"] != key:
            Jx, Jv = _local_jacobians(ts, p, x, v, Om)
            K, C, _ = operators(Om)
            cache["solve"] = _factor(M + (1 + alpha) * (gamma * h * (C - Jv) + beta * h * h * (K - Jx)))
            cache["key"] = key
            counts["factor"] += 1
        return cache["solve"]

    def step(h, x, v, a, Om, g0):
        # top drive (drive_mode 0) by the same trapezoidal rule, solved in closed form
        Om1 = (Om + h / 2 * (w_set - Om) / tau + h / (2 * tau) * w_set) / (1 + h / (2 * tau))
        Omd1 = (w_set - Om1) / tau
        a1 = a.copy()
        active = None
        for it in range(max_newton):
            x1 = x + h * v + h * h * ((0.5 - beta) * a + beta * a1)
            v1 = v + h * ((1 - gamma) * a + gamma * a1)
            g1, (N, G, thb, pen) = forces(x1, v1, Om1, Omd1)
            act = (tuple(G > 0), pen > 0)
            if act != active or it in (8, 16):
                if it in (8, 16):
                    cache["key"] = None  # slow: refresh the Jacobian at the current iterate
                active = act
            R = M @ a1 + (1 + alpha) * g1 - alpha * g0  # HHT-alpha (alpha = 0: trapezoidal rule)
            da = -iteration_matrix(h, Om1, x1, v1, active)(R)
            a1 = a1 + da
            counts["newton"] += 1
            Mz = M @ np.column_stack([da, x1, a1 - a])
            nda, nx = np.sqrt(max(da @ Mz[:, 0], 0.0)), np.sqrt(max(x1 @ Mz[:, 1], 0.0))
            if beta * h * h * nda <= newton_tol * (nx + x_ref):
                # the state is updated with the last correction; the forces of the last
                # evaluation differ from those at the update by O(newton_tol)
                x1 = x + h * v + h * h * ((0.5 - beta) * a + beta * a1)
                v1 = v + h * ((1 - gamma) * a + gamma * a1)
                g1 = (alpha * g0 - M @ a1) / (1 + alpha)  # R = 0 to the Newton tolerance
                err = abs(c_err) * h * h * np.sqrt(max((a1 - a) @ Mz[:, 2], 0.0)) / (rtol * (nx + x_ref))
                return True, err, (x1, v1, a1, Om1, N, G, thb, g1)
        return False, np.inf, None

    for k in range(K_out):
        done = 0
        while done < n_sub:
            ok, err, new = step(dt_out / n_sub, x, v, a, Om, g0)
            if not ok or err > 1.0:
                counts["reject"] += 1
                g = 4 if (not ok or err > 8.0) else 2  # local error ~ h^3
                if n_sub * g > 2**22:
                    raise RuntimeError(f"integrate: step size below {dt_out / 2**22:g} s at t = {k * dt_out:g} s")
                n_sub, done = n_sub * g, done * g  # the steps taken so far stay on the finer grid
                continue
            x, v, a, Om, N, G, thb, g0 = new
            done += 1
            counts["steps"] += 1
            if done == n_sub and err < 0.1 and n_sub > n_base and n_sub % 2 == 0:
                n_sub //= 2  # grow the step at the end of an output interval (keeps the grid)
        rec["y"].append(obs @ x)
        rec["N"].append(N)
        rec["G"].append(G)
        rec["om"].append(Om)
        rec["omb"].append(Om + thb)
        rec["sub"].append(n_sub)
    t = np.arange(K_out + 1) * dt_out
    return Transient(t=t, y=np.array(rec["y"]), N=np.array(rec["N"]), gap=np.array(rec["G"]),
                     omega=np.array(rec["om"]), omega_bit=np.array(rec["omb"]), substeps=np.array(rec["sub"]), x=x, v=v,
                     n_steps=counts["steps"], n_newton=counts["newton"], n_factor=counts["factor"],
                     n_reject=counts["reject"])


def _static_residual(ts: TransientSystem, p: Params, Om: float):
    """``K = K0 + Omega^2 K2`` and the residual ``R(x) = K x - f_bias - f_nl(x, 0, Omega)`` [N] of the
    equilibrium at constant speed (:func:`equilibrium`; the wall and bit laws through the selectors)."""
    P = np.vstack([ts.P_c, ts.P_bit]) if not ts.sparse else sp.vstack([ts.P_c, ts.P_bit], format="csr")
    K = ts.K0 + Om**2 * ts.K2
    z = np.zeros(ts.n)

    def res(x):
        return K @ x - ts.f_bias - P.T @ _local_forces(ts, p, P @ np.column_stack([x, z]), Om)[0]

    return K, res


def _newton(ts: TransientSystem, p: Params, Om: float, x0, tol: float, max_iter: int):
    """Newton with backtracking on ``|R|`` from ``x0``: ``(x, converged, |R|, iterations)``."""
    K, res = _static_residual(ts, p, Om)
    z = np.zeros(ts.n)

    x = z.copy() if x0 is None else np.array(x0, float)
    R = res(x)
    r0 = np.linalg.norm(ts.f_bias) + 1e-300
    for it in range(max_iter):
        if np.linalg.norm(R) <= tol * r0:
            return x, True, float(np.linalg.norm(R)), it
        # du = 1e-12 m resolves the wall law's switch from 0 to k_c over 1/(pi lam_k) ~ 5e-11 m
        # (the integrator's 1e-9 m does not: Newton then stalls on the nodes at the switch)
        Jx, _ = _local_jacobians(ts, p, x, z, Om, du=1e-12)
        dx = -_factor(K - Jx)(R)
        lam = 1.0
        while True:
            Rt = res(x + lam * dx)
            if np.linalg.norm(Rt) <= (1 - 1e-4 * lam) * np.linalg.norm(R) or lam < 1e-4:
                break
            lam /= 2
        x, R = x + lam * dx, Rt
        if lam == 1.0 and np.linalg.norm(dx) <= tol * (np.linalg.norm(x) + ts.q_ref):
            return x, True, float(np.linalg.norm(R)), it + 1
    return x, bool(np.linalg.norm(R) <= tol * r0), float(np.linalg.norm(R)), max_iter


#: pseudo-transient continuation of the equilibrium, as ``fmu/c/full_model.c`` ``equilibrium_ptc``:
#: first pseudo-time step [s^2], least growth of a step that lowered the residual, largest growth,
#: factorisations (rejected steps included)
PTC_TAU0, PTC_GROW, PTC_GROW_MAX, PTC_ITERS = 1e-6, 1.5, 10.0, 6000


def _static_tangent(ts: TransientSystem, p: Params, x, Om):
    """``J_x = d f_nl / d x`` at ``(x, x' = 0, Omega)`` as the full-order core assembles it: the
    analytic wall tangent (:func:`drillstring.model.contact.transient_wall_tangent`, the cores'
    ``law_body``) and the bit law by forward differences with a 1e-9 m step (``bit_tangent``)."""
    y3 = (ts.P_c @ x).reshape(-1, 3)
    law = ContactLaw(k_c=ts.k_c, lam_k=ts.lam_k, c_c=p.contact_damping_scale * ts.c_c, lam_c=ts.lam_c, v_r=ts.v_r)
    wt = transient_wall_tangent(ts.c_static[:, 0] + y3[:, 0], ts.c_static[:, 1] + y3[:, 1], ts.j0, ts.R_e,
                                p.mu_scale * ts.mu_s, p.mu_scale * ts.mu_d, law, Om)
    w = ts.bit_static[2] + (ts.P_bit @ x)[2]
    hw = 1e-9
    W0, T0 = bit_forces(ts, p, w, 0.0, Om)
    W1, T1 = bit_forces(ts, p, w + hw, 0.0, Om)
    B = np.zeros((4, 4))
    B[2, 2], B[3, 2] = -(W1 - W0) / hw, -(T1 - T0) / hw
    return _through_selectors(ts, -wt.K, B)


def _pseudo_transient(ts: TransientSystem, p: Params, Om: float, x0, r_tol: float, max_iter: int = PTC_ITERS):
    """Pseudo-transient continuation (Psi-tc, Kelley & Keyes 1998) of ``R(x) = (K0 + Omega^2 K2) x
    - f_nl(x, 0, Omega) = 0`` from ``x0`` (the full-order core's ``equilibrium_ptc``, step for step):
    implicit Euler on the pseudo-dynamics ``M dx/dtau = -R(x)``,

    .. math::

        (M / \\Delta\\tau + K - J_x)\\, \\Delta x = -R(x), \\qquad x \\leftarrow x + \\Delta x,

    with ``Delta tau`` [s^2] from ``PTC_TAU0``, grown by switched evolution relaxation
    ``Delta tau *= |R_old| / |R_new|`` (at least ``PTC_GROW`` when ``|R|`` fell, at most
    ``PTC_GROW_MAX``); a step that more than doubles ``|R|`` is rejected and retried with
    ``Delta tau / 4``. Large ``Delta tau`` makes it Newton. Returns ``(x, converged, |R| [N],
    factorisations)``, converged when ``|R| <= r_tol`` [N].
    """
    K, res = _static_residual(ts, p, Om)
    z = np.zeros(ts.n)

    x = z.copy() if x0 is None else np.array(x0, float)
    R = res(x)
    nr, tau, it = float(np.linalg.norm(R)), PTC_TAU0, 0
    while it < max_iter and nr > r_tol:
        it += 1
        try:
            dx = -_factor(ts.M / tau + K - _static_tangent(ts, p, x, Om))(R)
        except (RuntimeError, sla.LinAlgError, sla.LinAlgWarning):  # singular (the core: a zero pivot)
            tau *= 0.25
            continue
        xt = x + dx
        Rt = res(xt)
        nt = float(np.linalg.norm(Rt))
        if not nt <= 2.0 * nr:  # rejected (also NaN)
            tau *= 0.25
            continue
        g = nr / nt if nt > 0 else np.inf
        if nt < nr:
            g = max(g, PTC_GROW)
        tau *= min(g, PTC_GROW_MAX)
        x, R, nr = xt, Rt, nt
    return x, nr <= r_tol, nr, it


def equilibrium(ts: TransientSystem, p: Params, Om: float | None = None, tol: float = 1e-12, max_iter: int = 60,
                continuation: bool = True, plain_iter: int = 300, atol: float = 0.0,
                pseudo_transient: bool = True):
    """Equilibrium ``x`` of ``(K0 + Omega^2 K2) x = f_nl(x, 0, Omega)`` at constant speed (the
    FMU's ``init_equilibrium``), by Newton with backtracking on the residual norm, converged when
    ``|R| <= tol |f_bias|`` (or the full Newton step is below ``tol (|x| + q_ref)``).

    Newton from ``x = 0`` first, up to ``plain_iter`` iterations (as the full-order core: where
    the string has several equilibria, the one nearest the quasi-static state, docs/fmu-validation.md
    §7). When it fails and ``continuation``: continuation in the stop stiffness as
    the full-order core (``fmu/c/full_model.c``): ``k_c`` scaled by ``s = 1e-4, 30 s, ..., 1``, each
    stage from the equilibrium of the softer one (a failed stage retried with the square root of
    the factor; a failed first stage with ``s = 1e-3, 1e-2, 0.1``). When that fails too and
    ``pseudo_transient``: pseudo-transient continuation from ``x = 0`` (:func:`_pseudo_transient`,
    the core's third stage), converged when ``|R| <= tol |f_bias| + atol`` (the core's criterion
    is ``tol = 1e-9``, ``atol = 1e-6`` N). Where Newton or the continuation converges, its
    equilibrium is returned as before.

    Raises
    ------
    RuntimeError
        when none converges (with the residual).
    """
    Om = float(p.omega_td_set if Om is None else Om)
    x, ok, r, _ = _newton(ts, p, Om, None, tol, plain_iter)
    if ok or not continuation:
        if ok:
            return x
        raise RuntimeError(f"equilibrium: Newton did not converge; residual {r:.3g} N")
    kc0 = np.asarray(ts.k_c, float)
    start = 1e-4
    while start < 0.5:
        scale, fac = start, 30.0
        x, ok, r, _ = _newton(replace(ts, k_c=kc0 * scale), p, Om, None, tol, max_iter)
        while ok and scale < 1.0:
            nxt = min(1.0, scale * fac)
            xt, okt, r, _ = _newton(replace(ts, k_c=kc0 * nxt), p, Om, x, tol, max_iter)
            if okt:
                x, scale = xt, nxt
            elif (fac := np.sqrt(fac)) < 1.1:
                ok = False
        if ok:
            return x
        start *= 10.0
    if not pseudo_transient:
        raise RuntimeError(f"equilibrium: Newton did not converge with k_c continuation; residual {r:.3g} N")
    x, ok, r, _ = _pseudo_transient(ts, p, Om, None, tol * np.linalg.norm(ts.f_bias) + atol)
    if ok:
        return x
    raise RuntimeError(f"equilibrium: Newton did not converge with k_c and pseudo-transient continuation; "
                       f"residual {r:.3g} N")
