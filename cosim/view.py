"""``drillstring view FILE.mcap``: a run in Rerun (rerun-sdk 0.41), replayed or live.

The recording (application id ``drillstring``) has one timeline, ``sim_time`` (a duration,
simulated seconds). What it holds (display units in brackets; the MCAP log stays SI):

``/well3d`` (3D view, x north, y east, z down [m])
    ``path`` the well path and ``wall`` rings at ``M`` x clearance (hole radius minus the pipe's
    contact radius) around it, static; ``string/centreline`` the displaced centreline
    ``xyz + M (u e1 + v e2)`` at each frame with the lateral displacement magnified by ``M``
    (:func:`drillstring.cosim.view_string.magnification`, stated in the view's title and by the
    label ``scale``); ``string/contacts`` the candidate nodes in wall contact, coloured by their
    normal force (inferno colormap from 0 to the run's largest force); ``string/beyond_wall``
    the nodes whose lateral displacement exceeds the clearance by more than 5 % (red; the reduced
    FMU has wall contact at its contact candidates only, and a span between two of them can
    bow through the wall: drawn, not hidden); ``string/orbits/<node>``
    the orbit of the bit and of the FMU's output nodes over a trailing window (``ORBIT_WINDOW``).
    The string is rebuilt at every mesh node from the logged modal coordinates (``/string/modal``)
    and the FMU's shapes (the ``profile.npz`` attachment, :mod:`drillstring.cosim.view_string`).
``/series/<panel>/<signal>``
    ``Scalars`` with ``SeriesLines`` (name, colour) at every logged sample, one panel per unit
    (:data:`PANELS`: speed [rpm], torque [kN m], WOB [kN], hook load [kN], bit lateral [mm],
    largest contact force [kN], SSI [-]); each panel's y range is the 0.5-99.5 % quantile range of
    its data (start-up spikes do not set the scale).
``/profiles/<name>`` (charts against MD [m])
    ``lateral`` [mm] (with the clearance), ``contact_force`` [kN per node], ``axial_force`` [kN,
    tension +] and ``torque`` [kN m] at every node (element) at each frame, over the static state
    in grey; without the shapes, the FMU's output nodes as points.
``/bit_orbit``
    the bit centre in its cross-section [mm] over the trailing window, in the clearance circle.
``/campbell``
    the predicted branches (``LineStrips2D`` in rpm and Hz, F/T/L coloured as the PNGs of
    :mod:`drillstring.report.campbell_report`), the excitation lines ``f = k Omega`` (k = 1..5),
    the operating speed at the time cursor and, when the surface speed varies over the run, the
    measured Campbell diagram: the spectrogram of the analysed signal against rotary speed.
``/spectrogram``
    the spectrogram [log10 PSD] of the most active lateral signal, time [s] against frequency [Hz].
``/events``
    ``TextLog`` of the run events.

Charts against MD, rpm or frequency are drawn with axes by :mod:`drillstring.cosim.view_charts`.
The blueprint (:func:`blueprint`) puts them in four tabs (:data:`TABS`), the 3D view and the main
series first.
"""
from __future__ import annotations

import math
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drillstring.model.units import RAD_PER_S_PER_RPM
from drillstring.cosim.mcap_read import RunLog, read_log
from drillstring.cosim.view_charts import Chart, colormap, robust_range
from drillstring.cosim.view_string import StringShape, centreline, load_shape, magnification, string_state

RPM_PER_RAD_S = 1.0 / RAD_PER_S_PER_RPM  # display factor: rpm per rad/s
#: Branch colours by type, the matplotlib names of :data:`drillstring.report.campbell_report.TYPE_COLOURS`.
TYPE_COLOURS_MPL = {"F": "tab:blue", "T": "tab:green", "L": "tab:orange"}
TYPE_NAMES = {"F": "F bending", "T": "T torsional", "L": "L axial"}
ORDERS = (1, 2, 3, 4, 5)
ORBIT_WINDOW = 2.0  # s
_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}

