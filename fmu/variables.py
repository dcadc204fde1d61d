"""The one variable table of the drillstring FMU.

Everything a host sees comes from :func:`variable_table`: both ``modelDescription.xml`` files
(FMI 2.0 and 3.0, :mod:`drillstring.fmu.model_description`), the C value-reference header
``fmu/c/variables.h`` (:func:`c_header`) and ``docs/fmu-variables.md`` (:func:`render_markdown`),
so that they cannot drift.  Value references follow table order, starting at 1.  The first
``N_FIXED`` variables have the same value reference in every exported FMU; the per-node outputs
(``lateral_k``, ``contact_force_k``, k = 1..n_out) and the modal coordinates (``q_i``, ``qd_i``,
i = 1..n) follow, their count depends on the export (the C core reads ``n_out`` and ``n`` from
``resources/``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: Units of every FMU of the toolchain (the drillstring's and the controller's): name -> SI
#: base-unit exponents; a model description declares the ones its variables use.
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "m/s": {"m": 1, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "rad/(s.N.m)": {"rad": 1, "kg": -1, "m": -2, "s": 1},
}


@dataclass(frozen=True)
class Variable:
    """One scalar FMU variable.

    ``kind`` is ``"Real"`` (Float64 in FMI 3) or ``"Integer"`` (Int32); ``causality`` one of
    ``input``, ``output``, ``parameter``; ``variability`` ``continuous``, ``discrete``, ``fixed``
    or ``tunable``; ``unit`` a key of :data:`UNITS` or ``""`` (dimensionless); ``start`` the
    start value (inputs and parameters), ``None`` for outputs; ``min``/``max`` the accepted range
    of an input or parameter (inclusive; a value outside is rejected with an error); ``depends``
    the inputs an output depends on directly, at the same communication point without a doStep
    (FMI ``ModelStructure`` dependencies; ``()``: none).
    """

    name: str
    vr: int
    kind: str
    causality: str
    variability: str
    unit: str
    start: float | int | None
    description: str
    min: float | int | None = None
    max: float | int | None = None
    depends: tuple[str, ...] = ()


# name, kind, causality, variability, unit, default start, description
_FIXED: tuple[tuple, ...] = (
    ("omega_td_set", "Real", "input", "continuous", "rad/s", "Omega0",
     "top-drive speed set-point (drive_mode 0); the top drive follows it with time constant tau_td"),
    ("torque_motor", "Real", "input", "continuous", "N.m", "surface_torque",
     "top-drive motor torque on the inertia J_td (drive_mode 1)"),
    ("wob_set", "Real", "input", "continuous", "N", "wob_static",
     "weight-on-bit set-point: the hook moves so that the quasi-static WOB equals it"),
    ("omega_bit", "Real", "output", "continuous", "rad/s", None,
     "bit rotary speed Omega + d(theta_z)/dt at the bit"),
    ("omega_surface", "Real", "output", "continuous", "rad/s", None, "top-drive (surface) speed Omega"),
    ("torque_surface", "Real", "output", "continuous", "N.m", None,
     "torque transmitted by the top drive to the string"),
    ("tob", "Real", "output", "continuous", "N.m", None, "torque on bit (resisting, positive)"),
    ("wob", "Real", "output", "continuous", "N", None, "weight on bit: axial bit-rock contact force"),
    ("hook_load", "Real", "output", "continuous", "N", None, "hook load: axial tension at the top"),
    ("bit_lateral", "Real", "output", "continuous", "m", None, "radial displacement of the bit node"),
    ("bit_axial", "Real", "output", "continuous", "m", None,
     "axial bit displacement from its quasi-static position, positive downhole"),
    ("contact_force_max", "Real", "output", "continuous", "N", None,
     "largest wall normal contact force over the contact candidate nodes"),
    ("n_contacts", "Integer", "output", "discrete", "", None,
     "number of candidate nodes in wall contact (penetration > 0)"),
    ("ssi", "Real", "output", "continuous", "", None,
     "stick-slip index (omega_max - omega_min)/(2 omega_mean) of the bit speed over the trailing ssi_window"),
    ("energy", "Real", "output", "continuous", "J", None,
     "mechanical energy of the reduced motion in the frame turning at Omega (kinetic + elastic + contact - load work)"),
    ("drive_mode", "Integer", "parameter", "fixed", "", 0,
     "0: imposed top-drive speed (omega_td_set); 1: motor torque torque_motor on inertia J_td"),
    ("tau_td", "Real", "parameter", "tunable", "s", 0.05, "time constant of the top-drive speed loop (drive_mode 0)"),
    ("J_td", "Real", "parameter", "tunable", "kg.m2", 1000.0, "top-drive inertia (drive_mode 1)"),
    ("mu_scale", "Real", "parameter", "tunable", "", 1.0, "factor on the wall friction coefficients mu_s, mu_d"),
    ("damping_scale", "Real", "parameter", "tunable", "", 1.0,
     "factor on the structural (Rayleigh) and modal fluid damping"),
    ("contact_damping_scale", "Real", "parameter", "tunable", "", 1.0,
     "factor on the wall contact damping c_c and the bit-rock damping c_bit"),
    ("bit_law", "Integer", "parameter", "tunable", "", 0,
     "0: TOB = WOB R_b mu_b(omega_bit R_b) (eq. 4 form); 1: cutting + friction (Detournay type)"),
    ("mu_bs", "Real", "parameter", "tunable", "", 0.8, "bit static friction coefficient (bit_law 0)"),
    ("mu_bd", "Real", "parameter", "tunable", "", 0.5, "bit dynamic friction coefficient (bit_law 0)"),
    ("v_rb", "Real", "parameter", "tunable", "m/s", 0.005, "bit regularisation speed v_r of eq. 4 (bit_law 0)"),
    ("cut_eps", "Real", "parameter", "tunable", "Pa", 60.0e6, "intrinsic specific energy of the rock (bit_law 1)"),
    ("cut_zeta", "Real", "parameter", "tunable", "", 0.6, "cutting force inclination zeta (bit_law 1)"),
    ("cut_mu_gamma", "Real", "parameter", "tunable", "", 0.6,
     "friction coefficient times bit geometry factor mu*gamma (bit_law 1)"),
    ("rop", "Real", "parameter", "tunable", "m/s", 0.005, "rate of penetration, sets the depth of cut (bit_law 1)"),
    ("omega_reg", "Real", "parameter", "tunable", "rad/s", 0.05,
     "regularisation speed of the sign of the bit torque (bit_law 1)"),
    ("k_bit", "Real", "parameter", "tunable", "N/m", "k_bit", "axial bit-rock contact stiffness"),
    ("c_bit", "Real", "parameter", "tunable", "N.s/m", "c_bit", "axial bit-rock contact damping"),
    ("rtol", "Real", "parameter", "tunable", "", 1.0e-4, "relative tolerance of the internal integrator"),
    ("h_max", "Real", "parameter", "tunable", "s", 1.0e-3, "largest internal step of the integrator"),
    ("ssi_window", "Real", "parameter", "fixed", "s", 5.0, "trailing window of the stick-slip index"),
    ("init_equilibrium", "Integer", "parameter", "fixed", "", 1,
     "1: start from the reduced equilibrium at the initial speed (Newton); 0: start at q = 0"),
    ("kick_mode", "Integer", "parameter", "fixed", "", 0,
     "initial modal velocity qd_i = kick_qd for i = kick_mode (0: none); a free-response test input"),
    ("kick_qd", "Real", "parameter", "fixed", "", 0.0, "initial modal velocity of mode kick_mode"),
    ("substeps", "Real", "output", "discrete", "", None, "cumulative number of accepted internal integrator steps"),
    ("max_substeps", "Integer", "parameter", "tunable", "", 2000000,
     "largest number of internal steps in one doStep; beyond it (or below the smallest internal step) "
     "doStep returns Discard with the state rolled back to the start of the step"),
)

#: Accepted ranges (inclusive) of the inputs and parameters: physical bounds of a drilling rig
#: and of the model's validity, so that a host cannot drive the integrator into nonsense
#: (a value outside is rejected: Error, with the variable, the value and the range logged).
#: ``"n"`` is the number of modes of the export.
RANGES: dict[str, tuple[float, float | str]] = {
    "omega_td_set": (-60.0, 60.0), "torque_motor": (-1.0e6, 1.0e6), "wob_set": (-1.0e7, 1.0e7),
    "drive_mode": (0, 1), "tau_td": (1.0e-4, 100.0), "J_td": (1.0e-3, 1.0e6), "mu_scale": (0.0, 10.0),
    "damping_scale": (0.0, 1000.0), "contact_damping_scale": (0.0, 1000.0), "bit_law": (0, 1),
    "mu_bs": (0.0, 5.0), "mu_bd": (0.0, 5.0), "v_rb": (1.0e-6, 1.0), "cut_eps": (0.0, 1.0e10),
    "cut_zeta": (1.0e-3, 10.0), "cut_mu_gamma": (0.0, 10.0), "rop": (0.0, 1.0), "omega_reg": (1.0e-6, 10.0),
    "k_bit": (0.0, 1.0e13), "c_bit": (0.0, 1.0e10), "rtol": (1.0e-14, 0.1), "h_max": (1.0e-8, 1.0),
    "ssi_window": (1.0e-3, 1.0e4), "init_equilibrium": (0, 1), "kick_mode": (0, "n"),
    "kick_qd": (-1.0e3, 1.0e3), "max_substeps": (1, 1000000000),
}
#: Direct feedthrough: output -> the inputs it depends on at the same communication point. Every
#: other output is a function of the state only (inputs act through the integration): the speeds
#: and torques through the top-drive equation, wob/tob hold the bit force of the last step. The
#: energy is evaluated when read, its bit-rock term with the current wob_set (rock position).
DEPENDS: dict[str, tuple[str, ...]] = {"energy": ("wob_set",)}
#: Largest number of modes the reduced C core accepts.
N_MODES_MAX = 5000
#: The C table's bound of ``kick_mode`` (the cores check it against their own n: modes of the
#: reduced core, free dofs of the full-order core).
N_KICK_MAX = 10_000_000
#: What differs in the full-order FMU (``--model full``): the kick is a physical dof, the energy
#: that of the FE motion; it has no modal coordinates (``q_i``, ``qd_i``).
FULL_DESCRIPTIONS = {
    "kick_mode": "initial velocity xd_i = kick_qd of free dof i = kick_mode (1-based, free dofs ordered node "
                 "by node, u v w theta_x theta_y theta_z; 0: none); a free-response test input",
    "kick_qd": "initial velocity of the dof kick_mode [m/s or rad/s]",
    "energy": "mechanical energy of the FE motion in the frame turning at Omega (kinetic + elastic + contact - load work)",
    "init_equilibrium": "1: start from the full-order equilibrium of the transient laws at the initial speed (Newton, "
                        "k_c continuation, pseudo-transient continuation; Error if not found, residual in "
                        "equilibrium_residual); 0: start at x = 0",
}

#: Number of variables whose value reference is the same in every export.
N_FIXED = len(_FIXED)
#: Value reference of the first per-node output (``lateral_1``).
VR_DYN_BASE = N_FIXED + 1

#: Outputs of the full-order FMU only (``--model full``), after ``contact_force_k``: value references
#: ``VR_DYN_BASE + 2 n_out + k - 1`` in this order (issue 11 item 4). Evaluated over EVERY node with a
#: stop (not only the output nodes) at the communication point. name, unit, variability, description.
FULL_OUTPUTS: tuple[tuple[str, str, str, str], ...] = (
    ("penetration_ratio_max", "", "continuous",
     "largest wall penetration over all nodes with a stop as a fraction of the local radial clearance, "
     "max_j G_j/j0_j (G_j = r_j - j0_j > 0 in contact; 0: no node in contact)"),
    ("penetration_ratio_max_md", "m", "discrete", "measured depth of the node of penetration_ratio_max (0: none)"),
    ("contact_force_max_md", "m", "discrete", "measured depth of the node of contact_force_max (0: none)"),
    ("bit_u", "m", "continuous", "bit lateral displacement u (static + transient, bit node frame; bit_lateral = sqrt(bit_u^2 + bit_v^2))"),
    ("bit_v", "m", "continuous", "bit lateral displacement v (static + transient, bit node frame)"),
    ("equilibrium_residual", "N", "discrete",
     "Euclidean norm of the residual (K0 + Omega^2 K2) x - f(x, 0, Omega) of the initial equilibrium "
     "(init_equilibrium = 1; 0 otherwise)"),
)

def variable_table(n_modes: int, n_out: int, defaults: dict[str, float] | None = None,
                   model: str = "reduced") -> tuple[Variable, ...]:
    """Return the ordered variable table of an FMU with ``n_modes`` modal coordinates.

    Parameters
    ----------
    n_modes : int
        Size n of the reduced basis (``q_1..q_n``, ``qd_1..qd_n``); of the full-order model
        (``model="full"``) its number of free dofs (the range of ``kick_mode``; no ``q_i``, ``qd_i``).
    n_out : int
        Number of output nodes (``lateral_k``, ``contact_force_k``, k = 1..n_out).
    defaults : dict, optional
        Start values that depend on the case: ``Omega0`` [rad/s], ``surface_torque`` [N m],
        ``wob_static`` [N], ``k_bit`` [N/m], ``c_bit`` [N s/m]; any other name overrides that
        variable's default start.  Missing case values fall back to neutral numbers.
    model : {"reduced", "full"}
        The model core: the same variables with the same value references; the full-order FMU
        has other descriptions for :data:`FULL_DESCRIPTIONS` and no modal coordinates.

    Returns
    -------
    tuple of Variable
        Value references 1, 2, ... in table order.
    """
    if model not in ("reduced", "full"):
        raise ValueError(f"model: got {model!r}; expected 'reduced' or 'full'")
    d = {"Omega0": 0.0, "surface_torque": 0.0, "wob_static": 0.0, "k_bit": 1.0e8, "c_bit": 1.0e5}
    d.update(defaults or {})
    out: list[Variable] = []
    for name, kind, caus, var, unit, start, desc in _FIXED:
        if isinstance(start, str):
            start = d[start]
        if name in d and caus != "output":
            start = d[name]
        if start is not None:
            start = int(start) if kind == "Integer" else float(start)
        lo, hi = RANGES.get(name, (None, None))
        if hi == "n":
            hi = n_modes
        if model == "full":
            desc = FULL_DESCRIPTIONS.get(name, desc)
        out.append(Variable(name, len(out) + 1, kind, caus, var, unit, start, desc, lo, hi,
                            DEPENDS.get(name, ())))
    for k in range(1, n_out + 1):
        out.append(Variable(f"lateral_{k}", len(out) + 1, "Real", "output", "continuous", "m", None,
                            f"radial displacement at output node {k}"))
    for k in range(1, n_out + 1):
        out.append(Variable(f"contact_force_{k}", len(out) + 1, "Real", "output", "continuous", "N", None,
                            f"wall normal contact force at output node {k}"))
    if model == "full":
        for name, unit, var, desc in FULL_OUTPUTS:
            out.append(Variable(name, len(out) + 1, "Real", "output", var, unit, None, desc))
        return tuple(out)
    for i in range(1, n_modes + 1):
        out.append(Variable(f"q_{i}", len(out) + 1, "Real", "output", "continuous", "", None,
                            f"modal coordinate {i} (mass-normalised, kg^0.5 m for translations)"))
    for i in range(1, n_modes + 1):
        out.append(Variable(f"qd_{i}", len(out) + 1, "Real", "output", "continuous", "", None,
                            f"modal velocity {i}"))
    return tuple(out)


_CAUS = {"input": 0, "output": 1, "parameter": 2}
_VARI = {"continuous": 0, "discrete": 1, "fixed": 2, "tunable": 3}


def c_tables(rows: tuple[Variable, ...], prefix: str, what: str = "variable", note: str = "") -> list[str]:
    """C tables of ``rows`` (index vr - 1) for a model core: ``<prefix>_START``, ``_MIN``, ``_MAX``
    (no bound: +-DBL_MAX), ``_IS_INT``, ``_CAUSALITY``, ``_VARIABILITY`` and ``_NAME``, the data of
    the generic checks in ``model_core.h`` (:c:func:`ds_check_set`). Shared by every FMU of the
    toolchain (the drillstring and the controller)."""
    n = len(rows)
    big = repr(1.7976931348623157e308)

    def num(x, default):
        return default if x is None else repr(float(x))
    return [
        f"/* per {what}, index vr-1: start{' (' + note + ')' if note else ''}, accepted range [min, max],",
        "   1 if Integer, causality (0 input, 1 output, 2 parameter),",
        "   variability (0 continuous, 1 discrete, 2 fixed, 3 tunable), name */",
        f"static const double {prefix}_START[{n}] = {{{', '.join(num(v.start, '0.0') for v in rows)}}};",
        f"static const double {prefix}_MIN[{n}] = {{{', '.join(num(v.min, '-' + big) for v in rows)}}};",
        f"static const double {prefix}_MAX[{n}] = {{{', '.join(num(v.max, big) for v in rows)}}};",
        f"static const unsigned char {prefix}_IS_INT[{n}] = {{{', '.join('1' if v.kind == 'Integer' else '0' for v in rows)}}};",
        f"static const unsigned char {prefix}_CAUSALITY[{n}] = {{{', '.join(str(_CAUS[v.causality]) for v in rows)}}};",
        f"static const unsigned char {prefix}_VARIABILITY[{n}] = {{{', '.join(str(_VARI[v.variability]) for v in rows)}}};",
        f"static const char *const {prefix}_NAME[{n}] = {{{', '.join(chr(34) + v.name + chr(34) for v in rows)}}};",
    ]


def c_header() -> str:
    """C header with the value references of the fixed variables and the per-node layout."""
    lines = [
        "/* Generated by fmu/variables.py: do not edit. Value references of the drillstring FMU. */",
        "#ifndef DS_VARIABLES_H", "#define DS_VARIABLES_H", "",
        "enum ds_vr {",
    ]
    for i, row in enumerate(_FIXED):
        lines.append(f"    VR_{row[0].upper()} = {i + 1},")
    lines += [
        f"    VR_N_FIXED = {N_FIXED},",
        f"    VR_DYN_BASE = {VR_DYN_BASE}  /* lateral_1; then contact_force_k, q_i, qd_i in blocks */",
        "};", "",
        "/* per-node and modal blocks: lateral_k = VR_DYN_BASE + k-1, contact_force_k = VR_DYN_BASE + n_out + k-1,",
        "   q_i = VR_DYN_BASE + 2 n_out + i-1, qd_i = VR_DYN_BASE + 2 n_out + n + i-1 */",
    ]
    lines += c_tables(variable_table(N_KICK_MAX, 0, model="full")[:N_FIXED], "DS", "fixed variable",
                      "case-dependent starts are overridden from resources")
    lines += ["#endif", ""]
    return "\n".join(lines)


def write_c_header(path: str | Path) -> Path:
    """Write :func:`c_header` to ``path`` and return it."""
    path = Path(path)
    path.write_text(c_header())
    return path


def render_markdown(n_modes_example: int = 2, n_out_example: int = 2) -> str:
    """Markdown table of the variables (``docs/fmu-variables.md``)."""
    rows = variable_table(n_modes_example, n_out_example)
    txt = [
        "# Drillstring FMU variables",
        "",
        "Generated from `fmu/variables.py` (`python -m fmu.variables` rewrites this page).",
        "Value references are given in table order. The first "
        f"{N_FIXED} are the same in every exported FMU; the per-node outputs and the modal",
        "coordinates follow, their number depends on the export (`n_out` output nodes, `n` modes):",
        "`lateral_k` = " f"{VR_DYN_BASE} + k-1, `contact_force_k` = {VR_DYN_BASE} + n_out + k-1, "
        f"`q_i` = {VR_DYN_BASE} + 2 n_out + i-1, `qd_i` = {VR_DYN_BASE} + 2 n_out + n + i-1.",
        "Starts written `case` are taken from the quasi-static state of the exported case.",
        "Physics, laws and units: `docs/fmu.md`. Shown for n_out = "
        f"{n_out_example}, n = {n_modes_example}.",
        "",
        "Inputs and parameters outside [min, max] are rejected (Error naming the variable, the value and the",
        "range). 'depends on': the inputs an output changes with at the same communication point",
        "(ModelStructure dependencies; '-': none, a function of the state).",
        "",
        "| vr | name | type | causality | variability | unit | start | min | max | depends on | description |",
        "|---:|---|---|---|---|---|---|---|---|---|---|",
    ]
    case_dependent = {"omega_td_set", "torque_motor", "wob_set", "k_bit", "c_bit"}
    for v in rows:
        start = "case" if v.name in case_dependent else ("" if v.start is None else f"{v.start:g}")
        lo = "" if v.min is None else f"{v.min:g}"
        hi = "" if v.max is None else ("n" if v.name == "kick_mode" else f"{v.max:g}")
        dep = (", ".join(f"`{d}`" for d in v.depends) or "-") if v.causality == "output" else ""
        txt.append(f"| {v.vr} | `{v.name}` | {v.kind} | {v.causality} | {v.variability} | "
                   f"{v.unit or '-'} | {start} | {lo} | {hi} | {dep} | {v.description} |")
    full = variable_table(n_modes_example, n_out_example, model="full")[N_FIXED + 2 * n_out_example:]
    txt += ["", "## Full-order FMU only (`export-fmu --model full`)", "",
            "No `q_i`, `qd_i`; after `contact_force_k` (vr = " f"{VR_DYN_BASE} + 2 n_out + k-1, shown for n_out = "
            f"{n_out_example}):", "",
            "| vr | name | type | causality | variability | unit | description |", "|---:|---|---|---|---|---|---|"]
    for v in full:
        txt.append(f"| {v.vr} | `{v.name}` | {v.kind} | {v.causality} | {v.variability} | {v.unit or '-'} | "
                   f"{v.description} |")
    return "\n".join(txt) + "\n"


if __name__ == "__main__":  # pragma: no cover
    root = Path(__file__).resolve().parents[1]
    (root / "docs" / "fmu-variables.md").write_text(render_markdown())
    write_c_header(root / "fmu" / "c" / "variables.h")
