"""The reduced FMU against the full-order FMU on a short, coarse 3D well (issue 11 item 3).

Case: short-3d (bench/short-3d.toml: 600 m build-and-turn well, collars and drill pipe, the string
on the low side of the build; a coarse mesh already: one node per 9.5 m pipe joint, 65 nodes, 384
free dofs -- ``coarser_case`` with 20 m keeps it, the tool joints are forced nodes), the same mesh
for both models, so the test measures the reduction and not the mesh. Both FMUs are exported
from the case, started from their own equilibrium at the same operating point (the FMUs' ``init_equilibrium``: the same quasi-static
state, the same speed and WOB set-points) and run on the master of ``drillstring run`` (1 ms
communication step, imposed top-drive speed), as ``bench/bench_reduced_vs_full.py`` does for the
20 s tables of docs/fmu-validation.md §7.2.

The reduced model is the interface basis (``basis="interface"``, every stop a candidate:
docs/fmu.md, "Reduced basis"); with the contact-zone basis of issue 11 item 2 (the export default)
the test fails: stick-slip flag, torque 6.5 % and p99 85 % off (docs/fmu-validation.md §7.3).
The whirl flag is not asserted: the reduced run's largest bit lateral displacement depends on the
round-off of its basis (measured 1.11 mm with one BLAS thread, 3.52 mm with two: a chaotic run),
the full order's does not (1.30 mm both), so the flag is not a reproducible target here
(docs/fmu-validation.md §7.3).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillstring.cosim.run_stats import TARGETS, compare_statistics, record_run, run_statistics
from drillstring.cosim.scenario import parse_scenario
from drillstring.fmu.export import export_fmu
from drillstring.fmu.validation.slave import unzip
from drillstring.model.case_load import load_case
from drillstring.sweep.engine import bit_clearance

SHORT_3D = Path(__file__).resolve().parents[1] / "bench" / "short-3d.toml"
RPM, WOB_KN = 60.0, 40.0
DURATION = 6.0  # [s]; statistics over the second half
#: the reduced basis of the test (docs/fmu.md, "Reduced basis")
BASIS = {"basis": "interface", "margin": 1e9}
#: the targets meaningful on a short run (run_stats.TARGETS): regime (stick-slip; whirl: not reproducible,
#: module docstring), mean bit speed and torque, p99 contact force
CHECKED = ("stick_slip", "omega_bit_mean", "torque_mean", "contact_force_p99")


def scenario(rpm: float, wob_kn: float, duration: float):
    return parse_scenario({"name": f"{rpm:g}rpm-{wob_kn:g}kN", "duration": duration, "step": 1e-3,
                           "drive": {"mode": "speed"}, "rpm": {"initial": f"{rpm} rpm"},
                           "wob": {"initial": f"{wob_kn} kN"}}, "test")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("red_vs_full")
    case = load_case(str(SHORT_3D))
    red = export_fmu(case, tmp / "reduced.fmu", 2, **BASIS)
    full = export_fmu(case, tmp / "full.fmu", 2, model="full")
    clear = bit_clearance(full.read_bytes())
    sc = scenario(RPM, WOB_KN, DURATION)
    recs = {name: record_run(unzip(path, tmp / name), sc) for name, path in (("reduced", red), ("full", full))}
    for name, rec in recs.items():
        assert not rec.error, (name, rec.error)
        assert rec.t[-1] >= DURATION - 1e-9, (name, rec.t[-1])
    stats = {m: run_statistics(recs[m], DURATION / 2, clear) for m in recs}
    return stats, compare_statistics(stats["reduced"], stats["full"])


def test_reduced_fmu_meets_the_targets_of_the_full_order_on_a_coarse_3d_well(runs):
    """Same case, mesh, operating point (60 rpm / 40 kN) and start (each FMU's equilibrium): over
    3-6 s the reduced run has the full-order run's stick-slip flag, its mean bit speed
    and mean surface torque within 5 % and its 99th percentile of the largest contact force within
    30 % (run_stats.TARGETS, issue 11 item 3).

    Duration: the string leaves its equilibrium within the first second (the least-stable roots of
    both models at 60 rpm grow at 0.14 Hz and the bit-rock law's stick-slip starts at once,
    docs/fmu-validation.md §7.1), so 3-6 s is the developed motion; the window holds ~3 periods of
    the torsional stick-slip cycle (~1 Hz) and ~100 lateral impacts, enough for a mean and a 99th
    percentile (30 samples above it at 1 ms). The standard deviations and the SSI (a max - min
    statistic) are not asserted: over 3 s they are set by single spikes, and two full-order runs at
    rtol 1e-4 and 1e-5 differ by 0.5-1.0 in SSI even over 10 s (docs/fmu-validation.md §7.2).
    """
    stats, cmp = runs
    assert set(CHECKED) <= set(TARGETS)
    bad = {k: (stats["reduced"][k], stats["full"][k], cmp[k][:2]) for k in CHECKED if not cmp[k][2]}
    assert not bad, bad


def test_interface_basis_linear_stability_matches_the_full_order_at_its_equilibrium():
    """short-3d (10 m mesh) at 30 rpm / 20 kN, both models linearised about their own equilibrium
    (fmu/validation/stability.py): no reduced root grows faster than ALPHA_TOL without a full-order
    root of the same kind (growth rate within 0.02 Hz, frequency within 5 %, torsional energy
    fraction within 0.25), and the largest growth rates agree within 0.02 Hz
    (:func:`~drillstring.fmu.validation.stability.compare_roots`; tolerances:
    docs/fmu-validation.md §7.1). The old basis misses both (spurious +0.117 Hz root at 1.46 Hz,
    36 % torsional)."""
    import scipy.sparse as sp

    from drillstring.fmu.full import full_system
    from drillstring.fmu.reduce import reduce_for_transient
    from drillstring.fmu.validation.full_order import equilibrium, reduced_system
    from drillstring.fmu.validation.reference import default_params
    from drillstring.fmu.validation.stability import compare_roots, mode_character, spectrum
    from drillstring.model.pipeline import case_linear_model

    chain = case_linear_model(str(SHORT_3D))
    lm = chain.linear
    K_a = sp.csr_matrix(chain.model.matrices.K_a)
    M, free, md = lm.M.tocsr(), np.asarray(lm.free), lm.mesh.md
    Om = 30.0 * np.pi / 30.0

    def roots(ts, p, T=None, **kw):
        x = equilibrium(ts, p, Om, tol=1e-10, **kw)
        s = spectrum(ts, p, x, Om, f_max=3.0, **({} if T is not None else {"n_shifts": 13, "k": 40}))
        frac, mdp = mode_character(s.X, free, md, T=T, M=M)
        return np.column_stack([s.alpha, s.freq, frac[:, 2], mdp])

    rm, _ = reduce_for_transient(chain.model.case, lm, 16, static_problem=chain.problem, K_a_full=K_a, **BASIS)
    p = default_params(rm, omega_td_set=Om, wob_set=20e3)
    rr = roots(reduced_system(rm), p, T=rm.info["T"], plain_iter=300)
    rf = roots(full_system(chain.model.case, lm, static_problem=chain.problem, K_a_full=K_a), p)
    assert rf[:, 0].max() > 0.03  # precondition: the full order has friction-driven unstable roots here
    ok, msg = compare_roots(rr, rf)
    assert ok, msg
