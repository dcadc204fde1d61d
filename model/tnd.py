"""Torque and drag: hook load and surface torque for the drilling operations along bit depth.

Two models of the same case (``docs/tnd.md``):

- ``fe``: the quasi-static FE state (``model.static``) of the string shortened from the top to
  the bit depth, with wall friction against the sliding velocity at each contact
  (``model.contact.friction_direction``: trip speed along the axis and ``Omega R`` around it);
- ``soft``: the soft-string march of ``model.softstring`` (Johancsik et al. 1984).

For each bit depth the string is the lowest ``depth`` metres of the case's string (pipe taken off
at the top, as when tripping) in the unchanged well; the BHA stays whole. Operations:

========== ============================= ===================== =========================
operation  axial motion (+ downhole)      rotation              at the bit
========== ============================= ===================== =========================
trip-out   ``-trip_speed``                ``trip_rpm`` (def. 0) off bottom
trip-in    ``+trip_speed``                ``trip_rpm`` (def. 0) off bottom
rotate-off none                           ``rpm``               off bottom
drill      ``+rop``                       ``rpm``               WOB and TOB
slide      ``+rop``                       none                  WOB (motor torque not modelled)
========== ============================= ===================== =========================
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from drillstring.model import elements as el
from drillstring.model.assembly import assemble, dofs_from_held, elastic_stiffness
from drillstring.model.buckling import BucklingError, diagnose_failure
from drillstring.model.buckling import buckling_loads as closed_form_buckling
from drillstring.model.case import Case
from drillstring.model.contact import contact_law
from drillstring.model.errors import CaseError, ConvergenceError
from drillstring.model.loads import buoyed_weight_per_length
from drillstring.model.mesh import Mesh, build_mesh
from drillstring.model.softstring import SoftString, buckling_loads, soft_string
from drillstring.model.static import (StaticSettings, StaticState, axial_stiffening, element_axial_torque,
                                      solve_static, static_problem)
from drillstring.model.survey import Trajectory, build_trajectory
from drillstring.model.units import Text

OPERATIONS = ("trip-out", "trip-in", "rotate-off", "drill", "slide")
MODELS = ("fe", "soft")


@dataclass(frozen=True)
class TndInputs:
    """Speeds and bit loads of the operations (SI): trip_speed [m/s] (> 0), rpm and trip_rpm
    [rev/min] (rotating operations, tripping), rop [m/s] (> 0, on bottom), wob [N], tob [N m],
    gravity [m/s^2]."""

    trip_speed: float
    rpm: float
    trip_rpm: float
    rop: float
    wob: float
    tob: float
    gravity: float

    @classmethod
    def from_case(cls, case: Case, **override) -> "TndInputs":
        ld = case.loads
        kw = dict(trip_speed=ld.trip_speed, rpm=ld.rpm, trip_rpm=ld.trip_rpm, rop=ld.rop, wob=ld.wob,
                  tob=ld.tob, gravity=ld.gravity)
        kw.update({k: v for k, v in override.items() if v is not None})
        out = cls(**{k: float(v) for k, v in kw.items()})
        for key, lo, strict in (("trip_speed", 0.0, True), ("rop", 0.0, True), ("trip_rpm", 0.0, False),
                                ("wob", 0.0, False), ("tob", 0.0, False)):
            v = getattr(out, key)
            if not math.isfinite(v) or (v <= lo if strict else v < lo):
                raise CaseError(f"loads.{key}", v, f"a finite magnitude {'>' if strict else '>='} 0 "
                                "(the operation gives the direction)")
        if not math.isfinite(out.rpm):
            raise CaseError("loads.rpm", out.rpm, "a finite rotary speed [rev/min]")
        return out


@dataclass(frozen=True)
class Motion:
    """One operation's kinematics and bit loads: Omega [rad/s], axial speed [m/s] (+ downhole),
    wob [N], tob [N m]."""

    Omega: float
    axial: float
    wob: float
    tob: float


def operation_motion(op: str, inputs: TndInputs) -> Motion:
    """The motion and bit loads of operation ``op`` (table in the module docstring)."""
    w = 2.0 * math.pi / 60.0
    if op == "trip-out":
        return Motion(inputs.trip_rpm * w, -inputs.trip_speed, 0.0, 0.0)
    if op == "trip-in":
        return Motion(inputs.trip_rpm * w, inputs.trip_speed, 0.0, 0.0)
    if op == "rotate-off":
        return Motion(inputs.rpm * w, 0.0, 0.0, 0.0)
    if op == "drill":
        return Motion(inputs.rpm * w, inputs.rop, inputs.wob, inputs.tob)
    if op == "slide":
        return Motion(0.0, inputs.rop, inputs.wob, 0.0)
    raise CaseError("operations", op, f"one of {', '.join(OPERATIONS)}")


def sliding_direction(motion: Motion, R_e: float = 1.0) -> tuple[float, float]:
    """``(c_a, c_t)`` of the unit sliding velocity ``(axial, Omega R_e)`` at radius ``R_e`` [-]."""
    v_t = motion.Omega * R_e
    s = math.hypot(motion.axial, v_t)
    return (motion.axial / s, v_t / s) if s > 0 else (0.0, 0.0)


# --------------------------------------------------------------------------- depths
def bha_length(case: Case) -> float:
    """Length of the BHA [m]: from the bit up to the top of the highest component that is not
    drill pipe (``kind = "pipe"``); it stays whole when the string is shortened."""
    total, bha = 0.0, 0.0
    for comp in case.string:
        total += comp.total_length
        if comp.kind != "pipe":
            bha = total
    return bha


def check_depths(case: Case, depths) -> np.ndarray:
    """Bit depths [m] as a sorted float array; one-line CaseError for a depth above the BHA top,
    below the string's full length or the well, an empty list, or non-finite values."""
    d = np.asarray(depths, dtype=float).ravel()
    if d.size == 0:
        raise CaseError("depths", Text("[]"), "at least one bit depth")
    if not np.isfinite(d).all():
        raise CaseError("depths", list(d), "finite bit depths [m]")
    lo, hi = bha_length(case), case.string_length
    tol = 1e-9 * max(hi, 1.0)
    if d.min() < lo - tol:
        raise CaseError("depths", Text(f"{d.min():.6g} m"), f">= {lo:.6g} m, the length of the BHA (bit to the top "
                        "of the last non-pipe component; the string is shortened from the top, the BHA stays whole)")
    if d.max() > hi + tol:
        raise CaseError("depths", Text(f"{d.max():.6g} m"), f"<= {hi:.6g} m, the length of the case's string "
                        "(the string is only shortened)")
    if case.contact.stops != "all":
        raise CaseError("contact.stops", Text("a list of MDs"), "\"all\" for torque and drag (stops at fixed "
                        "string MDs do not follow a string that moves in the well)")
    return np.sort(d)


