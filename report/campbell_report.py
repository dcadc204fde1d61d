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
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from drillstring.model.campbell import CampbellResult, campbell, unstable_mask
from drillstring.model.case import Case
from drillstring.model.case_load import load_case
from drillstring.model.linearize import LinearModel, linearize
from drillstring.model.pipeline import build_model, solve_model_static
from drillstring.model.mode_select import (DEFAULT_MODES, MAX_MODES, ModeSelection, default_basis, default_speeds,
                                           select_basis)
from drillstring.model.modes import modal_basis
from drillstring.model.tracking import TrackSettings
from drillstring.report.plotting import PlotWorkers, figure, save, style
from drillstring.report.static_report import draw_static_figure, static_figures, static_to_dict
from drillstring.model.mesh import by_node
from drillstring.model.units import RAD_PER_S_PER_RPM

TYPE_COLOURS = {"F": "tab:blue", "T": "tab:green", "L": "tab:orange"}


#: What each ``contact_model`` holds at the static contact nodes (``campbell.json`` reduction.K_b).
CONTACT_READINGS = {
    "isotropic": "radial stop stiffness f'(r) in both lateral directions at the static contact nodes (the paper's)",
    "tangent": "tangent of the radial stop normal force at the static contact nodes: f'(r) radially, f/r along the wall",
    "transient": "linearised transient wall law at the static contact nodes: tangent normal law, contact damping and "
                 "kinetic friction mu(Omega R_e) with its slope, per speed",
}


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
            "contact_model": lm.contact_model,
            "K_b": CONTACT_READINGS[lm.contact_model],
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


ORDER_STYLES = (("k", "--"), ("0.35", "-."), ("tab:brown", ":"), ("tab:purple", (0, (5, 1, 1, 1, 1, 1))))


def _runs(keys) -> list[tuple[int, int]]:
    """``(start, stop)`` index ranges of equal consecutive ``keys``; each run reaches one point into
    the next so the branch stays connected."""
    out, i0 = [], 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[i0]:
            out.append((i0, min(i + 1, len(keys))))
            i0 = i
    return out


def plot_campbell(r: CampbellResult, out: Path, title: str = "") -> list[Path]:
    """Campbell diagram (Figs. 7, 15) and alpha against speed.

    Branches coloured by type (F bending, T torsion, L axial); a bending branch is solid where
    it whirls forward and dashed where backward (T and L modes have no whirl); unstable stretches
    over-drawn in red; each excitation line ``f = k rpm / 60`` in its own style, labelled at its
    end; critical speeds circled and labelled with their rpm; the legend outside the axes.
    """
    return [draw_campbell_figure(name, r, title, out) for name in CAMPBELL_FIGURES]


#: The figures of :func:`plot_campbell` (file stems).
CAMPBELL_FIGURES = ("campbell", "campbell_alpha")


def draw_campbell_figure(name: str, r: CampbellResult, title: str, out: Path) -> Path:
    """One figure of :func:`plot_campbell`: ``name`` in :data:`CAMPBELL_FIGURES`."""
    with style():
        return {"campbell": _plot_frequencies, "campbell_alpha": _plot_alpha}[name](r, out, title)