# panel: (title, [(topic, field, name, factor to the display unit, colour)])
PANELS = {
    "speed": ("rotary speed [rpm]", [("/surface", "omega_set", "set-point", RPM_PER_RAD_S, (200, 200, 200)),
                                     ("/surface", "omega", "surface", RPM_PER_RAD_S, (80, 140, 240)),
                                     ("/bit", "omega", "bit", RPM_PER_RAD_S, (250, 150, 40))]),
    "torque": ("torque [kN m]", [("/surface", "torque", "surface", 1e-3, (80, 140, 240)),
                                 ("/bit", "tob", "on bit (TOB)", 1e-3, (250, 150, 40)),
                                 ("/surface", "torque_motor", "motor", 1e-3, (110, 200, 110))]),
    "wob": ("weight on bit [kN]", [("/hook", "wob_set", "set-point", 1e-3, (200, 200, 200)),
                                   ("/bit", "wob", "WOB", 1e-3, (230, 80, 80))]),
    "hook": ("hook load [kN]", [("/hook", "hook_load", "hook load", 1e-3, (180, 120, 230))]),
    "lateral": ("bit lateral displacement [mm]", [("/bit", "lateral", "bit", 1e3, (60, 200, 200))]),
    "contact": ("largest wall contact force [kN]", [("/hook", "contact_force_max", "max", 1e-3, (240, 200, 60))]),
    "ssi": ("stick-slip index [-]", [("/bit", "ssi", "SSI", 1.0, (240, 110, 170))]),
}
PROFILES = {  # name: (view title, factor, colour, in-chart title)
    "lateral": ("lateral displacement [mm]", 1e3, (60, 200, 200), "mm; red: clearance, grey: static"),
    "contact_force": ("wall contact force [kN per node]", 1e-3, (240, 200, 60), "kN per node; grey: static"),
    "axial_force": ("axial force [kN]", 1e-3, (180, 120, 230), "kN, tension +; grey: static"),
    "torque": ("torque [kN m]", 1e-3, (250, 150, 40), "kN m; grey: static"),
}


class ViewError(ValueError):
    """A view that cannot be opened (no display, port in use): one line, exit code 2."""


def type_colours() -> dict[str, tuple[int, int, int]]:
    """RGB of :data:`TYPE_COLOURS_MPL` (the colours of the Campbell PNGs)."""
    from matplotlib.colors import to_rgb
    return {k: tuple(int(round(255 * c)) for c in to_rgb(v)) for k, v in TYPE_COLOURS_MPL.items()}


@dataclass
class Layout:
    """What the blueprint needs to know: the lateral magnification ``M``, the fixed ranges of the
    time-series panels (``series``) and the charts (``charts``: name -> :class:`Chart`)."""

    magnify: float | None = None
    eye: tuple | None = None
    waterfall: bool = False
    series: dict = field(default_factory=dict)
    charts: dict = field(default_factory=dict)
    panels: tuple = tuple(PANELS)


#: The tabs of the blueprint, in order: the first is open when the viewer starts.
TABS = ("overview", "time series", "profiles along MD", "Campbell and spectrum")
#: The time-series panels of the overview tab, beside the 3D view (the rest are in "time series").
OVERVIEW_PANELS = ("speed", "torque", "lateral")


def blueprint(layout: Layout | None = None, active_tab: str = TABS[0]):
    """The default Rerun blueprint of a run: four tabs (:data:`TABS`), each laid out for a
    1920 x 1080 screen, every panel large enough to read.

    * overview: the 3D string in the well (three fifths of the width) beside the rotary speed,
      torque and bit lateral displacement (:data:`OVERVIEW_PANELS`);
    * time series: every panel of :data:`PANELS` (one unit each) and the events, in a 2-column grid;
    * profiles along MD: lateral displacement, contact force, axial force, torque and the bit orbit;
    * Campbell and spectrum: the Campbell chart (with the measured one on a speed ramp) beside
      the spectrogram.

    ``active_tab``: the tab shown first (a name of :data:`TABS`).
    """
    import rerun.blueprint as rrb
    lo = layout or Layout()
    ch = lo.charts

    def chart_view(name, title, legend=False):
        c = ch.get(name)
        return rrb.Spatial2DView(origin=f"/{name}" if c is None else c.root, name=title,
                                 visual_bounds=None if c is None else c.bounds(legend),
                                 background=(20, 20, 24))

    def series_view(p):
        rng = lo.series.get(p)
        return rrb.TimeSeriesView(origin=f"/series/{p}", name=PANELS[p][0],
                                  axis_y=rrb.ScalarAxis(range=rng, zoom_lock=False) if rng else None,
                                  plot_legend=rrb.PlotLegend(rrb.Corner2D.LeftTop))

    m = f"lateral x {lo.magnify:g}" if lo.magnify else "lateral magnified"
    well = rrb.Spatial3DView(origin="/well3d", name=f"string in the well ({m}; wall at clearance x the same)",
                             background=(20, 20, 24), line_grid=rrb.LineGrid3D(visible=False),
                             eye_controls=None if lo.eye is None else rrb.EyeControls3D(
                                 position=lo.eye[0], look_target=lo.eye[1], eye_up=(0.0, 0.0, -1.0)))
    first = [p for p in OVERVIEW_PANELS if p in lo.panels]
    overview = rrb.Horizontal(well, rrb.Vertical(*(series_view(p) for p in first), name="main series"),
                              column_shares=[3, 2], name=TABS[0])
    series = rrb.Grid(*(series_view(p) for p in lo.panels), rrb.TextLogView(origin="/events", name="events"),
                      grid_columns=2, name=TABS[1])
    profiles = rrb.Grid(*(chart_view(f"profiles/{k}", f"{v[0]} vs MD [m]") for k, v in PROFILES.items()),
                        chart_view("bit_orbit", "bit orbit [mm] (trailing window)"), grid_columns=3, name=TABS[2])
    spectra = rrb.Horizontal(
        chart_view("campbell", "Campbell: frequency [Hz] vs rotary speed [rpm]" + (
            "; measured: spectrogram vs speed (grey)" if lo.waterfall else ""), legend=True),
        chart_view("spectrogram", "spectrogram: frequency [Hz] vs time [s]"),
        column_shares=[3, 2], name=TABS[3])
    # (rerun 0.41 finds a tab by name among views only: containers by index)
    return rrb.Blueprint(rrb.Tabs(overview, series, profiles, spectra, active_tab=TABS.index(active_tab)),
                         rrb.TimePanel(timeline="sim_time", play_state="following", state="collapsed"),
                         collapse_panels=True)


