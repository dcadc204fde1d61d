"""Campbell diagram against exact answers (issue 3 item 9; notes §7).

The academic tube of paper §4 (L = 11 m, R = 0.06/0.04 m, steel), pinned at both ends (u, v held
at both ends, w and theta_z at the top), 100 Timoshenko elements, no contact, no load.

Closed forms for a rotating pinned tube with ``u + i v = W sin(kz) e^{j w t}``, ``k = n pi / L``:

- Timoshenko (shear + rotary inertia + gyroscopy), whirl sense ``s = +1`` forward, -1 backward:
  ``(kGS k^2 - rho S w^2)(EI k^2 + kGS - rho I w^2 + 2 s rho I Omega w) - (kGS k)^2 = 0``
  (reduces to the notes' Timoshenko equation at Omega = 0 and to the Rayleigh one as kGS -> inf);
- Rayleigh (notes §7): ``(rho S + rho I k^2) w^2 - 2 s rho I k^2 Omega w - E I k^4 = 0``, whose
  split is exactly ``w_f - w_b = 2 rho I k^2 Omega / (rho S + rho I k^2)``.

Tolerances. The element is the Timoshenko-consistent one: its error against the Timoshenko
closed form is the discretisation error, O((k h)^4) ~ 1e-6 n^4 for h = 0.11 m (1e-5 used for
n <= 3). Against the Rayleigh beam the difference is the shear correction, of relative order
``s_n = (k r_g)^2 E / (kappa G)`` (4.9e-4 n^2): bound ``s_n`` for the frequencies (first-order
theory gives s_n / 2) and ``3 s_n`` for the split (first order: 2 s_n).
"""
import numpy as np
import pytest

from conftest import tube_mesh
from drillstring.model.assembly import assemble_model, dofs_from_held
from drillstring.model.campbell import campbell, classify, critical_speeds, unstable_ranges
from drillstring.model.linearize import constructed, linear_model
from drillstring.model.modes import full_order_eigs, modal_basis, qep_modes, reduce_model
from drillstring.model.units import RAD_PER_S_PER_RPM

RHO, E, NU, RO, RI, L = 7860.0, 2.1e11, 0.3, 0.06, 0.04, 11.0
S = np.pi * (RO**2 - RI**2)
I = np.pi * (RO**4 - RI**4) / 4
G = E / (2 * (1 + NU))
_m = RI / RO
KAPPA = 6 * (1 + NU) * (1 + _m**2) ** 2 / ((7 + 6 * NU) * (1 + _m**2) ** 2 + (20 + 12 * NU) * _m**2)


def _tube_model(n_el=100, **kw):
    mesh = tube_mesh(n_el, **kw)
    free = dofs_from_held(mesh.n_nodes, ("u", "v", "w", "theta_z"), ("u", "v")).free
    return linear_model(mesh, assemble_model(mesh), free)


@pytest.fixture(scope="module")
def tube():
    return _tube_model()


@pytest.fixture(scope="module")
def tube_campbell(tube):
    return campbell(tube, np.linspace(0.0, 3000.0, 16), 8)


def timoshenko_rotating(n, Omega, s):
    k = n * np.pi / L
    kGS = KAPPA * G * S
    p = np.polysub(np.polymul([-RHO * S, 0.0, kGS * k * k], [-RHO * I, 2 * s * RHO * I * Omega, E * I * k * k + kGS]),
                   [(kGS * k) ** 2])
    r = np.roots(p)
    r = r[(np.abs(r.imag) < 1e-9 * np.abs(r)) & (r.real > 0)].real
    return r.min()


def rayleigh_rotating(n, Omega, s):
    k = n * np.pi / L
    a, b, c = RHO * S + RHO * I * k * k, 2 * RHO * I * k * k, E * I * k**4
    return (s * b * Omega + np.sqrt((b * Omega) ** 2 + 4 * a * c)) / (2 * a)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_rotating_pinned_tube_matches_timoshenko_closed_form(tube_campbell, n):
    r = tube_campbell
    for k, rpm in enumerate(r.speeds_rpm):
        Om = rpm * RAD_PER_S_PER_RPM
        wb, wf = np.sort(2 * np.pi * r.f_hz[2 * n - 2:2 * n, k])  # the pair, backward below
        assert wb == pytest.approx(timoshenko_rotating(n, Om, -1), rel=1e-5)
        assert wf == pytest.approx(timoshenko_rotating(n, Om, +1), rel=1e-5)
    # the two branches of the pair never swap: one is the forward branch at every speed > 0
    d = np.diff(r.f_hz[2 * n - 2:2 * n, 1:], axis=0)
    assert np.all(d > 0) or np.all(d < 0)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_forward_backward_split_matches_rayleigh_beam_within_shear_correction(tube_campbell, n):
    r = tube_campbell
    k = n * np.pi / L
    s_n = k * k * I / S * E / (KAPPA * G)
    Om = r.speeds_rpm[-1] * RAD_PER_S_PER_RPM
    pair = np.argsort(r.f_hz[2 * n - 2:2 * n, -1]) + 2 * n - 2  # backward, forward branch
    wb, wf = 2 * np.pi * r.f_hz[pair, -1]
    assert wf == pytest.approx(rayleigh_rotating(n, Om, +1), rel=s_n)
    assert wb == pytest.approx(rayleigh_rotating(n, Om, -1), rel=s_n)
    split = 2 * RHO * I * k * k * Om / (RHO * S + RHO * I * k * k)
    assert wf - wb == pytest.approx(split, rel=3 * s_n)
    # the upper mode of each pair whirls forward, the lower backward (gyroscopic stiffening)
    assert list(r.whirl[pair, -1]) == ["backward", "forward"]


