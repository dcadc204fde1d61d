"""Candidate skipping in the reduced core (docs/fmu.md, "Integrator (C core)"): a contact candidate
more than 2 mm off its wall keeps the force of the last synchronisation of the projections while a
rigorous bound shows that it stays more than 1 mm off, travels less than 0.5 % of its radial
offset and changes its lateral speed by less than 0.1 m/s; ``DS_SKIP=0`` in the environment turns
the skipping off (read when an instance is created). ``DS_DEBUG=1`` makes the core print its
counters, the number of frozen candidates among them, when the instance is freed.

The conservative limit (the frozen tail force does no spurious work) is checked by
tests/test_fmu_dynamics.py::test_energy_drift_in_the_conservative_limit_is_set_by_the_tolerance,
which runs with the skipping on.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from drillstring.fmu.export import export_fmu
from drillstring.fmu.validation.slave import open_slave, unzip


@pytest.fixture(scope="module")
def paper3d(tmp_path_factory):
    d = tmp_path_factory.mktemp("skip")
    return unzip(export_fmu("paper-3d", d / "p.fmu", 2), d / "u")


def _run(u, skip: str, monkeypatch, capfd, stop: float):
    monkeypatch.setenv("DS_SKIP", skip)
    monkeypatch.setenv("DS_DEBUG", "1")
    n = np.load(u / "resources" / "profile.npz")["shapes"].shape[2]
    capfd.readouterr()
    s = open_slave(u)
    s.init()
    _, y = s.run(stop, 1e-3, tuple(f"q_{i + 1}" for i in range(n)), every=10)
    s.free()
    frozen = [int(k) for k in re.findall(r"frozen (\d+)", capfd.readouterr().err)]
    return y, frozen[-1]


def test_skipping_far_candidates_leaves_the_steady_contact_trajectory_at_round_off(paper3d, monkeypatch, capfd):
    """paper-3d at its case point, 0.3 s from the reduced equilibrium (the string at rest on the
    wall; the whirl sets in after ~0.7 s), with and without skipping. At rest every candidate stays
    where it was at the last synchronisation, so a frozen candidate's force is the law at the
    current state up to round-off: both runs differ by round-off only, accumulated over 300 steps
    and amplified by the instability of the equilibrium (growth ~10 1/s, x20 over 0.3 s):
    <= 1e-16 x 300 x 20 ~ 1e-12 of max |q|; bound 1e-9 (measured 4e-15). Precondition: the
    skipping run froze a large part of the 889 candidates (measured ~360), the other none."""
    y_skip, frozen_skip = _run(paper3d, "1", monkeypatch, capfd, 0.3)
    y_full, frozen_full = _run(paper3d, "0", monkeypatch, capfd, 0.3)
    assert frozen_full == 0
    assert frozen_skip > 200
    assert np.abs(y_skip - y_full).max() < 1e-9 * np.abs(y_full).max()
