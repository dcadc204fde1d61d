"""FMI 2.0 and 3.0 ``modelDescription.xml`` (and FMI 3 ``buildDescription.xml``) from the one
variable table of :mod:`drillstring.fmu.variables`."""
from __future__ import annotations

import datetime as _dt
from xml.sax.saxutils import quoteattr

from .variables import UNITS, Variable

MODEL_IDENTIFIER = "drillstring"
SOURCES = ("drillstring_model.c",)


def _units_xml() -> list[str]:
    out = ["  <UnitDefinitions>"]
    for name, exps in UNITS.items():
        attrs = " ".join(f'{k}="{v}"' for k, v in exps.items())
        out.append(f'    <Unit name="{name}"><BaseUnit {attrs}/></Unit>')
    out.append("  </UnitDefinitions>")
    return out


def _num(x: float | int, kind: str) -> str:
    return str(int(x)) if kind == "Integer" else repr(float(x))


def model_description_fmi2(variables: tuple[Variable, ...], guid: str, description: str, step: float = 1e-3) -> str:
    """FMI 2.0 Co-Simulation model description."""
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    x = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="2.0" modelName="drillstring" guid="{guid}"',
         f'  description={quoteattr(description)} generationTool="drillstring toolkit (fmu/export.py)"',
         f'  generationDateAndTime="{now}" variableNamingConvention="flat" numberOfEventIndicators="0">',
         f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
         '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">',
         '    <SourceFiles>']
    x += [f'      <File name="{s}"/>' for s in SOURCES + ("fmi2_cs.c",)]
    x += ['    </SourceFiles>', '  </CoSimulation>']
    x += _units_xml()
    x += ['  <LogCategories>', '    <Category name="logStatusError"/>', '    <Category name="logStatusWarning"/>',
          '    <Category name="logStatusFatal"/>', '  </LogCategories>',
          f'  <DefaultExperiment startTime="0.0" stepSize="{step!r}"/>', '  <ModelVariables>']
    outputs = []
    for i, v in enumerate(variables, start=1):
        attrs = f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
        if v.causality == "output":
            outputs.append(i)
        x.append(f'    <ScalarVariable {attrs} description={quoteattr(v.description)}>')
        t = []
        if v.kind == "Real" and v.unit:
            t.append(f'unit="{v.unit}"')
        if v.start is not None:
            t.append(f'start="{_num(v.start, v.kind)}"')
        x.append(f'      <{v.kind} {" ".join(t)}/>'.replace(" />", "/>"))
        x.append('    </ScalarVariable>')
    x += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    x += [f'      <Unknown index="{i}"/>' for i in outputs]
    x += ['    </Outputs>', '    <InitialUnknowns>']
    x += [f'      <Unknown index="{i}"/>' for i in outputs]
    x += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(x)


def model_description_fmi3(variables: tuple[Variable, ...], token: str, description: str, step: float = 1e-3) -> str:
    """FMI 3.0 Co-Simulation model description."""
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    x = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="3.0" modelName="drillstring" instantiationToken="{token}"',
         f'  description={quoteattr(description)} generationTool="drillstring toolkit (fmu/export.py)"',
         f'  generationDateAndTime="{now}" variableNamingConvention="flat">',
         f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
         '    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"'
         ' providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>']
    x += _units_xml()
    x += ['  <LogCategories>', '    <Category name="logStatusError"/>', '    <Category name="logStatusWarning"/>',
          '    <Category name="logStatusFatal"/>', '  </LogCategories>',
          f'  <DefaultExperiment startTime="0.0" stepSize="{step!r}"/>', '  <ModelVariables>',
          '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"'
          ' description="simulation time" unit="s"/>']
    outputs = []
    for v in variables:
        tag = "Float64" if v.kind == "Real" else "Int32"
        attrs = f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
        if v.causality == "output":
            outputs.append(v.vr)
        extra = ""
        if v.kind == "Real" and v.unit:
            extra += f' unit="{v.unit}"'
        if v.start is not None:
            extra += f' start="{_num(v.start, v.kind)}"'
        x.append(f'    <{tag} {attrs} description={quoteattr(v.description)}{extra}/>')
    x += ['  </ModelVariables>', '  <ModelStructure>']
    x += [f'    <Output valueReference="{vr}"/>' for vr in outputs]
    x += [f'    <InitialUnknown valueReference="{vr}"/>' for vr in outputs]
    x += ['  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(x)


def build_description_fmi3(guid_define: str) -> str:
    """FMI 3.0 ``sources/buildDescription.xml``."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in SOURCES + ("fmi3_cs.c",))
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}" description="C99; link with -lm">
    <SourceFileSet language="C99">
{files}
      <PreprocessorDefinition name="DS_GUID" value={quoteattr(guid_define)}/>
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
'''
