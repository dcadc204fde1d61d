"""Which modes and speeds a Campbell diagram covers when the user does not say (docs/campbell.md).

Defaults come from the case content, never from its name:

* speeds: ``0 .. stop`` [rpm] in :data:`N_SPEEDS` steps, ``stop`` the larger of four times the
  case's rotary speed (``loads.rpm``) and the speed at which the lowest excitation line
  ``f = k_min rpm / 60`` reaches 1.1 times the highest basis frequency (so every branch of the
  basis crosses it), rounded up to 1, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 x 10^m rpm;
* modes: with speeds given, the basis holds every non-rotating mode below
  ``f_top = 1.1 k_max stop / 60`` (the highest excitation frequency asked), at least
  :data:`MIN_MODES` and at most :data:`MAX_MODES` (the cap is reported); without, :data:`DEFAULT_MODES`.

A :class:`ModeSelection` keeps only some modes of the basis: by type (``F``, ``T``, ``L`` of the
non-rotating mode, eq. 11 on the basis vector) and by frequency band [Hz]. A vertical 2000 m
string has hundreds of bending modes below its first axial one: ``types=("T", "L")`` gives the
torsional and axial branches alone. The selected modes are a modal truncation like any basis: the
coupling through the modes left out is not represented.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .campbell import classify
from .linearize import CLASSES, LinearModel
from .modes import ModalBasis, modal_basis, reduce_model

DEFAULT_MODES = 10
MIN_MODES = 4
MAX_MODES = 40
N_SPEEDS = 201
#: Largest basis searched for a selection by type or band (lowest modes by shift-invert).
MAX_SEARCH = 400


@dataclass(frozen=True)
class ModeSelection:
    """Modes kept in the Campbell basis: ``types`` among ``("F", "T", "L")``, frequencies of the
    non-rotating modes in ``[f_min, f_max]`` [Hz] (``f_max`` None: no upper bound), at most
    ``n_max`` of them (lowest first)."""

    types: tuple = CLASSES
    f_min: float = 0.0
    f_max: float | None = None
    n_max: int = MAX_MODES

    @property
    def filters(self) -> bool:
        """True when the selection drops modes by type or band."""
        return set(self.types) != set(CLASSES) or self.f_min > 0 or self.f_max is not None


def nice_ceil(x: float) -> float:
    """Smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^m that is >= ``x`` (> 0)."""
    m = 10.0 ** math.floor(math.log10(x))
    return next(c * m for c in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0) if c * m >= x * (1 - 1e-12))


def default_speeds(case_rpm: float, f_top_hz: float, orders=(1,)) -> np.ndarray:
    """Default speed grid [rpm] (module docstring) for a case at ``case_rpm`` whose basis reaches
    ``f_top_hz``."""
    stop = max(4.0 * case_rpm, 1.1 * 60.0 * f_top_hz / min(orders), 1.0)
    return np.linspace(0.0, nice_ceil(stop), N_SPEEDS)


def basis_types(lm: LinearModel, basis: ModalBasis) -> np.ndarray:
    """(n,) 'F'/'T'/'L' of each basis vector (eq. 11 on the non-rotating mode)."""
    S = classify(reduce_model(lm, basis), np.eye(basis.n))
    return np.array(CLASSES)[np.argmax(S, axis=1)]


def _subset(basis: ModalBasis, keep: np.ndarray) -> ModalBasis:
    return ModalBasis(Phi=basis.Phi[:, keep], omega=basis.omega[keep], sigma=basis.sigma)


def select_basis(lm: LinearModel, selection: ModeSelection, f_top_hz: float | None = None) -> ModalBasis:
    """Basis of the modes of ``selection``, lowest first.

    The lowest modes are computed in growing batches (up to :data:`MAX_SEARCH`) until the
    highest reaches the band's top (``selection.f_max``, else ``f_top_hz``) or ``n_max`` selected
    modes are found.

    Raises
    ------
    ValueError
        No mode of the selection among the lowest ``MAX_SEARCH`` (one line naming the selection).
    """
    top = selection.f_max if selection.f_max is not None else f_top_hz
    n = min(max(2 * selection.n_max, 20), lm.n - 1, MAX_SEARCH)
    while True:
        basis = modal_basis(lm, n)
        f = basis.omega / (2 * np.pi)
        keep = (f >= selection.f_min) & (f <= (top if top is not None else np.inf))
        if set(selection.types) != set(CLASSES):
            keep &= np.isin(basis_types(lm, basis), selection.types)
        enough = np.count_nonzero(keep) >= selection.n_max or (top is not None and f[-1] >= top)
        if enough or n >= min(MAX_SEARCH, lm.n - 1):
            break
        n = min(2 * n, MAX_SEARCH, lm.n - 1)
    idx = np.flatnonzero(keep)[: selection.n_max]
    if idx.size == 0:
        band = f"{selection.f_min:g}..{'inf' if top is None else f'{top:g}'} Hz"
        raise ValueError(f"mode selection: got types {','.join(selection.types)} in {band}; expected at "
                         f"least one such mode among the lowest {n} (widen --band or --types)")
    return _subset(basis, idx)


def default_basis(lm: LinearModel, speeds_rpm, orders=(1,)) -> tuple[ModalBasis, bool]:
    """Basis of every mode below ``1.1 k_max max(speeds) / 60`` (module docstring); returns it and
    whether :data:`MAX_MODES` capped it."""
    f_top = 1.1 * max(orders) * float(np.max(speeds_rpm)) / 60.0
    basis = modal_basis(lm, min(MAX_MODES, lm.n - 1))
    below = int(np.count_nonzero(basis.omega / (2 * np.pi) <= f_top))
    n = max(MIN_MODES, below)
    capped = below >= basis.n and basis.omega[-1] / (2 * np.pi) < f_top
    return _subset(basis, np.arange(min(n, basis.n))), capped
