"""The model chain from a case: trajectory -> mesh -> matrices -> dofs -> static state.

One function per arrow lives in its stage module; this module only strings them together so
that the CLI, the Campbell report and the FMU export build the same model the same way.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import Dofs, Matrices, assemble_model, dofs_from_held
from .buckling import BucklingError, check_stable, diagnose_failure
from .case import Case
from .case_load import load_case
from .contact import ContactLaw
from .mesh import Mesh, build_mesh
from .static import (ConvergenceError, StaticProblem, StaticSettings, StaticState, axial_force_estimate, solve_static,
                     static_problem)
from .survey import Trajectory, build_trajectory


@dataclass(frozen=True, eq=False)
class Model:
    """A case with its mesh, assembled matrices and boundary conditions."""

    case: Case
    trajectory: Trajectory
    mesh: Mesh
    matrices: Matrices
    dofs: Dofs


def build_model(case: Case | str) -> Model:
    """Load (if given a name or path), mesh and assemble a case."""
    if not isinstance(case, Case):
        case = load_case(case)
    trajectory = build_trajectory(case)
    mesh = build_mesh(case, trajectory)
    matrices = assemble_model(mesh)
    dofs = dofs_from_held(mesh.n_nodes, case.boundary.top, case.boundary.bottom)
    return Model(case=case, trajectory=trajectory, mesh=mesh, matrices=matrices, dofs=dofs)


def contact_law(case: Case) -> ContactLaw:
    c = case.contact
    return ContactLaw(k_c=c.k_c, lam_k=c.lambda_k, c_c=c.c_c, lam_c=c.lambda_c, v_r=c.v_r)


def rotary_speed(case: Case) -> float:
    """Quasi-static rotary speed Omega [rad/s] of the case (``loads.rpm`` is in rev/min)."""
    return float(case.loads.rpm) * 2.0 * np.pi / 60.0


def model_static_problem(model: Model, friction: bool = True, reading: str | None = None) -> StaticProblem:
    """The static problem of a model with the case's ``[static]`` readings (``reading``
    overrides ``static.torque``: ``"bend"`` or ``"paper"``)."""
    case = model.case
    return static_problem(
        model.mesh, model.matrices.K_a, model.dofs.free, model.dofs.fixed, contact_law(case),
        g=case.loads.gravity, wob=case.loads.wob, tob=case.loads.tob, Omega=rotary_speed(case),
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


def global_displacements(mesh: Mesh, delta: np.ndarray) -> np.ndarray:
    """Translations of each node in global coordinates ``(n_nodes, 3)`` [m]."""
    u = delta.reshape(-1, 6)[:, 0:3]
    return np.einsum("nji,nj->ni", mesh.node_frames, u)
