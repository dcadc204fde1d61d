"""SSP 1.0 export of the co-simulation system, so that other FMI hosts can run it.

``write_ssp(path, fmu, scenario)`` writes a ``.ssp`` archive (zip) holding
``SystemStructure.ssd`` and the FMUs under ``resources/``. The SSD describes:

* the component ``drillstring`` (``resources/drillstring.fmu``) with its connectors (inputs,
  the logged outputs and its parameters),
* in the ``pi`` / ``soft_torque`` drives, the component ``controller``: the native top-drive
  controller FMU (``resources/controller.fmu``, :mod:`drillstring.cosim.controller_fmu`) with its inputs
  ``omega_set``, ``omega_surface``, ``torque_surface``, ``torque_ff``, its output
  ``torque_motor`` and its parameters,
* the system connectors: the scenario set-points as system inputs (``omega_set``, ``wob_set``,
  and ``torque_pulse`` in the controller drives) and the system outputs (the drillstring
  outputs, and ``torque_motor`` in the controller drives),
* the connections between them: exactly those of the master, :func:`drillstring.cosim.units.wiring`, with
  the master's ``scenario`` unit as the system itself,
* the parameter values as one inline ``ssv:ParameterSet`` binding: ``drillstring.drive_mode``
  (0 speed, 1 motor torque) and any extra drillstring parameter; ``controller.mode`` (0 PI, 1 soft
  torque), its gains and limits, and ``controller.torque_init`` = the drillstring FMU's start
  ``torque_motor`` (the static surface torque: bumpless start),
* the default experiment (``ssd:DefaultExperiment`` start and stop time), and an annotation
  ``org.drillstring.controller`` repeating the drive mode and gains for readers of the file.

:func:`read_ssp` parses the archive back with ``fmpy.ssp.ssd.read_ssd``, which validates it
against the SSP 1.0 XML schema shipped with fmpy. fmpy's SSP simulator
(``fmpy.ssp.simulation.simulate_ssp``, FMI 2 only) does not apply the SSD's parameter bindings
by itself: pass ``parameter_set=system_parameter_set(path)``. It also starts every connector at
0 and passes values on after each step (a Jacobi scheme, one step of delay on every connection),
so its first step sees zero inputs.
"""
from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from drillstring.cosim.units import FMU_INPUTS, FMU_OUTPUTS, wiring
from drillstring.cosim.scenario import Scenario

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
UNITS = {"omega_td_set": "rad/s", "omega_set": "rad/s", "torque_motor": "N.m", "wob_set": "N",
         "omega_bit": "rad/s", "omega_surface": "rad/s", "torque_surface": "N.m",
         "tob": "N.m", "wob": "N", "hook_load": "N", "bit_lateral": "m", "bit_axial": "m",
         "contact_force_max": "N", "ssi": "", "torque_ff": "N.m", "torque_pulse": "N.m",
         "kp": "N.m.s/rad", "ki": "N.m/rad", "k_torque": "rad/(s.N.m)", "tau_torque": "s",
         "torque_limit": "N.m", "torque_init": "N.m"}
_UNIT_DEF = {"rad/s": 'rad="1" s="-1"', "N.m": 'kg="1" m="2" s="-2"', "N": 'kg="1" m="1" s="-2"',
             "m": 'm="1"', "s": 's="1"', "N.m.s/rad": 'kg="1" m="2" s="-1" rad="-1"',
             "N.m/rad": 'kg="1" m="2" s="-2" rad="-1"', "rad/(s.N.m)": 'kg="-1" m="-2" s="1" rad="1"'}
CONTROLLER_INPUTS = ("omega_set", "omega_surface", "torque_surface", "torque_ff")


@dataclass(frozen=True)
class SspComponent:
    """One FMU of the system: name, archive path, connectors and parameter values."""
    name: str
    source: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[tuple[str, int | float], ...]


def _connector(name: str, kind: str, typ: str = "Real") -> str:
    unit = UNITS.get(name, "")
    u = f' unit="{unit}"' if unit and typ == "Real" else ""
    return (f'<ssd:Connector name={quoteattr(name)} kind="{kind}">'
            f'<ssc:{typ}{u}/></ssd:Connector>')


def _typ(v) -> str:
    return "Integer" if isinstance(v, int) else "Real"


def system_connections(drive: str) -> list[tuple[str, str, str, str]]:
    """``(startElement, startConnector, endElement, endConnector)`` of the system for a drive:
    :func:`drillstring.cosim.units.wiring` with the scenario unit as the system (element ``""``)."""
    el = lambda unit: "" if unit == "scenario" else unit
    return [(el(c.start_unit), c.start_var, el(c.end_unit), c.end_var) for c in wiring(drive)]


