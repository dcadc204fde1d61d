"""Static and quasi-static solutions against exact answers (issue 2 item 8; paper §4; notes §7).

Tolerances: the shear-corrected Hermite element with consistent loads is nodally exact for a
uniform load on a straight beam, so beam-theory comparisons are held to round-off plus the
Newton tolerance. The stops are penalties of stiffness k_c = 1e9 N/m: a stop carrying N newtons
lets the node through by N / k_c (micrometres here).
"""
from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
import scipy.optimize as so
import scipy.sparse.linalg as spla

from drillstring.model.case_load import EXAMPLES_DIR, case_from_dict
from drillstring.model.contact import ContactLaw, contact_law, normal_force_magnitude
from drillstring.model.elements import section_properties
from drillstring.model.loads import buoyed_weight_per_length
from drillstring.model.mesh import dof
from drillstring.model.pipeline import Model, build_model, global_displacements, model_static_problem, solve_model_static
from drillstring.model.static import ConvergenceError, StaticSettings, solve_static, static_problem

L, RO, RI, RHO, E, NU, G_ACC = 11.0, 0.06, 0.04, 7860.0, 2.1e11, 0.3, 9.81


def example_dict(name: str) -> dict:
    return tomllib.loads((EXAMPLES_DIR / f"{name}.toml").read_text())


def with_changes(name: str, **sections) -> Model:
    """Build an example after updating some of its tables, e.g. loads={"rpm": -250}."""
    d = example_dict(name)
    for key, upd in sections.items():
        d[key] = {**d.get(key, {}), **upd}
    return build_model(case_from_dict(d))


def solve(model: Model, friction=True, Omega=None, **kw):
    """The pipeline's static problem and its solution; ``Omega`` [rad/s] replaces the case's speed."""
    if Omega is None:
        p = model_static_problem(model, friction)
    else:
        c = model.case
        p = static_problem(model.mesh, model.matrices.K_a, model.dofs.free, model.dofs.fixed, contact_law(c),
                           g=c.loads.gravity, wob=c.loads.wob, tob=c.loads.tob, Omega=Omega, friction=friction)
    return p, solve_static(p, StaticSettings(**kw))


def closed_form_weight_per_length(d: dict) -> list[tuple[float, float]]:
    """``(length [m], buoyed weight per length [N/m])`` of each component of a raw case dict, bit
    first, from the case-file numbers alone: ``g (rho pi (OD^2 - ID^2)/4 + rho_f pi ID^2/4 [inside]
    - rho_f pi OD^2/4 [annulus])`` (Archimedes: the annulus fluid displaced by the outer area, the
    inner fluid carried)."""
    g, rho = d["loads"]["gravity"], d["material"]["rho"]
    fl = d.get("fluid", {})
    rho_in = fl.get("density", 0.0) if fl.get("inside", True) else 0.0
    rho_out = fl.get("density", 0.0) if fl.get("annulus", True) else 0.0
    out = []
    for c in d["string"]:
        a_out, a_in = np.pi * c["outer_diameter"] ** 2 / 4, np.pi * c["inner_diameter"] ** 2 / 4
        out.append((c["length"] * c.get("count", 1), g * (rho * (a_out - a_in) + rho_in * a_in - rho_out * a_out)))
    return out


def vertical_sag(model: Model, state) -> np.ndarray:
    return global_displacements(model.mesh, state.delta)[:, 2]  # global Z, down


