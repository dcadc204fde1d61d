"""Rerun view: the saved .rrd holds the expected entities, timeline, values and blueprint
(read back with ``rerun.chunk.RrdReader``, no viewer, no GPU)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring.cosim.mcap_log import McapLog
from drillstring.cosim.sink import write_campbell
from drillstring.cosim.spectra import Branch, CampbellData
from drillstring.cosim.view import view

from rerun.chunk import RrdReader  # noqa: E402

MD = np.array([100.0, 500.0, 900.0])
N, H = 400, 5e-3


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    campbell = CampbellData(np.array([0.0, 100.0, 200.0]), (
        Branch(0, np.array([1.0, 1.5, 2.0]), np.zeros(3), ("F",) * 3, ("forward",) * 3),
        Branch(1, np.array([4.0, 4.0, 4.0]), np.zeros(3), ("T",) * 3, ("none",) * 3)))
    with McapLog(d / "run.mcap", start_ns=0) as log:
        log.nodes(MD, clearance=[0.05, 0.05, 0.1])
        write_campbell(log, campbell, 0.0)
        for k in range(N):
            t = k * H
            log.scalars("/bit", t, (10.0 + k, 1.0, 2.0, 1e-3 * math.sin(2 * math.pi * 7 * t),
                                    0.0, 0.1))
            log.scalars("/surface", t, (120 * 2 * math.pi / 60, 12.5, 3.0, 0.0))
            log.scalars("/hook", t, (1e6, 4e4, 5.0))
            log.profile(t, MD * 1e-6 * k, MD * 0 + k, -MD, MD)
        log.event(0.5, "stick_start", "bit stuck", level=3)
    out = d / "run.rrd"
    view(d / "run.mcap", save=out, max_frames=50)
    return out


def _chunks(path):
    reader = RrdReader(path)
    return reader, reader.stream().to_chunks()


def test_recording_holds_the_expected_entities_and_timeline(rrd):
    _, chunks = _chunks(rrd)
    paths = {c.entity_path for c in chunks}
    for ent in ("/bit/omega", "/bit/wob", "/surface/torque", "/hook/hook_load",
                "/profile/lateral", "/profile/contact_force", "/spectrogram", "/events",
                "/campbell/branch_0", "/campbell/branch_1", "/campbell/operating_speed"):
        assert ent in paths, ent
    for c in chunks:
        if not c.is_static and not c.entity_path.startswith("/__"):
            assert "sim_time" in c.timeline_names


def test_scalar_values_and_times_equal_the_log(rrd):
    _, chunks = _chunks(rrd)
    times, vals = [], []
    for c in chunks:
        if c.entity_path == "/bit/omega" and not c.is_static:
            b = c.to_record_batch()
            times += b.column("sim_time").cast("int64").to_pylist()
            vals += [v[0] for v in b.column("Scalars:scalars").to_pylist()]
    order = np.argsort(times)
    np.testing.assert_array_equal(np.array(vals)[order], 10.0 + np.arange(N))
    # durations in ns: t_k = k h (float seconds -> integer ns: 1 ns rounding at most)
    np.testing.assert_allclose(np.array(times)[order], np.arange(N) * H * 1e9, rtol=0, atol=1)


def test_profile_bars_have_the_node_md_as_abscissa(rrd):
    _, chunks = _chunks(rrd)
    rows = []
    for c in chunks:
        if c.entity_path == "/profile/contact_force":
            b = c.to_record_batch()
            names = b.schema.names
            ab = [n for n in names if n.endswith("abscissa")][0]
            vv = [n for n in names if n.endswith("values")][0]
            for t, a, v in zip(b.column("sim_time").cast("int64").to_pylist(),
                               b.column(ab).to_pylist(), b.column(vv).to_pylist()):
                rows.append((t, a, v))
    assert 1 < len(rows) <= 50 + 1
    for t, a, v in rows:
        k = round(t / (H * 1e9))
        buf = a[0]["buffer"] if isinstance(a[0], dict) else a[0]
        np.testing.assert_allclose(np.asarray(buf.get("F64", buf) if isinstance(buf, dict)
                                              else buf, float).ravel(), MD)
        vbuf = v[0]["buffer"] if isinstance(v[0], dict) else v[0]
        arr = np.asarray(vbuf.get("F64", vbuf) if isinstance(vbuf, dict) else vbuf, float)
        np.testing.assert_allclose(arr.ravel(), np.full(3, float(k)))


def test_campbell_branches_are_in_rpm_and_hz(rrd):
    _, chunks = _chunks(rrd)
    for c in chunks:
        if c.entity_path == "/campbell/branch_0":
            strip = c.to_record_batch().column("LineStrips2D:strips").to_pylist()[0][0]
            np.testing.assert_allclose(np.array(strip), [[0, 1.0], [100, 1.5], [200, 2.0]])
            break
    else:
        pytest.fail("no campbell branch")
    marks = [c for c in chunks if c.entity_path == "/campbell/operating_speed"]
    strip = marks[0].to_record_batch().column("LineStrips2D:strips").to_pylist()[0][0]
    assert strip[0][0] == pytest.approx(120.0)  # the run's surface speed [rpm]


def test_blueprint_has_the_ready_views(rrd):
    reader, _ = _chunks(rrd)
    bps = reader.blueprints()
    assert bps, "no blueprint stored"
    classes = []
    for c in reader.stream(store=bps[0]).to_chunks():
        b = c.to_record_batch()
        if "ViewBlueprint:class_identifier" in b.schema.names:
            classes += [x for v in b.column("ViewBlueprint:class_identifier").to_pylist()
                        for x in (v if isinstance(v, list) else [v])]
    for cls in ("TimeSeries", "BarChart", "Tensor", "2D", "TextLog"):
        assert cls in classes, (cls, classes)
