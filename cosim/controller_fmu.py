"""The top-drive controller as a native FMI 2.0 / 3.0 Co-Simulation FMU (no Python inside).

The model core ``fmu/c/controller/controller_model.c`` implements the model-core API
``fmu/c/model_core.h``, so the project's generic FMI layers ``fmu/c/fmi2_cs.c`` and
``fmu/c/fmi3_cs.c`` serve it unchanged: the build copies them and the API header next to the
controller core. The control law is the one of :mod:`drillstring.cosim.controller` (the same
floating-point operations; docs/cosim.md, "Top-drive controller").

As for the drillstring FMU (:mod:`drillstring.fmu.variables`, :mod:`drillstring.fmu.model_description`,
:mod:`drillstring.fmu.build`), one variable table (:func:`variable_table`) generates both model
descriptions and the C value-reference header ``fmu/c/controller/variables.h``
(``python -m cosim.controller_fmu`` rewrites it; a test checks that it is current). The GUID /
instantiation token is a hash of the C sources and that header. The FMU is generic (no
resources): gains, limits, mode and the initial integrator value are parameters.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import shutil
import subprocess
import tempfile
import uuid
from pathlib import Path
from xml.sax.saxutils import quoteattr

from drillstring.cosim.controller import MODES, ControllerParams
from drillstring.fmu.build import C_DIR, HEADERS, PLATFORM_DIR, WRAPPER, BuildError, zip_dir
from drillstring.fmu.variables import Variable

MODEL_IDENTIFIER = "topdrive_controller"
CORE_DIR = C_DIR / "controller"
CORE_SOURCES = ("controller_model.c",)

#: units of the controller variables: name -> SI base-unit exponents
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "rad/(s.N.m)": {"rad": 1, "kg": -1, "m": -2, "s": 1},
}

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
#: outputs -> the inputs they depend on at the same time (direct feedthrough)
DEPENDS = {"torque_motor": ("omega_set", "omega_surface", "torque_surface", "torque_ff"),
           "omega_ref": ("omega_set", "torque_surface"), "torque_mean": ("torque_surface",),
           "integral": ()}


def variable_table() -> tuple[Variable, ...]:
    """The controller FMU variables; value references 1, 2, ... in table order."""
    return tuple(Variable(name, i, kind, caus, var, unit, start, desc)
                 for i, (name, kind, caus, var, unit, start, desc) in enumerate(_TABLE, start=1))


def fmu_parameters(params: ControllerParams, torque0: float = 0.0) -> dict:
    """FMU start values reproducing the Python unit ``TopDriveController(params, torque0)``."""
    return {"mode": MODES.index(params.mode), "kp": params.kp, "ki": params.ki,
            "k_torque": params.k_torque, "tau_torque": params.tau_torque,
            "torque_limit": params.torque_limit, "torque_init": float(torque0)}


def c_header() -> str:
    """C header with the value references and the per-variable tables of the controller core."""
    rows = variable_table()
    caus = {"input": 0, "output": 1, "parameter": 2}
    var = {"continuous": 0, "discrete": 1, "fixed": 2, "tunable": 3}
    n = len(rows)
    lines = ["/* Generated by cosim/controller_fmu.py: do not edit. Value references of the top-drive",
             "   controller FMU. */", "#ifndef CTL_VARIABLES_H", "#define CTL_VARIABLES_H", "",
             "enum ctl_vr {"]
    lines += [f"    VR_{v.name.upper()} = {v.vr}," for v in rows]
    lines += [f"    VR_N_VARS = {n}", "};", "",
              "/* per variable, index vr-1: start, 1 if Integer, causality (0 input, 1 output, 2 parameter),",
              "   variability (0 continuous, 1 discrete, 2 fixed, 3 tunable) */",
              f"static const double CTL_START[{n}] = {{"
              + ", ".join(repr(float(v.start or 0.0)) for v in rows) + "};",
              f"static const unsigned char CTL_IS_INT[{n}] = {{"
              + ", ".join("1" if v.kind == "Integer" else "0" for v in rows) + "};",
              f"static const unsigned char CTL_CAUSALITY[{n}] = {{"
              + ", ".join(str(caus[v.causality]) for v in rows) + "};",
              f"static const unsigned char CTL_VARIABILITY[{n}] = {{"
              + ", ".join(str(var[v.variability]) for v in rows) + "};",
              "#endif", ""]
    return "\n".join(lines)


def guid() -> str:
    """GUID / instantiation token: a UUID from the C sources (core and wrappers) and the header."""
    h = hashlib.sha256(c_header().encode())
    for p in [CORE_DIR / n for n in CORE_SOURCES] + [C_DIR / "model_core.h", C_DIR / WRAPPER[2], C_DIR / WRAPPER[3]]:
        h.update(p.read_bytes())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"


def _num(x, kind: str) -> str:
    return str(int(x)) if kind == "Integer" else repr(float(x))


def _head(fmi_version: int, token: str) -> list[str]:
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    key = "guid" if fmi_version == 2 else "instantiationToken"
    desc = "top-drive speed controller: PI with anti-windup and torque limit, or soft torque"
    x = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="{fmi_version}.0" modelName="{MODEL_IDENTIFIER}" {key}="{token}"',
         f'  description={quoteattr(desc)} generationTool="drillstring toolkit (cosim/controller_fmu.py)"',
         f'  generationDateAndTime="{now}" variableNamingConvention="flat"'
         + (' numberOfEventIndicators="0">' if fmi_version == 2 else ">")]
    if fmi_version == 2:
        x += [f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
              '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">',
              '    <SourceFiles>']
        x += [f'      <File name="{s}"/>' for s in ("controller_model.c", WRAPPER[2])]
        x += ['    </SourceFiles>', '  </CoSimulation>']
    else:
        x += [f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
              '    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"'
              ' providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>']
    x.append("  <UnitDefinitions>")
    for name, exps in UNITS.items():
        attrs = " ".join(f'{k}="{v}"' for k, v in exps.items())
        x.append(f'    <Unit name="{name}"><BaseUnit {attrs}/></Unit>')
    x += ["  </UnitDefinitions>", '  <LogCategories>', '    <Category name="logStatusError"/>',
          '    <Category name="logStatusWarning"/>', '    <Category name="logStatusFatal"/>', '  </LogCategories>',
          '  <DefaultExperiment startTime="0.0" stepSize="0.001"/>', '  <ModelVariables>']
    return x


def model_description(fmi_version: int, token: str | None = None) -> str:
    """``modelDescription.xml`` of the controller FMU for FMI ``fmi_version`` (2 or 3)."""
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    rows = variable_table()
    x = _head(fmi_version, token or guid())
    index = {v.name: i for i, v in enumerate(rows, start=1)}  # FMI 2 ScalarVariable index
    if fmi_version == 3:
        x.append('    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"'
                 ' description="simulation time" unit="s"/>')
    for v in rows:
        unit = f' unit="{v.unit}"' if v.kind == "Real" and v.unit else ""
        start = "" if v.start is None else f' start="{_num(v.start, v.kind)}"'
        attrs = (f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" '
                 f'variability="{v.variability}" description={quoteattr(v.description)}')
        if fmi_version == 2:
            x.append(f'    <ScalarVariable {attrs}><{v.kind}{unit}{start}/></ScalarVariable>')
        else:
            x.append(f'    <{"Float64" if v.kind == "Real" else "Int32"} {attrs}{unit}{start}/>')
    x += ['  </ModelVariables>', '  <ModelStructure>']
    outs = [v for v in rows if v.causality == "output"]
    if fmi_version == 2:
        dep = lambda v: " ".join(str(index[n]) for n in DEPENDS[v.name])
        x.append('    <Outputs>')
        x += [f'      <Unknown index="{index[v.name]}" dependencies="{dep(v)}"/>' for v in outs]
        x += ['    </Outputs>', '    <InitialUnknowns>']
        x += [f'      <Unknown index="{index[v.name]}"/>' for v in outs]
        x.append('    </InitialUnknowns>')
    else:
        vrs = {v.name: v.vr for v in rows}
        dep = lambda v: " ".join(str(vrs[n]) for n in DEPENDS[v.name])
        x += [f'    <Output valueReference="{v.vr}" dependencies="{dep(v)}"/>' for v in outs]
        x += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in outs]
    x += ['  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(x)


def build_description_fmi3(token: str) -> str:
    """FMI 3.0 ``sources/buildDescription.xml``."""
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}" description="C99; link with -lm">
    <SourceFileSet language="C99">
      <SourceFile name="controller_model.c"/>
      <SourceFile name="{WRAPPER[3]}"/>
      <PreprocessorDefinition name="DS_GUID" value={quoteattr(token)}/>
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
'''


def write_sources(directory: Path, fmi_version: int) -> Path:
    """Copy the controller core, the generic FMI layer and its headers, and write the generated
    ``variables.h`` and ``ds_config.h`` (GUID)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for name in CORE_SOURCES:
        shutil.copy2(CORE_DIR / name, directory / name)
    shutil.copy2(C_DIR / WRAPPER[fmi_version], directory / WRAPPER[fmi_version])
    for name in HEADERS[fmi_version]:
        shutil.copy2(C_DIR / f"fmi{fmi_version}" / name, directory / name)
    for lic in (C_DIR / f"fmi{fmi_version}").glob("*.txt"):
        shutil.copy2(lic, directory / lic.name)
    (directory / "variables.h").write_text(c_header())
    shutil.copy2(C_DIR / "model_core.h", directory / "model_core.h")
    (directory / "ds_config.h").write_text(f'#define DS_GUID "{guid()}"\n')
    return directory


def build_controller_fmu(out_path, fmi_version: int = 2) -> Path:
    """Compile and package the controller FMU (FMI 2.0 or 3.0 Co-Simulation) at ``out_path``.

    Raises
    ------
    ValueError
        ``fmi_version`` not 2 or 3.
    BuildError
        gcc missing or failing (the message holds its output).
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise BuildError("gcc: not found; expected a C99 compiler on PATH")
    token = guid()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        src = write_sources(root / "sources", fmi_version)
        (root / "modelDescription.xml").write_text(model_description(fmi_version, token))
        if fmi_version == 3:
            (src / "buildDescription.xml").write_text(build_description_fmi3(token))
        so = root / "binaries" / PLATFORM_DIR[fmi_version] / f"{MODEL_IDENTIFIER}.so"
        so.parent.mkdir(parents=True)
        cmd = [gcc, "-O2", "-fPIC", "-shared", "-std=c99", "-fvisibility=hidden", "-Wall", "-Wl,-Bsymbolic",
               "-I", str(src), str(src / "controller_model.c"), str(src / WRAPPER[fmi_version]),
               "-o", str(so), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise BuildError(f"gcc failed ({res.returncode}): {res.stderr.strip()}")
        return zip_dir(root, Path(out_path))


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