def test_pinned_tube_gravity_sag_equals_beam_theory_without_stops():
    m = build_model("academic-1")
    m = dataclasses.replace(m, mesh=dataclasses.replace(m.mesh, can_contact=np.zeros(m.mesh.n_nodes, bool)))
    _, s = solve(m, friction=False)
    sec = section_properties(np.array([RO]), np.array([RI]), np.array([NU]))
    S, I, kappa = sec.S[0], sec.I[0], sec.kappa[0]
    q = RHO * S * G_ACC
    Gm = E / (2 * (1 + NU))
    bending = 5 * q * L**4 / (384 * E * I)
    shear = q * L**2 / (8 * kappa * Gm * S)
    mid = vertical_sag(m, s)[m.mesh.n_nodes // 2]
    assert bending == pytest.approx(0.054, abs=5e-4)  # the paper's 0.054 m
    assert mid == pytest.approx(bending + shear, rel=1e-8)


def test_fine_pinned_tube_converges_at_the_residual_round_off_floor_and_matches_beam_theory():
    """3200 elements: the residual of K delta - F_s cannot go below ~eps |K| |delta| (4e-7 of the
    load scale here, above the 1e-8 tolerance); the solve must accept that floor (model/static.py)
    and the nodally exact element still gives the beam-theory sag. Bound: the backward error 4e-7
    times a small amplification (measured 2.2e-7)."""
    d = example_dict("academic-1")
    d["mesh"]["max_element_length"] = L / 3200
    d["contact"]["stops"] = "all"
    m = build_model(case_from_dict(d))
    m = dataclasses.replace(m, mesh=dataclasses.replace(m.mesh, can_contact=np.zeros(m.mesh.n_nodes, bool)))
    _, s = solve(m, friction=False)
    assert s.residual > 1e-8  # the floor is above the load tolerance: only the floor test accepts it
    sec = section_properties(np.array([RO]), np.array([RI]), np.array([NU]))
    S, I, kappa = sec.S[0], sec.I[0], sec.kappa[0]
    q = RHO * S * G_ACC
    exact = 5 * q * L**4 / (384 * E * I) + q * L**2 / (8 * kappa * E / (2 * (1 + NU)) * S)
    assert vertical_sag(m, s)[m.mesh.n_nodes // 2] == pytest.approx(exact, rel=1e-5)


@pytest.mark.parametrize("name", ["academic-1", "academic-2", "academic-3"])
def test_stops_hold_the_tube_at_the_clearance(name):
    m = build_model(name)
    s = solve_model_static(m)
    j0 = m.mesh.clearance
    # the stiff stop lets a node through by N/k_c at most (N < total weight 5.3 kN -> 5.3 um)
    weight = sum(length * w for length, w in closed_form_weight_per_length(example_dict(name)))
    assert np.max(s.radial_displacement - j0) <= weight / m.case.contact.k_c
    assert np.max(s.radial_displacement) > 0.99 * j0[0]


def test_case_1_has_one_contact_at_the_centre_and_cases_2_3_several_around_it():
    s1 = solve_model_static(build_model("academic-1"))
    assert np.flatnonzero(s1.in_contact).tolist() == [50]
    for name in ("academic-2", "academic-3"):
        m = build_model(name)
        s = solve_model_static(m)
        idx = np.flatnonzero(s.in_contact)
        assert len(idx) >= 3, name
        assert np.mean(m.mesh.md[idx]) == pytest.approx(5.5, abs=0.11)  # centred within one element
        assert np.all(np.diff(idx) == 1)  # one contiguous patch


def test_one_stop_equilibrium_matches_a_condensed_two_dof_solution():
    """Independent reference: condense the linear beam onto the stop node (flexibility C from
    K^-1 columns), then solve the 2-D equilibrium p = p_free + C F_c(p) with scipy's root finder."""
    m = build_model("academic-1")
    p, s = solve(m)
    free = p.free
    K = p.K[free][:, free].tocsc()
    lu = spla.splu(K)
    pos = {d: i for i, d in enumerate(free)}
    iu, iv, it = (pos[dof(50, name)] for name in ("u", "v", "theta_z"))
    x_free = lu.solve(p.F_s[free])
    cols = [lu.solve(np.eye(len(free))[:, k]) for k in (iu, iv, it)]
    C = np.array([[c[iu], c[iv]] for c in cols[:2]]).T  # 2x2 flexibility (u,v) <- (Fu,Fv)
    law = ContactLaw(k_c=1e9, lam_k=7e9)
    j0, mu_s, sense = 0.01, 0.2, 1.0

    def fc(uv):
        r = np.hypot(*uv)
        f, _ = normal_force_magnitude(r, j0, law)
        n = uv / r
        t = np.array([-n[1], n[0]])
        return -f * n - sense * mu_s * f * t

    # the condensed 2-dof equation, solved independently (Levenberg-Marquardt from a 1 % offset
    # start; residual scaled by the flexibility so that it reads in metres)
    res = lambda uv: uv - (x_free[[iu, iv]] + C @ fc(uv))  # noqa: E731
    ref = so.root(res, s.delta[[300, 301]] * 1.01, method="lm", options={"xtol": 1e-15, "ftol": 1e-15})
    ref = so.root(res, ref.x, method="hybr", options={"xtol": 1e-15})  # polish: LM may stop on its step
    assert np.abs(res(ref.x)).max() < 1e-14  # the reference itself is converged (metres)
    assert s.delta[300:302] == pytest.approx(ref.x, rel=1e-7, abs=1e-12)


def test_friction_moves_the_tube_out_of_plane_on_the_side_set_by_the_rotation():
    m = build_model("academic-2")
    y = {}
    for sign in (+1, -1, 0):
        _, s = solve(m, friction=sign != 0, Omega=sign * 26.18)
        y[sign] = global_displacements(m.mesh, s.delta)[:, 1]
    # Omega > 0 about the tube axis +X: the contact point at the bottom (+Z) moves along
    # X x Z = -Y, friction on the tube points +Y and the tube climbs towards +Y.
    mid = m.mesh.n_nodes // 2
    assert np.max(np.abs(y[0])) < 1e-12
    assert y[+1][mid] > 1e-4 and y[-1][mid] < -1e-4
    assert y[+1] == pytest.approx(-y[-1], rel=1e-6, abs=1e-12)  # mirror symmetry


def test_vertical_force_balance_supports_plus_stops_carry_the_buoyed_weight():
    for name in ("academic-1", "academic-2", "academic-3"):
        m = build_model(name)
        p, s = solve(m, friction=False)
        R = p.K @ s.delta - p.F_s  # = contact forces at stop dofs + support reactions
        weight = sum(length * w for length, w in closed_form_weight_per_length(example_dict(name)))
        assert weight > 0
        fz = global_displacements(m.mesh, R)[:, 2]  # same rotation as displacements (translation triad)
        # 1_Z^T K delta = 0 (rigid translation): stops + supports balance the weight exactly
        assert fz.sum() == pytest.approx(-weight, rel=1e-9), name


def test_fluid_buoyancy_reduces_the_contact_forces():
    s2 = solve_model_static(build_model("academic-2"))
    m3 = build_model("academic-3")
    s3 = solve_model_static(m3)
    assert s3.normal_force.sum() < s2.normal_force.sum()
    # effective weight ratio (rho S + rho_f pi r_i^2 - rho_f pi r_o^2) / (rho S) < 1
    ratio = buoyed_weight_per_length(m3.mesh)[0] / (RHO * np.pi * (RO**2 - RI**2))
    S = np.pi * (RO**2 - RI**2)
    assert ratio == pytest.approx((RHO * S + 1200 * np.pi * (RI**2 - RO**2)) / (RHO * S), rel=1e-12)
    assert ratio < 1


def test_torsional_equilibrium_surface_torque_is_tob_plus_friction_torques():
    m = with_changes("academic-2", loads={"tob": 150.0})
    s = solve_model_static(m)
    # signed sum over all stops (those off the wall carry no force: model.contact)
    assert s.surface_torque == pytest.approx(150.0 - np.sum(s.friction_torque), rel=1e-9)
    assert s.surface_torque == pytest.approx(150.0 + np.sum(np.abs(s.friction_torque[s.in_contact])), rel=1e-3)
    assert s.torque[0] == pytest.approx(s.surface_torque, rel=1e-6)  # first element carries it all


def vertical_case_dict(wob: float, fluid: bool) -> dict:
    d = {
        "name": "hanging", "well": {
            "survey": {"md": [0.0, 500.0], "inc": [0.0, 0.0], "azi": [0.0, 0.0], "angle_unit": "deg"},
            "sections": [{"kind": "open_hole", "bottom_md": 500.0, "inner_diameter": 0.216}]},
        "string": [
            {"kind": "collar", "length": 50.0, "outer_diameter": 0.159, "inner_diameter": 0.071},
            {"kind": "pipe", "length": 9.2, "outer_diameter": 0.127, "inner_diameter": 0.108, "count": 40},
        ],
        "material": {"rho": 7860.0, "E": 2.1e11, "nu": 0.3},
        "loads": {"gravity": 9.81, "wob": wob, "tob": 0.0, "rpm": 0.0},
        "boundary": {"top": ["u", "v", "w", "theta_x", "theta_y", "theta_z"], "bottom": ["u", "v"]},
        "mesh": {"max_element_length": 2.0},
    }
    if fluid:
        d["fluid"] = {"density": 1200.0, "inside": True, "annulus": True}
    return d


@pytest.mark.parametrize("wob,fluid", [(0.0, False), (30e3, True)])
def test_hanging_vertical_string_axial_force_is_buoyed_weight_below_minus_wob(wob, fluid):
    d = vertical_case_dict(wob, fluid)
    m = build_model(case_from_dict(d))
    # at 30 kN the straight state is an equilibrium but an unstable one: the 50 m of collars,
    # compressed over their lower 29 m, tilt about the pinned bit against the weak restoring
    # force of the pipe tension above (P-delta work 2.0e5 theta^2 against 1.8e5 theta^2 J);
    # model.buckling reports it (check=True). The axial balance holds for it all the same.
    s = solve_model_static(m)
    # the exact axial force at MD z: the buoyed weight of the string below z (closed form from the
    # case-file numbers, components bit first) minus WOB
    parts = closed_form_weight_per_length(d)
    bit_md = sum(length for length, _ in parts)
    total = sum(length * w for length, w in parts)

    def below(z):
        out, bottom = 0.0, bit_md
        for length, w in parts:
            top = bottom - length
            out += w * np.clip(bottom - np.maximum(z, top), 0.0, length)
            bottom = top
        return out

    z_mid = 0.5 * (m.mesh.md[:-1] + m.mesh.md[1:])
    # linear elements: the element force equals the exact (linear) force at the midpoint
    assert m.mesh.md[-1] == pytest.approx(bit_md, rel=1e-12)
    assert s.axial_force == pytest.approx(below(z_mid) - wob, rel=1e-9, abs=1e-9 * total)
    assert s.hook_load == pytest.approx(total - wob, rel=1e-9)


def test_newton_that_cannot_converge_raises_with_the_residual():
    m = build_model("academic-2")
    with pytest.raises(ConvergenceError, match="relative residual"):
        solve(m, k_start=1.0, max_iter=1)


def test_newton_history_is_reported_and_converges_quadratically_at_the_end():
    s = solve_model_static(build_model("academic-2"))
    res = [h[0] for h in s.history]
    assert s.converged and s.residual < 1e-8 and s.iterations == len(s.history)
    assert res[-1] < 1e-3 * res[-3]


def test_axial_stiffening_by_its_linear_map_equals_the_assembled_geometric_stiffness():
    """``K_GF`` is linear in the element axial forces; the solver forms it from two assemblies
    (even and odd elements at unit force) instead of assembling it for every ``F_a``: the same
    matrix to round-off (1e-14 of its largest entry), in both rotation readings."""
    from drillstring.model.assembly import assemble
    from drillstring.model.elements import geometric_axial
    from drillstring.model.static import _AxialStiffening

    m = with_changes("academic-2")
    F_a = np.random.default_rng(3).normal(scale=1e5, size=m.mesh.n_el)
    for reading in ("paper", "bend"):
        p = model_static_problem(m, reading=reading)
        ref = p.K + assemble(m.mesh, geometric_axial(m.mesh.length, F_a), reading)
        got = _AxialStiffening(p)(F_a).K
        assert abs(got - ref).max() <= 1e-14 * abs(ref - p.K).max(), reading