def _plot_frequencies(r: CampbellResult, out: Path, title: str) -> Path:
    from matplotlib.lines import Line2D

    rpm = r.speeds_rpm
    whirl = r.whirl
    fig, ax = figure((10, 6))
    fig.subplots_adjust(left=0.08, right=0.76, top=0.93, bottom=0.09)
    fmax = float(np.nanmax(r.f_hz)) * 1.08
    for b in range(r.f_hz.shape[0]):
        keys = [(str(t), "--" if (t == "F" and w == "backward") else "-") for t, w in zip(r.type[b], whirl[b])]
        for i0, i1 in _runs(keys):
            ax.plot(rpm[i0:i1], r.f_hz[b, i0:i1], ls=keys[i0][1], color=TYPE_COLOURS[keys[i0][0]], lw=1.3, zorder=2)
        uns = unstable_mask(r.f_hz[b], r.alpha[b])
        if uns.any():
            fu = np.where(uns, r.f_hz[b], np.nan)
            ax.plot(rpm, fu, "-", color="red", lw=3.5, alpha=0.55, zorder=1, solid_capstyle="butt")
    for j, k in enumerate(r.orders):
        col, ls = ORDER_STYLES[j % len(ORDER_STYLES)]
        x_end = min(rpm[-1], 60.0 * fmax / k)
        ax.plot([rpm[0], x_end], [k * rpm[0] / 60, k * x_end / 60], color=col, ls=ls, lw=1.1, zorder=3)
        ax.annotate(f"{k}\u00d7\u03a9", (x_end, k * x_end / 60), xytext=(3, -10 if x_end >= rpm[-1] else 2),
                    textcoords="offset points", fontsize=8, color=col)
    for i, c in enumerate(r.critical_speeds):
        ax.plot(c.rpm, c.f_hz, "o", mfc="none", mec="k", ms=6, zorder=4)
        ax.annotate(f"{c.rpm:.0f}", (c.rpm, c.f_hz), xytext=(5, -10 if i % 2 else 3), textcoords="offset points",
                    fontsize=7, zorder=5)
    handles = [Line2D([], [], color=TYPE_COLOURS["F"], label="F bending, forward whirl"),
               Line2D([], [], color=TYPE_COLOURS["F"], ls="--", label="F bending, backward whirl"),
               Line2D([], [], color=TYPE_COLOURS["T"], label="T torsion"),
               Line2D([], [], color=TYPE_COLOURS["L"], label="L axial"),
               Line2D([], [], color="red", lw=3.5, alpha=0.55, label="unstable (alpha > 0)")]
    for j, k in enumerate(r.orders):
        col, ls = ORDER_STYLES[j % len(ORDER_STYLES)]
        handles.append(Line2D([], [], color=col, ls=ls, label=f"f = {k} \u00d7 rpm / 60"))
    handles.append(Line2D([], [], ls="", marker="o", mfc="none", mec="k", label="critical speed [rpm]"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.set(xlabel="rotary speed [rpm]", ylabel="frequency f [Hz]", ylim=(0, fmax), xlim=(rpm[0], rpm[-1]),
           title=f"Campbell diagram {title}".strip())
    ax.grid(alpha=0.3)
    return save(fig, out / "campbell.png")


def _plot_alpha(r: CampbellResult, out: Path, title: str) -> Path:
    rpm = r.speeds_rpm
    fig, ax = figure((8, 5))
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.1)
    for b in range(r.alpha.shape[0]):
        ax.plot(rpm, r.alpha[b], "-", color=TYPE_COLOURS[str(r.type[b, -1])], lw=1)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="rotary speed [rpm]", ylabel="alpha [Hz] (Re r / 2 pi; > 0 unstable)",
           title=f"Real part of the eigenvalues {title}".strip())
    ax.grid(alpha=0.3)
    return save(fig, out / "campbell_alpha.png")


#: The dof shown for a mode of each type: lateral u, v for bending; theta_z for torsion; w for axial.
SHAPE_DOFS = {"F": ((0, "u"), (1, "v")), "T": ((5, "theta_z"),), "L": ((2, "w"),)}
#: Colours of the first and second component of a mode shape.
SHAPE_COLOURS = ("tab:blue", "tab:red")


def plot_modes(lm: LinearModel, r: CampbellResult, rpm: float, out: Path, n_show: int = 6) -> Path:
    """Mode shapes along MD at the speed nearest ``rpm`` (the paper's Figs. 8, 16 in 2D): for a
    bending mode the lateral ``u`` and ``v`` at t = 0 and a quarter period later (the whirl),
    for a torsional mode ``theta_z``, for an axial mode ``w``; each normalised to its largest
    amplitude. :func:`mode_shapes` and :func:`draw_modes`."""
    return draw_modes(mode_shapes(lm, r, rpm, n_show), out)