def eye_of(shape: StringShape) -> tuple:
    """Camera ``(position, target)``: the well seen from the side, normal to its main horizontal
    direction, a little from above (z down)."""
    c = 0.5 * (shape.xyz.min(axis=0) + shape.xyz.max(axis=0))
    d = shape.xyz[-1, :2] - shape.xyz[0, :2]
    h = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0])
    n = np.array([-h[1], h[0], 0.0])
    L = float(np.ptp(shape.xyz, axis=0).max())
    # 1.6 L away: the whole well fits the overview's 3D view (3/5 of a 1920 px screen) with a margin
    return tuple((c + 1.6 * L * n + np.array([0.0, 0.0, -0.4 * L])).tolist()), tuple(c.tolist())


def _frames(n: int, max_frames: int) -> np.ndarray:
    return np.arange(0, n, max(1, int(math.ceil(n / max_frames)))) if n else np.zeros(0, int)


# ----------------------------------------------------------------------------- static pieces

def log_well(rec, shape: StringShape, magnify: float) -> None:
    """The well path, the wall rings at ``magnify`` x clearance and the scale label (static)."""
    import rerun as rr
    ui = rr.Radius.ui_points
    rec.log("/well3d", rr.ViewCoordinates.FRD, static=True)  # x north, y east, z down
    rec.log("/well3d/path", rr.LineStrips3D([shape.xyz], colors=[(150, 150, 150)], radii=[ui(1.0)]), static=True)
    n = len(shape.md)
    idx = np.unique(np.linspace(0, n - 1, min(n, 120)).round().astype(int))
    a = np.linspace(0.0, 2.0 * np.pi, 33)
    rings = [shape.xyz[i] + magnify * shape.clearance[i] * (np.cos(a)[:, None] * shape.frames[i, 0]
                                                            + np.sin(a)[:, None] * shape.frames[i, 1]) for i in idx]
    rec.log("/well3d/wall", rr.LineStrips3D(rings, colors=[(110, 110, 130, 150)], radii=[ui(0.6)]), static=True)
    rec.log("/well3d/scale", rr.Points3D([shape.xyz[0]], labels=[f"lateral displacement x {magnify:g}"],
                                         colors=[(220, 220, 220)], radii=[ui(2.0)], show_labels=True), static=True)