def string_at_depth(case: Case, bit_md: float) -> Case:
    """The case with its string shortened from the top so that the bit is at ``bit_md`` [m].

    Whole components and joints are kept from the bit up; the joint that the cut falls in keeps
    its lower part (the body first, then the lower part of its tool joint).
    """
    remaining = float(bit_md)
    comps = []
    for comp in case.string:
        if remaining <= 1e-9:
            break
        if comp.total_length <= remaining + 1e-9:
            comps.append(comp)
            remaining -= comp.total_length
            continue
        n_full = int(math.floor(remaining / comp.joint_length + 1e-12))
        if n_full:
            comps.append(comp.model_copy(update={"count": n_full}))
        r = remaining - n_full * comp.joint_length
        if r > 1e-6:
            tj = comp.tool_joint
            upd = {"count": 1, "length": min(r, comp.length), "name": (comp.name or comp.kind) + " (cut)"}
            upd["tool_joint"] = tj.model_copy(update={"length": r - comp.length}) if tj and r > comp.length + 1e-6 else None
            comps.append(comp.model_copy(update=upd))
        remaining = 0.0
    return case.model_copy(update={"string": tuple(comps)})


# --------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Profile:
    """Profiles along the string at one depth (SI). md [m] with tension (effective, + tension)
    [N], torque [N m], buckling_sinusoidal, buckling_helical (critical compressions) [N] and
    buckling_margin = tension + buckling_sinusoidal [N] (< 0: sinusoidally buckled);
    side_md [m] with side_force (wall normal force per unit length) [N/m]."""

    md: np.ndarray
    tension: np.ndarray
    torque: np.ndarray
    buckling_sinusoidal: np.ndarray
    buckling_helical: np.ndarray
    buckling_margin: np.ndarray
    side_md: np.ndarray
    side_force: np.ndarray


