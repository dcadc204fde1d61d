"""Rerun view: the saved .rrd holds the 3D string, the profiles along MD, the Campbell chart, the
spectrogram and the time series with the values the log and the FMU's shapes give (read back with
``rerun.chunk.RrdReader``, no viewer), and a screenshot of it under Xvfb is not blank.

The run log is synthetic with a closed-form string: 11 nodes on a vertical line (MD 0..100 m),
nodal frames e1 = x, e2 = y, two modes ``u = 1e-3 (md/100) q_1`` and ``v = 1e-3 q_2`` [m], no static
displacement, a wall candidate at the bit with clearance 0.05 m; ``q = 60 (sin wt, cos wt)`` puts
the bit at r = 0.06 m, 0.01 m into the wall, at every frame.
"""
from __future__ import annotations

import io
import math
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring.cosim.mcap_log import McapLog
from drillstring.cosim.sink import write_campbell
from drillstring.cosim.spectra import Branch, CampbellData
from drillstring.cosim.view import PANELS, RPM_PER_RAD_S, type_colours, view
from drillstring.cosim.view_string import load_shape, magnification, string_state

from rerun.chunk import RrdReader  # noqa: E402

MD = np.linspace(0.0, 100.0, 11)
N, H, EVERY = 400, 5e-3, 10  # scalar samples, step [s], profile/modal every EVERY samples
W = 2 * math.pi * 3.0  # orbit angular speed [rad/s]
J0, KC = 0.05, 1e7


def profile_npz() -> dict:
    n = len(MD)
    frames = np.tile(np.eye(3), (n, 1, 1))
    shapes = np.zeros((n, 6, 2))
    shapes[:, 0, 0] = 1e-3 * MD / 100.0
    shapes[:, 1, 1] = 1e-3
    tq_m = np.zeros((n - 1, 2))
    tq_m[:, 0] = 100.0
    return {"md": MD, "xyz": np.column_stack([0 * MD, 0 * MD, MD]), "node_frames": frames,
            "clearance": np.full(n, J0), "hole_radius": np.full(n, 0.1), "contact_radius": np.full(n, 0.05),
            "delta_static": np.zeros((n, 6)), "shapes": shapes,
            "axial_static": np.linspace(1e5, -1e4, n - 1), "torque_static": np.full(n - 1, 5e3),
            "axial_modal": np.zeros((n - 1, 2)), "torque_modal": tq_m,
            "cand_nodes": np.array([n - 1]), "cand_P": shapes[[n - 1]][:, [0, 1, 5], :],
            "cand_static": np.zeros((1, 3)), "cand_j0": np.array([J0]), "cand_k_c": np.array([KC]),
            "cand_lam_k": np.array([1e9]), "cand_c_c": np.array([0.0]), "cand_lam_c": np.array([1e9]),
            "out_nodes": np.array([5, n - 1]), "omega2": np.array([1.0, 1.0])}


def q_at(t):
    return np.array([60.0 * math.sin(W * t), 60.0 * math.cos(W * t)])


def rpm_at(k):
    return 60.0 + 60.0 * k / (N - 1)  # a ramp 60 -> 120 rpm: the measured Campbell diagram is drawn


