"""The paper's findings (§4, §5) on the built-in examples, each stated as a test (issue 3 item 8).

These are literature comparisons, not exact answers: each test states a qualitative finding of
the paper, with bounds taken from the paper's text or from a closed form where one exists
(sources in each docstring). docs/campbell.md puts our numbers beside the paper's.
"""
import numpy as np
import pytest

from drillstring.model.campbell import campbell
from drillstring.model.pipeline import case_linear_model

SPEEDS = np.linspace(0.0, 3000.0, 31)  # the academic diagrams of Fig. 7 span 0-3000 rpm


def _campbell(name, speeds=SPEEDS, n_modes=8):
    lm = case_linear_model(name).linear
    return lm, campbell(lm, speeds, n_modes)


@pytest.fixture(scope="module")
def academic():
    return {name: _campbell(name) for name in ("academic-1", "academic-2", "academic-3", "academic-3b")}


def test_academic_cases_have_pure_flexural_modes(academic):
    """§4: "S_F = 2, S_T = 0, S_L = 0, only pure flexural modes are present" (8-mode basis)."""
    for name, (_, r) in academic.items():
        assert np.all(r.S[:, :, 0] > 2 - 1e-6), name
        assert np.all(r.type == "F"), name


def _is_pair(f, i, tol=1e-3):
    return abs(f[i + 1] - f[i]) < tol * f[i]


def test_case_1_keeps_the_pinned_tube_pair_with_a_node_at_the_centre(academic):
    """Case 1 (one stop at the centre node): the second pinned-pinned bending pair has a node at
    the centre, so the stop leaves it at the free-tube frequency (Timoshenko closed form of
    tests/test_campbell.py, 9.666 Hz; tolerance 1e-4 for discretisation and contact leakage)."""
    from test_campbell import timoshenko_rotating

    f0 = academic["academic-1"][1].f_hz[:, 0]
    f_exact = timoshenko_rotating(2, 0.0, 1) / (2 * np.pi)
    hits = np.flatnonzero(np.abs(f0 - f_exact) < 1e-4 * f_exact)
    assert hits.size == 2  # a degenerate pair (u and v planes)


