"""Mesh along the well: node placement, frames, wall data, against the paper's tables.

Table 3 of the paper lists clearances rounded to 1 mm; they follow from Tables 1-2 as
``(hole diameter - component outer diameter) / 2``. We check the mesh gives that formula
exactly and the table within its rounding (0.5 mm). One entry does not: pipe body - casing 1
is (0.451 - 0.127)/2 = 0.162 m where the table prints 0.163 m (1 mm off; the other seven
entries match to rounding), so that entry is checked within 1 mm.
"""
import numpy as np
import pytest

from drillstring.model.case import component_spans
from drillstring.model.case_load import case_from_dict, load_case
from drillstring.model.mesh import build_mesh
from drillstring.model.survey import build_trajectory
from drillstring.model.units import CaseError


def _mesh(name):
    case = load_case(name)
    return case, build_mesh(case, build_trajectory(case))


@pytest.fixture(scope="module")
def paper():
    return _mesh("paper-3d")


# (paper component, section name, Table 3 clearance [m], tolerance [m], component OD, hole ID)
TABLE3 = [
    ("pipe", "casing 1", 0.163, 1.0e-3, 0.127, 0.451),
    ("pipe", "casing 2", 0.048, 0.5e-3, 0.127, 0.222),
    ("pipe", "open hole", 0.045, 0.5e-3, 0.127, 0.216),
    ("stabilizer", "open hole", 0.029, 0.5e-3, 0.159, 0.216),
    ("collar", "open hole", 0.029, 0.5e-3, 0.159, 0.216),
    ("tool_joint", "casing 1", 0.145, 0.5e-3, 0.162, 0.451),
    ("tool_joint", "casing 2", 0.030, 0.5e-3, 0.162, 0.222),
    ("tool_joint", "open hole", 0.027, 0.5e-3, 0.162, 0.216),
]


@pytest.mark.parametrize("part, section, j0, tol, od, hole_id", TABLE3)
def test_table3_clearances_follow_from_tables_1_and_2(paper, part, section, j0, tol, od, hole_id):
    case, mesh = paper
    kinds = np.array([c.kind for c in case.string])[mesh.component]
    left = np.concatenate([[-1], np.arange(mesh.n_el)])  # element above each node
    right = np.concatenate([np.arange(mesh.n_el), [-1]])  # element below each node
    inner = (left >= 0) & (right >= 0) & ~mesh.blade

    def is_part(e):
        if part == "tool_joint":
            return mesh.tool_joint[e]
        return (kinds[e] == part) & ~mesh.tool_joint[e]

    sec = np.array(mesh.section_names)[mesh.node_section]
    if part == "tool_joint":  # tool-joint end nodes: touching a tool joint element
        nodes = inner & (is_part(left) | is_part(right)) & (sec == section)
    else:  # nodes inside a body: both neighbours are that body
        nodes = inner & is_part(left) & is_part(right) & (sec == section)
    assert nodes.sum() >= 2
    assert np.allclose(mesh.clearance[nodes], (hole_id - od) / 2, rtol=0, atol=1e-12)
    assert np.all(np.abs(mesh.clearance[nodes] - j0) <= tol + 1e-12)
    assert np.allclose(mesh.contact_radius[nodes], od / 2, rtol=0, atol=1e-12)


def test_in_gauge_points_have_a_1_mm_clearance_at_the_blade_radius(paper):
    case, mesh = paper
    assert mesh.blade.sum() == 3  # bit + two stabilisers
    assert np.allclose(mesh.clearance[mesh.blade], (0.216 - 0.214) / 2, atol=1e-12)
    assert np.allclose(mesh.contact_radius[mesh.blade], 0.214 / 2, atol=1e-12)
    assert mesh.blade[-1]  # the bit face is the last node
    spans = component_spans(case)
    for ci in (1, 3):  # stabilisers: blade at mid-length of the body
        a, b = spans[ci]
        assert np.any(np.isclose(mesh.md[mesh.blade], 0.5 * (a + b), atol=1e-9))