def write_log(path: Path) -> None:
    campbell = CampbellData(np.array([0.0, 100.0, 200.0]), (
        Branch(0, np.array([1.0, 1.5, 2.0]), np.zeros(3), ("F",) * 3, ("forward",) * 3),
        Branch(1, np.array([4.0, 4.0, 4.0]), np.zeros(3), ("T",) * 3, ("none",) * 3),
        Branch(2, np.array([6.0, 6.0, 6.0]), np.zeros(3), ("L",) * 3, ("none",) * 3)))
    buf = io.BytesIO()
    np.savez(buf, **profile_npz())
    with McapLog(path, start_ns=0) as log:
        log.nodes(MD[[5, 10]], clearance=[J0, J0])
        log.attachment("profile.npz", buf.getvalue())
        write_campbell(log, campbell, 0.0)
        for k in range(N):
            t = k * H
            log.scalars("/bit", t, (10.0 + k, 1000.0 + k, 2e4, 1e-3 * math.sin(2 * math.pi * 7 * t), 0.0, 0.1))
            log.scalars("/surface", t, (rpm_at(k) / RPM_PER_RAD_S, rpm_at(k) / RPM_PER_RAD_S, 3e3, 0.0))
            log.scalars("/hook", t, (1e6, 4e4, 5.0))
            if k % EVERY == 0:
                log.profile(t, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
                log.modal(t, q_at(t), np.zeros(2))
        log.event(0.5, "stick_start", "bit stuck", level=3)


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    write_log(d / "run.mcap")
    out = d / "run.rrd"
    view(d / "run.mcap", save=out, max_frames=1000)
    return out


def _chunks(path):
    reader = RrdReader(path)
    return reader, reader.stream().to_chunks()


def rows(chunks, entity: str, column: str):
    """``[(sim_time [ns] or None, value)]`` of ``column`` of ``entity``, in time order."""
    out = []
    for c in chunks:
        if c.entity_path == entity:
            b = c.to_record_batch()
            if column not in b.schema.names:
                continue
            ts = (b.column("sim_time").cast("int64").to_pylist() if "sim_time" in b.schema.names
                  else [None] * b.num_rows)
            out += list(zip(ts, b.column(column).to_pylist()))
    return sorted(out, key=lambda r: -1 if r[0] is None else r[0])


def test_recording_holds_the_3d_string_profiles_charts_and_series(rrd):
    _, chunks = _chunks(rrd)
    arche = {}
    for c in chunks:
        names = c.to_record_batch().schema.names
        arche.setdefault(c.entity_path, set()).update(n.split(":")[0] for n in names if ":" in n)
    want = {"/well3d/path": "LineStrips3D", "/well3d/wall": "LineStrips3D",
            "/well3d/string/centreline": "LineStrips3D", "/well3d/string/contacts": "Points3D",
            "/well3d/string/orbits/bit": "LineStrips3D", "/profiles/lateral/plot/now": "LineStrips2D",
            "/profiles/contact_force/plot/now": "LineStrips2D", "/profiles/axial_force/plot/now": "LineStrips2D",
            "/profiles/torque/plot/now": "LineStrips2D", "/bit_orbit/plot/now": "Points2D",
            "/campbell/plot/branches/0": "LineStrips2D", "/campbell/plot/orders": "LineStrips2D",
            "/campbell/plot/operating_speed": "LineStrips2D", "/campbell/plot/measured/image": "Image",
            "/spectrogram/plot/psd/image": "Image", "/series/speed/bit": "Scalars",
            "/series/torque/tob": "Scalars", "/series/wob/wob": "Scalars", "/events": "TextLog"}
    for ent, arch in want.items():
        assert arch in arche.get(ent, set()), (ent, arch, arche.get(ent))
    for c in chunks:
        if not c.is_static and not c.entity_path.startswith("/__"):
            assert "sim_time" in c.timeline_names


def test_centreline_is_the_well_path_plus_the_magnified_modal_displacement(rrd):
    """x = xyz + M (u e1 + v e2) with u = 1e-3 (md/100) q_1, v = 1e-3 q_2 and M = 50 (the round
    magnification that draws the median clearance 0.05 m at 1/40 of the 100 m extent)."""
    _, chunks = _chunks(rrd)
    assert magnification(load_shape(_npz_bytes())) == 50.0
    got = rows(chunks, "/well3d/string/centreline", "LineStrips3D:strips")
    assert len(got) == N // EVERY
    for t_ns, strips in got:
        q = q_at(t_ns * 1e-9)
        want = np.column_stack([50.0 * 1e-3 * MD / 100 * q[0], np.full(len(MD), 50.0 * 1e-3 * q[1]), MD])
        np.testing.assert_allclose(np.array(strips[0]), want, atol=2e-5)  # float32 storage
    path = rows(chunks, "/well3d/path", "LineStrips3D:strips")[0][1][0]
    np.testing.assert_allclose(np.array(path)[:, 2], MD, atol=1e-5)


def test_nodes_beyond_the_wall_are_marked_where_the_closed_form_radius_exceeds_the_clearance(rrd):
    """r_i = 0.06 sqrt((md_i/100)^2 sin^2 wt + cos^2 wt) against 1.05 x 0.05 m (BEYOND_WALL)."""
    from drillstring.cosim.view import BEYOND_WALL

    _, chunks = _chunks(rrd)
    got = rows(chunks, "/well3d/string/beyond_wall", "Points3D:positions")
    assert len(got) == N // EVERY
    seen = 0
    for t_ns, p in got:
        q = q_at(t_ns * 1e-9)
        u, v = 1e-3 * MD / 100 * q[0], np.full(len(MD), 1e-3 * q[1])
        beyond = np.hypot(u, v) > BEYOND_WALL * J0
        want = np.column_stack([50.0 * u, 50.0 * v, MD])[beyond]
        np.testing.assert_allclose(np.array(p).reshape(-1, 3), want, atol=2e-5)
        seen += int(beyond.sum())
    assert seen > 0  # the bit (r = 0.06 m) always, other nodes near wt = 0, pi


def test_only_the_bit_is_in_contact_and_the_profiles_are_the_closed_form(rrd):
    _, chunks = _chunks(rrd)
    pts = rows(chunks, "/well3d/string/contacts", "Points3D:positions")
    assert len(pts) == N // EVERY
    for t_ns, p in pts:  # the bit (r = 0.06 m > j0) and no other node
        q = q_at(t_ns * 1e-9)
        np.testing.assert_allclose(np.array(p), [[50e-3 * q[0], 50e-3 * q[1], 100.0]], atol=2e-5)
    for t_ns, strips in rows(chunks, "/profiles/lateral/plot/now", "LineStrips2D:strips"):
        q = q_at(t_ns * 1e-9)
        s = np.array(strips[0])
        np.testing.assert_allclose(s[:, 0], MD, atol=1e-5)
        np.testing.assert_allclose(s[:, 1], 1e3 * np.hypot(1e-3 * MD / 100 * q[0], 1e-3 * q[1]), rtol=1e-6)
    for t_ns, strips in rows(chunks, "/profiles/torque/plot/now", "LineStrips2D:strips"):
        q = q_at(t_ns * 1e-9)
        np.testing.assert_allclose(np.array(strips[0])[:, 1], 1e-3 * (5e3 + 100.0 * q[0]), rtol=1e-6)
        np.testing.assert_allclose(np.array(strips[0])[:, 0], 0.5 * (MD[1:] + MD[:-1]), atol=1e-5)


def test_contact_force_is_the_fmu_wall_law():
    """N = k_c/2 s(pi lam_k G) G with G = r - j0 = 0.01 m (s = (2/pi) atan + 1, qd = 0)."""
    shape = load_shape(_npz_bytes())
    st = string_state(shape, q_at(0.0), np.zeros(2))
    G = 0.06 - J0
    s = 2 / math.pi * math.atan(math.pi * 1e9 * G) + 1
    np.testing.assert_allclose(st.contact_force[-1], 0.5 * KC * s * G, rtol=1e-12)
    assert np.count_nonzero(st.contact_force) == 1


def test_scalar_series_are_in_display_units_one_unit_per_panel(rrd):
    _, chunks = _chunks(rrd)
    got = rows(chunks, "/series/speed/bit", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for _, v in got], (10.0 + np.arange(N)) * RPM_PER_RAD_S, rtol=1e-12)
    np.testing.assert_allclose([t for t, _ in got], np.arange(N) * H * 1e9, rtol=0, atol=1)
    tob = rows(chunks, "/series/torque/tob", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for _, v in tob], 1e-3 * (1000.0 + np.arange(N)), rtol=1e-12)
    from drillstring.cosim.mcap_schema import MESSAGES, TOPICS
    for p, (title, items) in PANELS.items():  # one SI unit (of the log schema) per panel
        units = {dict((f[0], f[2]) for f in MESSAGES[TOPICS[topic]][1])[fld] for topic, fld, *_ in items}
        assert len(units) == 1, (p, units)
        assert len({fac for *_, fac, _ in items}) == 1, p
    names = rows(chunks, "/series/speed/bit", "SeriesLines:names")
    assert names[0][1] == ["bit"]