@dataclass(frozen=True, eq=False)
class TndResult:
    """Hook load and surface torque ``(n_op, n_friction, n_depth)`` [N], [N m] of one model;
    friction: factor applied to every wall section, or None for the case's own per-section
    ``mu_s``; profiles[(op, i_friction)] at the deepest depth; info: solver figures."""

    model: str
    depths: np.ndarray
    operations: tuple
    friction: tuple
    hook_load: np.ndarray
    surface_torque: np.ndarray
    profiles: dict
    info: dict = field(default_factory=dict)


def _section_mu(case: Case, md: np.ndarray) -> np.ndarray:
    """``mu_s`` of the well section at each MD [-]."""
    bottoms = np.array([s.bottom_md for s in case.well.sections])
    k = np.minimum(np.searchsorted(bottoms, md, side="left"), bottoms.size - 1)
    return np.array([s.mu_s for s in case.well.sections])[k]


def _section_radius(case: Case, md: np.ndarray) -> np.ndarray:
    bottoms = np.array([s.bottom_md for s in case.well.sections])
    k = np.minimum(np.searchsorted(bottoms, md, side="left"), bottoms.size - 1)
    return np.array([s.inner_diameter / 2 for s in case.well.sections])[k]


# --------------------------------------------------------------------------- soft string
def soft_sweep(case: Case, depths, operations=OPERATIONS, friction=(None,), inputs: TndInputs | None = None,
               trajectory: Trajectory | None = None) -> TndResult:
    """Soft-string hook load and surface torque for every depth, operation and friction factor.

    The elements are those of the case's FE mesh of the full string (same lengths, outer radii,
    tool joints), placed from the bit at each depth and cut at MD 0; tangents are the survey's
    minimum-curvature tangents at the element ends; the friction radius of an element is the
    largest outer radius of its component (tool joint or blade), the contact of a cable lying on
    the wall along its largest diameter.
    """
    t0 = time.perf_counter()
    depths = check_depths(case, depths)
    inputs = inputs or TndInputs.from_case(case)
    traj = trajectory or build_trajectory(case)
    full = build_mesh(case, traj)
    # elements from the bit up: distance from the bit of their lower and upper ends
    s_edges = case.string_length - full.md[::-1]  # 0 at the bit
    s_lo, s_up = s_edges[:-1], s_edges[1:]
    rev = slice(None, None, -1)
    w = (buoyed_weight_per_length(full) * inputs.gravity)[rev]
    r_fric = np.array([c.max_outer_diameter / 2 for c in case.string])[full.component[rev]]
    D = depths[None, :]
    md_lo = np.maximum(D - s_lo[:, None], 0.0)
    md_up = np.maximum(D - s_up[:, None], 0.0)
    length = md_lo - md_up  # (n_el, n_depth)
    n_el, n_d = length.shape
    t_lo = traj.tangent_at(md_lo.ravel()).reshape(n_el, n_d, 3)
    t_up = traj.tangent_at(md_up.ravel()).reshape(n_el, n_d, 3)
    mid = 0.5 * (md_lo + md_up)
    mu_case = _section_mu(case, mid)
    mus = np.stack([mu_case if f is None else np.full_like(mu_case, f) for f in friction], axis=1)  # (n, F, D)
    motions = [operation_motion(op, inputs) for op in operations]
    # unit sliding direction per element and operation: (axial, Omega r) / |.|, shape (n_el, n_op, 1, 1)
    v_a = np.array([m.axial for m in motions])[None, :]
    v_t = np.array([m.Omega for m in motions])[None, :] * r_fric[:, None]
    speed = np.hypot(v_a, v_t)
    safe = np.where(speed > 0, speed, 1.0)
    c_a, c_t = (np.where(speed > 0, v / safe, 0.0)[:, :, None, None] for v in (v_a, v_t))
    F_bit = np.array([-m.wob for m in motions])
    T_bit = np.array([m.tob for m in motions])
    geo = SoftString(  # batch axes (operation, friction, depth), broadcast in the march
        length=length[:, None, None, :], t_lo=t_lo[:, None, None, :, :], t_up=t_up[:, None, None, :, :],
        w=w[:, None, None, None], r=r_fric[:, None, None, None], mu=mus[:, None, :, :],
    )
    o = (slice(None), None, None)
    res = soft_string(geo, F_bit[o], T_bit[o], c_a, c_t)
    # profiles at the deepest depth, top-down MD order
    alive = length[:, -1] > 0
    md_nodes = np.concatenate([[depths[-1]], md_up[:, -1]])
    keep_nodes = np.concatenate([[True], alive])
    Fs, Fh = _buckling(case, full, rev, inputs, t_lo[:, -1], t_up[:, -1], md_lo[:, -1], md_up[:, -1])
    Fs_n = np.concatenate([[Fs[0]], Fs])  # node k+1 is the upper end of element k
    Fh_n = np.concatenate([[Fh[0]], Fh])
    profiles = {}
    for i, op in enumerate(operations):
        for j in range(len(friction)):
            ten = res.tension[:, i, j, -1][keep_nodes][::-1]
            profiles[(op, j)] = Profile(
                md=md_nodes[keep_nodes][::-1], tension=ten, torque=res.torque[:, i, j, -1][keep_nodes][::-1],
                buckling_sinusoidal=Fs_n[keep_nodes][::-1], buckling_helical=Fh_n[keep_nodes][::-1],
                buckling_margin=ten + Fs_n[keep_nodes][::-1],
                side_md=mid[alive, -1][::-1], side_force=(res.normal[alive, i, j, -1] / length[alive, -1])[::-1],
            )
    return TndResult(model="soft", depths=depths, operations=tuple(operations), friction=tuple(friction),
                     hook_load=res.hook_load[..., :], surface_torque=res.surface_torque, profiles=profiles,
                     info={"seconds": time.perf_counter() - t0})


