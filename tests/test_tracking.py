"""Mode tracking on small constructed systems whose exact branches are known in closed form.

Crossing: ``K(Omega) = diag(1 + Omega, 3 - Omega)`` (M = I, no coupling): the branches are the
shapes e1 and e2 with omega^2 = 1 + Omega and 3 - Omega; they cross at Omega = 1.
Veering: the same with a coupling ``eps`` off the diagonal; the exact eigenvalues never cross
(gap >= 2 eps in omega^2) and each eigenvector turns continuously from e1 to e2 across the veering.
"""
import numpy as np
import pytest

from drillstring.model.modes import qep_modes
from drillstring.model.tracking import ModeSet, TrackSettings, degenerate_groups, nco, track


def _solver(eps, gyro=0.0):
    def solve(Om):
        k = np.array([[1.0 + Om, eps], [eps, 3.0 - Om]])
        m = np.eye(2)
        c = np.zeros((2, 2))
        lam, Q = qep_modes(m, c, k)
        return ModeSet(Om, lam, Q)
    return solve


def test_nco_is_one_for_same_shape_and_zero_for_orthogonal():
    W = np.diag([1.0, 2.0])
    a = np.array([[1.0], [0.0]]) * (1 + 2j)
    b = np.array([[0.0], [1.0]])
    assert nco(a, a, W)[0, 0] == pytest.approx(1.0)
    assert nco(a, b, W)[0, 0] == pytest.approx(0.0)


def test_crossing_branches_keep_their_shape_through_the_crossing_point():
    # grid point exactly at the crossing (degenerate there): identity from the predictor
    speeds = np.linspace(0.0, 2.0, 5)
    tr = track(_solver(0.0), speeds, np.eye(2))
    lam = np.array([tr.sets[k].lam[tr.order[k]] for k in range(5)])
    w2 = (lam.imag) ** 2
    np.testing.assert_allclose(w2[:, 0], 1.0 + speeds, rtol=1e-12)  # branch 0 is e1 all along
    np.testing.assert_allclose(w2[:, 1], 3.0 - speeds, rtol=1e-12)
    for k in (0, 1, 3, 4):  # away from the degenerate point the shapes are e1, e2 exactly
        Q = tr.sets[k].Q[:, tr.order[k]]
        assert abs(Q[1, 0]) < 1e-12 and abs(Q[0, 1]) < 1e-12
    assert not tr.ambiguous.any()


def test_veering_branches_keep_shape_continuity_and_never_cross():
    eps = 0.05
    speeds = np.array([0.0, 0.6, 1.1, 2.0])  # steps much wider than the veering (~2 eps / 2 = 0.05)
    exact = np.sqrt(np.array([np.linalg.eigvalsh([[1 + O, eps], [eps, 3 - O]]) for O in speeds]))
    tr = track(_solver(eps), speeds, np.eye(2))
    lam = np.array([tr.sets[k].lam[tr.order[k]] for k in range(4)])
    np.testing.assert_allclose(lam.imag, exact, rtol=1e-12)  # branch 0 = lower eigenvalue all along
    # refinement was needed and happened around the veering only
    assert tr.refined.size > 0
    assert np.all(np.abs(tr.refined - 1.0) < 0.2)
    assert not tr.ambiguous.any()
    assert tr.nco.min() >= TrackSettings().nco_min
    # without refinement the coarse step 0.6 -> 1.1 looks like a crossing by shape alone
    coarse = track(_solver(eps), speeds, np.eye(2), TrackSettings(max_depth=0))
    lam0 = np.array([coarse.sets[k].lam[coarse.order[k]] for k in range(4)])
    assert lam0[-1, 0].imag > lam0[-1, 1].imag


def test_crossing_off_grid_is_confirmed_by_refinement_and_kept():
    speeds = np.array([0.0, 0.6, 1.1, 2.0])
    tr = track(_solver(0.0), speeds, np.eye(2))
    lam = np.array([tr.sets[k].lam[tr.order[k]] for k in range(4)])
    np.testing.assert_allclose(lam.imag[:, 0] ** 2, 1.0 + speeds, rtol=1e-12)
    assert tr.refined.size > 0 and np.all(np.abs(tr.refined - 1.0) < 0.2)
    assert tr.nco.min() > 1 - 1e-12


