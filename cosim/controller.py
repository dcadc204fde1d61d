"""Top-drive speed controller as a co-simulation unit: PI and torque-feedback "soft torque".

The law is written once, in docs/cosim.md ("Top-drive controller"); :func:`torque_command` and
:func:`advance` implement it here, and the native controller FMU
(``fmu/c/controller/controller_model.c``, built by :mod:`drillstring.cosim.controller_fmu`) performs the same
floating-point operations in the same order, so the two give the same torque sequence on the same
inputs (test). The unit :class:`TopDriveController` has the step interface of every unit of the
master (:mod:`drillstring.cosim.run`): ``set_inputs`` / ``output_values`` (algebraic, from the inputs and the
state at ``t``) / ``do_step`` (advance the state over ``[t, t + h]`` with the inputs held,
zero-order hold).

Inputs: ``omega_set`` [rad/s] (scenario set-point), ``omega_surface`` [rad/s] and
``torque_surface`` [N m] (measured on the string, outputs of the drillstring FMU),
``torque_ff`` [N m] (feed-forward added to the command, e.g. a scenario pulse).
Output: ``torque_motor`` [N m], the command to the drive motor acting on the top-drive inertia
(FMU ``drive_mode`` 1).

PI (``mode = "pi"``)::

    e = omega_ref - omega_surface,   I' = k_i e,
    torque_motor = sat(k_p e + I + torque_ff, +-torque_limit),   omega_ref = omega_set

with conditional integration (the integrator holds while the command is saturated and the
error would push it further: anti-windup). ``I(t0) = torque0`` (the static surface torque)
starts the loop bumpless from the quasi-static state.

Soft torque (``mode = "soft_torque"``): the same PI with the speed reference lowered by the
string torque's deviation from its slow mean (a torque-feedback, in the spirit of the
SoftTorque systems of top drives)::

    omega_ref = omega_set - k_T (torque_surface - T_bar),   T_bar' = (torque_surface - T_bar) / tau_T

When the bit sticks and the string winds up, the top drive gives way instead of acting as a
fixed end, so torsional waves are absorbed at the surface rather than reflected. In steady state
``T_bar = torque_surface`` and the speed error vanishes, as with the plain PI; ``k_T = 0`` is the
plain PI exactly. ``T_bar(t0) = I(t0) = torque0`` (the static surface torque): the start does
not depend on the first measurement (FMI hosts differ in what they feed a unit before its first
step; fmpy's SSP master feeds zeros).

Over one step the integrator is advanced exactly for held inputs (``I += k_i e h``) and the
low-pass exactly (``T_bar += (1 - exp(-h / tau_T)) (T - T_bar)``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: controller modes; the index is the controller FMU's ``mode`` parameter
MODES = ("pi", "soft_torque")


@dataclass(frozen=True)
class ControllerParams:
    """Controller settings (SI).

    Attributes
    ----------
    mode : {"pi", "soft_torque"}
    kp : float
        Proportional gain [N m s/rad].
    ki : float
        Integral gain [N m/rad].
    k_torque : float
        Soft-torque feedback gain k_T [rad/(s N m)].
    tau_torque : float
        Time constant tau_T of the mean string torque [s].
    torque_limit : float
        Largest motor torque magnitude [N m].
    """

    mode: str = "pi"
    kp: float = 2.0e4
    ki: float = 2.0e4
    k_torque: float = 2.0e-5
    tau_torque: float = 2.0
    torque_limit: float = 1.0e5

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"drive.mode: got {self.mode!r}; expected 'pi' or 'soft_torque'")
        for name in ("kp", "tau_torque", "torque_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"drive.{name}: got {v}; expected a finite value > 0")
        for name in ("ki", "k_torque"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"drive.{name}: got {v}; expected a finite value >= 0")


@dataclass(frozen=True)
class ControllerState:
    """State of the controller: integrator ``integral`` I [N m] and mean string torque
    ``t_bar`` T_bar [N m] (used by the soft torque only)."""

    integral: float
    t_bar: float


def speed_error(p: ControllerParams, s: ControllerState, u) -> float:
    """Speed error ``e = omega_ref - omega_surface`` [rad/s] for inputs ``u = (omega_set,
    omega_surface, torque_surface, torque_ff)``; ``omega_ref = omega_set - k_T (torque_surface -
    T_bar)`` in soft torque, ``omega_set`` in PI."""
    omega_set, omega_s, torque_s, _ = u
    ref = omega_set
    if p.mode == "soft_torque":
        ref = omega_set - p.k_torque * (torque_s - s.t_bar)
    return ref - omega_s


def torque_command(p: ControllerParams, s: ControllerState, u) -> tuple[float, int]:
    """Motor torque ``sat(k_p e + I + torque_ff, +-torque_limit)`` [N m] and the saturation side
    (0 inside the limits, +1 / -1 at the upper / lower limit)."""
    raw = p.kp * speed_error(p, s, u) + s.integral + u[3]
    lim = p.torque_limit
    command = min(max(raw, -lim), lim)
    return command, (0 if raw == command else (1 if raw > 0 else -1))


def advance(p: ControllerParams, s: ControllerState, u, h: float) -> ControllerState:
    """State after a step ``h`` [s] with the inputs ``u`` held: ``I += k_i e h`` unless the
    command is saturated and ``e`` pushes it further (anti-windup); in soft torque
    ``T_bar += (1 - exp(-h / tau_T)) (torque_surface - T_bar)``."""
    e = speed_error(p, s, u)
    _, saturated = torque_command(p, s, u)
    integral, t_bar = s.integral, s.t_bar
    if not (saturated * e > 0):
        integral += p.ki * e * h
    if p.mode == "soft_torque":
        t_bar += (1.0 - math.exp(-h / p.tau_torque)) * (u[2] - t_bar)
    return ControllerState(integral, t_bar)


class TopDriveController:
    """PI / soft-torque top-drive speed controller unit (see module docstring).

    Parameters
    ----------
    params : ControllerParams
    torque0 : float
        Initial integrator value I(t0) [N m] (static surface torque for a bumpless start).
    """

    name = "controller"
    inputs = ("omega_set", "omega_surface", "torque_surface", "torque_ff")
    outputs = ("torque_motor",)
    feedthrough = True

    def __init__(self, params: ControllerParams, torque0: float = 0.0):
        self.p = params
        self.state = ControllerState(float(torque0), float(torque0))
        self.u = np.zeros(4)

    def reset(self, torque0: float) -> None:
        """Restart from ``I = T_bar = torque0`` [N m]."""
        self.state = ControllerState(float(torque0), float(torque0))

    def start(self, t0: float, t_stop: float) -> None:
        """Nothing to set up (the state is set in the constructor or by :meth:`reset`)."""

    def set_inputs(self, values) -> None:
        """Set ``(omega_set, omega_surface, torque_surface, torque_ff)``."""
        self.u[:] = values

    def output_values(self, k: int = 0) -> np.ndarray:
        """Motor torque command [N m] at the current time from the inputs and the state."""
        return np.array([torque_command(self.p, self.state, self.u)[0]])

    def do_step(self, t: float, h: float) -> None:
        """Advance the integrator and the torque low-pass over [t, t + h] (inputs held)."""
        self.state = advance(self.p, self.state, self.u, h)

    def terminate(self) -> None:
        """Nothing to release."""