def _buckling(case, full: Mesh, rev, inputs, t_lo, t_up, md_lo, md_up):
    """Sinusoidal and helical critical loads per element (bit first) at one depth [N]."""
    tb = t_lo + t_up
    tb /= np.linalg.norm(tb, axis=1, keepdims=True)
    sin_i = np.sqrt(np.maximum(1.0 - tb[:, 2] ** 2, 0.0))
    return component_buckling(case, full, full.component[rev], _section_radius(case, 0.5 * (md_lo + md_up)), sin_i)


def component_buckling(case: Case, full: Mesh, comp: np.ndarray, r_hole: np.ndarray, sin_i: np.ndarray):
    """Critical loads (sinusoidal, helical) [N] at elements of components ``comp`` in a hole of
    radius ``r_hole`` [m] at inclination ``arcsin(sin_i)``: ``I`` of the component's body,
    ``w`` its buoyed weight per length averaged over a joint (body and tool joint) [N/m],
    ``r_c`` = hole radius - its largest outer radius (tool joint) [m] (``softstring.buckling_loads``)."""
    g = case.loads.gravity
    wl = buoyed_weight_per_length(full) * full.length * g
    w_c = np.bincount(full.component, wl, len(case.string)) / np.bincount(full.component, full.length,
                                                                         len(case.string))
    ro = np.array([c.outer_diameter / 2 for c in case.string])
    ri = np.array([c.inner_diameter / 2 for c in case.string])
    I = el.section_properties(ro, ri, np.full(ro.size, case.material.nu)).I
    r_max = np.array([c.max_outer_diameter / 2 for c in case.string])
    r_c = np.maximum(r_hole - r_max[comp], 1e-4)
    return buckling_loads(case.material.E, I[comp], np.maximum(w_c[comp], 0.0), sin_i, r_c)


# --------------------------------------------------------------------------- FE
@dataclass(frozen=True, eq=False)
class DepthModel:
    """The FE model at one bit depth: shortened case, mesh, elastic stiffness ``K_a`` (paper
    reading) and ``K`` (the case's ``static.torque`` reading), held dofs, and the map
    ``F_a -> K + K_GF(F_a)`` of the stress stiffening (``static.axial_stiffening``; None
    without stiffening), shared by every operation and friction factor of the depth."""

    case: Case
    mesh: Mesh
    K_a: object
    free: np.ndarray
    fixed: np.ndarray
    K: object = None
    stiffening: object = None


