"""SSP 1.0 export of the co-simulation system, portable to the SSP hosts in use (fmpy's SSP
runner, libcosim / libcosimpy).

``write_ssp(path, fmu, scenario)`` writes a ``.ssp`` archive (zip) holding
``SystemStructure.ssd`` and the FMUs under ``resources/``. The SSD is written in the subset of
SSP 1.0 that these hosts implement:

* one system, no system-level connectors and no dotted names: every connection goes from an
  element's output connector to an element's input connector (``startElement`` and
  ``endElement`` always given), exactly the FMU-to-FMU connections of the master
  (:func:`drillstring.cosim.components.wiring`);
* the component ``drillstring`` (``resources/drillstring.fmu``) with its connected inputs, the
  logged outputs and its bound parameters as connectors; in the ``pi`` / ``soft_torque`` drives
  the component ``controller`` (the native controller FMU, :mod:`drillstring.cosim.controller_fmu`);
* each component's values as its own inline ``ssd:ParameterBinding`` (one ``ssv:ParameterSet``
  named ``scenario``, parameter names = the FMU's variable names): the parameters
  (``drive_mode``, extra drillstring parameters; the controller's ``mode``, gains, limits and
  ``torque_init`` = the drillstring FMU's start ``torque_motor``, a bumpless start), and the
  scenario's set-points at the start time as start values of the inputs they feed
  (``omega_td_set`` or ``omega_set``, ``wob_set``, ``torque_ff``). An SSD has no signal
  sources: the set-points hold their start values for the whole run (the time profile of the
  scenario stays with ``drillstring run``); inputs fed this way are declared as connectors of
  kind ``parameter`` (a value fixed for the run), so that no host drives them with a signal;
* ``ssd:DefaultExperiment`` (start and stop time) with the OSP annotation
  ``com.opensimulationplatform`` giving libcosim the fixed communication step of the scenario,
  and an annotation ``org.drillstring.scenario`` recording drive, gains and set-point schedule
  for readers of the file.

Hosts: libcosim applies the component parameter sets itself (FMI 2 FMUs only: libcosim has no
FMI 3 import, a limit of the host). fmpy's ``simulate_ssp`` (FMI 2 only) does not read
parameter bindings: pass ``parameter_set=system_parameter_set(path)``, which collects the
component sets under fmpy's names ``component.variable``. fmpy starts every connector at 0 and
passes values on after each step (a Jacobi scheme, one step of delay on every connection), so
its first step sees zero connected inputs.

:func:`read_ssp` parses the archive back with ``fmpy.ssp.ssd.read_ssd``, which validates it
against the SSP 1.0 XML schema shipped with fmpy.
"""
from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from drillstring.cosim.scenario import Scenario, setpoints
from drillstring.cosim.components import FMU_OUTPUTS, wiring
from drillstring.fmu.variables import UNITS

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')
#: scenario set-point -> its value at the start time, keyed like :func:`setpoints`
SETPOINT_OF = {"omega_set": "omega_set", "wob_set": "wob_set", "torque_pulse": "torque_pulse"}
#: ZIP entry date of every member (byte-reproducible archives)
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class SspComponent:
    """One FMU of the system: name, archive path, its variables (name -> (type, unit)), the
    connected inputs and the outputs given as connectors, and its bound values (parameters and
    start values of unconnected inputs)."""
    name: str
    source: str
    types: dict
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    values: tuple[tuple[str, int | float], ...]


def _fmu_types(md) -> dict:
    """name -> (``Real`` or ``Integer``, unit) of an fmpy model description."""
    out = {}
    for v in md.modelVariables:
        t = "Integer" if v.type in ("Integer", "Int32") else "Real"
        out[v.name] = (t, getattr(v, "unit", None) or "")
    return out


def _connector(c: SspComponent, name: str, kind: str) -> str:
    typ, unit = c.types.get(name, ("Real", ""))
    u = f' unit="{unit}"' if unit and typ == "Real" else ""
    return f'<ssd:Connector name={quoteattr(name)} kind="{kind}"><ssc:{typ}{u}/></ssd:Connector>'


def _value(c: SspComponent, name: str, v) -> str:
    typ = c.types.get(name, ("Real", ""))[0]
    val = str(int(v)) if typ == "Integer" else repr(float(v))
    return f'<ssv:Parameter name={quoteattr(name)}><ssv:{typ} value="{val}"/></ssv:Parameter>'


