"""FMI 2.0 and 3.0 ``modelDescription.xml`` and FMI 3 ``buildDescription.xml`` of any FMU of the
toolchain (:class:`drillstring.fmu.build.FmuSpec`), from its one variable table.

What a host reads here: the variables with units, starts and accepted ranges (``min``/``max``,
values outside are rejected by the binary), the output dependencies of ``ModelStructure`` (the
variable table's ``depends``: an output lists the inputs it depends on at the same communication
point; an empty list means none, so a host sees no algebraic loop where there is none), the
default experiment (start, stop, tolerance, communication step), ``generationTool`` with the
version and commit, and the vendor annotation. No generation date is written (reproducible
archives) unless ``SOURCE_DATE_EPOCH`` is set.
"""
from __future__ import annotations

import datetime as _dt
import os
from xml.sax.saxutils import escape, quoteattr

from .spec import WRAPPER, FmuSpec, generation_tool
from .variables import Variable

#: The drillstring FMU's model identifier (the controller's is in drillstring.cosim.controller_fmu).
MODEL_IDENTIFIER = "drillstring"
TOOL = "drillstring"
ANNOTATION_TYPE = "org.drillstring.toolkit"
LOG_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")


def _num(x: float | int, kind: str) -> str:
    return str(int(x)) if kind == "Integer" else repr(float(x))


def _date_attr() -> str:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if not epoch:
        return ""
    t = _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f' generationDateAndTime="{t}"'


def _units_xml(spec: FmuSpec) -> list[str]:
    used = [u for u in spec.units if any(v.unit == u for v in spec.variables)]
    if any(v.unit == "s" for v in spec.variables) or "s" in spec.units:
        used = list(dict.fromkeys(["s", *used]))  # time [s] (FMI 3 independent variable)
    out = ["  <UnitDefinitions>"]
    for name in used:
        attrs = " ".join(f'{k}="{v}"' for k, v in spec.units[name].items())
        out.append(f'    <Unit name="{name}"><BaseUnit {attrs}/></Unit>')
    out.append("  </UnitDefinitions>")
    return out


def _experiment(spec: FmuSpec) -> str:
    e = {"startTime": 0.0, **spec.experiment}
    attrs = " ".join(f'{k}="{float(e[k])!r}"' for k in ("startTime", "stopTime", "tolerance", "stepSize") if k in e)
    return f"  <DefaultExperiment {attrs}/>"


def _type_attrs(v: Variable) -> str:
    t = []
    if v.kind == "Real" and v.unit:
        t.append(f'unit="{v.unit}"')
    if v.min is not None:
        t.append(f'min="{_num(v.min, v.kind)}"')
    if v.max is not None:
        t.append(f'max="{_num(v.max, v.kind)}"')
    if v.start is not None:
        t.append(f'start="{_num(v.start, v.kind)}"')
    return " ".join(t)


def _check_depends(spec: FmuSpec) -> None:
    inputs = {v.name for v in spec.variables if v.causality == "input"}
    for v in spec.variables:
        bad = set(v.depends) - inputs
        if bad or (v.depends and v.causality != "output"):
            raise ValueError(f"{v.name}.depends: got {v.depends}; expected inputs of an output ({sorted(inputs)})")


def model_description(spec: FmuSpec, fmi_version: int, token: str) -> str:
    """``modelDescription.xml`` of ``spec`` for FMI ``fmi_version`` (2 or 3) with the given token."""
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    _check_depends(spec)
    return (_fmi2 if fmi_version == 2 else _fmi3)(spec, token)


def _head(spec: FmuSpec, version: str, key: str, token: str, extra: str) -> list[str]:
    return ['<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="{version}" modelName={quoteattr(spec.model_name)} {key}="{token}"',
            f'  description={quoteattr(spec.description)} generationTool={quoteattr(generation_tool())}'
            f'{_date_attr()}',
            f'  variableNamingConvention="flat"{extra}>']


