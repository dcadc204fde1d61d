"""Export of a real case through the whole chain (academic-2: the 11 m tube on stops)."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from drillstring.fmu.export import package_fmu
from drillstring.fmu.reduce import reduce_case
from drillstring.fmu.validation.slave import open_slave, unzip


@pytest.fixture(scope="module")
def academic2():
    return reduce_case("academic-2")


def test_reduced_basis_is_mass_orthonormal_and_candidates_cover_the_static_contacts(academic2):
    rm, prof = academic2
    T = rm.info["T"]
    assert np.allclose(rm.m, np.eye(rm.n))
    assert T.shape[1] == rm.n
    # every node in contact at the static state is a candidate (gap > -0.1 j0 criterion)
    d = prof["delta_static"]
    r = np.hypot(d[:, 0], d[:, 1])
    in_contact = np.flatnonzero(r > prof["clearance"])
    assert set(in_contact) <= set(rm.cand_nodes.tolist())
    # profile shapes reproduce the candidate rows
    sh = prof["shapes"]
    assert np.allclose(sh[rm.cand_nodes][:, [0, 1, 5]], rm.P_c)


@pytest.mark.parametrize("version", [2, 3])
def test_exported_case_validates_and_holds_its_equilibrium(academic2, tmp_path, version):
    rm, prof = academic2
    fmu = package_fmu(rm, tmp_path / f"a2_{version}.fmu", version, profile=prof)
    assert validate_fmu(str(fmu)) == []
    s = open_slave(unzip(fmu, tmp_path / "u"))
    s.init()
    _, y = s.run(0.2, 1e-3, ("omega_bit", "contact_force_max", "n_contacts", "lateral_3"))
    s.free()
    # started from the reduced equilibrium at the case speed: nothing moves beyond the
    # integrator tolerance (lateral drift << clearance 1e-2 m)
    assert np.ptp(y[:, 3]) < 1e-6
    assert np.allclose(y[:, 0], rm.Omega0, rtol=1e-6)
