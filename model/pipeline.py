"""The model chain from a case: trajectory -> mesh -> matrices -> dofs -> static state -> linear model.

One function per arrow lives in its stage module; this module only strings them together, and it
is the one entry for that chain: the reports, the FMU export, the tests and the benches build the
model the same way through it. The stages are exposed one by one (:func:`mesh_case`,
:func:`model_from_mesh`, :func:`model_static_problem`, :func:`solve_model_static`,
:func:`linearize_model`) so that a bench can time each; :func:`build_model` and
:func:`case_linear_model` are their compositions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import Dofs, Matrices, assemble_model, dofs_from_held
from .buckling import BucklingError, check_stable, diagnose_failure
from .case import Case
from .case_load import load_case
from .contact import contact_law
from .errors import ConvergenceError
from .linearize import LinearModel, linearize
from .mesh import N_DOF_NODE, Mesh, build_mesh
from .static import StaticProblem, StaticSettings, StaticState, axial_force_estimate, solve_static, static_problem
from .survey import Trajectory, build_trajectory


@dataclass(frozen=True, eq=False)
class Model:
    """A case with its mesh, assembled matrices and boundary conditions."""

    case: Case
    trajectory: Trajectory
    mesh: Mesh
    matrices: Matrices
    dofs: Dofs


@dataclass(frozen=True, eq=False)
class LinearChain:
    """The whole chain of a case: ``model``, the static ``problem`` (loads ``F_s`` [N, N m], contact
    law), its solution ``static`` and the ``linear`` model about it (see :func:`case_linear_model`)."""

    model: Model
    problem: StaticProblem
    static: StaticState
    linear: LinearModel


def mesh_case(case: Case | str) -> tuple[Case, Trajectory, Mesh]:
    """Load (if given a name or path) a case and mesh it along its trajectory."""
    if not isinstance(case, Case):
        case = load_case(case)
    trajectory = build_trajectory(case)
    return case, trajectory, build_mesh(case, trajectory)


def model_from_mesh(case: Case, trajectory: Trajectory, mesh: Mesh) -> Model:
    """Assemble the matrices of a meshed case and partition its dofs by its boundary conditions."""
    dofs = dofs_from_held(mesh.n_nodes, case.boundary.top, case.boundary.bottom)
    return Model(case=case, trajectory=trajectory, mesh=mesh, matrices=assemble_model(mesh), dofs=dofs)


def build_model(case: Case | str) -> Model:
    """Load (if given a name or path), mesh and assemble a case."""
    return model_from_mesh(*mesh_case(case))


def model_static_problem(model: Model, friction: bool = True, reading: str | None = None) -> StaticProblem:
    """The quasi-static problem of the case: gravity ``g`` [m/s^2] with buoyancy, WOB [N], TOB [N m],
    the contact law, at the case's rotary speed ``loads.Omega`` [rad/s] (friction with mu_s in the
    sense of rotation), or static without friction (``friction=False``), with the case's
    ``[static]`` readings (``reading`` overrides ``static.torque``: ``"bend"`` or ``"paper"``)."""
    case = model.case
    return static_problem(
        model.mesh, model.matrices.K_a, model.dofs.free, model.dofs.fixed, contact_law(case),
        g=case.loads.gravity, wob=case.loads.wob, tob=case.loads.tob, Omega=case.loads.Omega,
        friction=friction, reading=reading or case.static.torque, stiffening=case.static.stiffening,
    )


def solve_model_static(model: Model, friction: bool = True, settings: StaticSettings = StaticSettings(),
                       reading: str | None = None, check: bool = False) -> StaticState:
    """Quasi-static state (friction with mu_s in the sense of rotation) or static (friction=False).

    With ``check`` (``drillstring static``) the found state must be stable
    (``model.buckling.check_stable``), and a solve that fails where the closed-form buckling
    loads are exceeded says so. Without it (the library default: the Campbell and FMU chains
    linearise with their own permanent-contact stiffness) a ConvergenceError is raised as is.

    Raises
    ------
    BucklingError (a ConvergenceError)
        the state is unstable, or the solve failed where the closed forms predict buckling.
    ConvergenceError
        the Newton solve failed otherwise.
    """
    problem = model_static_problem(model, friction, reading)
    g = model.case.loads.gravity
    try:
        state = solve_static(problem, settings)
    except BucklingError:
        raise
    except ConvergenceError as exc:
        axial = exc.axial_force if exc.axial_force is not None else axial_force_estimate(problem)
        msg = diagnose_failure(problem, axial, g, str(exc)) if check else None
        if msg is None:
            raise
        raise BucklingError(msg) from None
    if check:
        check_stable(problem, state, g)
    return state


def linearize_model(model: Model, static: StaticState, contact_model: str = "isotropic") -> LinearModel:
    """Linear model of ``model`` about its state ``static`` (``model.linearize.linearize``)."""
    return linearize(model.case, model.mesh, model.matrices, model.dofs, static, contact_model=contact_model)


def case_linear_model(case: Case | str | Model, *, contact_model: str = "isotropic", friction: bool = True,
                      settings: StaticSettings = StaticSettings()) -> LinearChain:
    """The chain up to the linear model of a case (Case, path, example name or built Model).

    ``contact_model`` is the K_b reading of ``model.linearize`` ("isotropic" default, "tangent" =
    the consistent tangent of eq. (2), which is what the FMU's nonlinear contact law linearises
    to at a closed candidate); ``friction=False`` solves the frictionless static state (no mu_s
    forces), about which the FMU run with ``mu_scale = 0`` starts in exact equilibrium.
    """
    model = case if isinstance(case, Model) else build_model(case)
    problem = model_static_problem(model, friction)
    static = solve_static(problem, settings)
    return LinearChain(model=model, problem=problem, static=static,
                       linear=linearize_model(model, static, contact_model))


def global_displacements(mesh: Mesh, delta) -> np.ndarray:
    """Nodal translations ``(u, v, w)`` of ``delta`` rotated to global ``(X, Y, Z)``.

    Parameters
    ----------
    mesh : Mesh
    delta : (n_dofs,) array (real or complex) in nodal frames [m, rad]; also a force vector
        (its translation triad rotates the same way) [N]

    Returns
    -------
    (n_nodes, 3) array: ``node_frames[i].T @ (u_i, v_i, w_i)`` [m]

    Raises
    ------
    ValueError
        If ``delta`` does not have shape ``(n_dofs,)``.
    """
    d = np.asarray(delta)
    if d.shape != (mesh.n_dofs,):
        raise ValueError(f"delta: got shape {d.shape}; expected ({mesh.n_dofs},)")
    loc = d.reshape(mesh.n_nodes, N_DOF_NODE)[:, :3]
    return np.einsum("nji,nj->ni", mesh.node_frames, loc)