def depth_model(case: Case, bit_md: float, trajectory: Trajectory) -> DepthModel:
    """Mesh and elastic stiffness of the string shortened to ``bit_md`` [m]."""
    sub = string_at_depth(case, bit_md)
    mesh = build_mesh(sub, trajectory)
    K_a = assemble(mesh, el.stiffness(mesh.length, mesh.r_out, mesh.r_in, mesh.E, mesh.nu))
    dofs = dofs_from_held(mesh.n_nodes, case.boundary.top, case.boundary.bottom)
    reading = sub.static.torque
    K = K_a if reading == "paper" else elastic_stiffness(mesh, reading)
    stiff = None
    if sub.static.stiffening:
        stiff = axial_stiffening(static_problem(mesh, K_a, dofs.free, dofs.fixed, contact_law(sub), g=case.loads.gravity,
                                                wob=0.0, tob=0.0, Omega=0.0, reading=reading, stiffening=True, K=K))
    return DepthModel(case=sub, mesh=mesh, K_a=K_a, free=dofs.free, fixed=dofs.fixed, K=K, stiffening=stiff)


def with_friction(mesh: Mesh, mu: float | None) -> Mesh:
    """The mesh with every node's ``mu_s`` set to ``mu`` (None: unchanged)."""
    return mesh if mu is None else replace(mesh, mu_s=np.full(mesh.n_nodes, float(mu)))


def fe_state(dm: DepthModel, op: str, inputs: TndInputs, mu: float | None = None,
             settings: StaticSettings = StaticSettings(), delta0: np.ndarray | None = None,
             warm_iter: int = 6) -> StaticState:
    """Quasi-static FE state of operation ``op`` at one depth, friction against the sliding
    velocity. A warm start ``delta0`` gets ``warm_iter`` Newton iterations at the nominal stop
    stiffness (``solve_static`` with a start); if it has not converged by then the state is
    solved from the linear start with the stiffness continuation.

    Raises
    ------
    BucklingError (a ConvergenceError)
        the solve failed where the closed-form buckling loads of its last iterate's axial force
        are exceeded (``model.buckling.diagnose_failure``): e.g. sliding or slacking off with a
        friction that puts the upper string into compression above its helical buckling load
        (the soft string gives a negative hook load there: the string locks up).
    ConvergenceError
        the solve failed otherwise.
    """
    m = operation_motion(op, inputs)
    mesh = with_friction(dm.mesh, mu)
    p = static_problem(mesh, dm.K_a, dm.free, dm.fixed, contact_law(dm.case), g=inputs.gravity, wob=m.wob,
                       tob=m.tob, Omega=m.Omega, friction=True, trip_speed=m.axial,
                       reading=dm.case.static.torque, stiffening=dm.case.static.stiffening, K=dm.K)
    if delta0 is not None and warm_iter > 0:
        try:
            return solve_static(p, replace(settings, max_iter=warm_iter), delta0, stiffening=dm.stiffening)
        except ConvergenceError:
            pass
    try:
        return solve_static(p, settings, stalled=lockup_stalled(inputs.gravity), stiffening=dm.stiffening)
    except ConvergenceError as err:
        msg = None if err.axial_force is None else diagnose_failure(p, err.axial_force, inputs.gravity, str(err))
        if msg is None:
            raise
        raise BucklingError(msg) from None


def helically_buckled(mesh: Mesh, axial_force: np.ndarray, g: float) -> bool:
    """Whether any element's compression exceeds its closed-form helical buckling load
    (``model.buckling.buckling_loads``: ``C > F_hel``)."""
    b = closed_form_buckling(mesh, g, axial_force)
    return bool(np.any(b.compression > b.helical))


#: Stall test of :func:`lockup_stalled`: from iteration ``STALL_AFTER`` of a stage on, the stage
#: ends as failed when its residual is above ``STALL_DROP`` times its value ``STALL_WINDOW``
#: iterations earlier and the iterate is helically buckled.
STALL_AFTER, STALL_WINDOW, STALL_DROP = 22, 6, 0.5


