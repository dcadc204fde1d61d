"""The co-simulated system and its step loop, without I/O.

:func:`build_system` wires the units of a run: the drillstring FMU, the scenario's set-points and,
for the ``pi`` / ``soft_torque`` drives, a top-drive controller (the Python unit or the native
controller FMU, :func:`drillstring.cosim.components.controller_unit`), connected as
:func:`drillstring.cosim.components.wiring` says for the drive. Every unit output has a slot in one
signal vector.

:func:`step_loop` steps the system with the fixed communication step ``h`` and yields one
:class:`Sample` at each ``t_k = t0 + k h`` (time counted by an integer, never accumulated). At each
``t_k``:

1. read the outputs of the units without feedthrough (the FMU: its state at ``t_k``),
2. evaluate the feedthrough units in order (scenario set-points, then the controller),
3. set the FMU inputs, yield the sample, 4. step every unit over ``[t_k, t_k + h]``.

A unit that fails ends the loop with a last sample that names it (``Sample.failed``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from drillstring.cosim.scenario import Scenario
from drillstring.cosim.components import (FMU_INPUTS, FMU_OUTPUTS, ScenarioUnit, controller_unit,
                                          set_start_torque, wiring)
from drillstring.fmu.fmi_unit import FmuUnit, RunError


@dataclass(frozen=True)
class ProfileSpec:
    """Where the per-node profiles come from: output-node MDs and the FMU variables."""
    md: np.ndarray
    lateral: tuple[str, ...]
    contact_force: tuple[str, ...]
    axial_force: tuple[str, ...] = ()
    torque: tuple[str, ...] = ()
    clearance: np.ndarray | None = None
    q: tuple[str, ...] = ()
    qd: tuple[str, ...] = ()


def profile_spec(fmu: FmuUnit, md=None) -> ProfileSpec | None:
    """Profile layout of an FMU: ``lateral_k``/``contact_force_k`` (and ``axial_force_k``,
    ``torque_k`` when present), the modal coordinates ``q_i``/``qd_i`` when the FMU has them and a
    ``resources/profile.npz`` to rebuild the whole string from; node MDs from ``md``, else ``resources/profile.npz`` (``md``
    indexed by ``out_nodes``, as written by :mod:`drillstring.fmu.export`), else ``resources/*.json``
    (key ``output_md``), else the node numbers 1..n_out."""
    lat, k = [], 1
    while f"lateral_{k}" in fmu.variables:
        lat.append(f"lateral_{k}")
        k += 1
    if not lat:
        return None
    n = len(lat)
    names = lambda p: tuple(f"{p}_{i}" for i in range(1, n + 1)
                            if f"{p}_{i}" in fmu.variables)
    clearance = None
    npz = fmu.resources / "profile.npz"
    if md is None and npz.is_file():
        with np.load(npz) as data:  # fmu.export: mesh md, clearance and the output node indices
            if {"md", "out_nodes"} <= set(data.files) and data["out_nodes"].size == n:
                idx = np.asarray(data["out_nodes"], int)
                md = np.asarray(data["md"], float)[idx]
                if "clearance" in data.files:
                    clearance = np.asarray(data["clearance"], float)[idx]
    if md is None:
        for js in sorted(fmu.resources.glob("*.json")):
            try:
                data = json.loads(js.read_text())
            except (ValueError, OSError):
                continue
            for key in ("output_md", "output_nodes_md", "out_md"):
                if isinstance(data, dict) and len(data.get(key, [])) == n:
                    md = data[key]
                    clearance = data.get("output_clearance")
                    break
            if md is not None:
                break
    md = np.arange(1.0, n + 1) if md is None else np.asarray(md, float)
    if len(md) != n:
        raise RunError(f"profile md: got {len(md)} values; expected {n} (the FMU's output nodes)")
    q, i = [], 1
    while f"q_{i}" in fmu.variables and f"qd_{i}" in fmu.variables:
        q.append(f"q_{i}")
        i += 1
    if not npz.is_file():
        q = []
    return ProfileSpec(md=md, lateral=tuple(lat), contact_force=names("contact_force"),
                       axial_force=names("axial_force"), torque=names("torque"),
                       q=tuple(q), qd=tuple(f"qd_{j}" for j in range(1, len(q) + 1)),
                       clearance=None if clearance is None else np.asarray(clearance, float))


@dataclass(frozen=True, eq=False)
class System:
    """The wired units of a run and their signal vector.

    ``units``: the FMU first, then the scenario unit, then the controller (if any);
    ``slots[(unit, variable)]``: position of each unit output in ``sig``; ``in_src[unit]``: for
    each unit input, the slot it reads (-1: the unit's default, ``defaults[unit]``);
    ``spec``: the FMU's profile layout (or None); ``drive``: the scenario's drive mode.
    """

    fmu: FmuUnit
    units: tuple
    drive: str
    spec: ProfileSpec | None
    sig: np.ndarray
    slots: dict
    in_src: dict
    defaults: dict
    out_idx: dict
    omega_set_max: float = 0.0

    def slot(self, unit: str, variable: str) -> int:
        return self.slots[(unit, variable)]

    def inputs_of(self, unit) -> np.ndarray:
        idx = self.in_src[unit.name]
        return np.where(idx >= 0, self.sig[np.maximum(idx, 0)], self.defaults[unit.name])

    def start(self, t0: float, t_stop: float) -> None:
        """Initialise every unit; the controller starts bumpless from the string's torque at t0."""
        self.fmu.start(t0, t_stop)
        if self.drive != "speed":  # bumpless: I(t0) = T_bar(t0) = the string's torque at t0
            set_start_torque(self.units[2], float(self.fmu.output_values(0)[
                self.fmu.outputs.index("torque_surface")]))
        for u in self.units[1:]:
            u.start(t0, t_stop)

    def exchange(self, k: int) -> None:
        """Outputs at ``t_k`` into ``sig``, feedthrough units in order, then the FMU inputs.
        Raises :class:`UnitFailure` naming the unit."""
        cur = self.fmu
        try:
            self.sig[self.out_idx[cur.name]] = cur.output_values(k)
            for u in self.units[1:]:
                cur = u
                u.set_inputs(self.inputs_of(u))
                self.sig[self.out_idx[u.name]] = u.output_values(k)
            cur = self.fmu
            cur.set_inputs(self.inputs_of(cur))
        except Exception as exc:  # an FMU error status
            raise UnitFailure(cur, "exchange", exc) from exc

    def diverged(self) -> str:
        """Why the drillstring's outputs at the current exchange cannot be a physical state ("" if
        they can): a value that is not finite, or a bit or surface speed beyond
        :data:`SPEED_LIMIT_FACTOR` times the largest speed set-point of the scenario (at least
        1 rad/s). Stick-slip drives the bit to 2-3 times its mean speed; ten times the largest
        set-point means the integrated state has left the model, e.g. an unstable linear part
        growing without bound (docs/cosim.md, "Diverged runs")."""
        out = self.sig[self.out_idx[self.fmu.name]]
        names = self.fmu.outputs
        bad = np.flatnonzero(~np.isfinite(out))
        if bad.size:
            return f"{names[bad[0]]} = {out[bad[0]]:g} is not finite"
        limit = SPEED_LIMIT_FACTOR * max(self.omega_set_max, 1.0)
        for n in ("omega_bit", "omega_surface"):
            v = out[names.index(n)] if n in names else 0.0
            if abs(v) > limit:
                return (f"{n} = {v:.4g} rad/s exceeds {SPEED_LIMIT_FACTOR:g} x the largest speed set-point "
                        f"({limit:.4g} rad/s)")
        return ""

    def step(self, t: float, h: float) -> None:
        """Step every unit over ``[t, t + h]``; raises :class:`UnitFailure` naming the unit."""
        for u in self.units:
            try:
                u.do_step(t, h)
            except Exception as exc:  # an FMU error status
                raise UnitFailure(u, "doStep", exc) from exc

    def terminate(self) -> None:
        for u in self.units:
            u.terminate()


#: A run whose bit or surface speed exceeds this many times the largest speed set-point has
#: diverged (:meth:`System.diverged`).
SPEED_LIMIT_FACTOR = 10.0


class UnitFailure(Exception):
    """A unit failed in ``where`` (``exchange`` or ``doStep``); ``unit`` is the failing unit."""

    def __init__(self, unit, where: str, exc: Exception):
        super().__init__(f"{unit.name} {where}: {exc}")
        self.unit, self.where, self.exc = unit, where, exc


def build_system(fmu_path, scenario: Scenario, *, parameters=None, profile_md=None, controller: str = "python",
                 controller_fmu=None, cache_dir=None) -> System:
    """Wire the units of ``scenario`` around the drillstring FMU at ``fmu_path``.

    ``parameters`` (FMU parameters over the scenario's; ``drive_mode`` is set from the drive),
    ``profile_md`` (MDs of the FMU's output nodes, default from its resources), ``controller``
    (``"python"`` or ``"fmu"``), ``controller_fmu`` (a controller FMU to use, default built
    into ``cache_dir``). Raises :class:`RunError` for a drive the FMU cannot run.
    """
    sc, drive = scenario, scenario.drive.mode
    params = {**sc.parameters, **(parameters or {})}
    fmu = FmuUnit(fmu_path, inputs=list(FMU_INPUTS), outputs=FMU_OUTPUTS, parameters=params, name="drillstring")
    if "drive_mode" in fmu.variables:
        fmu.parameters["drive_mode"] = 0 if drive == "speed" else 1
    elif drive != "speed":
        raise RunError(f"drive.mode: got {drive!r}; expected 'speed' ({fmu.path.name} has no "
                       f"drive_mode parameter)")
    spec = profile_spec(fmu, profile_md)
    if spec is not None:
        fmu.outputs = (FMU_OUTPUTS + spec.lateral + spec.contact_force + spec.axial_force + spec.torque
                       + spec.q + spec.qd)
    units = [fmu, ScenarioUnit(sc, fmu.start_value("omega_td_set"), fmu.start_value("wob_set"))]
    if drive != "speed":
        units.append(controller_unit(sc, fmu.start_value("torque_motor"), controller, controller_fmu,
                                     fmi_version=3 if fmu.fmi3 else 2, cache_dir=cache_dir))
    slots = {}
    for u in units:
        for n in u.outputs:
            slots[(u.name, n)] = len(slots)
    conns = wiring(drive)
    in_src = {}
    for u in units:
        src = []
        for n in u.inputs:
            c = [c for c in conns if c.end_unit == u.name and c.end_var == n]
            src.append(slots[(c[0].start_unit, c[0].start_var)] if c else -1)
        in_src[u.name] = np.array(src, int)
    defaults = {u.name: np.array([fmu.start_value(n) if u is fmu else 0.0 for n in u.inputs]) for u in units}
    out_idx = {u.name: np.array([slots[(u.name, n)] for n in u.outputs], int) for u in units}
    omega_set_max = float(np.max(np.abs(units[1].table[:, units[1].outputs.index("omega_set")])))
    return System(fmu=fmu, units=tuple(units), drive=drive, spec=spec, sig=np.zeros(len(slots)), slots=slots,
                  in_src=in_src, defaults=defaults, out_idx=out_idx, omega_set_max=omega_set_max)


@dataclass(frozen=True)
class Sample:
    """The system at ``t = t0 + k h``: ``sig`` the signal vector (a view, valid until the next
    sample), ``messages`` what the units logged since the last sample as ``(unit, status, text)``
    (status 0 OK, 1 warning, 2+ error), ``failed`` the failure that ended the loop ("" if none),
    ``unit`` the failing unit's name."""

    k: int
    t: float
    sig: np.ndarray
    messages: tuple = ()
    failed: str = ""
    unit: str = ""


def step_loop(system: System, scenario: Scenario, stop: Callable[[], bool] = lambda: False) -> Iterator[Sample]:
    """Step ``system`` through ``scenario``: yields a :class:`Sample` at every ``t0 + k h``,
    ``k = 0 .. n_steps``, until the end, ``stop()`` or a unit failure (then the last sample has
    ``failed`` set, at the time the failing exchange or step started). The units must have been
    started (:meth:`System.start`). No I/O."""
    t0, h, n_steps = scenario.start_time, scenario.step, scenario.n_steps
    seen = {u.name: 0 for u in system.units if hasattr(u, "messages")}

    def new_messages(only=None):
        out = []
        for u in system.units:
            if u.name in seen and (only is None or u is only):
                out += [(u.name, st, text) for st, text in u.messages[seen[u.name]:]]
                seen[u.name] = len(u.messages)
        return tuple(out)

    def failure(k, t, err: UnitFailure) -> Sample:
        text = f"{err.unit.name} {err.where} at t = {t:.6g} s failed: {err.exc}"
        for _, _, m in new_messages(err.unit):
            text += f"; {m}"
        return Sample(k, t, system.sig, new_messages(), failed=text, unit=err.unit.name)

    k = 0
    while True:
        t = t0 + k * h
        try:
            system.exchange(k)
        except UnitFailure as err:
            yield failure(k, t, err)
            return
        why = system.diverged()
        if why:
            yield Sample(k, t, system.sig, new_messages(), unit=system.fmu.name,
                         failed=f"{system.fmu.name} diverged at t = {t:.6g} s: {why}; the run is stopped "
                                "(docs/cosim.md, \"Diverged runs\")")
            return
        yield Sample(k, t, system.sig, new_messages())
        if k == n_steps or stop():
            return
        try:
            system.step(t, h)
        except UnitFailure as err:
            yield failure(k, t, err)
            return
        k += 1
