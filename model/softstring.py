"""Soft-string torque and drag (Johancsik, Friesen and Dawson 1984, SPE 11380): numerics only.

The string is a cable lying on the wall: no bending stiffness, contact along its whole length,
buoyed weight per length from the buoyancy-factor method (``model.loads.buoyed_weight_per_length``
is the same quantity: steel plus inner fluid minus displaced annulus fluid). Elements are marched
from the bit to the surface. For element ``k`` of length ``l`` with unit tangents ``t_lo`` (lower
end) and ``t_up`` (upper end), effective tension ``F`` at its lower end and buoyed weight
``W = w l``, the wall's normal force is the lateral part of the force that tension and weight put
on the element (Johancsik's ``N = sqrt((F da sin I)^2 + (F dI + W sin I)^2)`` in vector form):

    N = | P (F (t_lo - t_up) + W e_Z) |,   P = 1 - tb tb^T,   tb = (t_lo + t_up) / |t_lo + t_up|

and the axial force and torque change along it (friction against the sliding velocity, whose
unit direction has axial component ``c_a`` (+ downhole) and circumferential ``c_t``):

    F_up = F + W (e_Z . tb) - c_a mu N,        M_up = M + c_t mu N r.

Tripping out (``c_a = -1``) adds ``mu N`` to the tension, tripping in subtracts it, rotation
(``c_t = 1``) puts it into torque. On a straight tangent ``N = W sin I`` exactly; over a weightless
arc of total angle ``theta`` in ``n`` elements ``F_top / F_bit = (1 +- 2 mu sin(theta / 2n))^n``,
which tends to the capstan factor ``exp(+- mu theta)`` with a relative error
``~ mu^2 theta^2 / (2 n)``.

All arrays are element-first: ``(n_el, *batch)``, element 0 at the bit, so that one march solves
many depths, operations and friction factors at once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class SoftString:
    """Geometry and properties of the elements, element 0 at the bit, shape ``(n_el, *batch)``
    (any shapes that broadcast to it: geometry need not be repeated over operations).

    length [m] (0 for padding above the string top), t_lo, t_up ``(n_el, *batch, 3)`` unit
    tangents (downhole) at the lower and upper ends, w buoyed weight per length [N/m],
    r friction (torque) radius [m], mu friction factor [-].
    """

    length: np.ndarray
    t_lo: np.ndarray
    t_up: np.ndarray
    w: np.ndarray
    r: np.ndarray
    mu: np.ndarray


@dataclass(frozen=True, eq=False)
class SoftStringResult:
    """March result. tension, torque ``(n_el + 1, *batch)`` at the element ends from the bit
    (index 0) up [N], [N m]; normal ``(n_el, *batch)`` wall force on each element [N];
    hook_load = tension at the top [N]; surface_torque = torque at the top [N m]."""

    tension: np.ndarray
    torque: np.ndarray
    normal: np.ndarray

    @property
    def hook_load(self) -> np.ndarray:
        return self.tension[-1]

    @property
    def surface_torque(self) -> np.ndarray:
        return self.torque[-1]


def soft_string(s: SoftString, F_bit, T_bit, c_a, c_t) -> SoftStringResult:
    """March the soft-string equations from the bit to the surface (module docstring).

    Parameters
    ----------
    s : SoftString, arrays ``(n_el, *batch)``.
    F_bit : effective tension at the bit [N] (``-WOB`` on bottom, 0 off bottom), broadcast to batch.
    T_bit : torque at the bit (TOB) [N m]; c_a, c_t : components of the unit sliding direction
        (axial + downhole, circumferential + with the rotation) [-], broadcast against
        ``(n_el, *batch)`` (per element when the friction radius varies: ``v_t = Omega r``).

    Returns
    -------
    SoftStringResult
    """
    batch = np.broadcast_shapes(s.length.shape[1:], s.t_lo.shape[1:-1], s.t_up.shape[1:-1], s.w.shape[1:],
                                s.r.shape[1:], s.mu.shape[1:], np.shape(F_bit), np.shape(T_bit))
    batch = np.broadcast_shapes((s.length.shape[0],) + batch, np.shape(c_a), np.shape(c_t))[1:]
    n = s.length.shape[0]
    tb = s.t_lo + s.t_up
    tb = tb / np.linalg.norm(tb, axis=-1, keepdims=True)
    d = s.t_lo - s.t_up
    d_perp = d - np.sum(d * tb, axis=-1, keepdims=True) * tb
    ez = np.array([0.0, 0.0, 1.0])
    cos_i = tb[..., 2]
    g_perp = ez - cos_i[..., None] * tb
    # |P(F d + W e_Z)|^2 = F^2 A + 2 F W B + W^2 C
    A = np.sum(d_perp * d_perp, axis=-1)
    B = np.sum(d_perp * g_perp, axis=-1)
    C = np.sum(g_perp * g_perp, axis=-1)
    W = s.w * s.length
    Wcos = W * cos_i
    mu_a = s.mu * np.asarray(c_a, float)
    mu_t = s.mu * s.r * np.asarray(c_t, float)
    F = np.broadcast_to(np.asarray(F_bit, float), batch).copy()
    M = np.broadcast_to(np.asarray(T_bit, float), batch).copy()
    tension = np.empty((n + 1,) + batch)
    torque = np.empty((n + 1,) + batch)
    normal = np.empty((n,) + batch)
    tension[0], torque[0] = F, M
    for k in range(n):
        N = np.sqrt(np.maximum(F * F * A[k] + 2.0 * F * W[k] * B[k] + W[k] * W[k] * C[k], 0.0))
        F = F + Wcos[k] - mu_a[k] * N
        M = M + mu_t[k] * N
        normal[k], tension[k + 1], torque[k + 1] = N, F, M
    return SoftStringResult(tension=tension, torque=torque, normal=normal)


def buckling_loads(E, I, w, sin_inc, r_c):
    """Critical compressive loads of a pipe lying on the low side of an inclined hole [N].

    Sinusoidal (Dawson and Paslay 1984): ``F_s = 2 sqrt(E I w sin I / r_c)``; helical
    (Chen, Lin and Cheatham 1990): ``F_h = 2 sqrt(2) F_s``; ``E`` [Pa], ``I`` [m^4], ``w`` buoyed
    weight per length [N/m], ``r_c`` radial clearance pipe body to wall [m]. In a vertical
    hole both are 0 (any effective compression buckles the pipe in this model).

    Returns
    -------
    (F_s, F_h) arrays, broadcast shape.
    """
    F_s = 2.0 * np.sqrt(np.maximum(E * I * w * np.abs(sin_inc), 0.0) / r_c)
    return F_s, 2.0 * np.sqrt(2.0) * F_s