def lockup_stalled(g: float):
    """The ``stalled`` test given to ``solve_static`` by :func:`fe_state`: a continuation stage
    whose residual has not halved over the last ``STALL_WINDOW`` iterations (from iteration
    ``STALL_AFTER`` on) while its iterate is in compression above the closed-form helical
    buckling load (:func:`helically_buckled`) ends there as failed instead of running to its cap
    of ``StaticSettings.stage_iter`` (30) iterations. On the paper-3d bench no stage that
    converges takes more than 21 iterations (4 108 stages, docs/tnd.md), so the stages it ends
    are ones that fail anyway, and a failed stage's iterate is discarded: the solve goes on as it
    would have (retries from the last converged stage, then the buckling diagnosis of a state with
    no equilibrium), with fewer iterations. Elsewhere a stage it ends might have converged later;
    the continuation then retries it with a smaller stiffness step, so a state that is found is
    still converged to the solver's tolerances, and the worst case is a helically buckled state
    reported without equilibrium that a longer stage would have found.
    """
    def stalled(p, delta, res) -> bool:
        n = len(res)
        if n < STALL_AFTER or res[-1] < STALL_DROP * res[-1 - STALL_WINDOW]:
            return False
        F_a = element_axial_torque(p.mesh, delta.reshape(-1, 6), p.reading)[0]
        return helically_buckled(p.mesh, F_a, g)

    return stalled


