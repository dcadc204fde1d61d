"""``drillstring static`` and ``drillstring examples``: quasi-static state to JSON and PNG.

``static.json`` keys (SI units; documented in docs/outputs.md):
nodes: md [m], xyz [m] (global X north, Y east, Z down), u, v, w [m] and theta_x, theta_y,
theta_z [rad] (nodal frames), radial_displacement [m], clearance [m], in_contact [bool],
normal_force [N], friction_force [N], friction_torque [N m];
elements: md_start, md_end [m], axial_force [N] (tension positive), torque [N m],
compression, buckling_load_sinusoidal, buckling_load_helical, buckling_margin [N];
reactions: hook_load [N], surface_torque [N m];
solver: converged, iterations, residual, history.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from drillstring.model.buckling import buckling_loads
from drillstring.model.case_load import list_examples, load_case
from drillstring.model.mesh import DOF, by_node
from drillstring.model.pipeline import Model, build_model, solve_model_static
from drillstring.model.static import StaticState
from drillstring.model.units import RAD_PER_S_PER_RPM
from drillstring.report.plotting import figure, save, style


def static_to_dict(model: Model, state: StaticState) -> dict:
    """The documented ``static.json`` content."""
    m = model.mesh
    d = by_node(state.delta)
    b = buckling_loads(m, model.case.loads.gravity, state.axial_force)
    nodes = {"md": m.md, "xyz": m.xyz}
    nodes.update({name: d[:, k] for k, name in enumerate(DOF)})
    nodes.update(
        radial_displacement=state.radial_displacement, clearance=m.clearance, in_contact=state.in_contact,
        normal_force=state.normal_force, friction_force=state.friction_force, friction_torque=state.friction_torque,
    )
    out = {
        "case": model.case.name,
        "rpm": state.Omega / RAD_PER_S_PER_RPM,
        "friction": state.friction,
        "nodes": {k: np.asarray(v).tolist() for k, v in nodes.items()},
        "elements": {
            "md_start": m.md[:-1].tolist(), "md_end": m.md[1:].tolist(),
            "axial_force": state.axial_force.tolist(), "torque": state.torque.tolist(),
            "compression": b.compression.tolist(), "buckling_load_sinusoidal": b.sinusoidal.tolist(),
            "buckling_load_helical": b.helical.tolist(), "buckling_margin": b.margin.tolist(),
        },
        "torque_reading": model.case.static.torque,
        "stress_stiffening": model.case.static.stiffening,
        "reactions": {"hook_load": state.hook_load, "surface_torque": state.surface_torque},
        "solver": {
            "converged": state.converged, "iterations": state.iterations, "residual": state.residual,
            "history": [dict(zip(("residual", "step", "alpha", "n_contact"), h)) for h in state.history],
        },
    }
    return out


def plot_static(model: Model, state: StaticState, static0: StaticState | None, out: Path,
                other: StaticState | None = None) -> list[Path]:
    """PNG plots like the paper's Figs. 6 and 11-14, the buckling margin, and (``other``: the
    state in the other torque reading) the element torque of both readings."""
    return [draw_static_figure(name, model, state, static0, other, out)
            for name in static_figures(other is not None)]


def static_figures(both_readings: bool = False) -> tuple[str, ...]:
    """Names of the static figures (file stems), the slowest first."""
    return STATIC_FIGURES + (("torque_readings",) if both_readings else ())


def draw_static_figure(name: str, model: Model, state: StaticState, static0: StaticState | None,
                       other: StaticState | None, out: Path) -> Path:
    """One static figure ``out / (name + '.png')`` (``name`` from :func:`static_figures`)."""
    with style():
        return _STATIC_DRAW[name](model, state, static0, other, out)


def _radial_displacement(model, state, static0, other, out):
    m = model.mesh
    md = m.md
    fig, ax = figure((9, 4))
    ax.plot(md, m.clearance, ".", color="0.6", ms=3, label="clearance j\u2080")
    if static0 is not None:
        ax.plot(md, static0.radial_displacement, "--", lw=1, label="static (no friction)")
    ax.plot(md, state.radial_displacement, "-", lw=1.2, label="quasi-static")
    ax.set(xlabel="MD [m]", ylabel="radial displacement r [m]", title=f"{model.case.name}: radial displacement")
    ax.legend()
    return _save(fig, out / "radial_displacement.png")


def _lateral_displacement(model, state, static0, other, out):
    md = model.mesh.md
    d = by_node(state.delta)
    fig, ax = figure((9, 4))
    ax.plot(md, d[:, 0], label="u (nodal x)")
    ax.plot(md, d[:, 1], label="v (nodal y)")
    ax.set(xlabel="MD [m]", ylabel="displacement [m]", title="lateral displacements")
    ax.legend()
    return _save(fig, out / "lateral_displacement.png")


def _contact_forces(model, state, static0, other, out):
    # contact forces as line densities averaged over a window (a pipe touches the wall at its
    # tool joints, so node by node they are a comb): q(x) = [C(x + W/2) - C(x - W/2)] / W with C
    # the cumulative node force along MD; the window W is a stand (3 joints, about 30 m) or a
    # twentieth of the string if shorter
    md = model.mesh.md
    window = min(30.0, (md[-1] - md[0]) / 20.0)
    x = np.linspace(md[0], md[-1], 1200)
    fig, axs = figure((9, 7), 3, 1, sharex=True)
    for ax, values, label, scale in ((axs[0], state.normal_force, "normal [kN/m]", 1e-3),
                                     (axs[1], state.friction_force, "friction [kN/m]", 1e-3),
                                     (axs[2], np.abs(state.friction_torque), "|friction torque|\n[N m/m]", 1.0)):
        cum = np.concatenate([[0.0], np.cumsum(np.abs(values))])
        c = lambda y: cum[np.searchsorted(md, y, side="right")]  # force on nodes with MD <= y
        q = (c(x + window / 2) - c(x - window / 2)) / window * scale
        ax.fill_between(x, 0.0, q, color="tab:red", alpha=0.3, lw=0)
        ax.plot(x, q, color="tab:red", lw=1.0)
        j = int(np.argmax(np.abs(values)))
        ax.annotate(f"largest node value {abs(values[j]) * scale * (1e3 if scale < 1 else 1):.3g} "
                    f"{'N' if scale < 1 else 'N m'} at MD {md[j]:.0f} m", xy=(0.01, 0.85),
                    xycoords="axes fraction", fontsize=7)
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
    n_c = int(np.count_nonzero(state.in_contact))
    axs[0].set_title(f"{model.case.name}: contact forces per unit length, averaged over {window:.3g} m "
                     f"({n_c} of {md.size} nodes in contact)", fontsize=10)
    axs[2].set_xlabel("MD [m]")
    return _save(fig, out / "contact_forces.png", top=0.94, bottom=0.08, hspace=0.12)


def _axial_force_torque(model, state, static0, other, out):
    md = model.mesh.md
    mid = 0.5 * (md[:-1] + md[1:])
    fig, (ax1, ax2) = figure((9, 5.5), 2, 1, sharex=True)
    ax1.plot(mid, state.axial_force / 1e3, "-", color="tab:blue", lw=1.2)
    ax1.axhline(0, color="0.5", lw=0.8)
    ax1.set(ylabel="axial force [kN]\n(tension +)", title=f"{model.case.name}: element axial force and torque")
    ax2.plot(mid, state.torque / 1e3, "-", color="tab:purple", lw=1.2)
    ax2.axhline(0, color="0.5", lw=0.8)
    ax2.set(ylabel="torque [kN m]", xlabel="MD [m]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    return _save(fig, out / "axial_force_torque.png", left=0.11, top=0.93, bottom=0.1, hspace=0.1)


def _buckling_margin(model, state, static0, other, out):
    m = model.mesh
    mid = 0.5 * (m.md[:-1] + m.md[1:])
    b = buckling_loads(m, model.case.loads.gravity, state.axial_force)
    fig, axs = figure((9, 6), 2, 1, sharex=True)
    axs[0].plot(mid, b.compression / 1e3, "-", label="compression (lower element end)")
    axs[0].plot(mid, b.sinusoidal / 1e3, "--", label="sinusoidal critical (Dawson-Paslay / vertical)")
    axs[0].plot(mid, b.helical / 1e3, ":", label="helical critical")
    axs[0].set(ylabel="force [kN]", yscale="symlog", title="buckling: compression against the critical loads")
    axs[0].legend(fontsize=8)
    axs[1].plot(mid, b.margin / 1e3, "-")
    axs[1].axhline(0, color="r", lw=0.8)
    axs[1].set(xlabel="MD [m]", ylabel="sinusoidal margin [kN]", yscale="symlog")
    for ax in axs:  # decade labels as plain text (matplotlib's default builds its mathtext parser: 0.3 s)
        ax.yaxis.set_major_formatter(_decades)
    return _save(fig, out / "buckling_margin.png")


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def _decades(x: float, pos=None) -> str:
    """Tick label of a symlog axis: ``0``, ``10\u00b3``, ``\u221210\u00b2`` at the decades (as matplotlib
    writes them in mathtext), ``x`` in ``%g`` elsewhere."""
    if x == 0:
        return "0"
    k = round(math.log10(abs(x)))
    if not math.isclose(abs(x), 10.0 ** k, rel_tol=1e-9):
        return f"{x:g}".replace("-", "\u2212")
    return ("\u2212" if x < 0 else "") + "10" + str(k).translate(_SUPERSCRIPT)


def _torque_readings(model, state, static0, other, out):
    md = model.mesh.md
    mid = 0.5 * (md[:-1] + md[1:])
    reading = model.case.static.torque
    alt = "paper" if reading == "bend" else "bend"
    fig, ax = figure((9, 4))
    ax.plot(mid, state.torque, "-", label=f"{reading!r} reading: surface {state.surface_torque:.5g} N m")
    ax.plot(mid, other.torque, "--", label=f"{alt!r} reading: surface {other.surface_torque:.5g} N m")
    balance = float(model.case.loads.tob - np.sum(state.friction_torque))
    ax.axhline(balance, color="0.6", lw=0.8, ls=":", label=f"TOB + sum of friction torques {balance:.5g} N m")
    ax.set(xlabel="MD [m]", ylabel="element torque [N m]", title=f"{model.case.name}: torque along the string")
    ax.legend(fontsize=8)
    return _save(fig, out / "torque_readings.png")


_STATIC_DRAW = {"buckling_margin": _buckling_margin, "contact_forces": _contact_forces,
                "axial_force_torque": _axial_force_torque, "lateral_displacement": _lateral_displacement,
                "radial_displacement": _radial_displacement, "torque_readings": _torque_readings}
#: The static figures drawn for every state (file stems), the slowest first.
STATIC_FIGURES = ("buckling_margin", "contact_forces", "axial_force_torque", "lateral_displacement",
                  "radial_displacement")


def _save(fig, path: Path, **margins) -> Path:
    """Fixed margins (``fig.subplots_adjust``, defaults overridden by ``margins``), then
    :func:`drillstring.report.plotting.save`."""
    fig.subplots_adjust(**{"left": 0.1, "right": 0.97, "top": 0.9, "bottom": 0.13, **margins})
    return save(fig, path, dpi=100)


def run_static(case: str, out_dir: str | Path, plots: bool = True, both_readings: bool = False) -> dict:
    """Build and solve ``case``, write ``static.json`` and the PNGs into ``out_dir``.

    ``both_readings``: also solve in the other torque reading and plot both torques
    (``torque_readings.png``). Nothing is written when the solve fails or the state is unstable
    (``model.buckling``): the error propagates.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    model = build_model(load_case(case))
    state = solve_model_static(model, friction=True, check=True)
    data = static_to_dict(model, state)
    data["solver"]["seconds"] = time.perf_counter() - t0
    (out / "static.json").write_text(json.dumps(data))
    if plots:
        static0 = solve_model_static(model, friction=False) if state.friction else None
        other = None
        if both_readings:
            other = solve_model_static(model, reading="paper" if model.case.static.torque == "bend" else "bend")
        plot_static(model, state, static0, out, other)
    return data