def test_case_2_loses_the_centre_node_pairs_and_gains_nearly_degenerate_pairs(academic):
    """§4: the multi-contacts around the centre remove the case-1 pairs whose displacement is zero
    only at the centre node; the remaining pairs come with new pairs very close in frequency,
    the two half-beams moving in phase for one and in opposite phase for the other."""
    from test_campbell import timoshenko_rotating

    lm, r = academic["academic-2"]
    f0 = np.sort(r.f_hz[:, 0])
    f_node = timoshenko_rotating(2, 0.0, 1) / (2 * np.pi)
    assert np.all(np.abs(f0 - f_node) > 0.05 * f_node)  # the centre-node pair is gone
    # 8 modes = 4 degenerate pairs, in two nearly coincident groups (within 1 %)
    for i in (0, 2, 4, 6):
        assert _is_pair(f0, i)
    assert f0[2] - f0[0] < 0.01 * f0[0] and f0[6] - f0[4] < 0.01 * f0[4]
    # in-phase / opposite-phase halves: shapes symmetric and antisymmetric about the centre
    mesh = lm.mesh
    order = np.argsort(r.f_hz[:, 0])
    parity = []
    for b in order[[0, 2]]:
        X = np.zeros(mesh.n_dofs, complex)
        X[lm.free] = r.basis.Phi @ r.Q[b, 0]
        lat = np.abs(X[0::6]) + np.abs(X[1::6])
        U = X[0::6] if np.abs(X[0::6]).max() >= np.abs(X[1::6]).max() else X[1::6]
        U = U / U[np.argmax(np.abs(U))]
        parity.append(np.sign(np.real(U[10] * np.conj(U[-11]))))
        assert lat[mesh.n_nodes // 2] < 0.05 * lat.max()  # held at the centre
    assert sorted(parity) == [-1.0, 1.0]


def test_fluid_lowers_the_frequencies_at_rest(academic):
    """§4: "the mode frequencies at Omega = 0 rpm decrease with the fluid presence" (case 3 vs 2).
    Upper bound: the added inner and annulus mass alone would give sqrt(m_s / (m_s + m_i + m_a))
    = 0.59; the contact set also changes (buoyancy: fewer contact nodes), so only "lower"."""
    f2 = np.sort(academic["academic-2"][1].f_hz[:, 0])
    for name in ("academic-3", "academic-3b"):
        f3 = np.sort(academic[name][1].f_hz[:, 0])
        assert np.all(f3 < f2)


def test_fluid_bends_the_flexural_branches_at_low_speed(academic):
    """§4: the fluid makes the (F) curves strongly deviate at low speed. At 300 rpm the lowest
    pair of case 3 is split by more than 100 times the (gyroscopic only) split of case 2."""
    def split(r, k):  # the two tracked branches of the lowest pair at rest
        b = np.argsort(r.f_hz[:, 0])[:2]
        return abs(r.f_hz[b[1], k] - r.f_hz[b[0], k])
    k = int(np.argmin(np.abs(SPEEDS - 300.0)))
    assert split(academic["academic-3"][1], k) > 100 * split(academic["academic-2"][1], k)


def test_a_larger_fluid_friction_coefficient_strengthens_the_fluid_effects(academic):
    """§4: the deviation depends on f_f rather than on the viscosity, larger with f_f = 0.05.
    In the paper's matrices f_f enters through gamma Omega X_M (damping) and (gamma/2) Omega^2
    X_C (circulatory), so in our model it acts first on alpha: every branch is more damped at
    low speed, and the fluid instability starts at a lower speed (docs/campbell.md discusses
    why the frequencies themselves barely change at low speed)."""
    r3, r3b = academic["academic-3"][1], academic["academic-3b"][1]
    k = int(np.argmin(np.abs(SPEEDS - 300.0)))
    assert np.all(np.sort(r3b.alpha[:, k]) < np.sort(r3.alpha[:, k]))
    onset = lambda r: min(u.from_rpm for u in r.unstable_ranges)  # noqa: E731
    assert onset(r3b) < onset(r3)


def test_fluid_makes_the_tube_unstable_at_high_speed_only(academic):
    """§4: "With the fluid, the unstable speeds of rotation exist from Omega = 2000 rpm"; without
    fluid (case 2) there are none. Accepted onset: 1000-3000 rpm ("at high speed")."""
    assert academic["academic-2"][1].unstable_ranges == ()
    for name in ("academic-3", "academic-3b"):
        r = academic[name][1]
        assert r.unstable_ranges, name
        onset = min(u.from_rpm for u in r.unstable_ranges)
        assert 1000.0 < onset < 3000.0, (name, onset)
        for u in r.unstable_ranges:
            assert set(r.type[u.branch]) == {"F"}


@pytest.fixture(scope="module")
def paper3d():
    return _campbell("paper-3d", np.linspace(0.0, 400.0, 81), 10)


def test_paper_3d_has_low_frequencies_and_F_T_L_modes(paper3d):
    """§5: "The long drill-string induces low natural frequencies"; (F), (T) and (L) modes are all
    present in Fig. 15 (first 10 modes, below about 2 Hz)."""
    lm, r = paper3d
    assert r.f_hz[:, 0].max() < 3.0
    types = set(r.type.ravel())
    assert types == {"F", "T", "L"}
    np.testing.assert_allclose(r.S.sum(axis=2), 2.0, atol=1e-9)


def test_paper_3d_has_a_flexural_longitudinal_coupled_mode(paper3d):
    """§5, Table 4: modes C1/C2 near 0.524 Hz with S_F ~ S_L ~ 1 (strong F-L coupling in the
    curved well). Accepted: some mode below 2 Hz with S_F and S_L both in 0.5-1.5 at some speed."""
    lm, r = paper3d
    coupled = (r.S[:, :, 0] > 0.5) & (r.S[:, :, 0] < 1.5) & (r.S[:, :, 2] > 0.5) & (r.S[:, :, 2] < 1.5) & (r.f_hz < 2.0)
    assert coupled.any()


def test_paper_3d_critical_speeds_in_the_tens_of_rpm(paper3d):
    """§5: critical speeds of order 1 at about 32, 34, 63, 63.5, 83.5 rpm: some below 100 rpm."""
    lm, r = paper3d
    rpm = [c.rpm for c in r.critical_speeds if c.order == 1]
    assert any(10.0 < x < 100.0 for x in rpm)


def test_paper_3d_flexural_modes_become_unstable_at_higher_speed(paper3d):
    """§5: "The unstable ranges of rotary speeds exist for some (F) modes from 280 rpm". Accepted:
    stable below 100 rpm (the tens-of-rpm critical speeds are stable), some branch unstable
    within 0-400 rpm while (F) at its onset or within its range."""
    lm, r = paper3d
    assert r.unstable_ranges
    assert min(u.from_rpm for u in r.unstable_ranges) > 100.0
    f_unstable = []
    for u in r.unstable_ranges:
        sel = (r.speeds_rpm >= u.from_rpm) & (r.speeds_rpm <= u.to_rpm)
        f_unstable.append(np.any(r.type[u.branch, sel] == "F"))
    assert any(f_unstable)
