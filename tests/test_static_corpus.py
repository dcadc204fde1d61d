"""The static solver on the 27-well corpus (tests/corpus.py), coarse meshes, and its invariants.

Every well must give a converged, stable state that satisfies the exact balances of the model:
- global force balance: ``1^T K delta = 0`` for a rigid translation (translations are global
  vectors in both rotation readings), so supports + stops + loads sum to zero in X, Y and Z
  (to round-off of the largest term, the hook load);
- torque balance along the string (the "bend" reading carries the twist through each bend):
  surface torque = TOB + sum of the wall friction torques, to the Newton tolerance;
- the stops hold the string: no node is through the wall by more than the largest normal force
  over k_c.
"""
from __future__ import annotations

import numpy as np
import pytest

from corpus import case_dict, corpus
from drillstring.model.assembly import assemble
from drillstring.model.case_load import case_from_dict
from drillstring.model.elements import geometric_axial
from drillstring.model.pipeline import build_model, global_displacements, model_static_problem, solve_model_static
from drillstring.model.static import contact_forces

SPECS = corpus()


def test_corpus_has_at_least_25_wells_with_long_vertical_sections_and_all_three_profiles():
    assert len(SPECS) >= 25
    assert len({s.name for s in SPECS}) == len(SPECS)
    assert max(s.kickoff for s in SPECS) >= 2000.0
    assert {s.inc for s in SPECS} == {30.0, 60.0, 90.0}
    assert any(s.drop > 0 for s in SPECS) and any(s.turn != 0 for s in SPECS)


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_corpus_well_converges_to_a_stable_state_that_balances_forces_and_torques(spec):
    model = build_model(case_from_dict(case_dict(spec, coarse=True)))
    state = solve_model_static(model, check=True)  # raises when not converged or unstable
    assert state.converged and state.residual < 1e-8
    p = model_static_problem(model)
    F_c = contact_forces(p, state.delta)[0]
    K = p.K + assemble(model.mesh, geometric_axial(model.mesh.length, state.axial_force), p.reading)
    total = global_displacements(model.mesh, K @ state.delta - p.F_s - F_c)  # supports only, global
    support = total[0]
    assert np.abs(total[1:]).max() <= 1e-6 * abs(state.hook_load)  # free nodes are in equilibrium
    loads = global_displacements(model.mesh, p.F_s + F_c).sum(axis=0)
    assert support + loads == pytest.approx(np.zeros(3), abs=1e-9 * np.abs(loads).max())
    tob = model.case.loads.tob
    assert state.surface_torque == pytest.approx(tob - state.friction_torque.sum(), rel=1e-6)
    f_max = state.normal_force.max()
    assert np.max(state.radial_displacement - model.mesh.clearance) <= f_max / model.case.contact.k_c * 1.01
