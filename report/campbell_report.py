"""``drillstring campbell``: Campbell diagram of a case to JSON, CSV and PNG (keys in docs/campbell.md).

``campbell.json`` (rpm for speeds, Hz for f and alpha, eigenvalue ``2 pi (alpha + j f)``):
case, static_rpm, speeds_rpm, orders; modes: list of tracked branches, each with branch, f_hz,
alpha, S_F, S_T, S_L, type ('F'/'T'/'L'), whirl ('forward'/'backward'/'none'), whirl_index,
nco (per speed); critical_speeds: list of {branch, order, rpm, f_hz, type}; unstable_ranges:
list of {branch, from_rpm, to_rpm}; reduction: basis size and frequencies, c_eta, fluid means,
contact nodes, dofs; tracking: refinement settings and inserted speeds; full_order (if asked):
per speed f_full, f_reduced, rel_error, alpha_full, alpha_reduced, mac.
"""
from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from drillstring.model.campbell import CampbellResult, campbell
from drillstring.model.case import Case
from drillstring.model.case_load import load_case
from drillstring.model.linearize import LinearModel
from drillstring.model.mesh import by_node
from drillstring.model.pipeline import case_linear_model
from drillstring.model.tracking import TrackSettings
from drillstring.model.units import RAD_PER_S_PER_RPM

#: Default speed grids (start, stop, count) [rpm] and basis sizes: the paper's ranges (§4: the
#: academic tube up to 3000 rpm with 8 modes; §5: the 3D well with 10 modes).
DEFAULTS = {"academic": ((0.0, 3000.0, 121), 8), "": ((0.0, 400.0, 201), 10)}
TYPE_COLOURS = {"F": "tab:blue", "T": "tab:green", "L": "tab:orange"}


def default_settings(case: Case):
    """(speeds_rpm, n_modes) for a case without explicit settings."""
    key = "academic" if case.name.startswith("academic") else ""
    (a, b, n), modes = DEFAULTS[key]
    return np.linspace(a, b, n), modes


def result_to_dict(case: Case, lm: LinearModel, r: CampbellResult, settings: TrackSettings) -> dict:
    """The documented ``campbell.json`` content."""
    whirl = r.whirl
    modes = [
        {"branch": b, "f_hz": r.f_hz[b].tolist(), "alpha": r.alpha[b].tolist(), "S_F": r.S[b, :, 0].tolist(),
         "S_T": r.S[b, :, 1].tolist(), "S_L": r.S[b, :, 2].tolist(), "type": r.type[b].tolist(),
         "whirl": whirl[b].tolist(), "whirl_index": r.whirl_index[b].tolist(), "nco": r.nco[b].tolist()}
        for b in range(r.f_hz.shape[0])
    ]
    st = lm.static
    n_contact = int(np.count_nonzero(st.in_contact & lm.mesh.can_contact)) if st is not None else 0
    fm = lm.fluid_mean
    return {
        "case": case.name,
        "static_rpm": lm.Omega0 / RAD_PER_S_PER_RPM,
        "speeds_rpm": r.speeds_rpm.tolist(),
        "orders": list(r.orders),
        "modes": modes,
        "critical_speeds": [asdict(c) for c in r.critical_speeds],
        "unstable_ranges": [asdict(u) for u in r.unstable_ranges],
        "reduction": {
            "n_modes": r.basis.n, "n_branches": int(r.f_hz.shape[0]), "n_free_dofs": lm.n,
            "basis_f_hz": (r.basis.omega / (2 * np.pi)).tolist(), "basis_shift": r.basis.sigma,
            "c_eta": r.reduced.c_eta.tolist(),
            "fluid_mean": None if fm is None else {"rho_f": fm.rho_f, "eta": fm.eta, "R_fi": fm.R_fi, "R_fe": fm.R_fe,
                                                    "m_a": fm.m_a},
            "contact_nodes": n_contact,
            "K_b": "tangent of the radial stop normal force at the static contact nodes",
        },
        "tracking": {**asdict(settings), "refined_rpm": r.refined_rpm.tolist(), "ambiguous_rpm": r.ambiguous_rpm.tolist()},
        "full_order": [
            {"rpm": c.rpm, "f_full": c.f_full.tolist(), "f_reduced": c.f_reduced.tolist(), "rel_error": c.rel_error.tolist(),
             "alpha_full": c.alpha_full.tolist(), "alpha_reduced": c.alpha_reduced.tolist(), "mac": c.mac.tolist()}
            for c in r.full_order
        ],
    }


def write_csv(r: CampbellResult, path: Path) -> Path:
    """One row per (branch, speed)."""
    whirl = r.whirl
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["branch", "rpm", "f_hz", "alpha", "S_F", "S_T", "S_L", "type", "whirl"])
        for b in range(r.f_hz.shape[0]):
            for k, rpm in enumerate(r.speeds_rpm):
                w.writerow([b, f"{rpm:.6g}", f"{r.f_hz[b, k]:.9g}", f"{r.alpha[b, k]:.6g}",
                            *(f"{x:.6f}" for x in r.S[b, k]), r.type[b, k], whirl[b, k]])
    return path