def test_campbell_branches_in_rpm_and_hz_with_the_png_colours(rrd):
    from drillstring.report.campbell_report import TYPE_COLOURS
    from drillstring.cosim.view import TYPE_COLOURS_MPL

    assert TYPE_COLOURS_MPL == TYPE_COLOURS
    _, chunks = _chunks(rrd)
    strip = rows(chunks, "/campbell/plot/branches/0", "LineStrips2D:strips")[0][1]
    # the chart ends at 1.5 x the run's top speed (180 rpm): the branch up to 100 rpm and clipped there
    np.testing.assert_allclose(np.array(strip[0])[:2], [[0, 1.0], [100, 1.5]])
    colour = rows(chunks, "/campbell/plot/branches/1", "LineStrips2D:colors")[0][1][0]
    r, g, b = type_colours()["T"]
    assert colour == (r << 24) | (g << 16) | (b << 8) | 255
    orders = np.array(rows(chunks, "/campbell/plot/orders", "LineStrips2D:strips")[0][1])
    np.testing.assert_allclose(orders[:, 1, 1] / orders[:, 1, 0] * 60.0, [1, 2, 3, 4, 5])  # f = k rpm / 60
    marks = rows(chunks, "/campbell/plot/operating_speed", "LineStrips2D:strips")
    assert marks[0][1][0][0][0] == pytest.approx(60.0, rel=1e-6)
    assert marks[-1][1][0][0][0] == pytest.approx(rpm_at((N - 1) // math.ceil(N / 1000) * math.ceil(N / 1000)))


def _blueprint_tree(path):
    """``(root, containers, views)`` of the stored blueprint: containers ``{path: (kind, name,
    contents, active)}``, views ``{path: (class, name, origin)}``, root the viewport's container."""
    import uuid

    reader = RrdReader(path)
    bps = reader.blueprints()
    assert bps, "no blueprint stored"
    containers, views, root = {}, {}, None

    def one(b, col):
        if col not in b.schema.names:
            return None
        v = b.column(col).to_pylist()[-1]
        return v[0] if isinstance(v, list) and len(v) == 1 and not col.endswith(("contents", "shares")) else v

    for c in reader.stream(store=bps[0]).to_chunks():
        b = c.to_record_batch()
        key = c.entity_path.lstrip("/")
        if "ViewportBlueprint:root_container" in b.schema.names:
            root = "container/" + str(uuid.UUID(bytes=bytes(one(b, "ViewportBlueprint:root_container"))))
        if "ContainerBlueprint:container_kind" in b.schema.names:
            contents = one(b, "ContainerBlueprint:contents")
            containers[key] = (one(b, "ContainerBlueprint:container_kind"), one(b, "ContainerBlueprint:display_name"),
                               contents[0] if contents and isinstance(contents[0], list) else contents,
                               one(b, "ContainerBlueprint:active_tab"))
        if "ViewBlueprint:class_identifier" in b.schema.names:
            views[key] = (one(b, "ViewBlueprint:class_identifier"), one(b, "ViewBlueprint:display_name"),
                          one(b, "ViewBlueprint:space_origin"))
    return root, containers, views


def _views_under(node, containers, views):
    if node in views:
        return [views[node]]
    return [v for sub in containers[node][2] for v in _views_under(sub, containers, views)]


def test_blueprint_is_four_tabs_the_overview_first_with_the_3d_view_and_the_main_series(rrd):
    from drillstring.cosim.view import OVERVIEW_PANELS, TABS

    root, containers, views = _blueprint_tree(rrd)
    kind, _, tabs, active = containers[root]
    assert kind == 1  # ContainerKind.Tabs
    assert [containers[t][1] for t in tabs] == list(TABS)
    assert active == tabs[0]  # the overview is open at start
    by_tab = {containers[t][1]: _views_under(t, containers, views) for t in tabs}
    overview = by_tab["overview"]
    assert [v[0] for v in overview].count("3D") == 1 and overview[0][2] == "/well3d"
    assert [v[2] for v in overview[1:]] == [f"/series/{p}" for p in OVERVIEW_PANELS]
    series = by_tab["time series"]
    assert sorted(v[2] for v in series if v[0] == "TimeSeries") == sorted(f"/series/{p}" for p in PANELS)
    assert ("TextLog", "events", "/events") in series
    assert sorted(v[2] for v in by_tab["profiles along MD"]) == sorted(
        ["/bit_orbit", "/profiles/lateral", "/profiles/contact_force", "/profiles/axial_force", "/profiles/torque"])
    assert [v[2] for v in by_tab["Campbell and spectrum"]] == ["/campbell", "/spectrogram"]
    assert all(v[0] == "2D" for t in ("profiles along MD", "Campbell and spectrum") for v in by_tab[t])


def _npz_bytes() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **profile_npz())
    return buf.getvalue()


def _rerun_exe() -> str | None:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.is_file() else shutil.which("rerun")


@pytest.mark.skipif(shutil.which("xvfb-run") is None,
                    reason="xvfb-run not found (apt packages xvfb, mesa-vulkan-drivers): no screenshot")
def test_screenshot_of_the_recording_under_xvfb_is_not_blank(rrd, tmp_path):
    exe = _rerun_exe()
    assert exe, "the rerun viewer executable of rerun-sdk is missing"
    shot = tmp_path / "shot.png"
    # --port auto: a viewer of its own (on the default port 9876 a running viewer, e.g. another
    # user's, would receive the recording and no screenshot would be taken)
    res = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1920x1080x24", exe, str(rrd), "--port", "auto",
                          "--window-size", "1920x1080", "--screenshot-to", str(shot)],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    from matplotlib.image import imread
    img = imread(shot)[..., :3]
    assert img.shape[0] >= 1080 and img.shape[1] >= 1920
    assert float(img.std()) > 0.05  # not one flat colour
    q = (img * 15).round().astype(int)
    colours = np.unique(q[..., 0] * 256 + q[..., 1] * 16 + q[..., 2])
    assert len(colours) > 40, len(colours)  # branches, series, image, text: many distinct colours


