"""Plots of the sweeps, as PNG and logged to a Rerun ``.rrd``.

* :func:`plot_stick_slip_map`: SSI over rpm x WOB (filled), contours at SSI 0.5 and 1, whirl points
  marked, failed points crossed out, the Campbell critical speeds at the case depth as vertical
  lines: the operating window.
* :func:`plot_critical_depth`: the critical speeds of each order against bit depth (depth down):
  the rpm to avoid as the well deepens.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

TYPE_COLOURS = {"F": "tab:blue", "T": "tab:green", "L": "tab:orange"}
_RGB = {"F": (31, 119, 180), "T": (44, 160, 44), "L": (255, 127, 14)}
ORDER_MARKERS = "o^sDv<>p"
SSI_TOP = 2.0  # top of the map's colour scale (full stick-slip is SSI >~ 1)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _first(ds, keep: tuple[str, ...]):
    """``ds`` at the first value of every grid dim not in ``keep`` (and a note saying so)."""
    sel = {d: 0 for d in ds["status"].dims if d not in keep}
    note = ", ".join(f"{d} = {float(ds[d][0]):g} {ds[d].attrs.get('units', '')}".strip() for d in sel)
    return ds.isel(sel), note


def plot_stick_slip_map(ds, out: Path) -> Path:
    """The stick-slip map of a transient sweep dataset (dims ``rpm`` and ``wob``) to ``out`` (PNG)."""
    plt = _plt()
    if not {"rpm", "wob"} <= set(ds.dims):
        raise ValueError(f"stick-slip map: got dims {tuple(ds.dims)}; expected rpm and wob among the grid keys")
    d, note = _first(ds, ("rpm", "wob"))
    d = d.transpose("wob", "rpm")
    rpm, wob = d["rpm"].values, d["wob"].values / 1e3
    ssi = d["ssi"].values
    fig, ax = plt.subplots(figsize=(8, 6))
    if rpm.size > 1 and wob.size > 1:
        mesh = ax.pcolormesh(rpm, wob, ssi, shading="nearest", cmap="viridis", vmin=0, vmax=SSI_TOP)
        if np.isfinite(ssi).sum() >= 4:
            cs = ax.contour(rpm, wob, np.nan_to_num(ssi, nan=-1.0), levels=[0.5, 1.0], colors=["w", "r"],
                            linewidths=[1.2, 2.0])
            ax.clabel(cs, fmt={0.5: "SSI 0.5", 1.0: "SSI 1"}, fontsize=8)
    else:
        mesh = ax.scatter(*np.meshgrid(rpm, wob), c=ssi, cmap="viridis", vmin=0, vmax=SSI_TOP, s=80)
    fig.colorbar(mesh, ax=ax, label=f"stick-slip index SSI [-] (saturated at {SSI_TOP:g})", extend="max")
    R, W = np.meshgrid(rpm, wob)
    wh = d["whirl"].values == 1
    ax.scatter(R[wh], W[wh], marker="o", s=70, facecolors="none", edgecolors="m", linewidths=1.5,
               label="whirl (bit lateral > threshold)")
    fail = d["status"].values == 2
    ax.scatter(R[fail], W[fail], marker="x", s=60, color="k", label="failed point")
    camp = json.loads(ds.attrs.get("campbell", "{}") or "{}")
    shown = set()
    for c in camp.get("critical", []):
        if rpm.min() - 1e-9 <= c["rpm"] <= rpm.max() + 1e-9:
            lab = f"critical speed, order {c['order']} ({c['type']})"
            ax.axvline(c["rpm"], color=TYPE_COLOURS.get(c["type"], "k"), ls="--" if c["order"] == 1 else ":",
                       lw=1.2, label=None if lab in shown else lab)
            shown.add(lab)
    ax.set(xlabel="rotary speed set-point [rpm]", ylabel="WOB set-point [kN]",
           title=f"Stick-slip map: {ds.attrs.get('case', '')}, {ds.attrs.get('scenario', '')}"
                 f"{', ' + note if note else ''}")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return Path(out)


def plot_critical_depth(ds, out: Path) -> Path:
    """Critical speeds against bit depth of a Campbell sweep dataset to ``out`` (PNG)."""
    plt = _plt()
    d, note = _first(ds, ("bit_depth",))
    fig, ax = plt.subplots(figsize=(8, 6))
    depth = d["bit_depth"].values
    codes = {int(k): v for k, v in json.loads(ds.attrs.get("critical_type_codes", "{}")).items()}
    seen = set()
    for j, k in enumerate(d["order"].values):
        mk = ORDER_MARKERS[j % len(ORDER_MARKERS)]
        rpm = d["critical_rpm"].values[:, j, :]
        typ = d["critical_type"].values[:, j, :]
        br = d["critical_branch"].values[:, j, :]
        for b in np.unique(br[np.isfinite(br)]):  # a thin line along each branch's crossings
            pts = [(rpm[i][br[i] == b].min(), depth[i]) for i in range(depth.size) if (br[i] == b).any()]
            if len(pts) > 1:
                ax.plot(*np.array(pts).T, "-", color="0.75", lw=0.7, zorder=1)
        for code, t in codes.items():
            sel = typ == code
            if sel.any():
                lab = f"order {k}, ({t})"
                ax.scatter(rpm[sel], np.broadcast_to(depth[:, None], rpm.shape)[sel], marker=mk, s=28,
                           color=TYPE_COLOURS[t], label=None if lab in seen else lab, zorder=2)
                seen.add(lab)
    fail = d["status"].values == 2
    for z in depth[fail]:
        ax.axhline(z, color="k", ls=":", lw=0.8)
    ax.invert_yaxis()
    ax.set(xlabel="critical rotary speed [rpm] (avoid)", ylabel="bit depth MD [m]",
           title=f"Critical speeds along the drilled depth: {ds.attrs.get('case', '')}{', ' + note if note else ''}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return Path(out)


def log_rrd(path: Path, images: dict[str, Path], ds=None, kind: str = "sweep") -> Path:
    """Write the PNGs (entity ``/plots/<name>``) and the data to a Rerun recording at ``path``:
    the SSI map as a tensor (``/sweep/ssi``, dims wob x rpm) for a transient sweep, the critical
    speeds as 2-D points (rpm, -depth) coloured by type (``/campbell_sweep/critical``)."""
    import rerun as rr
    rec = rr.RecordingStream(f"drillstring-{kind}", recording_id=Path(path).stem)
    rec.save(str(path))
    for name, png in images.items():
        rec.log(f"/plots/{name}", rr.EncodedImage(path=str(png)), static=True)
    if ds is not None and kind == "sweep" and {"rpm", "wob"} <= set(ds.dims):
        d, _ = _first(ds, ("rpm", "wob"))
        d = d.transpose("wob", "rpm")
        rec.log("/sweep/ssi", rr.Tensor(d["ssi"].values.astype(np.float32), dim_names=["wob", "rpm"]), static=True)
        rec.log("/sweep/axes", rr.TextDocument(
            f"rpm [rpm]: {np.round(d['rpm'].values, 3).tolist()}\nwob [N]: {np.round(d['wob'].values, 1).tolist()}"),
            static=True)
    if ds is not None and kind == "campbell_sweep":
        d, _ = _first(ds, ("bit_depth",))
        codes = {int(k): v for k, v in json.loads(ds.attrs.get("critical_type_codes", "{}")).items()}
        rpm = d["critical_rpm"].values
        typ = d["critical_type"].values
        depth = np.broadcast_to(d["bit_depth"].values[:, None, None], rpm.shape)
        ok = np.isfinite(rpm)
        cols = [_RGB[codes[int(t)]] for t in typ[ok]]
        rec.log("/campbell_sweep/critical", rr.Points2D(np.column_stack([rpm[ok], -depth[ok]]), colors=cols,
                                                        radii=2.0), static=True)
    rec.flush()
    rec.disconnect()
    return Path(path)
