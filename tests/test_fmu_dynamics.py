"""Dynamics of the FMU core on the lumped test strings (fmu/validation/lumped.py): integrator against an
independent scipy solution of the same reduced equations (fmu/validation/reference.py), energy in the
conservative limit, linear-limit frequencies, stick-slip at low speed only, bit bounce."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drillstring.fmu.export import package_fmu
from drillstring.fmu.validation.lumped import lumped_string
from drillstring.fmu.validation.reference import default_params, linear_jacobian, mu_law, rhs
from drillstring.fmu.validation.slave import open_slave, unzip
from conftest import spectral_peaks


@pytest.fixture(scope="module")
def lumped(tmp_path_factory):
    d = tmp_path_factory.mktemp("dyn")
    out = {}
    for n in (3, 5):
        rm = lumped_string(n_nodes=n)
        out[n] = (rm, unzip(package_fmu(rm, d / f"l{n}.fmu", 2), d / f"l{n}"))
    return out


def test_mu_law_peak_slope_and_limit():
    # notes §3: mu(0) = 0, slope 1/v_r at 0, peak mu_s at 2 v_r mu_d / (xi (1 - xi)), limit mu_d
    mu_s, mu_d, v_r = 0.3, 0.2, 0.01
    xi = np.sqrt(1 - mu_d / mu_s)
    v_peak = 2 * v_r * mu_d / (xi * (1 - xi))
    assert mu_law(0.0, mu_s, mu_d, v_r) == 0.0
    assert np.isclose(mu_law(1e-9, mu_s, mu_d, v_r) / 1e-9, 1 / v_r, rtol=1e-6)
    assert np.isclose(mu_law(v_peak, mu_s, mu_d, v_r), mu_s, rtol=1e-12)
    assert np.isclose(mu_law(1e6, mu_s, mu_d, v_r), mu_d, rtol=1e-4)


def test_integrator_matches_scipy_reference(lumped):
    rm, d = lumped[3]
    p = default_params(rm)
    y0 = np.zeros(2 * rm.n + 1)
    y0[rm.n + 2] = 0.05
    y0[-1] = rm.Omega0
    t_eval = np.arange(1, 501) * 1e-3
    ref = solve_ivp(rhs(rm, p), (0, 0.5), y0, method="DOP853", rtol=1e-10, atol=1e-13, t_eval=t_eval)
    assert ref.status == 0
    s = open_slave(d)
    s.init(kick_mode=3, kick_qd=0.05, rtol=1e-7, init_equilibrium=0)
    _, y = s.run(0.5, 1e-3, tuple(f"q_{i + 1}" for i in range(rm.n)))
    s.free()
    err = np.abs(y.T - ref.y[: rm.n]).max() / np.abs(ref.y[: rm.n]).max()
    # trapezoidal rule, local error h^2/12 |a1 - a0| held below rtol (|q| + q_ref) per step;
    # over ~500+ steps the global error stays within 1e3 rtol (measured 4.5e-5 at rtol 1e-7)
    assert err < 1e3 * 1e-7


def _energy_drift(d, rtol):
    s = open_slave(d)
    # no damping (structural, modal, contact, bit), no friction; gyroscopic and fluid inertia stay
    s.init(kick_mode=2, kick_qd=12.0, rtol=rtol, damping_scale=0, contact_damping_scale=0, mu_scale=0,
           mu_bs=0, mu_bd=0)
    _, y = s.run(3.0, 1e-3, ("energy", "n_contacts"))
    s.free()
    return np.abs(y[:, 0] - y[0, 0]).max(), np.unique(y[:, 1])


def test_energy_drift_in_the_conservative_limit_is_set_by_the_tolerance(lumped):
    rm, d = lumped[5]
    kinetic0 = 0.5 * 12.0**2  # the kick in mass-normalised coordinates [J]
    drifts = {}
    for rtol in (1e-6, 1e-8):
        drifts[rtol], contacts = _energy_drift(d, rtol)
        assert contacts.size > 1  # contacts open and close during the run
    # the trapezoidal rule conserves the energy of a linear conservative system exactly; the
    # contact impacts leave an error of the order of the local tolerance, which shrinks with
    # rtol (second-order steps under a per-step error bound: ~ rtol^(2/3), measured 15x for 100x)
    assert drifts[1e-8] < drifts[1e-6] / 5
    assert drifts[1e-8] < 1e-4 * kinetic0


def test_linear_limit_free_response_frequencies_equal_eigenfrequencies(lumped):
    """Small motion, contacts closed (node 2 pressed on the wall), no friction, no damping: the
    spectrum of the free response after a kick of basis mode 1 shows the eigenfrequencies of the
    linearised reduced model at the operating speed (gyroscopic and fluid terms included), each
    with the amplitude the linear modal solution predicts.

    Prediction: ``x(t) = V exp(Lambda t) V^-1 x0`` with ``x0 = (0, kick_qd e_1)``; a signal with
    linear output row ``c`` carries the eigenfrequency ``f_i`` with amplitude ``2 |c v_i (V^-1 x0)_i|``
    (rows: q_1; omega_bit = Omega + P_bit[theta_z] qd; bit_lateral = n_s . P_bit[u, v] q about the
    bit's static offset of unit normal n_s). Checks per signal: (1) the strongest peak is the
    predicted strongest component (for q_1: the kicked mode) to 2e-5 Hz (measured 4e-6 Hz: no
    stronger neighbour leaks into it); (2) completeness: every component predicted above 2 % of
    the strongest is found (peaks above 1 % of the strongest), within 1e-3 Hz = 1/25 of the
    0.025 Hz bin of the 40 s record (parabolic interpolation on the Hann spectrum, biased by the
    leakage of stronger components; measured <= 2.6e-4 Hz); (3) every peak found is a predicted
    component above 0.5 %, within the same 1e-3 Hz (no chance match with another frequency)."""
    rm, d = lumped[5]
    s = open_slave(d)
    changes = dict(mu_scale=0.0, mu_bs=0.0, mu_bd=0.0, damping_scale=0.0, contact_damping_scale=0.0)
    kick = 1e-3
    s.init(kick_mode=1, kick_qd=kick, rtol=1e-8, **changes)
    q0 = s.get(*[f"q_{i + 1}" for i in range(rm.n)])
    t, y = s.run(40.0, 2e-3, ("bit_lateral", "omega_bit", "q_1"), every=1)
    s.free()
    A = linear_jacobian(rm, default_params(rm, **changes), q0, rm.Omega0)
    lam, V = np.linalg.eig(A)
    n = rm.n
    x0 = np.zeros(2 * n)
    x0[n] = kick
    modal = np.linalg.solve(V, x0)
    up = lam.imag > 1e-6
    f_eig = lam.imag[up] / (2 * np.pi)
    assert np.abs(lam.real).max() < 1e-6 * np.abs(lam.imag).max()  # undamped: peaks ~ amplitudes
    r_s = np.asarray(rm.bit_static[:2], float)
    assert np.linalg.norm(r_s) > 0  # the bit sits off-centre: bit_lateral is linear in q to first order
    zeros = np.zeros(n)
    rows = {"bit_lateral": np.r_[(r_s / np.linalg.norm(r_s)) @ rm.P_bit[:2], zeros],
            "omega_bit": np.r_[zeros, rm.P_bit[3]],
            "q_1": np.r_[np.eye(n)[0], zeros]}
    for j, (name, c) in enumerate(rows.items()):
        amp = 2 * np.abs((c @ V[:, up]) * modal[up])
        rel = amp / amp.max()
        found = spectral_peaks(t, y[:, j], 20, floor=0.01)
        assert abs(found[0] - f_eig[np.argmax(amp)]) < 2e-5, (name, found[0], f_eig[np.argmax(amp)])
        for f in f_eig[rel > 0.02]:
            assert np.min(np.abs(found - f)) < 1e-3, (name, f, found)
        for f in found:
            assert np.min(np.abs(f_eig[rel > 0.005] - f)) < 1e-3, (name, f, f_eig[rel > 0.005])


@pytest.mark.parametrize("speed, stick", [(5.0, True), (20.0, False)])
def test_stick_slip_at_low_speed_only(lumped, speed, stick):
    """Vertical-well lumped string with velocity-weakening bit (bit_law 0) at WOB 100 kN and
    damping_scale 20 (torsional damping ratio ~1 %): full stick-slip at 5 rad/s, none at 20."""
    rm, d = lumped[5]
    s = open_slave(d)
    s.init(omega_td_set=speed, wob_set=1e5, kick_mode=int(np.argmax(np.abs(rm.r_theta))) + 1, kick_qd=0.1,
           damping_scale=20.0)
    t, y = s.run(40.0, 1e-3, ("omega_bit", "ssi"), every=5)
    s.free()
    late = y[t > 20]
    if stick:
        assert late[:, 0].min() < 0.05 * speed  # the bit stops
        assert np.mean(late[:, 0] < 0.05 * speed) > 0.1  # for a part of each cycle
        assert late[-1, 1] > 0.5
    else:
        assert np.ptp(y[t > 35, 0]) < 1e-3 * speed  # the initial kick has died out
        assert late[-1, 1] < 1e-3


def test_bit_bounce_when_the_hook_lifts(lumped):
    """wob_set below zero pulls the bit off the rock: WOB drops to 0 (unilateral contact)."""
    rm, d = lumped[5]
    s = open_slave(d)
    s.init()
    s.run(0.1, 1e-3, ("wob",))
    s.set(wob_set=-2e4)
    t, y = s.run(2.0, 1e-3, ("wob", "bit_axial"), t0=0.1)
    s.free()
    # off the rock the smoothed penalty leaves k_bit eps^2 / (4 gap) (eps = 1e-7 m): < 0.01 N
    assert y[-1, 0] < 1e-2
    # relieved of WOB the hanging chain extends by c_ax WOB_s (axial vibration damped by then)
    # (mean over the last 0.5 s, about 11 periods of the slowly decaying axial mode)
    assert np.isclose(y[t > 1.5, 1].mean(), rm.c_ax * rm.WOB_s, rtol=0.03)
