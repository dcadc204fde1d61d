"""The string rebuilt from the logged modal coordinates and the FMU's ``profile.npz`` agrees with
what the C core computes, on a real exported case (academic-2, the 11 m tube on stops) co-simulated
on fmpy through a kicked free response; and the live Rerun sink, fed by the same samples, records the
3D string.

The C core evaluates ``lateral_k`` and ``contact_force_k`` at its output nodes from its own
candidate rows and wall law (fmu/c/drillstring_model.c); :func:`string_state` rebuilds them in
Python from ``delta_static + shapes q`` and the candidate data of ``profile.npz``. Both are double
precision evaluations of the same formulas, so they agree to round-off (relative 1e-9 on values of
order 1e-3 m and 1e2 N).
"""
from __future__ import annotations

import numpy as np
import pytest

from drillstring.cosim.mcap_read import read_log
from drillstring.cosim.run import run_cosim
from drillstring.cosim.scenario import parse_scenario
from drillstring.cosim.view_string import load_shape, string_state
from drillstring.fmu.export import package_fmu
from drillstring.fmu.reduce import reduce_case


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("a2run")
    rm, prof = reduce_case("academic-2")
    fmu = package_fmu(rm, d / "a2.fmu", 2, profile=prof)
    sc = parse_scenario({"name": "kick", "duration": "0.3 s", "step": "1 ms",
                         "parameters": {"kick_mode": 1, "kick_qd": 5.0},
                         "output": {"interval": "1 ms", "profile_interval": "5 ms"}})
    import rerun as rr
    from drillstring.cosim.rerun_sink import RerunSink

    rec = rr.RecordingStream("drillstring", recording_id="live")
    rec.save(str(d / "live.rrd"))
    res = run_cosim(fmu, sc, d / "run.mcap", progress=False,
                    sinks=(lambda system, s: RerunSink(system, s, rec=rec, frame_dt=0.01),))
    rec.flush()
    rec.disconnect()
    assert not res.failed and res.steps == sc.n_steps
    return read_log(d / "run.mcap"), prof, d / "live.rrd"


def test_the_log_holds_the_shapes_and_a_modal_row_per_profile(run):
    log, prof, _ = run
    assert "profile.npz" in log.attachments
    shape = load_shape(log.attachments["profile.npz"])
    assert shape is not None and shape.n_modes == prof["shapes"].shape[2]
    np.testing.assert_array_equal(log.modal_time, log.profile_time)
    assert log.modal["q"].shape == (len(log.profile_time), shape.n_modes)
    assert np.ptp(log.modal["q"], axis=0).max() > 0  # the kick moves the string


def test_rebuilt_lateral_and_contact_force_equal_the_fmu_outputs(run):
    log, _, _ = run
    shape = load_shape(log.attachments["profile.npz"])
    out = shape.out_nodes
    lat, cf = [], []
    for q, qd in zip(log.modal["q"], log.modal["qd"]):
        st = string_state(shape, q, qd)
        lat.append(st.lateral[out])
        cf.append(st.contact_force[out])
    lat, cf = np.array(lat), np.array(cf)
    np.testing.assert_allclose(lat, log.profiles["lateral"], rtol=1e-9, atol=1e-15)
    scale = max(float(np.abs(log.profiles["contact_force"]).max()), 1.0)
    assert np.abs(log.profiles["contact_force"]).max() > 0  # some output node is on its stop
    np.testing.assert_allclose(cf, log.profiles["contact_force"], rtol=1e-9, atol=1e-9 * scale)


def test_live_sink_records_the_3d_string_and_the_series(run):
    from rerun.chunk import RrdReader

    _, _, live = run
    ents = {}
    for c in RrdReader(live).stream().to_chunks():
        ents.setdefault(c.entity_path, set()).update(n.split(":")[0] for n in c.to_record_batch().schema.names)
    for ent, arch in {"/well3d/string/centreline": "LineStrips3D", "/well3d/string/contacts": "Points3D",
                      "/profiles/lateral/plot/now": "LineStrips2D", "/series/speed/bit": "Scalars",
                      "/campbell/plot/operating_speed": None}.items():
        if arch is None:  # no Campbell result given: no Campbell chart
            assert ent not in ents
            continue
        assert arch in ents.get(ent, set()), (ent, ents.get(ent))