def test_view_without_display_ends_at_once_with_the_hint(tmp_path):
    write_log(tmp_path / "run.mcap")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run([sys.executable, "-m", "drillstring.cli", "view", str(tmp_path / "run.mcap")],
                         capture_output=True, text=True, env=env)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--save" in lines[0] and "--web" in lines[0], res.stderr


def test_busy_port_is_a_one_line_error(tmp_path):
    write_log(tmp_path / "run.mcap")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("0.0.0.0", 0))
        s.listen(1)
        port = s.getsockname()[1]
        res = subprocess.run([sys.executable, "-m", "drillstring.cli", "view", str(tmp_path / "run.mcap"), "--web",
                              "--port", str(port)], capture_output=True, text=True)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"port {port} is in use" in lines[0], res.stderr


@pytest.mark.parametrize("extra, needle", [(["--live"], "--connect"), (["--connect", "localhost:1"], "--live")])
def test_run_live_without_display_or_connect_without_live_is_refused_before_any_work(tmp_path, extra, needle):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "r.mcap"
    res = subprocess.run([sys.executable, "-m", "drillstring.cli", "run", "academic-2", "--scenario", "rpm-ramp",
                          "--out", str(out), *extra], capture_output=True, text=True, env=env)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert not out.exists() and not (tmp_path / ".fmu-cache").exists()  # no FMU built, no log written