@dataclass(frozen=True)
class ModePanel:
    """One panel of the mode-shape figure: ``branch``, its frequency ``f_hz`` [Hz], ``type``
    ('F'/'T'/'L'), ``whirl``, ``S`` (S_F, S_T, S_L), and ``comps``: (name, shape (n_nodes,)
    complex, normalised to a largest amplitude of 1) per component shown."""

    branch: int
    f_hz: float
    type: str
    whirl: str
    S: tuple[float, float, float]
    comps: tuple[tuple[str, np.ndarray], ...]


@dataclass(frozen=True)
class ModeShapes:
    """What the mode-shape figure shows: ``md`` (n_nodes,) [m], the speed ``rpm`` [rpm] and the
    panels, lowest frequency first."""

    md: np.ndarray
    rpm: float
    panels: tuple[ModePanel, ...]


def mode_shapes(lm: LinearModel, r: CampbellResult, rpm: float, n_show: int = 6) -> ModeShapes:
    """The lowest ``n_show`` branches at the speed of ``r`` nearest ``rpm``, expanded to the full
    dofs (``X = Phi q``), each normalised to its largest component amplitude."""
    k = int(np.argmin(np.abs(r.speeds_rpm - rpm)))
    mesh = lm.mesh
    panels = []
    for b in np.argsort(r.f_hz[:, k])[:min(n_show, r.f_hz.shape[0])]:
        X = np.zeros(mesh.n_dofs, complex)
        X[lm.free] = r.basis.Phi @ r.Q[b, k]
        t = str(r.type[b, k])
        comps = [(name, X[j::6]) for j, name in SHAPE_DOFS[t]]
        s = max(max(np.abs(c).max() for _, c in comps), 1e-300)
        panels.append(ModePanel(int(b), float(r.f_hz[b, k]), t, str(r.whirl[b, k]),
                                tuple(float(x) for x in r.S[b, k]), tuple((name, c / s) for name, c in comps)))
    return ModeShapes(mesh.md, float(r.speeds_rpm[k]), tuple(panels))


def draw_modes(shapes: ModeShapes, out: Path) -> Path:
    """The mode-shape figure ``out / 'campbell_modes.png'`` of :func:`mode_shapes`."""
    with style():
        return _draw_modes(shapes, out)


def _draw_modes(shapes: ModeShapes, out: Path) -> Path:
    from matplotlib.lines import Line2D

    md = shapes.md
    n_show = len(shapes.panels)
    cols = min(2, n_show)
    rows = int(np.ceil(n_show / cols))
    height = 2.2 * rows + 0.8  # inches: the panels, the title and legend above, the MD label below
    fig, axs = figure((6 * cols, height), rows, cols, sharex=True, squeeze=False)
    fig.subplots_adjust(left=0.07, right=0.98, top=1 - 0.75 / height, bottom=0.5 / height,
                        hspace=0.45, wspace=0.15)
    for ax in axs.flat[n_show:]:
        ax.set_visible(False)
    for ax, p in zip(axs.flat, shapes.panels):
        for (name, c), col in zip(p.comps, SHAPE_COLOURS):
            ax.plot(md, c.real, "-", color=col, lw=1.0)
            if p.type == "F":
                ax.plot(md, (c * 1j).real, ":", color=col, lw=0.9)
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_ylim(-1.1, 1.1)
        ax.set_yticks([-1.0, 0.0, 1.0])
        ax.set_ylabel(", ".join(name for name, _ in p.comps), fontsize=8)
        label = f"{p.type}, {p.whirl} whirl" if p.type == "F" else p.type
        ax.set_title(f"branch {p.branch}: {p.f_hz:.3f} Hz ({label}); S_F={p.S[0]:.2f} "
                     f"S_T={p.S[1]:.2f} S_L={p.S[2]:.2f}", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axs[-1]:
        ax.set_xlabel("MD [m]", fontsize=8)
    fig.suptitle(f"Mode shapes at {shapes.rpm:.0f} rpm (normalised)", fontsize=10, y=0.995)
    # one legend for all panels (the panel's y label names its components)
    handles = [Line2D([], [], color=SHAPE_COLOURS[0], label="u (bending), theta_z (torsion), w (axial) at t = 0"),
               Line2D([], [], color=SHAPE_COLOURS[0], ls=":", label="u at t = T/4"),
               Line2D([], [], color=SHAPE_COLOURS[1], label="v at t = 0"),
               Line2D([], [], color=SHAPE_COLOURS[1], ls=":", label="v at t = T/4")]
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 1 - 0.28 / height), ncol=4,
               fontsize=7, frameon=False)
    return save(fig, out / "campbell_modes.png")