def system_description(scenario: Scenario, components: tuple[SspComponent, ...],
                       connections, sys_inputs, sys_outputs) -> str:
    """The ``SystemStructure.ssd`` XML text.

    ``connections`` are ``(startElement, startConnector, endElement, endConnector)`` with ``""``
    for the system; ``sys_outputs`` are ``(element, connector)`` pairs exposed as system outputs
    of the same name."""
    sysc = [_connector(n, "input") for n in sys_inputs]
    sysc += [_connector(n, "output") for _, n in sys_outputs]
    conns = list(connections) + [(e, n, "", n) for e, n in sys_outputs]
    conn_xml = []
    for se, sc_, ee, ec in conns:
        a = (f' startElement="{se}"' if se else "") + f' startConnector="{sc_}"'
        a += (f' endElement="{ee}"' if ee else "") + f' endConnector="{ec}"'
        conn_xml.append(f"<ssd:Connection{a}/>")
    elements, pvals = [], []
    for c in components:
        con = [_connector(n, "input") for n in c.inputs]
        con += [_connector(n, "output") for n in c.outputs]
        con += [_connector(n, "parameter", _typ(v)) for n, v in c.parameters]
        elements.append(f'<ssd:Component name="{c.name}" type="application/x-fmu-sharedlibrary" '
                        f'source="{c.source}"><ssd:Connectors>{"".join(con)}</ssd:Connectors>'
                        '</ssd:Component>')
        pvals += [f'<ssv:Parameter name="{c.name}.{n}"><ssv:{_typ(v)} value="{v!r}"/>'
                  "</ssv:Parameter>" for n, v in c.parameters]
    units = [f'<ssc:Unit name="{u}"><ssc:BaseUnit {d}/></ssc:Unit>' for u, d in _UNIT_DEF.items()]
    drive, d = scenario.drive.mode, scenario.drive
    ann = ""
    if drive != "speed":
        wiring_txt = "".join(f'<connection from="{c.start_unit}.{c.start_var}" '
                             f'to="{c.end_unit}.{c.end_var}"/>' for c in wiring(drive))
        ann = ('<ssd:Annotations><ssc:Annotation type="org.drillstring.controller">'
               f'<controller xmlns="urn:drillstring:controller" mode="{drive}" kp="{d.kp!r}" '
               f'ki="{d.ki!r}" k_torque="{d.k_torque!r}" tau_torque="{d.tau_torque!r}" '
               f'torque_limit="{d.torque_limit!r}" component="controller">{wiring_txt}'
               "</controller></ssc:Annotation></ssd:Annotations>")
    t0, t1 = scenario.start_time, scenario.start_time + scenario.duration
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<ssd:SystemStructureDescription {NS} version="1.0" name={quoteattr(scenario.name)}>'
        '<ssd:System name="drillstring_system">'
        f'<ssd:Connectors>{"".join(sysc)}</ssd:Connectors>'
        '<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
        f'<ssv:ParameterSet version="1.0" name="parameters"><ssv:Parameters>{"".join(pvals)}'
        '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
        '</ssd:ParameterBindings>'
        f'<ssd:Elements>{"".join(elements)}</ssd:Elements>'
        f'<ssd:Connections>{"".join(conn_xml)}</ssd:Connections>'
        '</ssd:System>'
        f'<ssd:Units>{"".join(units)}</ssd:Units>'
        f'<ssd:DefaultExperiment startTime="{t0!r}" stopTime="{t1!r}"/>'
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
        Drive mode and gains, start and stop time.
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
    drive = scenario.drive.mode
    params = {"drive_mode": 0 if drive == "speed" else 1,
              **{k: v for k, v in (parameters or {}).items() if k in names}}
    ds = SspComponent("drillstring", "resources/drillstring.fmu",
                      tuple(n for n in FMU_INPUTS if n in names),
                      tuple(n for n in FMU_OUTPUTS if n in names), tuple(params.items()))
    components, sys_outputs = [ds], [("drillstring", n) for n in ds.outputs]
    conns = [c for c in system_connections(drive) if c[2] != "drillstring" or c[3] in ds.inputs]
    sys_inputs = list(dict.fromkeys(c[1] for c in conns if c[0] == ""))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        if drive != "speed":
            d = scenario.drive
            cp = ControllerParams(drive, d.kp, d.ki, d.k_torque, d.tau_torque, d.torque_limit)
            v = names.get("torque_motor")
            torque0 = float(v.start) if v is not None and v.start not in (None, "") else 0.0
            if controller_fmu is None:
                controller_fmu = build_controller_fmu(Path(tmp) / "controller.fmu",
                                                      3 if md.fmiVersion.startswith("3") else 2)
            components.append(SspComponent("controller", "resources/controller.fmu",
                                           CONTROLLER_INPUTS, ("torque_motor",),
                                           tuple(fmu_parameters(cp, torque0).items())))
            sys_outputs.append(("controller", "torque_motor"))
        xml = system_description(scenario, tuple(components), conns, sys_inputs, sys_outputs)
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", xml)
            z.write(fmu_path, "resources/drillstring.fmu")
            if drive != "speed":
                z.write(controller_fmu, "resources/controller.fmu")
    return path


def read_ssp(path):
    """Parse and schema-validate an ``.ssp`` (``fmpy.ssp.ssd.read_ssd``); returns its SSD."""
    from fmpy.ssp.ssd import read_ssd
    return read_ssd(str(path), validate=True)


def system_parameter_set(path):
    """The SSD's inline system ``ParameterSet`` (fmpy object), for
    ``fmpy.ssp.simulation.simulate_ssp(..., parameter_set=...)``."""
    return read_ssp(path).system.parameterBindings[0].parameterValues[0]
