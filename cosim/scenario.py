"""Scenario files (TOML) of a co-simulation run: set-point schedules, drive, output selection.

A scenario says what the driller does: the rotary-speed set-point (steps and ramps), the WOB
set-point (steps, ramps, off-bottom until a time then on-bottom), short pulses added to a
set-point (to excite the string around its quasi-static state), the top-drive drive mode
(imposed speed, PI speed controller, soft-torque controller), FMU parameter start values
(``[parameters]``, e.g. the free-response kick ``kick_mode``/``kick_qd``), the run length and
communication step, and which outputs are logged. Quantities may carry units (``"120 rpm"``, ``"25 klbf"``,
``"10 s"``); plain numbers are SI. The format is documented in ``docs/cosim.md``; built-in
scenarios live in ``cosim/scenarios/NAME.toml`` (:func:`list_scenarios`).

A set-point schedule is piecewise linear in time: starting from ``initial`` (or the FMU's start
value when omitted), each change at time ``at`` moves the value linearly to ``to`` over ``ramp``
seconds (``ramp = 0``: a step, taking effect at ``t >= at``).
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from drillstring.model.units import CaseError, to_si

SCENARIO_DIR = Path(__file__).with_name("scenarios")
PULSE_INPUTS = ("rpm", "wob", "torque_motor")


class ScenarioError(ValueError):
    """Bad scenario: one line ``"<field path>: got <value>; expected <what>"``."""


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios (``cosim/scenarios/*.toml``)."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def describe_scenarios() -> list[tuple[str, str]]:
    """``(name, description)`` of each built-in scenario (the files' ``description`` key)."""
    out = []
    for name in list_scenarios():
        data = tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text())
        out.append((name, str(data.get("description", ""))))
    return out


def _q(dimension: str):
    """Field validator converting a quantity (number or string with unit) to SI."""
    def conv(cls, v, info):
        if v is None:
            return None
        try:
            return to_si(v, dimension, info.field_name)
        except CaseError as err:
            raise ValueError(f"{err.expected}") from None
    return conv


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Change(_Model):
    """One change of a set-point: move to ``to`` starting at ``at`` over ``ramp`` [s]."""
    at: float
    to: float
    ramp: float = Field(0.0, ge=0)
    _at = field_validator("at", "ramp", mode="before")(_q("time"))


class RpmChange(Change):
    _to = field_validator("to", mode="before")(_q("angular_velocity"))


class WobChange(Change):
    _to = field_validator("to", mode="before")(_q("weight"))


class RpmSchedule(_Model):
    """Rotary-speed set-point [rad/s inside; rpm in files]."""
    initial: float | None = None
    changes: tuple[RpmChange, ...] = ()
    _i = field_validator("initial", mode="before")(_q("angular_velocity"))


class WobSchedule(_Model):
    """WOB set-point [N]; zero (off bottom) before ``off_bottom_until``, then ramped on bottom
    over ``on_bottom_ramp``."""
    initial: float | None = None
    changes: tuple[WobChange, ...] = ()
    off_bottom_until: float = Field(0.0, ge=0)
    on_bottom_ramp: float = Field(0.0, ge=0)
    _i = field_validator("initial", mode="before")(_q("weight"))
    _t = field_validator("off_bottom_until", "on_bottom_ramp", mode="before")(_q("time"))


class Pulse(_Model):
    """A rectangular pulse of ``amplitude`` added to set-point ``input`` on [at, at + width)."""
    input: Literal["rpm", "wob", "torque_motor"]
    at: float
    width: float = Field(gt=0)
    amplitude: float
    _t = field_validator("at", "width", mode="before")(_q("time"))

    @model_validator(mode="before")
    @classmethod
    def _amp(cls, data):
        if isinstance(data, dict) and "amplitude" in data and data.get("input") in PULSE_INPUTS:
            dim = {"rpm": "angular_velocity", "wob": "force", "torque_motor": "torque"}
            try:
                data = {**data, "amplitude": to_si(data["amplitude"], dim[data["input"]])}
            except CaseError as err:
                raise ValueError(f"amplitude: got {data['amplitude']!r}; expected "
                                 f"{err.expected}") from None
        return data