@dataclass(frozen=True)
class CampbellSettings:
    """What :func:`run_campbell` computed on: ``speeds_rpm`` (K,), the basis size ``n_modes``,
    where each came from (``"given"`` or the rule of :mod:`drillstring.model.mode_select`), and
    whether :data:`drillstring.model.mode_select.MAX_MODES` capped the default basis."""

    speeds_rpm: np.ndarray
    n_modes: int
    speeds_from: str
    modes_from: str
    capped: bool = False


def choose_settings(lm: LinearModel, case: Case, speeds_rpm=None, n_modes: int | None = None, orders=(1,),
                    selection: ModeSelection | None = None):
    """Speeds and basis of a Campbell run from what was given and the case content (never its
    name): :mod:`drillstring.model.mode_select`. Returns ``(basis, CampbellSettings)``."""
    capped = False
    if selection is not None and selection.filters:
        if n_modes is not None:
            selection = ModeSelection(selection.types, selection.f_min, selection.f_max, int(n_modes))
        basis = select_basis(lm, selection)  # the lowest n_max modes of the types in the band
        modes_from = f"types {','.join(selection.types)}, band {selection.f_min:g}.." + (
            "" if selection.f_max is None else f"{selection.f_max:g}") + " Hz"
    elif n_modes is not None:
        basis, modes_from = modal_basis(lm, int(n_modes)), "given"
    elif speeds_rpm is not None:
        basis, capped = default_basis(lm, speeds_rpm, orders)
        modes_from = f"modes below 1.1 x {max(orders)} x {float(np.max(speeds_rpm)):g} rpm / 60" + (
            f" (capped at {MAX_MODES})" if capped else "")
    else:
        basis, modes_from = modal_basis(lm, min(DEFAULT_MODES, lm.n - 1)), "default"
    if speeds_rpm is None:
        f_top = float(basis.omega.max()) / (2 * np.pi)
        speeds, speeds_from = default_speeds(case.loads.rpm, f_top, orders), "case rpm and basis"
    else:
        speeds, speeds_from = np.asarray(speeds_rpm, float), "given"
    return basis, CampbellSettings(speeds, basis.n, speeds_from, modes_from, capped)


def run_campbell(case, out_dir, speeds_rpm=None, n_modes: int | None = None, orders=(1,), full_order=False,
                 plots: bool = True, mode_rpm: float | None = None, selection: ModeSelection | None = None,
                 timings: dict | None = None, parallel_plots: bool = True,
                 contact_model: str = "isotropic") -> CampbellResult:
    """Whole chain for a case: mesh, assembly, quasi-static state, linearisation, Campbell.

    Parameters
    ----------
    case : Case, file path or built-in example name; out_dir : output directory (created);
    speeds_rpm : (K,) speeds [rpm] and n_modes : basis size (defaults from the case content:
    :func:`choose_settings`); orders : excitation orders; full_order : False, True (first, middle
    and last speed) or a list of speeds [rpm] where the unreduced problem is solved too;
    mode_rpm : speed of the mode-shape plot (default: the case's static speed); selection :
    modes by type or frequency band (:class:`drillstring.model.mode_select.ModeSelection`);
    timings : a dict that receives the wall seconds of each stage (``load``, ``model``, ``static``,
    ``linearize``, ``campbell``, ``write``, ``plots``: in this process, with ``plots`` the
    hand-over of the figures and the wait for them) and their CPU seconds (``load_cpu``, ...;
    ``plot_workers_cpu``: those of the processes that drew);
    parallel_plots : draw the figures in two worker processes
    (:class:`drillstring.report.plotting.PlotWorkers`: the static plots while the Campbell
    diagram is computed, the Campbell plots while the results are written); False: in line;
    contact_model : reading of the static contacts (``model.linearize``: "isotropic", the
    paper's, "tangent" or "transient", the linearised transient wall law).

    Writes ``campbell.json``, ``campbell.csv``, ``static.json`` (the quasi-static state it
    linearises around) and (``plots``) ``campbell.png``, ``campbell_alpha.png``,
    ``campbell_modes.png`` and the static plots in ``out_dir``.
    """
    clock = _Clock(timings)
    out = Path(out_dir)
    workers = PlotWorkers(out, 2 if parallel_plots else 0) if plots else None
    clock("plots")
    try:
        r = _compute_write_and_plot(case, out, speeds_rpm, n_modes, orders, full_order, mode_rpm, selection,
                                    workers, clock, contact_model)
    except BaseException:
        if workers is not None:  # wait for the workers, drop their figures; the error here is the one to report
            workers.abort()
        raise
    if workers is not None:
        cpu = workers.join()
        if timings is not None:
            timings["plot_workers_cpu"] = cpu
    clock("plots")
    return r