def log_campbell(rec, campbell, chart: Chart, waterfall=None) -> None:
    """Branches coloured by type, the k Omega lines and (optional) the measured waterfall image."""
    import rerun as rr
    ui = rr.Radius.ui_points
    cols = type_colours()
    chart.log_axes(rec, legend=[(TYPE_NAMES[t], cols[t]) for t in ("F", "T", "L")]
                   + [("k x Omega, k = 1..5", (200, 200, 200))])
    rpm = np.asarray(campbell.speeds_rpm, float)
    for i, b in enumerate(campbell.branches):  # a /campbell message (.branch) or CampbellData (.index)
        name = getattr(b, "branch", getattr(b, "index", i))
        f = np.asarray(b.f_hz, float)
        types = [str(t)[:1] for t in b.type] if len(b.type) else ["F"] * len(f)
        inside = (rpm <= chart.x[1] + 1e-9) & (f <= chart.y[1])
        strips, colours, start = [], [], 0
        for k in range(1, len(f) + 1):  # split into runs of one type, inside the chart
            if k == len(f) or types[k] != types[start] or inside[k] != inside[start]:
                if inside[start]:
                    seg = slice(start, min(k + 1, len(f)) if k < len(f) and inside[k] else k)
                    strips.append(np.column_stack([rpm[seg], f[seg]]))
                    colours.append(cols.get(types[start], (200, 200, 200)))
                start = k
        if not strips:
            continue
        rec.log(f"{chart.plot}/branches/{name}", rr.LineStrips2D(strips, colors=colours, radii=[ui(1.6)],
                                                                     draw_order=20.0), static=True)
    x1, y1 = chart.x[1], chart.y[1]
    lines, ends = [], []
    for k in ORDERS:
        r_end = min(x1, 60.0 * y1 / k)
        lines.append([[0.0, 0.0], [r_end, k * r_end / 60.0]])
        ends.append([0.93 * r_end, 0.93 * k * r_end / 60.0])  # the label just inside the chart
    rec.log(f"{chart.plot}/orders", rr.LineStrips2D(lines, colors=[(200, 200, 200)], radii=[ui(0.7)],
                                                    draw_order=15.0), static=True)
    rec.log(f"{chart.plot}/orders/labels", rr.Points2D(ends, labels=[f"{k}x" for k in ORDERS], colors=[(200, 200, 200)],
                                                       radii=[ui(0.1)], show_labels=True), static=True)
    if waterfall is not None:  # the frequency rows inside the chart only (the image stays in the frame)
        x_edges, y_edges, values, lo, hi = waterfall
        df = (y_edges[-1] - y_edges[0]) / values.shape[0]
        lower = y_edges[0] + df * np.arange(values.shape[0])
        rows = np.flatnonzero((lower >= chart.y[0] - 1e-9 * df) & (lower + df <= chart.y[1] + 1e-9 * df))
        if rows.size:
            i0, i1 = int(rows[0]), int(rows[-1]) + 1
            log_image(rec, f"{chart.plot}/measured", x_edges, np.array([lower[i0], lower[i0] + df * (i1 - i0)]),
                      values[i0:i1], lo, hi, cmap="gray")


def log_image(rec, entity: str, x_edges, y_edges, values, lo, hi, cmap: str = "viridis") -> None:
    """``values`` (n_y, n_x), NaN transparent, as an image covering ``x_edges x y_edges`` in data
    units (the chart's transform does the rest)."""
    import rerun as rr
    rgb = colormap(np.nan_to_num(values, nan=lo), lo, hi, cmap)
    alpha = np.where(np.isfinite(values), 255, 0).astype(np.uint8)[..., None]
    img = np.concatenate([rgb, alpha], axis=-1)[::-1]  # row 0 = the highest y
    dx = (x_edges[-1] - x_edges[0]) / values.shape[1]
    dy = (y_edges[-1] - y_edges[0]) / values.shape[0]
    rec.log(entity, rr.Transform3D(translation=[x_edges[0], y_edges[-1], 0.0], scale=[dx, -dy, 1.0]), static=True)
    rec.log(f"{entity}/image", rr.Image(np.ascontiguousarray(img), draw_order=5.0), static=True)