def test_pure_flexural_modes_have_S_F_equal_2_and_the_indicators_sum_to_2(tube_campbell):
    S_ = tube_campbell.S
    np.testing.assert_allclose(S_.sum(axis=2), 2.0, atol=1e-12)
    np.testing.assert_allclose(S_[:, :, 0], 2.0, atol=1e-9)  # straight tube: F, T, L uncoupled
    assert np.all(tube_campbell.type == "F")


def test_torsional_and_axial_modes_are_classified_and_at_fixed_free_frequencies(tube):
    # fixed (top) - free (bottom) for w and theta_z: f = (2n-1) c / (4L); linear elements with
    # consistent mass overestimate by (k h)^2 / 12 = 2e-5 for n = 1 (tolerance 1e-4)
    r = campbell(tube, [0.0, 1000.0], 18)
    c_t, c_l = np.sqrt(G / RHO), np.sqrt(E / RHO)
    for kind, c, col in (("T", c_t, 1), ("L", c_l, 2)):
        b = np.flatnonzero(r.type[:, 0] == kind)
        assert b.size >= 1
        assert r.f_hz[b[0], 0] == pytest.approx(c / (4 * L), rel=1e-4)
        np.testing.assert_allclose(r.S[b[0], :, col], 2.0, atol=1e-9)
        assert r.f_hz[b[0], 1] == pytest.approx(r.f_hz[b[0], 0], rel=1e-9)  # no speed dependence


def test_at_rest_undamped_eigenvalues_equal_the_generalised_eigenproblem():
    lm = _tube_model(n_el=20)
    K, M = lm.K(0.0).toarray(), lm.M.toarray()  # 120 dofs: dense is fine for the reference
    from scipy.linalg import eigh
    w_ref = np.sqrt(eigh(K, M, eigvals_only=True)[:8])
    r = campbell(lm, [0.0, 1.0], 8)
    np.testing.assert_allclose(2 * np.pi * r.f_hz[:, 0], w_ref, rtol=1e-10)
    np.testing.assert_allclose(r.alpha[:, 0], 0.0, atol=1e-9)
    lam, _ = full_order_eigs(lm, 0.0, 6)
    np.testing.assert_allclose(lam.imag, w_ref[:6], rtol=1e-9)
    np.testing.assert_allclose(lam.real, 0.0, atol=1e-6)


def test_reduced_frequencies_within_half_percent_of_full_order_with_fluid_and_rotation():
    lm = _tube_model(rho_f_in=1200.0, rho_f_out=1200.0, r_hole=0.07, f_f=0.05)
    r = campbell(lm, [0.0, 500.0, 1500.0], 12, full_order_speeds=(500.0, 1500.0))
    for chk in r.full_order:
        assert chk.f_full.size >= 4
        assert np.all(chk.rel_error[:4] < 5e-3)
        assert np.all(chk.mac[:4] > 0.99)


def test_critical_speed_is_found_on_the_branch_by_interpolation():
    # one branch f = 1 + 0.01 rpm crosses f = rpm/60 at rpm = 60/(1 - 0.6) = 150
    rpm = np.linspace(0, 300, 7)
    f = (1 + 0.01 * rpm)[None, :] * np.ones((1, 1))
    cs = critical_speeds(rpm, f, np.full(f.shape, "F"), (1,))
    assert len(cs) == 1 and cs[0].rpm == pytest.approx(1 / (1 / 60 - 0.01)) and cs[0].order == 1
    assert cs[0].f_hz == pytest.approx(cs[0].rpm / 60)


def test_unstable_range_ends_interpolated_where_alpha_changes_sign():
    rpm = np.linspace(0, 100, 11)
    alpha = np.minimum(rpm - 35.0, 75.0 - rpm)[None, :]  # linear across both sign changes
    (u,) = unstable_ranges(rpm, alpha)
    assert u.from_rpm == pytest.approx(35.0) and u.to_rpm == pytest.approx(75.0)


