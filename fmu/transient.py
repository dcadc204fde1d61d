"""The transient equations of the drillstring FMU in physical or modal coordinates (docs/fmu.md).

:class:`TransientSystem` is what :func:`drillstring.fmu.reduce.transient_system` builds on the free
dofs (sparse) and what the reduction projects on its basis; the validation integrator
(:mod:`drillstring.fmu.validation.full_order`) integrates it unreduced.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .reduced import TransientData


@dataclass(frozen=True, eq=False, kw_only=True)
class TransientSystem(TransientData):
    """Transient equations ``M xdd + (s_d C0 + Omega G) xd + (K0 + Omega^2 K2) x + r_theta dOmega/dt
    = f_bias + P_c^T F_c + P_bit^T F_bit`` (module docstring), in physical coordinates on the free
    dofs (sparse, :func:`full_order_system`) or in modal coordinates (dense, :func:`reduced_system`).

    ``M, C0, G, K0, K2`` (n, n) [kg, N s/m, N/m]; ``r_theta = M 1_theta`` (n,); ``f_bias`` (n,) [N];
    ``T_row``, ``H_row`` (n,) top reactions; ``P_c`` (3 nc, n) rows (u, v, theta_z) per candidate,
    ``P_bit`` (4, n) rows (u, v, w, theta_z) at the bit; the candidate and bit data as in
    :class:`fmu.reduced.ReducedModel` (same names, same units). ``weight`` candidates' group sizes,
    ``free`` the free global dofs, ``one_theta`` (n,) the rigid rotation about the axis.
    """

    M: object
    C0: object
    G: object
    K0: object
    K2: object
    P_c: object
    out_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    weight: np.ndarray = field(default_factory=lambda: np.zeros(0))
    free: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    one_theta: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.M.shape[0])

    @property
    def sparse(self) -> bool:
        return sp.issparse(self.M)
