"""Campbell defaults from the case content, mode selection by type and band, and the unstable
threshold relative to the frequency (issue 13 item 4).

Exact answers: the academic tube of tests/test_campbell.py (pinned laterally, w and theta_z held
at the top only) has the fixed-free torsional and axial frequencies
``f_n = (2n - 1) / (4 L) sqrt(G / rho)`` and ``(2n - 1) / (4 L) sqrt(E / rho)``; the consistent bar
element's error is O((k h)^2) ~ 1e-5 here (k = pi / (2 L), h = 0.11 m): 1e-4 used.
"""
import math

import numpy as np
import pytest

from test_campbell import E, G, L, RHO, _tube_model
from drillstring.model.campbell import ALPHA_REL, campbell, unstable_mask
from drillstring.model.mode_select import (ModeSelection, basis_types, default_basis, default_speeds, nice_ceil,
                                           select_basis)


@pytest.fixture(scope="module")
def tube():
    return _tube_model()


def test_torsional_and_axial_selection_gives_the_fixed_free_bar_frequencies(tube):
    basis = select_basis(tube, ModeSelection(types=("T", "L"), n_max=4))
    f = basis.omega / (2 * np.pi)
    f_t = lambda n: (2 * n - 1) / (4 * L) * math.sqrt(G / RHO)
    f_l = lambda n: (2 * n - 1) / (4 * L) * math.sqrt(E / RHO)
    assert f == pytest.approx(sorted([f_t(1), f_l(1), f_t(2), f_l(2)]), rel=1e-4)
    assert list(basis_types(tube, basis)) == ["T", "L", "T", "L"]


def test_band_selection_keeps_exactly_the_modes_inside_the_band(tube):
    everything = select_basis(tube, ModeSelection(f_max=100.0, n_max=40)).omega / (2 * np.pi)
    band = select_basis(tube, ModeSelection(f_min=20.0, f_max=60.5, n_max=40)).omega / (2 * np.pi)
    assert np.array_equal(band, everything[(everything >= 20.0) & (everything <= 60.5)])
    with pytest.raises(ValueError, match="mode selection: got types T in 1000..1001 Hz"):
        select_basis(tube, ModeSelection(types=("T",), f_min=1000.0, f_max=1001.0))


def test_undamped_conservative_tube_is_never_reported_unstable(tube):
    r = campbell(tube, np.linspace(0.0, 3000.0, 31), 12)
    assert np.abs(r.alpha).max() < 1e-9 * r.f_hz.max()  # round-off only: the system is conservative
    assert r.unstable_ranges == ()
    assert not unstable_mask(r.f_hz, r.alpha).any()


def test_unstable_threshold_is_relative_to_the_root_modulus():
    f = np.array([10.0, 10.0, 0.0, 1e-3])
    alpha = np.array([0.5 * ALPHA_REL * 10.0, 2 * ALPHA_REL * 10.0, 1e-12, -1.0])
    assert unstable_mask(f, alpha).tolist() == [False, True, True, False]  # a real positive root is unstable


def test_default_speeds_follow_the_case_rpm_and_the_basis_not_the_name():
    assert nice_ceil(400.0) == 400.0 and nice_ceil(401.0) == 500.0 and nice_ceil(2900.0) == 3000.0
    s = default_speeds(100.0, 1.67, (1,))  # paper-3d: 4 x 100 rpm beats 1.1 x 60 x 1.67 Hz
    assert (s[0], s[-1], s.size) == (0.0, 400.0, 201)
    s = default_speeds(250.0, 57.2, (1,))  # academic tube: the basis reaches 57 Hz = 3432 rpm
    assert s[-1] == 4000.0 and s[-1] >= 1.1 * 60 * 57.2


def test_default_basis_holds_every_mode_below_the_highest_excitation_frequency(tube):
    basis, capped = default_basis(tube, np.linspace(0, 3000, 11), (1, 2))
    f = basis.omega / (2 * np.pi)
    f_top = 1.1 * 2 * 3000 / 60
    assert not capped and f.max() <= f_top
    assert modal_next_above(tube, basis.n) > f_top


def modal_next_above(lm, n):
    from drillstring.model.modes import modal_basis

    return modal_basis(lm, n + 1).omega[-1] / (2 * np.pi)
