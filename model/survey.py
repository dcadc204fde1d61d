"""Well trajectory by the minimum-curvature method, with exact interpolation on its arcs.

Global frame: X north, Y east, Z down (true vertical depth). The unit tangent of a station with
inclination ``i`` and azimuth ``a`` is ``t = (sin i cos a, sin i sin a, cos i)``.

Minimum curvature joins consecutive stations by the circular arc (or the straight line) that is
tangent to both station tangents. With course length ``L = md_2 - md_1`` and dogleg angle
``beta`` between ``t_1`` and ``t_2``, the arc at the fraction ``f = s / L`` of the course has

    t(f) = [sin((1 - f) beta) t_1 + sin(f beta) t_2] / sin(beta)

    r(f) = r_1 + L / (beta sin beta) * {[cos((1 - f) beta) - cos(beta)] t_1 + [1 - cos(f beta)] t_2}

which at ``f = 1`` is the classical ``r_2 = r_1 + L/2 * RF * (t_1 + t_2)`` with the ratio factor
``RF = 2/beta tan(beta/2)``. The coefficients are evaluated in product form
(``cos a - cos b = 2 sin((a+b)/2) sin((b-a)/2)``) so they keep full relative precision for small
doglegs, and fall back to the straight-line limit ``(f - f^2/2, f^2/2)`` below ``beta = 1e-12``.

The dogleg is ``beta = 2 atan2(|t_2 - t_1|, |t_2 + t_1|)``, accurate at every angle, whereas the
textbook ``arccos(cos(i_2 - i_1) - sin i_1 sin i_2 (1 - cos(a_2 - a_1)))`` (used e.g. by
wellpathpy) loses half the digits for small doglegs. This is why the stations are computed here
rather than by wellpathpy; the tests check them against wellpathpy as an independent reference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drillstring.model.units import CaseError, Text

_BETA_SMALL = 1e-12


def tangent(inc: np.ndarray, azi: np.ndarray) -> np.ndarray:
    """Unit tangent ``(sin i cos a, sin i sin a, cos i)``, shape ``(n, 3)``; angles in rad."""
    inc, azi = np.asarray(inc, dtype=float), np.asarray(azi, dtype=float)
    return np.stack([np.sin(inc) * np.cos(azi), np.sin(inc) * np.sin(azi), np.cos(inc)], axis=-1)


def dogleg(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Angle between unit vectors [rad], ``2 atan2(|t2 - t1|, |t2 + t1|)``; rows of ``(n, 3)``."""
    return 2.0 * np.arctan2(np.linalg.norm(t2 - t1, axis=-1), np.linalg.norm(t2 + t1, axis=-1))


def _arc_coefficients(f: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, ...]:
    """Coefficients (A, B) of the position and (a, b) of the tangent on a min-curvature arc.

    ``r = r_1 + L (A t_1 + B t_2)``, ``t = a t_1 + b t_2`` (normalised by the caller).
    """
    small = beta < _BETA_SMALL
    bs = np.where(small, 1.0, beta)
    denom = bs * np.sin(bs)
    A = 2.0 * np.sin((2.0 - f) * bs / 2.0) * np.sin(f * bs / 2.0) / denom
    B = 2.0 * np.sin(f * bs / 2.0) ** 2 / denom
    a = np.sin((1.0 - f) * bs) / np.sin(bs)
    b = np.sin(f * bs) / np.sin(bs)
    A = np.where(small, f - 0.5 * f * f, A)
    B = np.where(small, 0.5 * f * f, B)
    a = np.where(small, 1.0 - f, a)
    b = np.where(small, f, b)
    return A, B, a, b


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Survey stations and their minimum-curvature positions (SI).

    Attributes
    ----------
    md : (n,) measured depth of the stations [m], starting at 0, increasing.
    inc, azi : (n,) inclination and azimuth [rad].
    xyz : (n, 3) station positions, X north, Y east, Z down [m]; ``xyz[0] = 0``.
    tangent : (n, 3) unit tangents at the stations.
    dogleg : (n-1,) dogleg angle of each course [rad].
    """

    md: np.ndarray
    inc: np.ndarray
    azi: np.ndarray
    xyz: np.ndarray
    tangent: np.ndarray
    dogleg: np.ndarray

    def _locate(self, md: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        md = np.atleast_1d(np.asarray(md, dtype=float))
        span = self.md[-1] - self.md[0]
        tol = 1e-9 * max(span, 1.0)
        if np.any(~np.isfinite(md)) or np.any(md < self.md[0] - tol) or np.any(md > self.md[-1] + tol):
            bad = md[~np.isfinite(md) | (md < self.md[0] - tol) | (md > self.md[-1] + tol)][0]
            raise ValueError(f"md {bad!r} outside the survey [{self.md[0]:.6g}, {self.md[-1]:.6g}] m")
        k = np.clip(np.searchsorted(self.md, md, side="right") - 1, 0, self.md.size - 2)
        L = self.md[k + 1] - self.md[k]
        f = np.clip((md - self.md[k]) / L, 0.0, 1.0)
        return k, f, L

    def position(self, md: np.ndarray) -> np.ndarray:
        """Positions at any MDs on the minimum-curvature path, shape ``(m, 3)`` [m]."""
        k, f, L = self._locate(md)
        A, B, _, _ = _arc_coefficients(f, self.dogleg[k])
        return self.xyz[k] + (L * A)[:, None] * self.tangent[k] + (L * B)[:, None] * self.tangent[k + 1]

    def tangent_at(self, md: np.ndarray) -> np.ndarray:
        """Unit tangents at any MDs on the minimum-curvature path, shape ``(m, 3)``."""
        k, f, _ = self._locate(md)
        _, _, a, b = _arc_coefficients(f, self.dogleg[k])
        t = a[:, None] * self.tangent[k] + b[:, None] * self.tangent[k + 1]
        return t / np.linalg.norm(t, axis=1, keepdims=True)


def trajectory_from_stations(md: np.ndarray, inc: np.ndarray, azi: np.ndarray) -> Trajectory:
    """Minimum-curvature trajectory through survey stations (MD [m], angles [rad]).

    Raises
    ------
    CaseError
        A course whose dogleg is (nearly) 180 deg, where the arc is undefined.
    """
    md, inc, azi = (np.asarray(x, dtype=float) for x in (md, inc, azi))
    t = tangent(inc, azi)
    beta = dogleg(t[:-1], t[1:])
    if np.any(beta > np.pi - 1e-6):
        k = int(np.argmax(beta > np.pi - 1e-6)) + 1
        raise CaseError(f"well.survey.inc[{k}]", Text(f"{np.degrees(inc[k]):.6g} deg"),
                        "a dogleg below 180 deg from the previous station")
    L = np.diff(md)
    A, B, _, _ = _arc_coefficients(np.ones_like(L), beta)
    steps = (L * A)[:, None] * t[:-1] + (L * B)[:, None] * t[1:]
    xyz = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    return Trajectory(md=md, inc=inc, azi=azi, xyz=xyz, tangent=t, dogleg=beta)


def build_trajectory(case) -> Trajectory:
    """Trajectory of ``case.well.survey`` (a :class:`drillstring.model.case.Case`)."""
    s = case.well.survey
    return trajectory_from_stations(np.array(s.md), np.array(s.inc), np.array(s.azi))
