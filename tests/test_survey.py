"""Minimum-curvature trajectory against exact circles, straight lines and wellpathpy.

A circular arc is reproduced exactly by minimum curvature: between two points of a circle of
radius R the arc tangent to both end tangents is that circle. The only error is round-off, so
the tolerance is 1e-9 relative to the size of the arc (round-off is ~1e-15 per course and the
positions accumulate over ~100 courses).
"""
import numpy as np
import pytest
import wellpathpy.mincurve as wpp

from drillstring.model.case_load import load_case
from drillstring.model.survey import build_trajectory, tangent, trajectory_from_stations
from drillstring.model.units import CaseError

RTOL = 1e-9


def _angles(t):
    inc = np.arccos(np.clip(t[:, 2], -1.0, 1.0))
    azi = np.arctan2(t[:, 1], t[:, 0])
    return inc, azi


def test_vertical_build_to_horizontal_reproduces_the_circle():
    R, azi0 = 400.0, np.radians(30.0)
    theta = np.linspace(0.0, np.pi / 2, 10)
    md = R * theta
    traj = trajectory_from_stations(md, theta, np.full_like(theta, azi0))
    h = R * (1 - np.cos(theta))
    exact = np.stack([h * np.cos(azi0), h * np.sin(azi0), R * np.sin(theta)], axis=1)
    assert np.allclose(traj.xyz, exact, rtol=0, atol=RTOL * R)
    # interpolated points, not at stations
    s = np.random.default_rng(0).uniform(0.0, md[-1], 200)
    th = s / R
    h = R * (1 - np.cos(th))
    exact = np.stack([h * np.cos(azi0), h * np.sin(azi0), R * np.sin(th)], axis=1)
    assert np.allclose(traj.position(s), exact, rtol=0, atol=RTOL * R)
    assert np.allclose(traj.tangent_at(s), tangent(th, np.full_like(th, azi0)), rtol=0, atol=RTOL)


def test_tilted_3d_arc_with_uneven_stations_reproduces_the_circle():
    R = 250.0
    t0 = np.array([0.3, -0.2, 0.9])
    t0 /= np.linalg.norm(t0)
    n0 = np.cross(t0, [0.2, 0.7, 0.1])
    n0 /= np.linalg.norm(n0)  # in-plane normal, orthogonal to t0
    s = np.sort(np.concatenate([[0.0], np.random.default_rng(1).uniform(0, 0.9 * np.pi * R, 30)]))

    def circle(s):
        a = s / R
        return (R * np.sin(a)[:, None] * t0 + R * (1 - np.cos(a))[:, None] * n0,
                np.cos(a)[:, None] * t0 + np.sin(a)[:, None] * n0)

    xyz, t = circle(s)
    inc, azi = _angles(t)
    traj = trajectory_from_stations(s, inc, azi)
    assert np.allclose(traj.xyz, xyz, rtol=0, atol=RTOL * R)
    q = np.linspace(0.0, s[-1], 333)
    xq, tq = circle(q)
    assert np.allclose(traj.position(q), xq, rtol=0, atol=RTOL * R)
    assert np.allclose(traj.tangent_at(q), tq, rtol=0, atol=RTOL)


def test_straight_hold_section_is_exact():
    inc, azi = np.radians(37.0), np.radians(123.0)
    md = np.array([0.0, 17.0, 250.0, 1000.0])
    traj = trajectory_from_stations(md, np.full(4, inc), np.full(4, azi))
    t = tangent(np.array([inc]), np.array([azi]))[0]
    q = np.linspace(0.0, 1000.0, 101)
    assert np.allclose(traj.position(q), q[:, None] * t, rtol=0, atol=1e-12 * 1000)
    assert np.allclose(traj.tangent_at(q), t, rtol=0, atol=1e-15)


def test_tiny_dogleg_matches_the_straight_limit_continuously():
    # dogleg 1e-13 rad (below the series switch) and 1e-11 rad (above it): both courses must
    # agree with the straight line to O(L * beta), i.e. far below 1e-9 m on a 100 m course
    for dinc in (1e-13, 1e-11):
        traj = trajectory_from_stations(np.array([0.0, 100.0]), np.array([0.5, 0.5 + dinc]), np.zeros(2))
        q = np.linspace(0, 100, 11)
        line = q[:, None] * tangent(np.array([0.5]), np.array([0.0]))
        assert np.allclose(traj.position(q), line, rtol=0, atol=1e-9)


def test_stations_agree_with_wellpathpy_on_the_paper_3d_survey():
    case = load_case("paper-3d")
    traj = build_trajectory(case)
    tvd, north, east, _ = wpp.minimum_curvature(traj.md, np.degrees(traj.inc), np.degrees(traj.azi))
    ref = np.stack([north, east, tvd], axis=1)
    # wellpathpy's arccos dogleg loses ~8 digits on small doglegs; the effect on positions is
    # second order in the dogleg, well below 1e-9 of the 2000 m MD
    assert np.allclose(traj.xyz, ref, rtol=0, atol=RTOL * traj.md[-1])


def test_paper_3d_surrogate_lands_near_800_m_tvd_horizontal():
    traj = build_trajectory(load_case("paper-3d"))
    assert traj.md[-1] == 2000.0
    assert 790.0 < traj.xyz[-1, 2] < 810.0
    assert np.isclose(traj.inc[-1], np.pi / 2)


def test_query_outside_the_survey_raises():
    traj = trajectory_from_stations(np.array([0.0, 10.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="outside the survey"):
        traj.position([10.5])


def test_a_180_degree_dogleg_is_rejected():
    with pytest.raises(CaseError, match=r"well\.survey\.inc\[1\]"):
        trajectory_from_stations(np.array([0.0, 10.0]), np.array([0.0, np.pi]), np.zeros(2))