def _compute_write_and_plot(case, out, speeds_rpm, n_modes, orders, full_order, mode_rpm, selection, workers,
                            clock, contact_model: str = "isotropic") -> CampbellResult:
    """The stages of :func:`run_campbell`; each figure is handed to ``workers`` as soon as its data exist."""
    case = case if isinstance(case, Case) else load_case(case)
    clock("load")
    model = build_model(case)
    clock("model")
    static = solve_model_static(model)
    clock("static")
    if workers is not None:  # the static plots drawn while the Campbell diagram is computed
        light = replace(model, matrices=None)  # the figures need the case and mesh, not the matrices
        for name in static_figures():
            workers.submit(draw_static_figure, name, light, static, None, None)
        clock("plots")
    lm = linearize(case, model.mesh, model.matrices, model.dofs, static, contact_model=contact_model)
    basis, cs = choose_settings(lm, case, speeds_rpm, n_modes, orders, selection)
    speeds = cs.speeds_rpm
    clock("linearize")
    if full_order is True:
        full_speeds = tuple(speeds[[0, speeds.size // 2, -1]])
    elif full_order:
        full_speeds = tuple(float(s) for s in full_order)
    else:
        full_speeds = ()
    settings = TrackSettings()
    r = campbell(lm, speeds, basis.n, orders=orders, full_order_speeds=full_speeds, basis=basis, settings=settings)
    clock("campbell")
    if workers is not None:
        title = f"({case.name})" if contact_model == "isotropic" else f"({case.name}, {contact_model} contact reading)"
        shapes = mode_shapes(lm, r, lm.Omega0 / RAD_PER_S_PER_RPM if mode_rpm is None else mode_rpm)
        workers.submit(draw_modes, shapes)
        for name in CAMPBELL_FIGURES:
            workers.submit(draw_campbell_figure, name, r, title)
        clock("plots")
    out.mkdir(parents=True, exist_ok=True)
    data = result_to_dict(case, lm, r, settings)
    data["settings"] = {"speeds_from": cs.speeds_from, "modes_from": cs.modes_from, "capped": cs.capped}
    (out / "campbell.json").write_text(json.dumps(data, indent=1))
    write_csv(r, out / "campbell.csv")
    (out / "static.json").write_text(json.dumps(static_to_dict(model, static)))
    clock("write")
    return r


class _Clock:
    """Stage timer: ``clock(name)`` adds the wall seconds since the previous call to
    ``timings[name]`` and the process CPU seconds to ``timings[name + "_cpu"]``."""

    def __init__(self, timings: dict | None):
        self.timings, self.t, self.c = timings, time.perf_counter(), time.process_time()

    def __call__(self, name: str) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        if self.timings is not None:
            self.timings[name] = self.timings.get(name, 0.0) + now - self.t
            self.timings[name + "_cpu"] = self.timings.get(name + "_cpu", 0.0) + cpu - self.c
        self.t, self.c = now, cpu