def spectrogram_of(t, x, fmax: float, seg_seconds: float = 4.0):
    """``(f [Hz], t_mid [s], log10 PSD (n_f, n_t))`` of ``x(t)`` up to ``fmax``: Hann segments of
    about ``seg_seconds`` (at most an eighth of the record) with 7/8 overlap (resolution about
    ``1/seg_seconds`` Hz), linear detrend."""
    import scipy.signal as sps
    t, x = np.asarray(t, float), np.asarray(x, float)
    seg_seconds = min(seg_seconds, (t[-1] - t[0]) / 8.0)
    fs = 1.0 / float(np.median(np.diff(t)))
    step = max(1, int(fs // max(4.0 * fmax, 1e-9)))  # block means: anti-alias, then decimate
    if step > 1:
        m = len(x) // step
        x, t, fs = x[:m * step].reshape(m, step).mean(1), t[:m * step].reshape(m, step).mean(1), fs / step
    n = min(len(x), max(16, 2 ** int(round(np.log2(max(seg_seconds * fs, 16))))))
    f, ts, S = sps.spectrogram(x, fs=fs, window="hann", nperseg=n, noverlap=(7 * n) // 8,
                               detrend="linear", scaling="density")
    keep = f <= fmax
    return f[keep], ts + t[0], np.log10(S[keep] + 1e-300)


def log_spectrogram(rec, f, ts, S, label: str) -> Chart:
    """The spectrogram chart (time [s] x frequency [Hz], log10 PSD over five decades), static."""
    df, dt = f[1] - f[0], ts[1] - ts[0]
    # the y range holds the whole first bin (centred on f[0] = 0 Hz): the image stays inside the frame
    ch = Chart("/spectrogram", (float(ts[0] - dt / 2), float(ts[-1] + dt / 2)), (float(f[0] - df / 2), float(f[-1] + df / 2)),
               "time [s]", f"Hz; {label}, log10 PSD (5 decades)", box=(1.3, 1.0))
    ch.log_axes(rec)
    log_image(rec, f"{ch.plot}/psd", np.array([ts[0] - dt / 2, ts[-1] + dt / 2]),
              np.array([f[0] - df / 2, f[-1] + df / 2]), S, *_db_range(S))
    return ch


def _db_range(S: np.ndarray) -> tuple[float, float]:
    hi = float(np.nanquantile(S, 0.995))
    return hi - 5.0, hi  # five decades


def waterfall(f, ts, S, t_rpm, rpm, x_range, n_bins: int = 90):
    """The spectrogram against rotary speed: each column at the surface speed of its mid time,
    averaged into ``n_bins`` speed bins (empty bins NaN)."""
    r = np.interp(ts, t_rpm, rpm)
    edges = np.linspace(x_range[0], x_range[1], n_bins + 1)
    out = np.full((len(f), n_bins), np.nan)
    k = np.clip(np.searchsorted(edges, r) - 1, 0, n_bins - 1)
    for j in np.unique(k):
        out[:, j] = S[:, k == j].mean(axis=1)
    have = np.flatnonzero(np.isfinite(out[0]))
    if len(have) > 1:  # bins the ramp crossed between two columns: interpolated along the speed
        gap = np.arange(have[0], have[-1] + 1)
        out[:, gap] = np.array([np.interp(gap, have, row[have]) for row in out])
    return edges, np.concatenate([f - 0.5 * (f[1] - f[0]), [f[-1] + 0.5 * (f[1] - f[0])]]), out


# ----------------------------------------------------------------------------- per frame

#: A node is drawn as beyond the wall (``/well3d/string/beyond_wall``) where its lateral
#: displacement exceeds this multiple of the clearance (a contact node on its stop is a
#: fraction of a per cent past it: the penalty law's penetration).
BEYOND_WALL = 1.05


def log_frame(rec, shape: StringShape, magnify: float, state, trail_q: np.ndarray, f_scale: float,
              charts: dict) -> None:
    """One frame of the string (at the time already set on ``rec``): centreline, contacts, orbits
    (``trail_q`` (k, n): the modal coordinates over the trailing window, last row now) and profiles."""
    import rerun as rr
    ui = rr.Radius.ui_points
    c = centreline(shape, state.uv, magnify)
    every = max(1, len(c) // 600)  # the drawn line: at most ~600 points
    rec.log("/well3d/string/centreline", rr.LineStrips3D([c[np.unique(np.r_[np.arange(0, len(c), every), len(c) - 1])]], colors=[(250, 150, 40)], radii=[ui(2.5)]))
    # nodes beyond the wall: the reduced FMU has wall contact at its contact candidates only
    # (drillstring.fmu.reduce.select_candidates), a span between two of them can bow through it
    out = np.flatnonzero(state.lateral > BEYOND_WALL * shape.clearance)
    rec.log("/well3d/string/beyond_wall", rr.Points3D(c[out].reshape(-1, 3), colors=[(235, 40, 40)],
                                                      radii=[ui(3.5)]))
    on = np.flatnonzero(state.contact_force > 0.0)
    rec.log("/well3d/string/contacts", rr.Points3D(c[on], colors=colormap(state.contact_force[on], 0.0, f_scale,
                                                                          "inferno") if len(on) else None,
                                                   radii=[ui(3.5)]))
    nodes = orbit_nodes(shape)
    uv_trail = np.einsum("nkm,tm->tnk", shape.shapes_uv[nodes], trail_q) + shape.delta_uv[nodes][None]
    for j, (name, i) in enumerate(nodes_named(shape).items()):
        p = shape.xyz[i] + magnify * (uv_trail[:, j, :1] * shape.frames[i, 0] + uv_trail[:, j, 1:2] * shape.frames[i, 1])
        rec.log(f"/well3d/string/orbits/{name}", rr.LineStrips3D([p], colors=[(90, 220, 120)], radii=[ui(1.2)]))
    bit = uv_trail[:, -1, :] * 1e3
    cb = charts.get("bit_orbit")
    if cb is not None:
        rec.log(f"{cb.plot}/trail", rr.LineStrips2D([bit], colors=[(90, 220, 120)], radii=[ui(1.2)], draw_order=20.0))
        rec.log(f"{cb.plot}/now", rr.Points2D(bit[-1:], colors=[(250, 150, 40)], radii=[ui(5.0)], draw_order=30.0))
    md, md_el = shape.md, shape.md_el
    vals = {"lateral": (md, state.lateral), "contact_force": (md, state.contact_force),
            "axial_force": (md_el, state.axial_force), "torque": (md_el, state.torque)}
    for k, (x, y) in vals.items():
        ch = charts.get(f"profiles/{k}")
        if ch is not None:
            rec.log(f"{ch.plot}/now", rr.LineStrips2D([np.column_stack([x, y * PROFILES[k][1]])],
                                                      colors=[PROFILES[k][2]], radii=[ui(1.3)], draw_order=20.0))


def nodes_named(shape: StringShape) -> dict[str, int]:
    """The nodes whose orbits are drawn: the bit (last node) and the FMU's output nodes, by MD."""
    out = {f"md_{shape.md[i]:.0f}m": int(i) for i in shape.out_nodes if i != len(shape.md) - 1}
    out["bit"] = len(shape.md) - 1
    return out


def orbit_nodes(shape: StringShape) -> np.ndarray:
    return np.array(list(nodes_named(shape).values()), int)


def log_static_profiles(rec, shape: StringShape, charts: dict) -> None:
    """Static-state profiles (grey) and the clearance (lateral chart), static."""
    import rerun as rr
    ui = rr.Radius.ui_points
    st = string_state(shape, np.zeros(shape.n_modes), np.zeros(shape.n_modes))
    vals = {"lateral": (shape.md, st.lateral), "contact_force": (shape.md, st.contact_force),
            "axial_force": (shape.md_el, st.axial_force), "torque": (shape.md_el, st.torque)}
    for k, (x, y) in vals.items():
        ch = charts[f"profiles/{k}"]
        ch.log_axes(rec)
        rec.log(f"{ch.plot}/static", rr.LineStrips2D([np.column_stack([x, y * PROFILES[k][1]])],
                                                     colors=[(120, 120, 120)], radii=[ui(1.0)],
                                                     draw_order=10.0), static=True)
    ch = charts["profiles/lateral"]
    rec.log(f"{ch.plot}/clearance", rr.LineStrips2D([np.column_stack([shape.md, shape.clearance * 1e3])],
                                                    colors=[(200, 80, 80)], radii=[ui(1.0)], draw_order=12.0),
            static=True)
    cb = charts["bit_orbit"]
    cb.log_axes(rec)
    a = np.linspace(0.0, 2.0 * np.pi, 97)
    j = shape.clearance[-1] * 1e3
    rec.log(f"{cb.plot}/clearance", rr.LineStrips2D([np.column_stack([j * np.cos(a), j * np.sin(a)])],
                                                    colors=[(200, 80, 80)], radii=[ui(1.0)], draw_order=12.0),
            static=True)


def shape_charts(shape: StringShape, ranges: dict) -> dict:
    """Charts of the profiles and the bit orbit; ``ranges[name]`` the y range in display units."""
    md0, md1 = float(shape.md[0]), float(shape.md[-1])
    out = {f"profiles/{k}": Chart(f"/profiles/{k}", (md0, md1), ranges[k], "MD [m]", v[3], box=(1.4, 1.0),
                                  ticks=(3, 4)) for k, v in PROFILES.items()}
    j = 1.15e3 * float(shape.clearance[-1] or 1e-3)
    out["bit_orbit"] = Chart("/bit_orbit", (-j, j), (-j, j), "x: high side [mm]", "", box=(1.0, 1.0), ticks=(3, 3))
    return out


# ----------------------------------------------------------------------------- replay

def log_run(rec, log: RunLog, max_frames: int = 400) -> Layout:
    """Log a decoded run into the Rerun recording stream ``rec``; returns its :class:`Layout`."""
    import rerun as rr
    lo = Layout()
    panels = []
    for p, (title, items) in PANELS.items():
        vals = []
        for topic, fld, name, fac, col in items:
            s = log.series[topic]
            if not len(s["sim_time"]) or (fld in ("torque_motor",) and not np.any(s[fld])):
                continue
            ent = f"/series/{p}/{fld if topic != '/bit' or p != 'speed' else 'bit'}"
            rec.log(ent, rr.SeriesLines(names=name, colors=[col], widths=[1.5]), static=True)
            rec.send_columns(ent, indexes=[rr.TimeColumn("sim_time", duration=s["sim_time"])],
                             columns=rr.Scalars.columns(scalars=s[fld] * fac))
            t = s["sim_time"]
            t_skip = t[0] + min(1.0, 0.05 * (t[-1] - t[0]))  # start-up transient
            vals.append((s[fld] * fac)[t >= t_skip])
        if vals:
            panels.append(p)
            lo.series[p] = robust_range(np.concatenate(vals), floor=0.0 if p in ("speed", "contact", "lateral")
                                        else None)
    lo.panels = tuple(panels)
    shape = load_shape(log.attachments["profile.npz"]) if "profile.npz" in log.attachments else None
    if shape is not None and len(log.modal_time) and log.modal["q"].shape[1] != shape.n_modes:
        shape = None
    surf = log.series["/surface"]
    if shape is not None and len(log.modal_time):
        lo.magnify, lo.eye = magnification(shape), eye_of(shape)
        log_well(rec, shape, lo.magnify)
        q, qd, tq = log.modal["q"], log.modal["qd"], log.modal_time
        ks = _frames(len(tq), max_frames)
        states = [string_state(shape, q[k], qd[k]) for k in ks]
        rng = {k: robust_range(np.concatenate([getattr(s, k) for s in states]) * PROFILES[k][1],
                               floor=0.0 if k in ("lateral", "contact_force", "axial_force") else None)
               for k in PROFILES}
        rng["lateral"] = (0.0, max(rng["lateral"][1], 1.1e3 * float(shape.clearance.max())))
        lo.charts.update(shape_charts(shape, rng))
        log_static_profiles(rec, shape, lo.charts)
        f_scale = max(float(np.quantile(np.concatenate([s.contact_force for s in states]), 0.995)), 1.0)
        n_win = max(2, int(round(ORBIT_WINDOW / max(float(np.median(np.diff(tq))) if len(tq) > 1 else 1.0, 1e-9))))
        for k, st in zip(ks, states):
            rec.set_time("sim_time", duration=float(tq[k]))
            log_frame(rec, shape, lo.magnify, st, q[max(0, k - n_win):k + 1], f_scale, lo.charts)
    elif log.nodes is not None and len(log.profile_time):  # the FMU's output nodes only
        md = np.asarray(log.nodes.md, float)
        names = ("lateral", "contact_force", "axial_force", "torque")
        for k in names:
            ch = Chart(f"/profiles/{k}", (float(md.min()), float(md.max()) if md.max() > md.min() else md.min() + 1),
                       robust_range(log.profiles[k] * PROFILES[k][1]), "MD [m]", PROFILES[k][0])
            lo.charts[f"profiles/{k}"] = ch
            ch.log_axes(rec)
        for k in _frames(len(log.profile_time), max_frames):
            rec.set_time("sim_time", duration=float(log.profile_time[k]))
            for name in names:
                ch = lo.charts[f"profiles/{name}"]
                rec.log(f"{ch.plot}/now", rr.Points2D(np.column_stack([md, log.profiles[name][k] * PROFILES[name][1]]),
                                                      colors=[PROFILES[name][2]], radii=[rr.Radius.ui_points(4.0)]))
    sig = _spectral_signal(log)
    c = log.campbell if log.campbell is not None and len(log.campbell.speeds_rpm) else None
    fmax = 10.0
    if c is not None:
        fmax = 1.15 * max((max(b.f_hz) for b in c.branches if len(b.f_hz)), default=1.0)
    spec = None
    if sig is not None:
        t, x, label = sig
        f, ts, S = spectrogram_of(t, x, fmax)
        if S.size and len(ts) > 1:
            spec = (f, ts, S, label)
            lo.charts["spectrogram"] = log_spectrogram(rec, f, ts, S, label)
    if c is not None:
        rpm_run = surf["omega"] * RPM_PER_RAD_S if len(surf["sim_time"]) else np.zeros(1)
        x1 = float(min(np.asarray(c.speeds_rpm)[-1], max(1.5 * float(np.max(rpm_run)), 10.0)))
        ch = Chart("/campbell", (0.0, x1), (0.0, fmax), "rotary speed [rpm]", "", box=(1.3, 1.0))
        lo.charts["campbell"] = ch
        wf = None
        if spec is not None and wf_wanted(surf):
            f, ts, S, _ = spec
            wf = (*waterfall(f, ts, S, surf["sim_time"], rpm_run, (0.0, x1)), *_db_range(S))
        log_campbell(rec, c, ch, wf)
        lo.waterfall = wf is not None
        for k in _frames(len(surf["sim_time"]), max_frames):
            r = float(rpm_run[k])
            rec.set_time("sim_time", duration=float(surf["sim_time"][k]))
            rec.log(f"{ch.plot}/operating_speed", rr.LineStrips2D(
                [[[r, 0.0], [r, fmax]]], colors=[(255, 255, 255)], radii=[rr.Radius.ui_points(1.5)], draw_order=30.0))
            rec.log(f"{ch.plot}/operating_speed/label", rr.Points2D(
                [[r, 0.05 * fmax]], labels=[f"{r:.0f} rpm"], colors=[(255, 255, 255)], radii=[rr.Radius.ui_points(3.0)],
                show_labels=True, draw_order=31.0))
    for e in log.events:
        rec.set_time("sim_time", duration=float(e.sim_time))
        rec.log("/events", rr.TextLog(f"[{e.kind}] {e.message}", level=_LEVELS.get(e.level, "INFO")))
    return lo


def wf_wanted(surf) -> bool:
    """A measured Campbell diagram is drawn when the surface speed varies by more than 20 %."""
    w = np.asarray(surf["omega"], float)
    return len(w) > 1 and float(np.ptp(w)) > 0.2 * max(float(np.max(np.abs(w))), 1e-9)


def _spectral_signal(log: RunLog):
    """``(t, x, label)``: the lateral signal with the largest spread after the first tenth of the
    run (profile nodes, else the bit), or the bit speed."""
    cands = []
    tp = log.profile_time
    if len(tp) > 64 and log.nodes is not None:
        lat = log.profiles["lateral"]
        for j, md in enumerate(np.asarray(log.nodes.md, float)):
            cands.append((tp, lat[:, j], f"lateral at MD {md:.0f} m"))
    b = log.series["/bit"]
    if len(b["sim_time"]) > 64:
        cands.append((b["sim_time"], b["lateral"], "bit lateral"))
    cands = [c for c in cands if np.ptp(c[1]) > 0]
    if not cands and len(b["sim_time"]) > 64 and np.ptp(b["omega"]) > 0:
        return b["sim_time"], b["omega"], "bit speed"
    if not cands:
        return None

    def spread(c):
        t, x, _ = c
        keep = t >= t[0] + 0.1 * (t[-1] - t[0])
        return float(np.std(x[keep]))
    return max(cands, key=spread)


# ----------------------------------------------------------------------------- viewer plumbing

def has_display() -> bool:
    """True when a native viewer window can open (an X11 or Wayland display on Linux)."""
    if os.name == "nt" or os.uname().sysname == "Darwin":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_port(port: int, what: str = "--port") -> None:
    """Raise :class:`ViewError` when TCP ``port`` on this machine is not free to listen on."""
    if not 0 < int(port) < 65536:
        raise ViewError(f"{what}: got {port}; expected a TCP port 1..65535")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", int(port)))
        except OSError as exc:
            raise ViewError(f"{what}: port {port} is in use ({exc.strerror}); expected a free port, "
                            f"choose another with {what}") from None


def open_stream(rec, bp, *, save=None, web: bool = False, port: int = 9876, web_port: int = 9090,
                connect: str | None = None) -> None:
    """Connect ``rec`` to its sink: a ``.rrd`` file, a served web viewer, a running viewer at
    ``connect`` (a ``rerun+http://HOST:PORT/proxy`` URL or ``HOST:PORT``) or a spawned viewer."""
    import rerun as rr
    if save is not None:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(save), default_blueprint=bp)
    elif connect:
        url = connect if "://" in connect else f"rerun+http://{connect}/proxy"
        rec.connect_grpc(url, default_blueprint=bp)
    elif web:
        check_port(port)
        check_port(web_port, "--web-port")
        url = rec.serve_grpc(grpc_port=port, default_blueprint=bp)
        rr.serve_web_viewer(web_port=web_port, open_browser=has_display(), connect_to=url)
    else:
        if not has_display():
            raise ViewError("view: no display (DISPLAY is not set); expected one for the native viewer: use "
                            "--save FILE.rrd (open it where there is a display) or --web")
        check_port(port)
        rec.spawn(port=port, default_blueprint=bp)


def view(path, save=None, web: bool = False, max_frames: int = 400, port: int = 9876, web_port: int = 9090):
    """Open a run log in Rerun: save to ``.rrd``, serve the web viewer, or spawn the viewer.

    The blueprint is sent after the data (it needs the panel ranges and the magnification the data
    give). Raises :class:`ViewError` without a display for the native viewer or with a busy port.
    Returns the ``rerun.RecordingStream``.
    """
    import rerun as rr
    if save is None and not web and not has_display():
        raise ViewError("view: no display (DISPLAY is not set); expected one for the native viewer: use "
                        "--save FILE.rrd (open it where there is a display) or --web")
    log = read_log(path)
    rec = rr.RecordingStream("drillstring", recording_id=Path(path).stem)
    open_stream(rec, None, save=save, web=web, port=port, web_port=web_port)
    layout = log_run(rec, log, max_frames)
    rec.send_blueprint(blueprint(layout))
    rec.flush()
    if save is not None:
        rec.disconnect()  # writes the .rrd footer
    return rec
