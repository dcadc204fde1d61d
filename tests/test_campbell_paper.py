"""The paper's findings (§4, §5) on the built-in examples, each stated as a test (issue 3 item 8).

These are literature comparisons, not exact answers: each test states a qualitative finding of
the paper, with bounds taken from the paper's text or from a closed form where one exists
(sources in each docstring). docs/campbell.md puts our numbers beside the paper's.

They are made with the paper's own equations: the static state of eq. 5 (``K_a`` alone, no
axial-force stiffening) and the paper's FE torque reading (``[static] stiffening = false,
torque = "paper"``). The toolkit's defaults (stiffening, torque along the bend) are physically
more complete and move paper-3d's critical speeds (docs/campbell.md); they are not the paper.
"""
import numpy as np
import pytest

from drillstring.model.campbell import campbell
from drillstring.model.case import StaticOptions
from drillstring.model.case_load import load_case
from drillstring.model.mesh import by_node
from drillstring.model.pipeline import case_linear_model

PAPER_EQUATIONS = StaticOptions(torque="paper", stiffening=False)

SPEEDS = np.linspace(0.0, 3000.0, 31)  # the academic diagrams of Fig. 7 span 0-3000 rpm


def _campbell(name, speeds=SPEEDS, n_modes=8):
    case = load_case(name).model_copy(update={"static": PAPER_EQUATIONS})
    lm = case_linear_model(case).linear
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
        Xu, Xv = by_node(X)[:, 0], by_node(X)[:, 1]
        lat = np.abs(Xu) + np.abs(Xv)
        U = Xu if np.abs(Xu).max() >= np.abs(Xv).max() else Xv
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


def test_fluid_makes_the_forward_branches_of_the_two_lowest_pairs_unstable_from_about_2000_rpm(academic):
    """§4: "With the fluid, the unstable speeds of rotation exist from Omega = 2000 rpm"; without
    fluid (case 2) there are none.

    Named: the unstable branches are exactly the forward-whirl branches of the two lowest pairs
    at rest (8.49 and 8.86 Hz; the higher pairs near 27.5 and 28.6 Hz stay stable), pure (F),
    unstable from their onset to the end of the range (3000 rpm: "exist from"). Band for the onset:
    2000 rpm +- 20 % (1600-2400 rpm): the paper gives a round value read on its 0-3000 rpm
    diagram, and the modal fluid damping c_eta it adds is our reading of §3.2 (docs/campbell.md;
    we find 1713 and 1672 rpm for f_f = 0.02 and 0.05)."""
    assert academic["academic-2"][1].unstable_ranges == ()
    for name in ("academic-3", "academic-3b"):
        r = academic[name][1]
        pairs = np.argsort(r.f_hz[:, 0])[:4]  # the two lowest pairs at rest
        k = int(np.flatnonzero(SPEEDS == 500.0)[0])  # below 1300 rpm, where backward branches reach f = 0
        forward = {int(b) for b in pairs if r.whirl[b, k] == "forward"}
        assert len(forward) == 2, (name, r.whirl[pairs, k])
        assert {u.branch for u in r.unstable_ranges} == forward and len(r.unstable_ranges) == 2, name
        for u in r.unstable_ranges:
            assert 1600.0 < u.from_rpm < 2400.0, (name, u)
            assert u.to_rpm == SPEEDS[-1], (name, u)
            assert set(r.type[u.branch]) == {"F"} and set(r.whirl[u.branch, SPEEDS > u.from_rpm]) == {"forward"}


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


def test_paper_3d_has_the_flexural_longitudinal_coupled_mode_C1_at_100_rpm(paper3d):
    """§5, Table 4: mode C1 at 100 rpm, 0.524 Hz, S_F = 0.995, S_T = 0.000, S_L = 1.005 (strong F-L
    coupling in the curved well).

    Named: at 100 rpm, the branch closest to 0.524 Hz among those without torsion (S_T < 0.01;
    the T mode at 0.524 Hz is excluded by it) lies within 10 % of 0.524 Hz and has both S_F and
    S_L in 0.5-1.5, i.e. each carries at least a quarter of the total 2. Bands: paper-3d is a
    documented surrogate of the paper's well and BHA (docs/campbell.md), whose L and T modes at
    rest (0.524, 0.527 Hz) match the paper's near-0.52 Hz family; the coupling split it moves the
    coupled mode off that frequency (ours 0.498 Hz, S_F = 0.55, S_L = 1.45), hence 10 % and a
    share rather than equality of S_F and S_L."""
    lm, r = paper3d
    k = int(np.flatnonzero(r.speeds_rpm == 100.0)[0])
    S = r.S[:, k]
    no_torsion = np.flatnonzero(S[:, 1] < 0.01)
    b = no_torsion[np.argmin(np.abs(r.f_hz[no_torsion, k] - 0.524))]
    assert abs(r.f_hz[b, k] / 0.524 - 1.0) < 0.10, r.f_hz[b, k]
    assert 0.5 < S[b, 0] < 1.5 and 0.5 < S[b, 2] < 1.5, S[b]


def test_paper_3d_critical_speeds_match_the_papers_32_34_63_63p5_83p5_rpm(paper3d):
    """§5: critical speeds of order 1 "about 32 rpm, 34 rpm, 63 rpm, 63.5 rpm, 83.5 rpm etc.".

    Named: (1) the lowest is the crossing of the speed-independent T mode near 0.524 Hz with
    f = rpm/60, so it equals 60 f_T(0) to the T mode's drift with speed (1e-3) and lies within 5 %
    of the paper's 32 rpm; none is below 30 rpm. (2) Each of the paper's five speeds is matched by
    a distinct one of ours within 10 % (one-to-one, nearest first; ours 31.4, 31.5, 61.5, 66.1,
    81.8 rpm). Bands: the paper reads its speeds off Fig. 15 ("about"); paper-3d is a surrogate
    whose basis frequencies differ from the paper's by up to about 10 % (docs/campbell.md)."""
    lm, r = paper3d
    crit = sorted((c for c in r.critical_speeds if c.order == 1), key=lambda c: c.rpm)
    first = crit[0]
    assert first.type == "T" and 30.0 < first.rpm and abs(first.rpm / 32.0 - 1.0) < 0.05, first
    f_T0 = r.f_hz[first.branch, 0]
    assert abs(first.rpm / (60.0 * f_T0) - 1.0) < 1e-3, (first, f_T0)
    ours = [c.rpm for c in crit]
    for paper in (32.0, 34.0, 63.0, 63.5, 83.5):
        j = int(np.argmin(np.abs(np.array(ours) - paper)))
        assert abs(ours[j] / paper - 1.0) < 0.10, (paper, ours)
        ours.pop(j)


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