def test_refinement_not_triggered_for_a_well_separated_system():
    def solve(Om):
        lam, Q = qep_modes(np.eye(2), np.zeros((2, 2)), np.diag([1.0 + 0.1 * Om, 4.0]))
        return ModeSet(Om, lam, Q)
    tr = track(solve, np.linspace(0, 1, 4), np.eye(2))
    assert tr.refined.size == 0


def test_gyroscopic_pairs_forward_and_backward_branches_cross_and_keep_identity():
    # two isotropic rotors (dofs (u1, v1), (u2, v2)) without coupling: omega^2 = k, G = Omega g J.
    # Lower pair forward rises, upper pair backward falls: they cross. At Omega = 0 both pairs
    # are exactly degenerate (treated as subspaces).
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    k = np.diag([1.0, 1.0, 2.0, 2.0])

    def solve(Om):
        c = np.zeros((4, 4))
        c[:2, :2] = 0.8 * Om * J
        c[2:, 2:] = 0.8 * Om * J
        lam, Q = qep_modes(np.eye(4), c, k)
        return ModeSet(Om, lam, Q)

    speeds = np.linspace(0.0, 1.0, 11)
    tr = track(solve, speeds, np.eye(4))
    lam = np.array([tr.sets[i].lam[tr.order[i]] for i in range(11)])
    # exact: omega^2 -/+ g Omega omega - k = 0 for each rotor, g = 0.8
    for b in range(4):
        Q = np.array([tr.sets[i].Q[:, tr.order[i][b]] for i in range(1, 11)])
        rotor = np.argmax(np.abs(Q[0]) ** 2 @ np.array([[1, 0], [1, 0], [0, 1], [0, 1]]))
        on_rotor = np.abs(Q[:, 2 * rotor:2 * rotor + 2]) ** 2
        assert np.all(on_rotor.sum(1) > 1 - 1e-10)  # stays on its rotor
        kk = 1.0 if rotor == 0 else 2.0
        w = lam[1:, b].imag
        sgn = np.sign(w[-1] - w[0])  # forward: + g, backward: - g
        np.testing.assert_allclose(w**2 - sgn * 0.8 * speeds[1:] * w - kk, 0.0, atol=1e-10)


def test_degenerate_groups_label_close_eigenvalues_together():
    lab = degenerate_groups(np.array([1j, 1j * (1 + 1e-7), 2j, 3j]), 1e-4)
    assert list(lab) == [0, 0, 1, 2]


def test_linear_assignment_is_scipys_minimum_on_random_square_and_rectangular_matrices():
    from itertools import permutations

    from scipy.optimize import linear_sum_assignment

    from drillstring.model.tracking import linear_assignment

    rng = np.random.default_rng(13)
    for n, m in [(1, 1), (2, 2), (5, 5), (10, 10), (40, 40), (4, 7), (7, 4)]:
        for _ in range(20):
            C = rng.standard_normal((n, m))
            rows, cols = linear_assignment(C)
            ref_rows, ref_cols = linear_sum_assignment(C)
            np.testing.assert_array_equal(rows, ref_rows)
            np.testing.assert_array_equal(cols, ref_cols)
    for _ in range(20):  # and the minimum over all assignments, by enumeration
        C = rng.integers(0, 4, (6, 6)).astype(float)  # many ties
        rows, cols = linear_assignment(C)
        assert C[rows, cols].sum() == min(C[np.arange(6), list(p)].sum() for p in permutations(range(6)))
        np.testing.assert_array_equal(cols, linear_sum_assignment(C)[1])