def test_nodes_at_every_component_boundary_and_tool_joint_end(paper):
    case, mesh = paper
    expected = [0.0]
    for comp in reversed(case.string):  # top down
        for _ in range(comp.count):
            if comp.tool_joint:
                expected.append(expected[-1] + comp.tool_joint.length)
            expected.append(expected[-1] + comp.length)
    expected = np.array(expected)
    dist = np.min(np.abs(mesh.md[None, :] - expected[:, None]), axis=1)
    assert dist.max() < 1e-9
    assert mesh.md[0] == 0.0
    assert np.isclose(mesh.md[-1], case.string_length, rtol=0, atol=1e-9)
    assert np.isclose(case.string_length, 2000.0, atol=1e-9)


def test_element_lengths_respect_the_maximum(paper):
    case, mesh = paper
    limit = np.array([c.max_element_length or case.mesh.max_element_length for c in case.string])
    assert np.all(mesh.length <= limit[mesh.component] * (1 + 1e-12))
    assert np.all(mesh.length > 0)
    assert np.isclose(mesh.length.sum(), case.string_length, rtol=1e-14)


def test_paper_3d_element_count_is_close_to_1811(paper):
    _, mesh = paper
    assert abs(mesh.n_el - 1811) <= 0.01 * 1811


def test_frames_are_orthonormal_right_handed_with_z_along_the_chord(paper):
    _, mesh = paper
    F = mesh.frames
    assert np.allclose(F @ F.transpose(0, 2, 1), np.eye(3), atol=1e-13)
    assert np.allclose(np.linalg.det(F), 1.0, atol=1e-13)
    chord = np.diff(mesh.xyz, axis=0) / mesh.length[:, None]
    assert np.allclose(F[:, 2], chord, atol=1e-12)
    assert np.array_equal(mesh.node_frames[1:], F)
    assert np.array_equal(mesh.node_frames[0], F[0])


def test_transport_equals_a_sequential_minimal_rotation(paper):
    # independent reference: rotate x by Rodrigues' formula about z_e x z_(e+1), one element at a time
    _, mesh = paper
    F = mesh.frames
    x = F[0, 0].copy()
    for e in range(1, 400):
        z1, z2 = F[e - 1, 2], F[e, 2]
        k = np.cross(z1, z2)
        s, c = np.linalg.norm(k), z1 @ z2
        if s > 0:
            k /= s
            x = x * c + np.cross(k, x) * s + k * (k @ x) * (1 - c)
        assert np.allclose(F[e, 0], x, atol=1e-10)


def _planar_case(inc0):
    data = load_case("paper-3d").model_dump()
    azi = np.radians(30.0)
    md = np.linspace(0.0, 2000.0, 41)
    inc = inc0 + np.clip((md - 100.0) / 1200.0, 0.0, 1.0) * (np.pi / 2 - inc0)  # hold, build, horizontal
    data["well"]["survey"] = {"md": list(md), "inc": list(inc), "azi": [azi] * md.size, "angle_unit": "rad"}
    data["well"].pop("survey_file")
    case = case_from_dict(data)
    return build_mesh(case, build_trajectory(case)), np.array([-np.sin(azi), np.cos(azi), 0.0])


def test_planar_well_frames_do_not_twist_out_of_the_plane():
    # inclined top: x starts on the high side, in the well's vertical plane, and stays there
    mesh, normal = _planar_case(np.radians(5.0))
    assert np.allclose(mesh.frames[:, 0] @ normal, 0.0, atol=1e-12)
    assert np.allclose(mesh.frames[:, 1] @ normal, 1.0, atol=1e-12)
    assert np.all(mesh.frames[:, 0, 2] < 0)  # x points up (high side) all along
    # vertical top: x starts as global X, at 60 deg to the plane of azimuth 30 deg, and keeps that angle
    mesh, normal = _planar_case(0.0)
    assert np.allclose(mesh.frames[0, 0], [1.0, 0.0, 0.0])
    assert np.allclose(mesh.frames[:, 0] @ normal, -0.5, atol=1e-12)