def element_connections(drive: str) -> list[tuple[str, str, str, str]]:
    """``(startElement, startConnector, endElement, endConnector)`` between FMUs for a drive: the
    connections of :func:`drillstring.cosim.components.wiring` that do not start at the scenario."""
    return [(c.start_unit, c.start_var, c.end_unit, c.end_var) for c in wiring(drive) if c.start_unit != "scenario"]


def scenario_start_values(scenario: Scenario, drive: str, omega0: float, wob0: float) -> dict:
    """``{(element, input): value}``: the scenario set-points at the start time on the inputs the
    scenario unit feeds (:func:`drillstring.cosim.components.wiring`); ``omega0``, ``wob0`` are the FMU's
    starts, used when the scenario gives no initial value."""
    sp = setpoints(scenario, np.array([scenario.start_time]), omega0, wob0)
    return {(c.end_unit, c.end_var): float(sp[SETPOINT_OF[c.start_var]][0])
            for c in wiring(drive) if c.start_unit == "scenario"}


def system_description(scenario: Scenario, components: tuple[SspComponent, ...], connections) -> str:
    """The ``SystemStructure.ssd`` XML text (module docstring)."""
    used_units = set()
    elements = []
    for c in components:
        bound = {n for n, _ in c.values}
        con = [_connector(c, n, "input") for n in c.inputs]
        con += [_connector(c, n, "output") for n in c.outputs]
        con += [_connector(c, n, "parameter") for n, _ in c.values if n not in c.inputs]
        used_units |= {c.types[n][1] for n in (*c.inputs, *c.outputs, *bound) if n in c.types and c.types[n][0] == "Real"}
        pb = ""
        if c.values:
            pb = ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                  '<ssv:ParameterSet version="1.0" name="scenario"><ssv:Parameters>'
                  + "".join(_value(c, n, v) for n, v in c.values)
                  + '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
                  '</ssd:ParameterBindings>')
        elements.append(f'<ssd:Component name="{c.name}" type="application/x-fmu-sharedlibrary" '
                        f'source="{c.source}"><ssd:Connectors>{"".join(con)}</ssd:Connectors>{pb}'
                        '</ssd:Component>')
    conn_xml = "".join(f'<ssd:Connection startElement="{se}" startConnector="{sc_}" endElement="{ee}" '
                       f'endConnector="{ec}"/>' for se, sc_, ee, ec in connections)
    units = "".join(f'<ssc:Unit name="{u}"><ssc:BaseUnit {" ".join(f"{k}={chr(34)}{x}{chr(34)}" for k, x in UNITS[u].items())}/>'
                    '</ssc:Unit>' for u in sorted(used_units) if u in UNITS)
    d = scenario.drive
    sched = "".join(f'<change at="{ch.at!r}" to="{ch.to!r}" ramp="{ch.ramp!r}"/>' for ch in scenario.rpm.changes)
    ann = ('<ssd:Annotations><ssc:Annotation type="org.drillstring.scenario">'
           f'<scenario xmlns="urn:drillstring:scenario" name={quoteattr(scenario.name)} drive="{d.mode}" '
           f'kp="{d.kp!r}" ki="{d.ki!r}" k_torque="{d.k_torque!r}" tau_torque="{d.tau_torque!r}" '
           f'torque_limit="{d.torque_limit!r}" step="{scenario.step!r}">'
           f'<rpm>{sched}</rpm></scenario></ssc:Annotation></ssd:Annotations>')
    t0, t1 = scenario.start_time, scenario.start_time + scenario.duration
    osp = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
           f'<osp:FixedStepAlgorithm baseStepSize="{scenario.step!r}"/></osp:Algorithm></ssc:Annotation>'
           '</ssd:Annotations>')
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<ssd:SystemStructureDescription {NS} version="1.0" name={quoteattr(scenario.name)}>'
        '<ssd:System name="drillstring_system">'
        f'<ssd:Elements>{"".join(elements)}</ssd:Elements>'
        + (f'<ssd:Connections>{conn_xml}</ssd:Connections>' if conn_xml else "")
        + '</ssd:System>'
        + (f'<ssd:Units>{units}</ssd:Units>' if units else "")
        + f'<ssd:DefaultExperiment startTime="{t0!r}" stopTime="{t1!r}">{osp}</ssd:DefaultExperiment>'
        f"{ann}"
        "</ssd:SystemStructureDescription>\n")


