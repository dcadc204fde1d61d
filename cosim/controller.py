"""Top-drive speed controller as a co-simulation unit: PI and torque-feedback "soft torque".

The unit has the step interface of every unit of the master (:mod:`cosim.run`):
``set_inputs`` / ``outputs`` (algebraic, from the inputs and the state at ``t``) / ``do_step``
(advance the state over ``[t, t + h]`` with the inputs held, zero-order hold).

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
plain PI exactly.

Over one step the integrator is advanced exactly for held inputs (``I += k_i e h``) and the
low-pass exactly (``T_bar += (1 - exp(-h / tau_T)) (T - T_bar)``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
        if self.mode not in ("pi", "soft_torque"):
            raise ValueError(f"drive.mode: got {self.mode!r}; expected 'pi' or 'soft_torque'")
        for name in ("kp", "tau_torque", "torque_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"drive.{name}: got {v}; expected a finite value > 0")
        for name in ("ki", "k_torque"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"drive.{name}: got {v}; expected a finite value >= 0")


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
        self.integral = float(torque0)
        self.t_bar: float | None = None  # initialised from the first torque measurement
        self.u = np.zeros(4)
        self.command = float(torque0)
        self._saturated = 0

    def start(self, t0: float, t_stop: float) -> None:
        """Nothing to set up (the state is set in the constructor)."""

    def set_inputs(self, values) -> None:
        """Set ``(omega_set, omega_surface, torque_surface, torque_ff)``."""
        self.u[:] = values
        if self.t_bar is None:
            self.t_bar = float(values[2])

    def _error(self) -> float:
        omega_set, omega_s, torque_s, _ = self.u
        ref = omega_set
        if self.p.mode == "soft_torque":
            ref = omega_set - self.p.k_torque * (torque_s - self.t_bar)
        return ref - omega_s

    def output_values(self, k: int = 0) -> np.ndarray:
        """Motor torque command [N m] at the current time from the inputs and the state."""
        e = self._error()
        raw = self.p.kp * e + self.integral + self.u[3]
        lim = self.p.torque_limit
        self.command = min(max(raw, -lim), lim)
        self._saturated = 0 if raw == self.command else (1 if raw > 0 else -1)
        return np.array([self.command])

    def do_step(self, t: float, h: float) -> None:
        """Advance the integrator and the torque low-pass over [t, t + h] (inputs held)."""
        e = self._error()
        if not (self._saturated * e > 0):  # anti-windup: hold while saturated and pushing out
            self.integral += self.p.ki * e * h
        if self.p.mode == "soft_torque":
            self.t_bar += (1.0 - math.exp(-h / self.p.tau_torque)) * (self.u[2] - self.t_bar)

    def terminate(self) -> None:
        """Nothing to release."""
