"""The top-drive controller as a native FMI 2.0 / 3.0 Co-Simulation FMU (no Python inside).

The model core ``fmu/c/controller/controller_model.c`` implements the model-core API
``fmu/c/model_core.h``; this module gives only what is the controller's own: its variable table
(:func:`variable_table`: value references, starts, ranges and output dependencies), its C header
``fmu/c/controller/variables.h`` (``python -m cosim.controller_fmu`` rewrites it; a test checks
that it is current), the parameters reproducing a :class:`ControllerParams`, and its
:class:`drillstring.fmu.build.FmuSpec`. Model description, build description, FMI layers,
compiler flags, token, documentation, licence and archive come from the one FMU toolchain
(:mod:`drillstring.fmu.build`), the same as for the drillstring FMU. The control law is the one
of :mod:`drillstring.cosim.controller` (the same floating-point operations; docs/cosim.md,
"Top-drive controller"). The FMU is generic (no resources): gains, limits, mode and the initial
integrator value are parameters.
"""
from __future__ import annotations

from pathlib import Path

from drillstring.cosim.controller import MODES, ControllerParams
from drillstring.fmu.build import C_DIR, FmuSpec, package, token
from drillstring.fmu.documentation import index_html
from drillstring.fmu.variables import Variable, c_tables

MODEL_IDENTIFIER = "topdrive_controller"
CORE_DIR = C_DIR / "controller"
CORE_FILES = (CORE_DIR / "controller_model.c", C_DIR / "ds_log.h")

_P = ControllerParams()
# name, kind, causality, variability, unit, start, description
_TABLE: tuple[tuple, ...] = (
    ("omega_set", "Real", "input", "continuous", "rad/s", 0.0, "speed set-point"),
    ("omega_surface", "Real", "input", "continuous", "rad/s", 0.0,
     "measured surface (top-drive) speed, drillstring output omega_surface"),
    ("torque_surface", "Real", "input", "continuous", "N.m", 0.0,
     "measured string torque at the surface, drillstring output torque_surface"),
    ("torque_ff", "Real", "input", "continuous", "N.m", 0.0, "feed-forward torque added to the command"),
    ("torque_motor", "Real", "output", "continuous", "N.m", None,
     "motor torque command sat(kp e + I + torque_ff, +-torque_limit), to drillstring torque_motor"),
    ("omega_ref", "Real", "output", "continuous", "rad/s", None,
     "speed reference: omega_set, minus k_torque (torque_surface - torque_mean) in soft torque"),
    ("torque_mean", "Real", "output", "continuous", "N.m", None,
     "slow mean T_bar of torque_surface (low-pass tau_torque; soft torque only)"),
    ("integral", "Real", "output", "continuous", "N.m", None, "integrator state I"),
    ("mode", "Integer", "parameter", "fixed", "", 0, "0: PI on the surface speed; 1: soft torque"),
    ("kp", "Real", "parameter", "tunable", "N.m.s/rad", _P.kp, "proportional gain (> 0)"),
    ("ki", "Real", "parameter", "tunable", "N.m/rad", _P.ki, "integral gain (>= 0)"),
    ("k_torque", "Real", "parameter", "tunable", "rad/(s.N.m)", _P.k_torque,
     "soft-torque feedback gain k_T (>= 0)"),
    ("tau_torque", "Real", "parameter", "tunable", "s", _P.tau_torque,
     "time constant of the mean string torque (> 0)"),
    ("torque_limit", "Real", "parameter", "tunable", "N.m", _P.torque_limit, "largest motor torque magnitude (> 0)"),
    ("torque_init", "Real", "parameter", "fixed", "N.m", 0.0,
     "initial integrator value I(t0) and mean torque T_bar(t0): the static surface torque (bumpless start)"),
)
#: outputs -> the inputs they depend on at the same time (direct feedthrough; torque_surface acts
#: on torque_motor and omega_ref in soft torque only, the declaration covers both modes). The
#: mean torque and the integrator are states: they change only in doStep.
DEPENDS = {"torque_motor": ("omega_set", "omega_surface", "torque_surface", "torque_ff"),
           "omega_ref": ("omega_set", "torque_surface"), "torque_mean": (), "integral": ()}
