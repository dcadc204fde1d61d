"""Metrics of one co-simulation run, accumulated from the samples of the step loop (no log).

Over the analysis window ``t >= t_from`` (default: the second half of the run, past the start-up
transient), from the FMU outputs of ``docs/fmu-variables.md``:

========================  =====  ==================================================================
name                      unit   meaning
========================  =====  ==================================================================
``ssi``                   -      stick-slip index of the bit, (max omega_bit - min omega_bit) / (2 mean omega_bit)
``stick_fraction``        -      fraction of the window the bit is stuck (:class:`EventDetector`: below 5 % of the set-point, released at 10 %)
``bounce_fraction``       -      fraction of the window the bit is off bottom (WOB <= 0 with a positive WOB set-point)
``lateral_max``           m      largest lateral (radial) bit displacement ``bit_lateral``
``whirl``                 -      1 when ``lateral_max`` exceeds the whirl threshold (1.25 x the radial clearance at the bit), else 0
``contact_force_p99``     N      99th percentile over time of the largest wall contact force ``contact_force_max``
``contact_force_max``     N      its maximum
``torque_mean``           N m    mean surface torque ``torque_surface``
``torque_std``            N m    its standard deviation
``rop_mean``              m/s    mean rate of penetration: bit law 1 takes ROP as the ``rop`` parameter (it sets the depth of cut), so this is that value; NaN with bit law 0, which has none
========================  =====  ==================================================================
"""
from __future__ import annotations

import math

import numpy as np

from drillstring.cosim.sink import EventDetector

#: metric -> (unit, description); the order of the dataset variables.
METRICS: dict[str, tuple[str, str]] = {
    "ssi": ("1", "stick-slip index of the bit (max - min)/(2 mean) of omega_bit over the window"),
    "stick_fraction": ("1", "fraction of the window with the bit stuck"),
    "bounce_fraction": ("1", "fraction of the window with the bit off bottom"),
    "lateral_max": ("m", "largest lateral bit displacement"),
    "whirl": ("1", "1 when lateral_max exceeds the whirl threshold"),
    "contact_force_p99": ("N", "99th percentile of the largest wall contact force"),
    "contact_force_max": ("N", "maximum of the largest wall contact force"),
    "torque_mean": ("N*m", "mean surface torque"),
    "torque_std": ("N*m", "standard deviation of the surface torque"),
    "rop_mean": ("m/s", "mean rate of penetration (bit law 1: the imposed rop; NaN for law 0)"),
}


class MetricsAccumulator:
    """Collects the samples of :func:`drillstring.cosim.system.step_loop` at ``t >= t_from``.

    ``system``: the :class:`drillstring.cosim.system.System`; ``whirl_threshold`` [m] (NaN: no
    whirl flag); ``rop``: the imposed ROP [m/s] (NaN when the bit law gives none).
    """

    _NAMES = ("omega_bit", "wob", "bit_lateral", "contact_force_max", "torque_surface")

    def __init__(self, system, t_from: float, whirl_threshold: float = math.nan, rop: float = math.nan):
        s = system.slot
        self.idx = [s("drillstring", n) for n in self._NAMES]
        self.i_om_set, self.i_wob_set = s("scenario", "omega_set"), s("scenario", "wob_set")
        self.t_from, self.whirl_threshold, self.rop = t_from, whirl_threshold, rop
        self.detector = EventDetector()
        self.rows: list[tuple] = []

    def add(self, sample) -> None:
        """Take one sample (failure samples are ignored)."""
        if sample.failed:
            return
        sig = sample.sig
        om, wob = sig[self.idx[0]], sig[self.idx[1]]
        self.detector.update(sample.t, om, sig[self.i_om_set], wob, sig[self.i_wob_set])
        if sample.t >= self.t_from - 1e-12:
            self.rows.append((*sig[self.idx], float(self.detector.stuck), float(self.detector.off)))

    def result(self) -> dict[str, float]:
        """The metrics of :data:`METRICS` (NaN for all when the window holds no sample)."""
        if not self.rows:
            return {k: math.nan for k in METRICS}
        a = np.array(self.rows)
        om, lat, cf, tq = a[:, 0], a[:, 2], a[:, 3], a[:, 4]
        mean = om.mean()
        lat_max = float(np.abs(lat).max())
        return {
            "ssi": float((om.max() - om.min()) / (2 * mean)) if mean > 0 else math.nan,
            "stick_fraction": float(a[:, 5].mean()),
            "bounce_fraction": float(a[:, 6].mean()),
            "lateral_max": lat_max,
            "whirl": (float(lat_max > self.whirl_threshold) if math.isfinite(self.whirl_threshold)
                      else math.nan),
            "contact_force_p99": float(np.percentile(cf, 99)),
            "contact_force_max": float(cf.max()),
            "torque_mean": float(tq.mean()),
            "torque_std": float(tq.std()),
            "rop_mean": float(self.rop),
        }
