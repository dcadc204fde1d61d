"""Co-simulation components with one step interface: the FMUs (drillstring, controller) as
:class:`drillstring.fmu.fmi_unit.FmuUnit`, the scenario set-points, and the wiring between them (used by :mod:`drillstring.cosim.run` and :mod:`drillstring.cosim.ssp`).

Interface: ``start(t0, t_stop)``, ``set_inputs(values)``, ``output_values(k)``, ``do_step(t, h)``,
``terminate()``; ``feedthrough`` tells whether outputs depend on the inputs at the same time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillstring.cosim.controller import ControllerParams, TopDriveController
from drillstring.cosim.scenario import Scenario, setpoints
from drillstring.fmu.fmi_unit import FmuUnit, RunError

__all__ = ["FMU_INPUTS", "FMU_OUTPUTS", "Connection", "wiring", "ScenarioUnit",
           "controller_unit", "set_start_torque"]

#: FMU variable names the master uses (docs/fmu-variables.md); missing outputs read as 0.
FMU_INPUTS = ("omega_td_set", "torque_motor", "wob_set")
FMU_OUTPUTS = ("omega_bit", "omega_surface", "torque_surface", "tob", "wob", "hook_load",
               "bit_lateral", "bit_axial", "contact_force_max", "ssi")


@dataclass(frozen=True)
class Connection:
    """``start_unit.start_var -> end_unit.end_var``."""
    start_unit: str
    start_var: str
    end_unit: str
    end_var: str


def wiring(drive: str) -> tuple[Connection, ...]:
    """Connections of the system for a drive mode (``speed``, ``pi`` or ``soft_torque``)."""
    c = [Connection("scenario", "wob_set", "drillstring", "wob_set")]
    if drive == "speed":
        c.append(Connection("scenario", "omega_set", "drillstring", "omega_td_set"))
    else:
        c += [Connection("scenario", "omega_set", "controller", "omega_set"),
              Connection("drillstring", "omega_surface", "controller", "omega_surface"),
              Connection("drillstring", "torque_surface", "controller", "torque_surface"),
              Connection("scenario", "torque_pulse", "controller", "torque_ff"),
              Connection("controller", "torque_motor", "drillstring", "torque_motor")]
    return tuple(c)


class ScenarioUnit:
    """Set-points of a scenario, tabulated at every communication point ``t_k``."""

    name = "scenario"
    inputs = ()
    outputs = ("omega_set", "wob_set", "torque_pulse")
    feedthrough = True

    def __init__(self, sc: Scenario, omega0: float, wob0: float):
        t = sc.start_time + np.arange(sc.n_steps + 1) * sc.step
        sp = setpoints(sc, t, omega0, wob0)
        self.table = np.column_stack([sp[n] for n in self.outputs])

    def start(self, t0, t_stop): pass
    def set_inputs(self, values): pass
    def output_values(self, k: int = 0) -> np.ndarray: return self.table[k]
    def do_step(self, t, h): pass
    def terminate(self): pass


def controller_unit(sc: Scenario, torque0: float, controller: str = "python",
                    controller_fmu=None, *, fmi_version: int = 2, cache_dir=None):
    """The top-drive controller unit of a ``pi`` / ``soft_torque`` scenario.

    ``controller="python"``: :class:`drillstring.cosim.controller.TopDriveController`; ``"fmu"``: the
    native controller FMU (``controller_fmu``, or built once into ``cache_dir``) stepped as an
    :class:`FmuUnit` named ``controller`` with the same parameters. ``torque0`` [N m] is the
    start value ``I(t0) = T_bar(t0)``; :func:`run_cosim` replaces it by the string's measured
    torque at ``t0`` (:func:`set_start_torque`) before the unit starts.

    Raises
    ------
    RunError
        ``controller`` is neither ``"python"`` nor ``"fmu"``.
    """
    d = sc.drive
    params = ControllerParams(d.mode, d.kp, d.ki, d.k_torque, d.tau_torque, d.torque_limit)
    if controller == "python":
        return TopDriveController(params, torque0)
    if controller != "fmu":
        raise RunError(f"controller: got {controller!r}; expected 'python' or 'fmu'")
    from drillstring.cosim.controller_fmu import cached_controller_fmu, fmu_parameters
    path = controller_fmu or cached_controller_fmu(cache_dir or ".fmu-cache", fmi_version)
    return FmuUnit(path, inputs=TopDriveController.inputs, outputs=TopDriveController.outputs,
                   parameters=fmu_parameters(params, torque0), name="controller")


def set_start_torque(unit, torque0: float) -> None:
    """Set the controller's ``I(t0) = T_bar(t0)`` [N m] before its ``start`` (Python unit or
    controller FMU parameter ``torque_init``)."""
    if isinstance(unit, FmuUnit):
        unit.parameters["torque_init"] = torque0
    else:
        unit.reset(torque0)