def test_tracking_does_not_import_scipy_optimize():
    import subprocess
    import sys

    code = ("import sys, numpy as np; from drillstring.model.tracking import linear_assignment; "
            "linear_assignment(np.eye(3)); print('scipy.optimize' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _factored_qep(Om):
    """``r^2 I + r C + K = (r I - S1)(r I - S2)`` (roots: eig S1 and eig S2, exactly):
    ``S1 = diag(1 + 0.2 Omega, 0.6 + 0.1 Omega)``, two real roots that are the two branches (each
    the least damped root of its mode); ``S2 = [[-p, 1], [-g, -p]]``, ``g = Omega - 0.5``, the
    partner roots ``-p -/+ sqrt(-g)``: two real roots that meet at Omega = 0.5 and leave the
    real axis as the conjugate pair ``-p +/- j sqrt(g)``."""
    S1 = np.diag([1.0 + 0.2 * Om, 0.6 + 0.1 * Om])
    S2 = np.array([[-0.8, 1.0], [-(Om - 0.5), -0.8]])
    return np.eye(2), -(S1 + S2), S1 @ S2


def test_branches_stay_on_their_real_roots_when_two_partner_roots_meet_and_leave_the_real_axis():
    """The tracked branches are the closed-form roots 1 + 0.2 Omega and 0.6 + 0.1 Omega at every
    speed, across the point where the two other (partner) real roots become a conjugate pair: the
    per-speed choice alone (Im > 0 first, then the least damped real roots) would swap the second
    branch onto the partner root -p + j sqrt(g) there, a jump of alpha from 0.65 to -0.8 (the
    short-3d transient-reading Campbell at 182 rpm). The solver is the Campbell's own
    (:func:`drillstring.model.campbell._modes_at`)."""
    from types import SimpleNamespace

    from drillstring.model.campbell import _modes_at

    red = SimpleNamespace(m=np.eye(2), at=_factored_qep)
    # precondition: past Omega = 0.5 the per-speed choice is not the two branches
    lam1, _ = qep_modes(*_factored_qep(0.75), n_keep=2)
    assert np.any(np.abs(lam1 - (-0.8 + 0.5j)) < 1e-12)
    speeds = np.linspace(0.0, 1.0, 40)  # the coalescence at 0.5 falls between two grid points
    tr = track(_modes_at(red), speeds, np.eye(2))
    lam = np.array([tr.sets[k].lam[tr.order[k]] for k in range(speeds.size)])
    np.testing.assert_allclose(lam[:, 0], 1.0 + 0.2 * speeds, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lam[:, 1], 0.6 + 0.1 * speeds, rtol=1e-12, atol=1e-12)
    assert not tr.ambiguous.any()


def test_two_real_branch_roots_that_meet_continue_as_both_members_of_their_conjugate_pair():
    """The converse: the two branches' own real roots ``-p + 1.5 -/+ sqrt(-g)`` (S2 shifted to be the
    least damped, ``g = 0.05 (Omega - 0.5)``) meet at Omega = 0.5 and become ``0.7 +/- j sqrt(g)``;
    the partner roots (eig S1 shifted below) stay real. Each branch continues on one member of the
    pair (the per-speed choice keeps only the Im > 0 one and a partner root instead), reported as
    alpha = 0.7 and |f| = sqrt(g) / 2 pi by both. (Within the tracker's near-zero-frequency band,
    sqrt(g) < low_f |r|: here up to 0.16 < 0.3 x 0.72.)"""
    from types import SimpleNamespace

    from drillstring.model.campbell import _modes_at

    def qep(Om):
        S1 = np.diag([-1.0 - 0.2 * Om, -1.6 - 0.1 * Om])
        S2 = np.array([[0.7, 1.0], [-0.05 * (Om - 0.5), 0.7]])
        return np.eye(2), -(S1 + S2), S1 @ S2

    speeds = np.linspace(0.0, 1.0, 40)
    tr = track(_modes_at(SimpleNamespace(m=np.eye(2), at=qep)), speeds, np.eye(2))
    lam = np.array([tr.sets[k].lam[tr.order[k]] for k in range(speeds.size)])
    g = 0.05 * (speeds - 0.5)
    root = np.sqrt(np.abs(g))
    exact_hi = np.where(g < 0, 0.7 + root, 0.7 + 0j)
    exact_lo = np.where(g < 0, 0.7 - root, 0.7 + 0j)
    np.testing.assert_allclose(lam.real.max(1), exact_hi.real, atol=1e-9)
    np.testing.assert_allclose(lam.real.min(1), exact_lo.real, atol=1e-9)
    np.testing.assert_allclose(np.abs(lam.imag), np.where(g > 0, root, 0.0)[:, None] * np.ones(2), atol=1e-9)
    assert np.all(np.sqrt(np.abs(g)) < TrackSettings().low_f * np.abs(lam).min(1))  # the band stated
