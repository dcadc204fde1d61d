"""Contact and friction laws against their closed-form properties (paper eqs. 2-4, notes §3)."""
import numpy as np
import pytest

from drillstring.model.contact import ContactLaw, K_c, mu, normal_force_magnitude, static_contact

MU_S, MU_D, V_R = 0.3, 0.2, 1e-3


def test_friction_law_is_zero_at_rest_with_slope_one_over_vr():
    assert mu(0.0, MU_S, MU_D, V_R) == 0.0
    # mu = v/v_r (1 - c|v| + ...) with c ~ (1-xi)/(v_r mu_d): the central difference has a relative
    # error O(c h) = 2e-9 at h = 1e-11; rounding adds ~1e-16 * mu(h) / h ~ 1e-13 relative.
    h = 1e-11
    slope = (mu(h, MU_S, MU_D, V_R) - mu(-h, MU_S, MU_D, V_R)) / (2 * h)
    assert slope == pytest.approx(1 / V_R, rel=1e-6)


def test_friction_law_peaks_at_mu_s_at_the_closed_form_speed():
    xi = np.sqrt(1 - MU_D / MU_S)
    v_peak = 2 * V_R * MU_D / (xi * (1 - xi))
    assert mu(v_peak, MU_S, MU_D, V_R) == pytest.approx(MU_S, rel=1e-12)
    v = np.linspace(0, 50 * v_peak, 200001)
    m = mu(v, MU_S, MU_D, V_R)
    assert m.max() <= MU_S * (1 + 1e-12)
    assert v[np.argmax(m)] == pytest.approx(v_peak, rel=1e-3)  # grid spacing 2.5e-4 v_peak


def test_friction_law_tends_to_mu_d_and_is_odd():
    assert mu(1e6, MU_S, MU_D, V_R) == pytest.approx(MU_D, rel=1e-6)
    assert mu(-0.5, MU_S, MU_D, V_R) == -mu(0.5, MU_S, MU_D, V_R)


def test_stop_force_is_a_step_of_height_kc_with_the_off_contact_asymptote():
    k_c, lam = 1e9, 7e9
    G = np.array([-1e-3, 1e-3])
    f = K_c(G, k_c, lam) * G
    # off contact K_c(G) G -> -k_c / (pi^2 lam_k); next term is O(1/(lam_k G)^2) relative
    assert f[0] == pytest.approx(-k_c / (np.pi**2 * lam), rel=1e-6)
    assert f[1] == pytest.approx(k_c * 1e-3, rel=1e-6)


def test_quasi_static_normal_force_is_eq2_without_its_offset_vanishing_off_the_wall_and_increasing():
    """``f = K_c(G) G + k_c/(pi^2 lam_k)`` and ``df/dG = K_c + K_c' G`` against the same formulas in
    50-digit arithmetic (mpmath): relative 1e-12 (a few ulps of the double evaluation, which
    avoids the cancellation of K_c(G) G against the offset). Off the wall ``f = k_c / (3 pi^4
    lam_k^3 G^2) + ...`` (1e-17 N at 1 mm); in contact ``f = k_c G``; ``df/dG = (k_c/2)[1 + (2/pi)
    (arctan x + x / (1 + x^2))]``, ``x = pi lam_k G``, lies in [0, k_c]: f increases from 0."""
    import mpmath  # the test extra installs it (also a sympy dependency)

    mpmath.mp.dps = 50
    k_c, lam = 1e9, 7e9
    law = ContactLaw(k_c=k_c, lam_k=lam)
    r, j0 = 0.01 + np.concatenate([-np.logspace(-14, -2, 97)[::-1], [0.0], np.logspace(-14, -2, 97)]), 0.01
    G = r - j0  # the penetration the law sees (the reference takes the same doubles)
    f, df = normal_force_magnitude(r, np.full(G.size, j0), law)
    pi, kc, lk = mpmath.pi, mpmath.mpf(k_c), mpmath.mpf(lam)
    for g, fi, dfi in zip(G, f, df):
        g = mpmath.mpf(g)
        x = pi * lk * g
        f_ref = kc / 2 * (2 / pi * mpmath.atan(x) + 1) * g + kc / (pi**2 * lk)
        df_ref = kc / 2 * (2 / pi * mpmath.atan(x) + 1) + kc * lk / (1 + x * x) * g
        assert fi == pytest.approx(float(f_ref), rel=1e-12, abs=1e-300)
        assert dfi == pytest.approx(float(df_ref), rel=1e-12, abs=1e-300)
    assert f[0] == pytest.approx(k_c / (3 * np.pi**4 * lam**3 * G[0] ** 2), rel=1e-6)
    assert f[-1] == pytest.approx(k_c * G[-1], rel=1e-12)
    assert np.all(f >= 0.0) and np.all(np.diff(f) >= 0.0)
    assert np.all(df >= 0.0) and np.all(df <= k_c * (1 + 4 * np.finfo(float).eps))


def test_static_contact_jacobian_matches_central_differences():
    law = ContactLaw(k_c=1e9, lam_k=7e9)
    rng = np.random.default_rng(1)
    u = rng.uniform(-0.02, 0.02, 20)
    v = rng.uniform(-0.02, 0.02, 20)
    j0 = np.full(20, 0.01)
    R_e = np.full(20, 0.06)
    mu_s = np.full(20, 0.2)
    keep = np.abs(np.hypot(u, v) - 0.01) > 1e-4  # away from the 4.5e-11 m wide transition
    u, v, j0, R_e, mu_s = u[keep], v[keep], j0[keep], R_e[keep], mu_s[keep]
    c = static_contact(u, v, j0, R_e, mu_s, law, sense=-1.0)
    h = 1e-8
    for k, (du, dv) in enumerate(((h, 0), (0, h))):
        p = static_contact(u + du, v + dv, j0, R_e, mu_s, law, -1.0)
        m = static_contact(u - du, v - dv, j0, R_e, mu_s, law, -1.0)
        num = np.stack([(p.F[:, 0] - m.F[:, 0]), (p.F[:, 1] - m.F[:, 1]), (p.T - m.T)], 1) / (2 * h)
        scale = np.abs(c.J[:, :, k]).max() + 1.0
        # central differences: O(h^2) truncation plus ~1e-16 * |F| / h rounding (|F| <= 1e7 N)
        assert np.max(np.abs(num - c.J[:, :, k])) < 1e-5 * scale


def test_friction_opposes_the_surface_velocity_and_torque_opposes_rotation():
    law = ContactLaw(k_c=1e9, lam_k=7e9)
    # node pressed against the wall in +x; Omega > 0 about +z moves the contact point along +y
    c = static_contact(np.array([0.011]), np.array([0.0]), np.array([0.01]), np.array([0.06]), np.array([0.2]), law, 1.0)
    N = 1e9 * 0.001
    assert c.F[0, 0] == pytest.approx(-N, rel=1e-6)
    assert c.F[0, 1] == pytest.approx(-0.2 * N, rel=1e-6)
    assert c.T[0] == pytest.approx(-0.2 * N * 0.06, rel=1e-6)
