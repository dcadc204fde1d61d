"""SSP 1.0 export of the co-simulation system, so that other FMI hosts can run it.

``write_ssp(path, fmu, scenario)`` writes a ``.ssp`` archive (zip) holding
``SystemStructure.ssd`` and ``resources/drillstring.fmu``. The SSD describes:

* the component ``drillstring`` (the FMU) with its connectors (inputs, the logged outputs and
  the ``drive_mode`` parameter),
* the system connectors: the set-points the scenario provides (``omega_set``, ``wob_set``, and
  ``torque_motor`` in the controller drives) and the system outputs,
* the connections between them (:func:`cosim.run.wiring`),
* the parameter values (``drive_mode`` and any extra FMU parameter) as an inline
  ``ssv:ParameterSet`` binding,
* the default experiment (``ssd:DefaultExperiment`` start and stop time).

The top-drive controller of the ``pi`` / ``soft_torque`` drives is a Python unit (no FMU of it
exists); in those drives the system exposes ``torque_motor`` as an input and the surface speed
and torque as outputs, and the controller's mode and gains are recorded in an annotation of type
``org.drillstring.controller`` so that a host can close the same loop.

:func:`read_ssp` parses the archive back with ``fmpy.ssp.ssd.read_ssd``, which validates it
against the SSP 1.0 XML schema shipped with fmpy.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from cosim.run import FMU_OUTPUTS, wiring
from cosim.scenario import Scenario

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
UNITS = {"omega_td_set": "rad/s", "omega_set": "rad/s", "torque_motor": "N.m", "wob_set": "N",
         "omega_bit": "rad/s", "omega_surface": "rad/s", "torque_surface": "N.m",
         "tob": "N.m", "wob": "N", "hook_load": "N", "bit_lateral": "m", "bit_axial": "m",
         "contact_force_max": "N", "ssi": ""}
_UNIT_DEF = {"rad/s": 'rad="1" s="-1"', "N.m": 'kg="1" m="2" s="-2"', "N": 'kg="1" m="1" s="-2"',
             "m": 'm="1"'}


def _connector(name: str, kind: str, typ: str = "Real") -> str:
    unit = UNITS.get(name, "")
    u = f' unit="{unit}"' if unit and typ == "Real" else ""
    return (f'<ssd:Connector name={quoteattr(name)} kind="{kind}">'
            f'<ssc:{typ}{u}/></ssd:Connector>')


def system_description(scenario: Scenario, fmu_source: str = "resources/drillstring.fmu",
                       fmu_inputs=("omega_td_set", "torque_motor", "wob_set"),
                       outputs=FMU_OUTPUTS, parameters=None) -> str:
    """The ``SystemStructure.ssd`` XML text of the system for ``scenario``'s drive."""
    drive = scenario.drive.mode
    params = {"drive_mode": 0 if drive == "speed" else 1, **(parameters or {})}
    sys_inputs = ["omega_set", "wob_set"] if drive == "speed" else ["torque_motor", "wob_set"]
    comp = [_connector(n, "input") for n in fmu_inputs]
    comp += [_connector(n, "output") for n in outputs]
    comp += [_connector(n, "parameter", "Integer" if isinstance(v, int) else "Real")
             for n, v in params.items()]
    sysc = [_connector(n, "input") for n in sys_inputs]
    sysc += [_connector(n, "output") for n in outputs]
    conns = []
    if drive == "speed":
        conns.append(("", "omega_set", "drillstring", "omega_td_set"))
    else:
        conns.append(("", "torque_motor", "drillstring", "torque_motor"))
    conns.append(("", "wob_set", "drillstring", "wob_set"))
    conns += [("drillstring", n, "", n) for n in outputs]
    conn_xml = []
    for se, sc_, ee, ec in conns:
        a = (f' startElement="{se}"' if se else "") + f' startConnector="{sc_}"'
        a += (f' endElement="{ee}"' if ee else "") + f' endConnector="{ec}"'
        conn_xml.append(f"<ssd:Connection{a}/>")
    pvals = []
    for n, v in params.items():
        typ = "Integer" if isinstance(v, int) else "Real"
        pvals.append(f'<ssv:Parameter name="drillstring.{n}"><ssv:{typ} value="{v!r}"/>'
                     f"</ssv:Parameter>")
    units = [f'<ssc:Unit name="{u}"><ssc:BaseUnit {d}/></ssc:Unit>' for u, d in _UNIT_DEF.items()]
    d = scenario.drive
    ctl = ""
    if drive != "speed":
        wiring_txt = "".join(f'<connection from="{c.start_unit}.{c.start_var}" '
                             f'to="{c.end_unit}.{c.end_var}"/>' for c in wiring(drive))
        ctl = ('<ssd:Annotations><ssc:Annotation type="org.drillstring.controller">'
               f'<controller xmlns="urn:drillstring:controller" mode="{drive}" kp="{d.kp!r}" '
               f'ki="{d.ki!r}" k_torque="{d.k_torque!r}" tau_torque="{d.tau_torque!r}" '
               f'torque_limit="{d.torque_limit!r}">{wiring_txt}</controller>'
               "</ssc:Annotation></ssd:Annotations>")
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
        '<ssd:Elements>'
        f'<ssd:Component name="drillstring" type="application/x-fmu-sharedlibrary" '
        f'source="{fmu_source}"><ssd:Connectors>{"".join(comp)}</ssd:Connectors></ssd:Component>'
        '</ssd:Elements>'
        f'<ssd:Connections>{"".join(conn_xml)}</ssd:Connections>'
        '</ssd:System>'
        f'<ssd:Units>{"".join(units)}</ssd:Units>'
        f'<ssd:DefaultExperiment startTime="{t0!r}" stopTime="{t1!r}"/>'
        f"{ctl}"
        "</ssd:SystemStructureDescription>\n")


def write_ssp(path, fmu_path, scenario: Scenario, parameters=None) -> Path:
    """Write the ``.ssp`` archive (SSD + the FMU under ``resources/``); returns its path."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path), validate=False)
    names = {v.name: v for v in md.modelVariables}
    outputs = [n for n in FMU_OUTPUTS if n in names]
    inputs = [n for n in ("omega_td_set", "torque_motor", "wob_set") if n in names]
    params = {k: v for k, v in (parameters or {}).items() if k in names}
    xml = system_description(scenario, fmu_inputs=inputs, outputs=outputs, parameters=params)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", xml)
        z.write(fmu_path, "resources/drillstring.fmu")
    return path


def read_ssp(path):
    """Parse and schema-validate an ``.ssp`` (``fmpy.ssp.ssd.read_ssd``); returns its SSD."""
    from fmpy.ssp.ssd import read_ssd
    return read_ssd(str(path), validate=True)