#: accepted ranges (inclusive) of the inputs and parameters
RANGES = {"omega_set": (-60.0, 60.0), "omega_surface": (-1.0e3, 1.0e3), "torque_surface": (-1.0e8, 1.0e8),
          "torque_ff": (-1.0e7, 1.0e7), "mode": (0, 1), "kp": (1.0e-6, 1.0e9), "ki": (0.0, 1.0e10),
          "k_torque": (0.0, 1.0), "tau_torque": (1.0e-4, 1.0e4), "torque_limit": (1.0, 1.0e7),
          "torque_init": (-1.0e7, 1.0e7)}
#: DefaultExperiment: the drillstring FMU's
EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "tolerance": 1.0e-4, "stepSize": 1.0e-3}
DESCRIPTION = "top-drive speed controller: PI with anti-windup and torque limit, or soft torque"
LAW = """<pre>omega_ref = omega_set                                       (mode 0, PI)
omega_ref = omega_set - k_torque (torque_surface - T_bar)   (mode 1, soft torque)
e = omega_ref - omega_surface
raw = kp e + I + torque_ff,   torque_motor = min(max(raw, -torque_limit), torque_limit)
over [t, t + h], inputs held:  I += ki e h  unless the command is saturated in the direction of e
                               T_bar += (1 - exp(-h / tau_torque)) (torque_surface - T_bar)
I(t0) = T_bar(t0) = torque_init</pre>"""


def variable_table() -> tuple[Variable, ...]:
    """The controller FMU variables; value references 1, 2, ... in table order."""
    return tuple(Variable(name, i, kind, caus, var, unit, start, desc, *RANGES.get(name, (None, None)),
                          DEPENDS.get(name, ()))
                 for i, (name, kind, caus, var, unit, start, desc) in enumerate(_TABLE, start=1))


def fmu_parameters(params: ControllerParams, torque0: float = 0.0) -> dict:
    """FMU start values reproducing the Python unit ``TopDriveController(params, torque0)``."""
    return {"mode": MODES.index(params.mode), "kp": params.kp, "ki": params.ki,
            "k_torque": params.k_torque, "tau_torque": params.tau_torque,
            "torque_limit": params.torque_limit, "torque_init": float(torque0)}


def c_header() -> str:
    """C header with the value references and the per-variable tables of the controller core."""
    rows = variable_table()
    lines = ["/* Generated by cosim/controller_fmu.py: do not edit. Value references of the top-drive",
             "   controller FMU. */", "#ifndef CTL_VARIABLES_H", "#define CTL_VARIABLES_H", "",
             "enum ctl_vr {"]
    lines += [f"    VR_{v.name.upper()} = {v.vr}," for v in rows]
    lines += [f"    VR_N_VARS = {len(rows)}", "};", ""]
    lines += c_tables(rows, "CTL")
    lines += ["#endif", ""]
    return "\n".join(lines)


def controller_spec() -> FmuSpec:
    """The :class:`FmuSpec` of the controller FMU."""
    rows = variable_table()
    return FmuSpec(model_identifier=MODEL_IDENTIFIER, model_name=MODEL_IDENTIFIER, description=DESCRIPTION,
                   variables=rows, core_files=CORE_FILES, header=c_header(), experiment=EXPERIMENT,
                   annotation=('<controller xmlns="urn:drillstring:controller" modes="0: PI, 1: soft torque" '
                               'discardRollsBack="true"/>'),
                   documentation=index_html("top-drive controller FMU", DESCRIPTION, rows, (("Law", LAW),)))


def guid() -> str:
    """GUID / instantiation token (:func:`drillstring.fmu.build.token`)."""
    return token(controller_spec())


def build_controller_fmu(out_path, fmi_version: int = 2) -> Path:
    """Compile and package the controller FMU (FMI 2.0 or 3.0 Co-Simulation) at ``out_path``.

    Raises
    ------
    ValueError
        ``fmi_version`` not 2 or 3.
    BuildError
        gcc missing or failing (the message holds its output).
    """
    return package(controller_spec(), out_path, fmi_version)


def cached_controller_fmu(cache_dir, fmi_version: int = 2) -> Path:
    """Build the controller FMU once into ``cache_dir``; the file name carries the GUID (a hash of
    the sources), so any source change rebuilds."""
    cache = Path(cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    path = cache / f"{MODEL_IDENTIFIER}-fmi{fmi_version}-{guid()[1:13]}.fmu"
    if not path.is_file():
        tmp = path.with_suffix(".tmp.fmu")
        build_controller_fmu(tmp, fmi_version)
        tmp.replace(path)
    return path


if __name__ == "__main__":  # pragma: no cover
    (CORE_DIR / "variables.h").write_text(c_header())