def _fmi2(spec: FmuSpec, token: str) -> str:
    x = _head(spec, "2.0", "guid", token, ' numberOfEventIndicators="0"')
    x += [f'  <CoSimulation modelIdentifier="{spec.model_identifier}" canHandleVariableCommunicationStepSize="true"',
          '    canInterpolateInputs="false" canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
          ' canNotUseMemoryManagementFunctions="true">',
          '    <SourceFiles>']
    x += [f'      <File name="{s}"/>' for s in spec.c_sources + (WRAPPER[2],)]
    x += ['    </SourceFiles>', '  </CoSimulation>']
    x += _units_xml(spec)
    x += ['  <LogCategories>'] + [f'    <Category name="{c}"/>' for c in LOG_CATEGORIES] + ['  </LogCategories>']
    x.append(_experiment(spec))
    if spec.annotation:
        x += ['  <VendorAnnotations>', f'    <Tool name="{TOOL}">{spec.annotation}</Tool>', '  </VendorAnnotations>']
    x.append('  <ModelVariables>')
    index = {v.name: i for i, v in enumerate(spec.variables, start=1)}  # ScalarVariable index
    for v in spec.variables:
        attrs = f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
        x.append(f'    <ScalarVariable {attrs} description={quoteattr(v.description)}>')
        x.append(f'      <{v.kind} {_type_attrs(v)}/>'.replace(" />", "/>"))
        x.append('    </ScalarVariable>')
    outs = [v for v in spec.variables if v.causality == "output"]
    x += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    x += [f'      <Unknown index="{index[v.name]}" dependencies="{" ".join(str(index[n]) for n in v.depends)}"/>'
          for v in outs]
    x += ['    </Outputs>', '    <InitialUnknowns>']
    x += [f'      <Unknown index="{index[v.name]}"/>' for v in outs]
    x += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(x)


def _fmi3(spec: FmuSpec, token: str) -> str:
    x = _head(spec, "3.0", "instantiationToken", token, "")
    x += [f'  <CoSimulation modelIdentifier="{spec.model_identifier}" canHandleVariableCommunicationStepSize="true"',
          '    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"'
          ' providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"'
          ' mightReturnEarlyFromDoStep="false"/>']
    x += _units_xml(spec)
    x += ['  <LogCategories>'] + [f'    <Category name="{c}"/>' for c in LOG_CATEGORIES] + ['  </LogCategories>']
    x.append(_experiment(spec))
    x += ['  <ModelVariables>',
          '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"'
          ' description="simulation time" unit="s"/>']
    vrs = {v.name: v.vr for v in spec.variables}
    for v in spec.variables:
        tag = "Float64" if v.kind == "Real" else "Int32"
        attrs = f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
        t = _type_attrs(v)
        x.append(f'    <{tag} {attrs} description={quoteattr(v.description)}{" " + t if t else ""}/>')
    outs = [v for v in spec.variables if v.causality == "output"]
    x += ['  </ModelVariables>', '  <ModelStructure>']
    x += [f'    <Output valueReference="{v.vr}" dependencies="{" ".join(str(vrs[n]) for n in v.depends)}"/>'
          for v in outs]
    x += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in outs]
    x.append('  </ModelStructure>')
    if spec.annotation:
        x += ['  <Annotations>', f'    <Annotation type="{ANNOTATION_TYPE}">{spec.annotation}</Annotation>',
              '  </Annotations>']
    x += ['</fmiModelDescription>', '']
    return "\n".join(x)


def build_description(spec: FmuSpec) -> str:
    """FMI 3.0 ``sources/buildDescription.xml``: the C99 sources and libm, nothing else needed
    (the identity of the sources is in the shipped ``ds_config.h``, the floating-point contract
    and the symbol visibility are pinned in the sources)."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in spec.c_sources + (WRAPPER[3],))
    desc = escape("C99; every .c file in sources/ with sources/ as include directory; link with libm")
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{spec.model_identifier}" description="{desc}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
    <Library name="m" external="true" description="the C math library (libm)"/>
  </BuildConfiguration>
</fmiBuildDescription>
'''