def map_state(md_from: np.ndarray, delta_from: np.ndarray, md_to: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """A displacement field carried to another mesh of the same well by MD (linear
    interpolation of each nodal-frame dof; held dofs 0): the warm start of the next depth."""
    d = delta_from.reshape(-1, 6)
    out = np.stack([np.interp(md_to, md_from, d[:, k]) for k in range(6)], axis=1).ravel()
    out[fixed] = 0.0
    return out


def fe_profile(dm: DepthModel, st: StaticState, inputs: TndInputs) -> Profile:
    """Profiles of an FE state: element axial force and torque at element mid-MDs, nodal normal
    force over the node's tributary length, buckling loads per element."""
    m = dm.mesh
    mid = 0.5 * (m.md[:-1] + m.md[1:])
    trib = np.zeros(m.n_nodes)
    trib[:-1] += 0.5 * m.length
    trib[1:] += 0.5 * m.length
    sin_i = np.sqrt(np.maximum(1.0 - m.frames[:, 2, 2] ** 2, 0.0))
    Fs, Fh = component_buckling(dm.case, m, m.component, m.r_hole, sin_i)
    return Profile(md=mid, tension=st.axial_force, torque=st.torque, buckling_sinusoidal=Fs, buckling_helical=Fh,
                   buckling_margin=st.axial_force + Fs, side_md=m.md, side_force=st.normal_force / trib)


def fe_sweep(case: Case, depths, operations=OPERATIONS, friction=(None,), inputs: TndInputs | None = None,
             settings: StaticSettings = StaticSettings(), trajectory: Trajectory | None = None,
             progress=None, warm_iter: int = 0, jobs: int = 1, buckled: str = "raise") -> TndResult:
    """FE hook load and surface torque for every depth (deepest first), operation and friction.

    Each solve first tries a warm start (``warm_iter`` iterations, 0: none, see :func:`fe_state`):
    the previous depth's state of the same operation and friction carried over by MD
    (:func:`map_state`); at the deepest depth the first operation's state for the others.
    ``progress(i, n)`` is called after each depth (in one process); ``info`` counts solves,
    Newton iterations and warm starts that converged. Warm starts are off by default: at the nominal stop stiffness
    they did not converge on paper-3d (docs/tnd.md). ``jobs > 1`` solves the depths in that many
    processes (:func:`_fe_parallel`; each depth is independent when no warm start is used).
    ``buckled = "record"``: a state with no equilibrium by the buckling diagnosis of
    :func:`fe_state` gets NaN hook load and torque and its one-line reason in
    ``info["no_equilibrium"]`` (``(depth [m], operation, friction, reason)``), and the sweep goes
    on; ``"raise"`` (default) raises it.

    Raises
    ------
    BucklingError
        (``buckled = "raise"``) naming the depth, operation and friction factor of a state with
        no equilibrium where the closed-form buckling loads are exceeded.
    ConvergenceError
        naming the depth, operation and friction factor of a state that did not converge.
    """
    t0 = time.perf_counter()
    depths = check_depths(case, depths)
    inputs = inputs or TndInputs.from_case(case)
    if jobs > 1 and depths.size > 1:
        return _fe_parallel(case, depths, operations, friction, inputs, settings, warm_iter, jobs, t0, buckled)
    traj = trajectory or build_trajectory(case)
    n_o, n_f, n_d = len(operations), len(friction), depths.size
    hook = np.zeros((n_o, n_f, n_d))
    torque = np.zeros((n_o, n_f, n_d))
    profiles: dict = {}
    prev: dict = {}
    iters, newton, warm_ok, failed = 0, 0, 0, []
    for di in range(n_d - 1, -1, -1):
        dm = depth_model(case, depths[di], traj)
        for j, mu in enumerate(friction):
            here = None
            for i, op in enumerate(operations):
                start = None
                if (op, j) in prev:
                    md0, d0 = prev[(op, j)]
                    start = map_state(md0, d0, dm.mesh.md, dm.fixed)
                elif here is not None:
                    start = here
                f = "case mu_s" if mu is None else f"friction {mu:g}"
                try:
                    st = fe_state(dm, op, inputs, mu, settings, start, warm_iter)
                except BucklingError as err:
                    if buckled != "record":
                        raise BucklingError(f"bit depth {depths[di]:.6g} m, {op}, {f}: {err}") from None
                    failed.append((float(depths[di]), op, mu, str(err)))
                    hook[i, j, di] = torque[i, j, di] = np.nan
                    continue
                except ConvergenceError as err:
                    raise ConvergenceError(f"bit depth {depths[di]:.6g} m, {op}, {f}: {err}") from None
                iters += 1
                newton += st.iterations
                warm_ok += int(start is not None and warm_iter > 0 and st.iterations <= warm_iter
                               and st.history[0][4] == 1.0)
                here = st.delta if here is None else here
                prev[(op, j)] = (dm.mesh.md, st.delta)
                hook[i, j, di], torque[i, j, di] = st.hook_load, st.surface_torque
                if di == n_d - 1:
                    profiles[(op, j)] = fe_profile(dm, st, inputs)
        if progress is not None:
            progress(n_d - di, n_d)
    return TndResult(model="fe", depths=depths, operations=tuple(operations), friction=tuple(friction),
                     hook_load=hook, surface_torque=torque, profiles=profiles,
                     info={"seconds": time.perf_counter() - t0, "solves": iters, "newton_iterations": newton,
                           "warm_starts_converged": warm_ok, "no_equilibrium": failed})


def _fe_chunk(case, depths, operations, friction, inputs, settings, warm_iter, buckled):
    return fe_sweep(case, depths, operations, friction, inputs, settings, warm_iter=warm_iter, buckled=buckled)


def _fe_parallel(case, depths, operations, friction, inputs, settings, warm_iter, jobs, t0,
                 buckled="raise") -> TndResult:
    """:func:`fe_sweep` over the depths in ``jobs`` processes, merged. Without warm starts each
    depth is a task of its own, handed out deepest (longest string, most work) first to whichever
    process is free, so that both cores stay busy to the end; with warm starts (``warm_iter`` >
    0), whose chains run from one depth to the next, each process takes an interleaved subset."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    order = np.arange(depths.size)[::-1]  # deepest first
    if warm_iter > 0:
        chunks = [order[k::jobs] for k in range(min(jobs, depths.size))]
    else:
        chunks = [order[k:k + 1] for k in range(depths.size)]
    with ProcessPoolExecutor(min(jobs, len(chunks)), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_fe_chunk, case, depths[c], operations, friction, inputs, settings, warm_iter,
                               buckled) for c in chunks]
        try:
            parts = [f.result() for f in futures]
        except BaseException:  # e.g. a state without equilibrium (buckled = "raise"): the depths
            for f in futures:  # not started yet are not solved
                f.cancel()
            raise
    shape = (len(operations), len(friction), depths.size)
    hook, torque = np.zeros(shape), np.zeros(shape)
    info = {"solves": 0, "newton_iterations": 0, "warm_starts_converged": 0, "no_equilibrium": []}
    for c, r in zip(chunks, parts):
        idx = np.sort(c)  # each part's depths are sorted
        hook[:, :, idx] = r.hook_load
        torque[:, :, idx] = r.surface_torque
        for k in info:
            info[k] += r.info[k]
    info["no_equilibrium"].sort(key=lambda f: (f[0], f[1], -1.0 if f[2] is None else f[2]))
    info.update(seconds=time.perf_counter() - t0, jobs=min(jobs, len(chunks)))
    return TndResult(model="fe", depths=depths, operations=tuple(operations), friction=tuple(friction),
                     hook_load=hook, surface_torque=torque, profiles=parts[0].profiles, info=info)