def test_classification_of_a_constructed_coupled_mode_splits_energy_as_designed():
    # 2 dofs, dof 0 flexural, dof 1 axial, mode shape (1, 1) with M = K = I: S_F = S_L = 1
    import scipy.sparse as sp
    Z = sp.csr_matrix((2, 2))
    F, Lm = sp.diags([1.0, 0.0]), sp.diags([0.0, 1.0])
    lm = constructed(sp.eye(2), sp.eye(2), M_class=(F, Z, Lm), K_class=(F, Z, Lm))
    red = reduce_model(lm, modal_basis(lm, 1))
    S_ = classify(red, np.ones((1, 1)))
    assert S_.sum() == pytest.approx(2.0)
    q = np.array([[1.0], [1.0]])
    red2 = reduce_model(lm, type("B", (), {"Phi": np.eye(2), "omega": np.ones(2), "n": 2})())
    np.testing.assert_allclose(classify(red2, q)[0], [1.0, 0.0, 1.0])


def test_qep_modes_of_a_damped_oscillator_match_the_closed_form():
    m, c, k = 2.0, 0.4, 50.0
    lam, Q = qep_modes(np.array([[m]]), np.array([[c]]), np.array([[k]]))
    assert lam[0] == pytest.approx(complex(-c / (2 * m), np.sqrt(k / m - (c / (2 * m)) ** 2)))
    assert abs(Q[0, 0]) ** 2 * m == pytest.approx(1.0)


def test_bad_speeds_and_orders_are_rejected_with_the_field_named(tube):
    with pytest.raises(ValueError, match="speeds_rpm"):
        campbell(tube, [100.0, 50.0], 4)
    with pytest.raises(ValueError, match="orders"):
        campbell(tube, [0.0, 50.0], 4, orders=(0,))
    with pytest.raises(ValueError, match="n_modes"):
        campbell(tube, [0.0, 50.0], 0)


def test_transient_wall_term_is_projected_per_speed_exactly_as_the_sparse_matrices():
    """contact_model "transient" on short-3d (65 stops, 53 in static contact): the reduced wall
    term of each speed (rows of Phi at the contact nodes, no n_free matrix) equals
    ``Phi^T K_w(Omega) Phi`` and ``Phi^T C_w(Omega) Phi`` of the sparse free-dof matrices to
    round-off, LinearModel.K/C carry the term, and it changes with the speed (mu(Omega R_e))."""
    from pathlib import Path

    from drillstring.model.campbell import reduce_wall
    from drillstring.model.pipeline import case_linear_model

    lm = case_linear_model(Path(__file__).resolve().parents[1] / "bench" / "short-3d.toml",
                           contact_model="transient").linear
    assert lm.contact_model == "transient" and lm.wall is not None and lm.wall.idx.shape[0] > 40
    basis = modal_basis(lm, 12)
    rw = reduce_wall(lm, basis)
    for Om in (0.5, 4.0):
        Kw, Cw = lm.wall.matrices(Om)
        k, c = rw.at(Om)
        P = basis.Phi
        np.testing.assert_allclose(k, P.T @ (Kw @ P), rtol=0, atol=1e-12 * np.abs(k).max())
        np.testing.assert_allclose(c, P.T @ (Cw @ P), rtol=0, atol=1e-12 * np.abs(c).max())
        assert abs(lm.K(Om) - lm.K0() - Om**2 * lm.K_fe - Kw).max() <= 1e-9 * abs(Kw).max()
        assert abs(lm.C(Om) - lm.C_ad - Om * lm.G - Cw).max() <= 1e-9 * abs(Cw).max()
    assert abs(lm.wall.matrices(0.5)[1] - lm.wall.matrices(4.0)[1]).max() > 0


def test_campbell_cli_contact_model_is_recorded_and_a_bad_one_is_refused(tmp_path, capsys):
    """``drillstring campbell CASE --contact-model transient`` writes its reading into
    campbell.json (reduction.contact_model, and what K_b holds); the default stays the paper's
    isotropic reading; an unknown reading is refused by the parser (exit 2)."""
    import json

    from drillstring.cli.main import main

    assert main(["campbell", "academic-2", "--out", str(tmp_path / "tr"), "--contact-model", "transient",
                 "--no-plots", "--speeds", "0:500:6"]) == 0
    red = json.loads((tmp_path / "tr" / "campbell.json").read_text())["reduction"]
    assert red["contact_model"] == "transient" and "friction" in red["K_b"]
    assert main(["campbell", "academic-2", "--out", str(tmp_path / "is"), "--no-plots", "--speeds", "0:500:6"]) == 0
    assert json.loads((tmp_path / "is" / "campbell.json").read_text())["reduction"]["contact_model"] == "isotropic"
    with pytest.raises(SystemExit) as e:
        main(["campbell", "academic-2", "--out", str(tmp_path / "x"), "--contact-model", "bilateral"])
    assert e.value.code == 2
    assert "--contact-model" in capsys.readouterr().err
