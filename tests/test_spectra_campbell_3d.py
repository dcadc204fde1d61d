"""Spectra of the full-order FMU against the Campbell diagram on a coarse 3D well (issue 11 item 5).

short-3d (bench/short-3d.toml: 600 m build-and-turn well, 10 m elements, 384 free dofs, 65 nodes
with a stop, the string on the low side) turned at 40 rpm, without surface and bit torque and
without wall friction (mu_s = 0 in both sections: the steady rotation in contact is then stable;
with the paper's friction it is not, docs/fmu-validation.md §8). The full-order FMU starts from
its own equilibrium; a 1e-6 m/s kick of the bit's u dof; the spectrum of bit_u, bit_v against the
branches of ``drillstring campbell --contact-model transient`` (the linearised transient wall law)
at 40 rpm, through the comparison's own reader (``cosim.spectra``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillstring.cosim.spectra import find_peaks, load_campbell, require_contact_model, welch
from drillstring.fmu.export import package_full_fmu
from drillstring.fmu.full import full_case
from drillstring.fmu.validation.slave import open_slave, unzip
from drillstring.report.campbell_report import run_campbell

SHORT_3D = Path(__file__).resolve().parents[1] / "bench" / "short-3d.toml"
RPM = 40.0
KICK = 1e-6  # [m/s]
T_END, DT = 40.0, 1e-2  # record [s] and output interval [s]


def short_3d_variant(tmp: Path, name: str, casing: str, hole: str) -> Path:
    """short-3d at 40 rpm without torque, the wall friction lines of the casing and the open hole
    replaced by ``casing`` and ``hole`` (test-local TOML ``tmp/name``)."""
    text = SHORT_3D.read_text()
    for a, b in (('rpm = "60 rpm"', 'rpm = "40 rpm"'), ('tob = "1.5 kN*m"', 'tob = "0 kN*m"'),
                 ("mu_s = 0.2", casing), ("mu_s = 0.3", hole)):
        assert a in text, a
        text = text.replace(a, b)
    p = tmp / name
    p.write_text(text)
    return p


def dry_short_3d(tmp: Path) -> Path:
    """short-3d at 40 rpm, no torque, no wall friction."""
    return short_3d_variant(tmp, "short-3d-dry.toml", "mu_s = 0.0", "mu_s = 0.0")


@pytest.fixture(scope="module")
def kicked(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spectra3d")
    case = dry_short_3d(tmp)
    cb = run_campbell(case, tmp / "campbell", speeds_rpm=[RPM - 2, RPM, RPM + 2], n_modes=240, plots=False,
                      contact_model="transient")
    fm, ts, prof = full_case(case)
    s = open_slave(unzip(package_full_fmu(fm, tmp / "full.fmu", 2, profile=prof), tmp / "u"))
    s.init(omega_td_set=RPM * np.pi / 30, kick_mode=int(fm.bit_dofs[0]) + 1, kick_qd=KICK, mu_bs=0.0, mu_bd=0.0)
    names = ("bit_u", "bit_v", "n_contacts")
    y0 = np.array(s.get(*names))
    t, y = s.run(T_END, DT, names)
    s.free()
    return cb, load_campbell(tmp / "campbell"), t, y, y0


def test_kicked_full_order_bit_spectrum_peaks_lie_on_the_transient_campbell_branches(kicked):
    """The three largest peaks of the bit's lateral response (u and v, 40 s at 100 Hz, one Hann
    window: bin 0.025 Hz, the peak refined by the parabola through three bins) each within 2 % of
    the nearest branch of the transient-reading Campbell at 40 rpm (240 modes, up to 30+ Hz: the
    BHA modes at 4.8 and 26-27 Hz dominate the bit).

    Tolerance: the frequency estimate is within a fraction of a bin (0.025 Hz: 0.5 % at 4.8 Hz,
    0.1 % at 26 Hz); the 240-mode branches at these peaks equal the dense eigenvalues of the
    unreduced transient linearisation to 5 digits (measured), so the remaining difference is the
    linearisation itself. Measured: 4.8354 Hz vs 4.8156 Hz (+0.41 %), 26.652 Hz vs 26.711 Hz
    (-0.22 %), 27.104 Hz vs 27.168 Hz (-0.24 %; the isotropic reading: +2.8 %). Preconditions: the kick is
    small (the bit moves by < 1e-8 m, far below the static penetrations of the nodes that carry
    the string) and the run stays in the contact state of its equilibrium (n_contacts constant).
    Note: near 4.8 Hz the branches are 0.06 Hz (1.3 %) apart, so this checks the band in which the
    energy sits rather than one mode; at 26-27 Hz the peaks are separated by 2 % and resolved."""
    cb, cd, t, y, y0 = kicked
    require_contact_model(cd, "transient")
    assert cb.f_hz[:, 1].max() > 30.0  # the basis reaches the bit's frequencies
    du = y[:, :2] - y0[:2]
    assert 1e-12 < np.abs(du).max() < 1e-8
    assert np.all(y[:, 2] == y0[2])
    fb = np.array([b["f_hz"] for b in cd.at(RPM) if b["f_hz"] > 0])
    fs = 1.0 / DT
    for k in range(2):
        f, p = welch(du[:, k], fs, nperseg=du.shape[0])
        peaks = find_peaks(f, p, n_peaks=3, fmin=2.0 / T_END, fmax=0.5 * fs)
        assert len(peaks) == 3
        for fp, _ in peaks:
            near = fb[np.argmin(np.abs(fb - fp))]
            assert abs(fp - near) <= 0.02 * near, (k, fp, near)


def test_transient_campbell_of_the_dry_case_has_no_unstable_speed_and_records_its_reading(kicked):
    """Without wall friction the transient reading is the tangent normal law plus contact damping
    (c_c = 1e5 N s/m): every branch at 38-42 rpm damped (alpha < 0), so the kicked run is a free
    decay about a stable state; campbell.json says which reading it is."""
    cb, cd, *_ = kicked
    assert cd.contact_model == "transient"
    assert not cb.unstable_ranges
    assert np.all(cb.alpha[cb.f_hz > 0] < 0)


def test_with_friction_the_bit_grows_at_the_fastest_unstable_root_of_the_transient_linearisation(tmp_path):
    """The same well with the case's wall friction (mu_s 0.2 / 0.3) but mu_d = mu_s (no velocity
    weakening: mu(Omega R_e) = mu_s to 0.1 % at 0.3 m/s, so the FMU's equilibrium is the
    quasi-static state the Campbell linearises about). The steady rotation is then unstable
    (friction flutter of the contact-node modes through the circulatory term mu k_n t n^T), and
    the fair comparison is the growing mode: a 1e-9 m/s kick, 1 ms outputs, rtol 1e-6; over the
    linear window (0.05 s until a contact changes or the bit has moved 1e-8 m) the bit's u
    oscillates at the frequency of the fastest-growing root within 5 % of it among the roots of
    the unreduced transient linearisation (``full_order_eigs`` of ``LinearModel.K/C(Omega)``,
    wall term included), within 2 %, and grows at 0.5-1.0 of that root's rate (the other roots
    in the response grow slower).

    Measured: 152.32 Hz against 154.618 Hz (-1.5 %), envelope growth +8.8 Hz against alpha
    +11.7 Hz. The window is 0.2 s (bin 4.7 Hz): the frequency is the parabola-refined peak of a
    growing sinusoid (its spectrum is symmetric about the frequency, so the refinement holds);
    the roots within 5 % grow at most at +0.4 Hz besides this one, so the growth-rate bound
    tells it from its neighbours."""
    from drillstring.model.modes import full_order_eigs
    from drillstring.model.pipeline import case_linear_model

    case = short_3d_variant(tmp_path, "short-3d-mu.toml", "mu_s = 0.2\nmu_d = 0.2", "mu_s = 0.3\nmu_d = 0.3")
    fm, ts, prof = full_case(case)
    s = open_slave(unzip(package_full_fmu(fm, tmp_path / "full.fmu", 2, profile=prof), tmp_path / "u"))
    s.init(omega_td_set=RPM * np.pi / 30, kick_mode=int(fm.bit_dofs[0]) + 1, kick_qd=1e-9, mu_bs=0.0, mu_bd=0.0,
           rtol=1e-6)
    names = ("bit_u", "bit_v", "n_contacts")
    y0 = np.array(s.get(*names))
    t, y = s.run(0.5, 1e-3, names)
    s.free()
    du, dv = y[:, 0] - y0[0], y[:, 1] - y0[1]
    big = np.flatnonzero((y[:, 2] != y0[2]) | (np.hypot(du, dv) > 1e-8))
    assert big.size  # it does leave the equilibrium within 0.5 s
    sel = (t >= 0.05) & (t <= t[big[0]])
    xs, tw = du[sel], t[sel]
    assert tw[-1] - tw[0] > 0.15
    f, p = welch(xs, 1000.0, nperseg=xs.size)
    fp = find_peaks(f, p, n_peaks=1, fmin=5.0, fmax=500.0)[0][0]
    w = 20
    env = np.array([np.abs(xs[k:k + 2 * w]).max() for k in range(0, xs.size - 2 * w, w)])
    rate = np.polyfit(tw[w: xs.size - w: w][: env.size], np.log(env), 1)[0] / (2 * np.pi)  # [Hz]
    lm = case_linear_model(case, contact_model="transient").linear
    lam, _ = full_order_eigs(lm, RPM * np.pi / 30, 80, sigma=2j * np.pi * 1.05 * fp)
    fl, al = lam.imag / (2 * np.pi), lam.real / (2 * np.pi)
    near = np.flatnonzero(np.abs(fl - fp) <= 0.05 * fp)
    j = near[np.argmax(al[near])]
    assert al[j] > 0
    assert abs(fp - fl[j]) <= 0.02 * fl[j], (fp, fl[j])
    assert 0.5 * al[j] <= rate <= 1.0 * al[j], (rate, al[j])