def write_ssp(path, fmu_path, scenario: Scenario, parameters=None, controller_fmu=None) -> Path:
    """Write the ``.ssp`` archive (SSD + the FMUs under ``resources/``); returns its path.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` to write.
    fmu_path : str or Path
        Drillstring FMU (variables of docs/fmu-variables.md).
    scenario : Scenario
        Drive mode and gains, start and stop time, set-points (their start values are bound).
    parameters : dict, optional
        Extra drillstring parameter values (names the FMU does not have are left out).
    controller_fmu : str or Path, optional
        Controller FMU for the ``pi`` / ``soft_torque`` drives (default: built now, same FMI
        version as the drillstring FMU).
    """
    from fmpy import read_model_description

    from drillstring.cosim.controller import ControllerParams
    from drillstring.cosim.controller_fmu import build_controller_fmu, fmu_parameters
    md = read_model_description(str(fmu_path), validate=False)
    names = {v.name: v for v in md.modelVariables}

    def start(name: str) -> float:
        v = names.get(name)
        return float(v.start) if v is not None and v.start not in (None, "") else 0.0
    drive = scenario.drive.mode
    conns = [c for c in element_connections(drive) if c[2] != "drillstring" or c[3] in names]
    sv = scenario_start_values(scenario, drive, start("omega_td_set"), start("wob_set"))
    ds_values = {"drive_mode": 0 if drive == "speed" else 1,
                 **{k: v for k, v in (parameters or {}).items() if k in names},
                 **{n: v for (e, n), v in sv.items() if e == "drillstring" and n in names}}
    ds = SspComponent("drillstring", "resources/drillstring.fmu", _fmu_types(md),
                      tuple(c[3] for c in conns if c[2] == "drillstring"),
                      tuple(n for n in FMU_OUTPUTS if n in names), tuple(ds_values.items()))
    components = [ds]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        if drive != "speed":
            d = scenario.drive
            cp = ControllerParams(drive, d.kp, d.ki, d.k_torque, d.tau_torque, d.torque_limit)
            if controller_fmu is None:
                controller_fmu = build_controller_fmu(Path(tmp) / "controller.fmu",
                                                      3 if md.fmiVersion.startswith("3") else 2)
            cmd = read_model_description(str(controller_fmu), validate=False)
            values = {**fmu_parameters(cp, start("torque_motor")),
                      **{n: v for (e, n), v in sv.items() if e == "controller"}}
            components.append(SspComponent("controller", "resources/controller.fmu", _fmu_types(cmd),
                                           tuple(c[3] for c in conns if c[2] == "controller"),
                                           tuple(c[1] for c in conns if c[0] == "controller"),
                                           tuple(values.items())))
        xml = system_description(scenario, tuple(components), conns)
        members = [("SystemStructure.ssd", xml.encode()), ("resources/drillstring.fmu", Path(fmu_path).read_bytes())]
        if drive != "speed":
            members.append(("resources/controller.fmu", Path(controller_fmu).read_bytes()))
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in sorted(members):
                info = zipfile.ZipInfo(name, ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(info, data)
    return path


def read_ssp(path):
    """Parse and schema-validate an ``.ssp`` (``fmpy.ssp.ssd.read_ssd``); returns its SSD."""
    from fmpy.ssp.ssd import read_ssd
    return read_ssd(str(path), validate=True)


def component_values(path) -> dict[str, dict[str, str]]:
    """``{component: {variable: value text}}`` of the SSD's component parameter bindings."""
    out = {}
    for e in read_ssp(path).system.elements:
        vals = {}
        for b in e.parameterBindings:
            for ps in b.parameterValues:
                vals.update({p.name: p.value for p in ps.parameters})
        out[e.name] = vals
    return out


def system_parameter_set(path):
    """The component parameter sets of the SSD as one fmpy ``ParameterSet`` with fmpy's names
    ``component.variable``, for ``fmpy.ssp.simulation.simulate_ssp(..., parameter_set=...)``
    (fmpy does not read parameter bindings itself)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet
    params = [Parameter(name=f"{comp}.{n}", value=v) for comp, vals in component_values(path).items()
              for n, v in vals.items()]
    return ParameterSet(name="scenario", parameters=params)