class Drive(_Model):
    """Top-drive drive: ``speed`` (FMU follows omega_td_set), ``pi`` or ``soft_torque`` (a
    controller unit computes torque_motor, see :mod:`drillstring.cosim.controller`)."""
    mode: Literal["speed", "pi", "soft_torque"] = "speed"
    kp: float = Field(2.0e4, gt=0)          # N m s/rad
    ki: float = Field(2.0e4, ge=0)          # N m/rad
    k_torque: float = Field(2.0e-5, ge=0)   # rad/(s N m), soft-torque feedback gain
    tau_torque: float = Field(2.0, gt=0)    # s, low-pass time constant of the mean torque
    torque_limit: float = Field(1.0e5, gt=0)  # N m
    _tl = field_validator("torque_limit", mode="before")(_q("torque"))
    _tt = field_validator("tau_torque", mode="before")(_q("time"))


class Output(_Model):
    """What is logged: every ``interval`` [s] the scalar groups, every ``profile_interval`` the
    profiles; ``signals`` restricts the scalar topics (names ``bit``, ``surface``, ``hook``)."""
    interval: float | None = None
    profile_interval: float | None = None
    topics: tuple[Literal["bit", "surface", "hook", "profile", "events"], ...] = (
        "bit", "surface", "hook", "profile", "events")
    _i = field_validator("interval", "profile_interval", mode="before")(_q("time"))


class Scenario(_Model):
    """A validated scenario; times in s, speeds in rad/s, forces in N (see module docstring)."""
    name: str
    description: str = ""
    duration: float = Field(gt=0)
    step: float = Field(gt=0)
    start_time: float = 0.0
    drive: Drive = Drive()
    rpm: RpmSchedule = RpmSchedule()
    wob: WobSchedule = WobSchedule()
    pulses: tuple[Pulse, ...] = ()
    output: Output = Output()
    parameters: dict[str, int | float] = {}  # FMU parameter start values (e.g. kick_mode)
    _t = field_validator("duration", "step", "start_time", mode="before")(_q("time"))

    @property
    def n_steps(self) -> int:
        """Number of communication steps N (t_k = start_time + k step, k = 0..N)."""
        return int(round(self.duration / self.step))

    def every(self, interval: float | None) -> int:
        """Logging decimation: steps between two logged samples (1 when ``interval`` is None)."""
        return 1 if interval is None else max(1, int(round(interval / self.step)))


def _check(sc: Scenario, source: str) -> Scenario:
    """Cross-field checks: whole number of steps, logging intervals, ordered changes."""
    def bad(field, value, expected):
        return ScenarioError(f"{source}: {field}: got {value:g}; expected {expected}")
    n = sc.duration / sc.step
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise bad("duration", sc.duration, f"a whole number of steps of {sc.step:g} s")
    for name in ("interval", "profile_interval"):
        v = getattr(sc.output, name)
        if v is not None and (v < sc.step * (1 - 1e-9) or
                              abs(v / sc.step - round(v / sc.step)) > 1e-6 * (v / sc.step)):
            raise bad(f"output.{name}", v, f"a whole multiple of the step {sc.step:g} s")
    for sched in ("rpm", "wob"):
        prev_end = -math.inf
        for i, c in enumerate(getattr(sc, sched).changes):
            if c.at < prev_end:
                raise bad(f"{sched}.changes[{i}].at", c.at,
                          f">= {prev_end:g} s (the end of the previous change's ramp)")
            prev_end = c.at + c.ramp
    return sc


_EXPECT = {"missing": "a value (the key is required)", "extra_forbidden": "no such key"}


def _one_line(err: ValidationError, source: str) -> ScenarioError:
    errors = err.errors()
    # a misspelt key gives "no such key" and "key missing": name the misspelt one first
    e = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])
    loc = ".".join(str(p) for p in e["loc"] if not isinstance(p, int))
    for p in e["loc"]:  # indices as [i] after their list name
        if isinstance(p, int):
            loc = loc.replace(f"{_prev(e['loc'], p)}", f"{_prev(e['loc'], p)}[{p}]", 1)
    msg = e["msg"].removeprefix("Value error, ")
    more = len(err.errors()) - 1
    tail = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
    if msg.startswith("amplitude: got "):
        return ScenarioError(f"{source}: {loc}.{msg}{tail}")
    msg = _EXPECT.get(e["type"], msg[0].lower() + msg[1:]).removeprefix("input should be ")
    got = e.get("input")
    got_s = ("<missing>" if e["type"] == "missing" else repr(got) if isinstance(got, str)
             else "a table" if isinstance(got, dict) else str(got))
    if e["type"] == "extra_forbidden":
        near = [x["loc"][-1] for x in errors if x["type"] == "missing" and x["loc"][:-1] == e["loc"][:-1]]
        msg += _did_you_mean(e["loc"][-1], near or (list(Scenario.model_fields) if len(e["loc"]) == 1 else []))
    return ScenarioError(f"{source}: {loc or '<scenario>'}: got {got_s}; expected {msg}{tail}")