def test_inclined_top_element_starts_from_the_high_side():
    _, mesh = _mesh("academic-1")  # horizontal towards north: high side is up (-Z)
    assert np.allclose(mesh.frames[0], [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-15)
    assert np.allclose(mesh.frames[:, 0], [0, 0, -1], atol=1e-15)


def test_academic_meshes_match_paper_section_4():
    for name in ("academic-1", "academic-2", "academic-3", "academic-3b"):
        case, mesh = _mesh(name)
        assert mesh.n_nodes == 101
        assert np.allclose(mesh.length, 0.11, rtol=1e-12)
        assert np.allclose(mesh.clearance, 0.01, atol=1e-15)
        assert np.allclose(mesh.r_out, 0.06) and np.allclose(mesh.r_in, 0.04)
        assert np.allclose(mesh.mu_s, 0.2)
        assert np.allclose(mesh.xyz[:, 0], mesh.md, atol=1e-12)  # along global X
        fluid = name.startswith("academic-3")
        assert np.allclose(mesh.rho_f_in, 1200.0 if fluid else 0.0)
        assert np.allclose(mesh.rho_f_out, 1200.0 if fluid else 0.0)
        ff = {"academic-3": 0.02, "academic-3b": 0.05}.get(name, 0.0)
        assert np.allclose(mesh.f_f, ff)
    _, m1 = _mesh("academic-1")
    assert np.flatnonzero(m1.can_contact).tolist() == [50]
    _, m2 = _mesh("academic-2")
    assert m2.can_contact.all()


def _two_section_case(stops="all", bottom=4.0):
    return case_from_dict({
        "name": "t",
        "well": {"survey": {"md": [0, 10], "inc": [0, 0], "azi": [0, 0], "angle_unit": "deg"},
                 "sections": [{"kind": "casing", "bottom_md": bottom, "inner_diameter": 0.3, "mu_s": 0.1},
                              {"kind": "open_hole", "bottom_md": 10, "inner_diameter": 0.2, "mu_s": 0.4}]},
        "string": [{"kind": "pipe", "length": 10, "outer_diameter": 0.1, "inner_diameter": 0.05}],
        "material": {"rho": 7860, "E": 2.1e11, "nu": 0.3},
        "contact": {"stops": stops},
        "mesh": {"max_element_length": 1.0},
    })


def test_node_on_a_section_boundary_takes_the_narrower_hole():
    case = _two_section_case()
    mesh = build_mesh(case, build_trajectory(case))
    i = int(np.argmin(np.abs(mesh.md - 4.0)))
    assert mesh.md[i] == pytest.approx(4.0)
    assert mesh.hole_radius[i] == pytest.approx(0.1) and mesh.mu_s[i] == pytest.approx(0.4)
    assert np.allclose(mesh.hole_radius[:i], 0.15) and np.allclose(mesh.hole_radius[i:], 0.1)
    # elements by midpoint
    mid = 0.5 * (mesh.md[:-1] + mesh.md[1:])
    assert np.allclose(mesh.r_hole, np.where(mid < 4.0, 0.15, 0.1))
    assert np.allclose(mesh.clearance, mesh.hole_radius - 0.05)


def test_listed_stops_go_to_nodes_and_off_node_stops_are_errors():
    case = _two_section_case(stops=[3.0, 7.0])
    mesh = build_mesh(case, build_trajectory(case))
    assert np.flatnonzero(mesh.can_contact).tolist() == [3, 7]
    case = _two_section_case(stops=[3.4])
    with pytest.raises(CaseError, match=r"^contact\.stops\[0\]: got 3\.4; expected the MD of a node"):
        build_mesh(case, build_trajectory(case))
