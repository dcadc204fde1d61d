"""Charts with real axes in a Rerun 2D view (rerun-sdk 0.41).

Rerun's plot views draw against time only (``TimeSeriesView``) or categories (``BarChartView``);
a chart against MD, rotary speed or frequency is drawn here in a ``Spatial2DView``. A chart at
entity ``root`` keeps its data in physical units under ``root/plot``, whose ``Transform3D`` maps
``(x, y)`` onto a fixed box ``[0, W] x [-H, 0]`` of the view (y up): ``x' = sx x + tx``,
``y' = -sy y + ty`` with ``sx = W / (x1 - x0)``, ``sy = H / (y1 - y0)``. The frame, grid, tick
labels and axis titles are static entities under ``root/plot/axes``; line widths are in UI points
(negative radii), so they do not scale with the data.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

W, H = 1.6, 1.0  # the chart box in view units
GRID = (80, 80, 80)
AXIS = (170, 170, 170)
TEXT = (210, 210, 210)


def nice_ticks(lo: float, hi: float, n: int = 6) -> np.ndarray:
    """Round tick values (1, 2, 2.5 or 5 x 10^k steps) covering ``[lo, hi]`` with about ``n`` ticks."""
    if not hi > lo:
        return np.array([lo])
    raw = (hi - lo) / max(n - 1, 1)
    e = 10.0 ** math.floor(math.log10(raw))
    step = min((m * e for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * e >= raw), default=10 * e)
    k0, k1 = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return np.arange(k0, k1 + 1) * step


def _fmt(v: float) -> str:
    return f"{v:.6g}" if abs(v) >= 1e-9 else "0"


@dataclass(frozen=True)
class Chart:
    """A chart at entity ``root``: data ranges ``x = (x0, x1)``, ``y = (y0, y1)`` and axis titles."""

    root: str
    x: tuple[float, float]
    y: tuple[float, float]
    x_title: str
    y_title: str
    box: tuple[float, float] = (W, H)
    ticks: tuple[int, int] = (5, 5)

    @property
    def plot(self) -> str:
        return f"{self.root}/plot"

    @property
    def scale(self) -> tuple[float, float]:
        return self.box[0] / (self.x[1] - self.x[0]), self.box[1] / (self.y[1] - self.y[0])

    def log_axes(self, rec, legend: list[tuple[str, tuple]] = ()) -> None:
        """Log the transform, frame, grid, tick labels, axis titles and a legend (static)."""
        import rerun as rr
        sx, sy = self.scale
        (x0, x1), (y0, y1) = self.x, self.y
        rec.log(self.plot, rr.Transform3D(translation=[-sx * x0, sy * y0, 0.0], scale=[sx, -sy, 1.0]), static=True)
        ax = f"{self.plot}/axes"
        ui = rr.Radius.ui_points
        rec.log(f"{ax}/frame", rr.LineStrips2D([[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]],
                                               colors=[AXIS], radii=[ui(1.0)], draw_order=40.0), static=True)
        xt, yt = nice_ticks(x0, x1, self.ticks[0]), nice_ticks(y0, y1, self.ticks[1])
        grid = [[[v, y0], [v, y1]] for v in xt] + [[[x0, v], [x1, v]] for v in yt]
        rec.log(f"{ax}/grid", rr.LineStrips2D(grid, colors=[GRID], radii=[ui(0.5)], draw_order=1.0), static=True)
        dy, dx = 0.05 * (y1 - y0) / self.box[1], 0.02 * (x1 - x0) / self.box[0]
        pts = [[v, y0 - dy] for v in xt] + [[x0 - dx, v] for v in yt]
        labels = [_fmt(v) for v in xt] + [_fmt(v) for v in yt]
        for i, (p, text) in enumerate(zip(pts, labels)):  # one entity per label: each is drawn
            rec.log(f"{ax}/ticks/{i}", rr.Points2D([p], labels=[text], radii=[ui(0.1)], colors=[TEXT],
                                                   show_labels=True, draw_order=50.0), static=True)
        if self.x_title:
            rec.log(f"{ax}/x_title", rr.Points2D([[0.5 * (x0 + x1), y0 - 2.4 * dy]], labels=[self.x_title],
                                                 radii=[ui(0.1)], colors=[TEXT], show_labels=True), static=True)
        if self.y_title:
            rec.log(f"{ax}/y_title", rr.Points2D([[x0 + 0.5 * (x1 - x0), y1 + 1.6 * dy]], labels=[self.y_title],
                                                 radii=[ui(0.1)], colors=[TEXT], show_labels=True), static=True)
        for i, (text, colour) in enumerate(legend):
            rec.log(f"{ax}/legend/{i}", rr.Points2D([[x1 + 0.06 * (x1 - x0), y1 - (1.0 + 1.6 * i) * dy]],
                                                    labels=[text], radii=[ui(4.0)], colors=[colour],
                                                    show_labels=True, draw_order=60.0), static=True)

    def bounds(self, legend: bool = False):
        """The view's visual bounds: the box with room for the tick labels and titles."""
        import rerun.blueprint as rrb
        bw, bh = self.box
        return rrb.VisualBounds2D(x_range=[-0.08 * bw, bw * (1.38 if legend else 1.03)], y_range=[-bh - 0.12, 0.2])


def robust_range(values, pad: float = 0.08, floor: float | None = None) -> tuple[float, float]:
    """A plot range from the 0.5 and 99.5 % quantiles of the finite ``values`` (start-up spikes and
    single outliers do not set it), padded by ``pad`` of the span; ``floor`` is included when given."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if not v.size:
        return (0.0, 1.0)
    lo, hi = np.quantile(v, [0.005, 0.995])
    if floor is not None:
        lo, hi = min(lo, floor), max(hi, floor)
    span = hi - lo
    if span <= 1e-12 * max(abs(lo), abs(hi), 1e-300):
        span = abs(hi) or 1.0
        return (lo - 0.5 * span, hi + 0.5 * span)
    return (lo - pad * span, hi + pad * span)


def colormap(values: np.ndarray, lo: float, hi: float, name: str = "viridis") -> np.ndarray:
    """RGB uint8 colours of ``values`` on ``[lo, hi]`` (matplotlib colormap ``name``)."""
    from matplotlib import colormaps
    x = np.clip((np.asarray(values, float) - lo) / ((hi - lo) or 1.0), 0.0, 1.0)
    return (colormaps[name](x)[..., :3] * 255).astype(np.uint8)