def _did_you_mean(key, missing: list) -> str:
    """``" (did you mean 'duration'?)"`` for a key close to a missing one (difflib ratio >= 0.6)."""
    import difflib

    close = difflib.get_close_matches(str(key), [str(m) for m in missing], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _prev(loc: tuple, index: int) -> str:
    i = list(loc).index(index)
    return str(loc[i - 1]) if i > 0 else ""


def parse_scenario(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a scenario given as a dict (a parsed TOML document).

    Raises
    ------
    ScenarioError
        One line naming the field, the value and what was expected.
    """
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as err:
        raise _one_line(err, source) from None
    return _check(sc, source)


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario from a TOML file or a built-in name (see :func:`list_scenarios`).

    Raises
    ------
    ScenarioError
        Unknown name or missing file, TOML syntax error, or a bad value (one line).
    """
    p = Path(path_or_name)
    if not p.is_file():
        builtin = SCENARIO_DIR / f"{path_or_name}.toml"
        if not builtin.is_file():
            raise ScenarioError(f"scenario: got {str(path_or_name)!r}; expected a TOML file or "
                                f"one of {list_scenarios()}")
        p = builtin
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{p.name}: got invalid TOML; expected valid TOML ({err})") from None
    return parse_scenario(data, p.name)


def schedule(initial: float, changes: tuple[Change, ...], t: np.ndarray) -> np.ndarray:
    """Evaluate a piecewise-linear set-point at times ``t``.

    ``v(t) = initial`` before the first change; a change (at, to, ramp) moves ``v`` linearly
    from its value at ``at`` to ``to`` over ``[at, at + ramp]`` (a step at ``t >= at`` when
    ``ramp = 0``).
    """
    t = np.asarray(t, float)
    v = np.full_like(t, initial)
    v0 = initial  # changes are sorted and do not overlap: each starts from the previous target
    for c in changes:
        if c.ramp > 0:
            frac = np.clip((t - c.at) / c.ramp, 0.0, 1.0)
            v = np.where(t >= c.at, v0 + frac * (c.to - v0), v)
        else:
            v = np.where(t >= c.at, c.to, v)
        v0 = c.to
    return v


def setpoints(sc: Scenario, t: np.ndarray, rpm0: float, wob0: float) -> dict[str, np.ndarray]:
    """Set-points of the scenario at times ``t`` [s].

    Parameters
    ----------
    sc : Scenario
    t : ndarray
        Times [s].
    rpm0, wob0 : float
        Start values [rad/s], [N] used when the scenario gives no ``initial`` (the FMU's).

    Returns
    -------
    dict
        ``omega_set`` [rad/s], ``wob_set`` [N], ``torque_pulse`` [N m] arrays like ``t``.
    """
    omega = schedule(sc.rpm.initial if sc.rpm.initial is not None else rpm0, sc.rpm.changes, t)
    wob = schedule(sc.wob.initial if sc.wob.initial is not None else wob0, sc.wob.changes, t)
    if sc.wob.off_bottom_until > 0:
        t_on = sc.wob.off_bottom_until
        ramp = (np.clip((t - t_on) / sc.wob.on_bottom_ramp, 0.0, 1.0)
                if sc.wob.on_bottom_ramp > 0 else (t >= t_on).astype(float))
        wob = wob * np.where(t < t_on, 0.0, ramp)
    torque = np.zeros_like(np.asarray(t, float))
    out = {"omega_set": omega, "wob_set": wob, "torque_pulse": torque}
    key = {"rpm": "omega_set", "wob": "wob_set", "torque_motor": "torque_pulse"}
    for p in sc.pulses:
        on = (t >= p.at) & (t < p.at + p.width)
        out[key[p.input]] = out[key[p.input]] + np.where(on, p.amplitude, 0.0)
    return out