def plot_campbell(r: CampbellResult, out: Path, title: str = "") -> list[Path]:
    """Campbell diagram (Figs. 7, 15) and alpha against speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rpm = r.speeds_rpm
    paths = []
    fig, ax = plt.subplots(figsize=(8, 6))
    for b in range(r.f_hz.shape[0]):
        ax.plot(rpm, r.f_hz[b], "-", color="0.6", lw=0.8, zorder=1)
        for t, col in TYPE_COLOURS.items():
            sel = r.type[b] == t
            ax.scatter(rpm[sel], r.f_hz[b, sel], s=6, color=col, zorder=2, label=f"({t})" if b == 0 else None)
        uns = r.alpha[b] > 0
        ax.scatter(rpm[uns], r.f_hz[b, uns], s=18, marker="x", color="red", zorder=3,
                   label="unstable (alpha > 0)" if b == 0 else None)
    fmax = np.nanmax(r.f_hz) * 1.05
    for k in r.orders:
        ax.plot(rpm, k * rpm / 60, "k--", lw=1, label=f"f = {k} rpm / 60")
    for c in r.critical_speeds:
        ax.plot(c.rpm, c.f_hz, "o", mfc="none", mec="k", ms=6)
    handles, labels = ax.get_legend_handles_labels()
    for t, col in TYPE_COLOURS.items():  # make sure all types appear in the legend
        if f"({t})" not in labels:
            handles.append(plt.Line2D([], [], ls="", marker="o", color=col))
            labels.append(f"({t})")
    ax.legend(handles, labels, loc="upper left", fontsize=8)
    ax.set(xlabel="rotary speed [rpm]", ylabel="frequency f [Hz]", ylim=(0, fmax), xlim=(rpm[0], rpm[-1]),
           title=f"Campbell diagram {title}".strip())
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "campbell.png"))

    fig, ax = plt.subplots(figsize=(8, 5))
    for b in range(r.alpha.shape[0]):
        ax.plot(rpm, r.alpha[b], "-", color=TYPE_COLOURS[str(r.type[b, -1])], lw=1)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="rotary speed [rpm]", ylabel="alpha [Hz] (Re r / 2 pi; > 0 unstable)",
           title=f"Real part of the eigenvalues {title}".strip())
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "campbell_alpha.png"))
    return paths


def plot_modes(lm: LinearModel, r: CampbellResult, rpm: float, out: Path, n_show: int = 6) -> Path:
    """Mode shapes (t = 0) and lateral orbits along MD at the speed nearest ``rpm`` (Figs. 8, 16)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = int(np.argmin(np.abs(r.speeds_rpm - rpm)))
    mesh = lm.mesh
    n_show = min(n_show, r.f_hz.shape[0])
    cols = min(3, n_show)
    rows = int(np.ceil(n_show / cols))
    fig = plt.figure(figsize=(5 * cols, 4 * rows))
    t = np.linspace(0, 2 * np.pi, 40)
    order = np.argsort(r.f_hz[:, k])
    for i, b in enumerate(order[:n_show]):
        X = np.zeros(mesh.n_dofs, complex)
        X[lm.free] = r.basis.Phi @ r.Q[b, k]
        U, V = by_node(X)[:, 0], by_node(X)[:, 1]
        s = max(np.abs(U).max(), np.abs(V).max(), 1e-300)
        U, V = U / s, V / s
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        ax.plot(mesh.md, U.real, V.real, "k-", lw=1)
        for p in np.linspace(0, mesh.n_nodes - 1, min(25, mesh.n_nodes)).astype(int):
            z = (U[p] * np.exp(1j * t)).real, (V[p] * np.exp(1j * t)).real
            ax.plot(np.full(t.size, mesh.md[p]), z[0], z[1], "-", color=TYPE_COLOURS[str(r.type[b, k])], lw=0.7)
        ax.set(xlabel="MD [m]", ylabel="u", zlabel="v")
        ax.set_title(f"branch {b}: {r.f_hz[b, k]:.3f} Hz ({r.type[b, k]}, {r.whirl[b, k]})\n"
                     f"S_F={r.S[b, k, 0]:.2f} S_T={r.S[b, k, 1]:.2f} S_L={r.S[b, k, 2]:.2f}", fontsize=8)
    fig.suptitle(f"Mode shapes at {r.speeds_rpm[k]:.0f} rpm (black: t = 0; coloured: orbits)")
    return _save(fig, out / "campbell_modes.png")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_campbell(case, out_dir, speeds_rpm=None, n_modes: int | None = None, orders=(1,), full_order=False,
                 plots: bool = True, mode_rpm: float | None = None) -> CampbellResult:
    """Whole chain for a case: mesh, assembly, quasi-static state, linearisation, Campbell.

    Parameters
    ----------
    case : Case, file path or built-in example name; out_dir : output directory (created);
    speeds_rpm : (K,) speeds [rpm] (default: :data:`DEFAULTS`); n_modes : basis size;
    orders : excitation orders; full_order : False, True (first, middle and last speed) or a
    list of speeds [rpm] where the unreduced problem is solved too; mode_rpm : speed of the
    mode-shape plot (default: the case's static speed).

    Writes ``campbell.json``, ``campbell.csv`` and (``plots``) ``campbell.png``,
    ``campbell_alpha.png``, ``campbell_modes.png`` in ``out_dir``.
    """
    case = case if isinstance(case, Case) else load_case(case)
    d_speeds, d_modes = default_settings(case)
    speeds = d_speeds if speeds_rpm is None else np.asarray(speeds_rpm, float)
    n_modes = d_modes if n_modes is None else int(n_modes)
    if full_order is True:
        full_speeds = tuple(speeds[[0, speeds.size // 2, -1]])
    elif full_order:
        full_speeds = tuple(float(s) for s in full_order)
    else:
        full_speeds = ()
    lm = case_linear_model(case).linear
    settings = TrackSettings()
    r = campbell(lm, speeds, n_modes, orders=orders, full_order_speeds=full_speeds, settings=settings)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "campbell.json").write_text(json.dumps(result_to_dict(case, lm, r, settings), indent=1))
    write_csv(r, out / "campbell.csv")
    if plots:
        plot_campbell(r, out, f"({case.name})")
        plot_modes(lm, r, lm.Omega0 / RAD_PER_S_PER_RPM if mode_rpm is None else mode_rpm, out)
    return r
