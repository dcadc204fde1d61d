"""The Campbell sweep: critical speeds along the drilled depth, one Campbell diagram per point.

A point is a bit depth (and values of the ``--grid`` case keys): the case drilled to that depth
(:func:`drillstring.sweep.depth.case_at_depth`), its quasi-static state, linearisation and Campbell
diagram (:func:`drillstring.model.campbell.campbell`), and the critical speeds of each excitation
order: the crossings of the tracked branches with ``f = k rpm / 60``, sorted by speed. Stored as
``critical_rpm`` [rpm], ``critical_f_hz`` [Hz], ``critical_branch`` and ``critical_type`` (0 F, 1 T,
2 L) over the dims ``(bit_depth, <grid keys>, order, crossing)`` (NaN past the last crossing),
``n_critical`` (crossings per order, also those beyond the stored ``crossing`` slots) and
``n_dofs``.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from drillstring.model.case import Case
from drillstring.model.errors import CaseError
from drillstring.sweep.depth import case_at_depth, si_unit, si_value, with_values
from drillstring.sweep.engine import SweepResult, _version, drive
from drillstring.sweep.grid import GridAxis, split_spec
from drillstring.sweep.store import Lock, PointStore

TYPES = ("F", "T", "L")
VARIABLES = {
    "critical_rpm": ("rpm", "critical speed: a branch crossing f = order rpm / 60"),
    "critical_f_hz": ("Hz", "frequency of the branch at the crossing"),
    "critical_branch": ("1", "tracked branch index"),
    "critical_type": ("1", "type of the branch at the crossing: 0 F (flexural), 1 T (torsional), 2 L (axial)"),
}


def depth_axis(spec: str) -> GridAxis:
    """``--bit-depths A:B:N`` (lengths, plain numbers in m) or a list ``d1,d2,...``."""
    from drillstring.sweep.grid import expand
    _, items, n = split_spec(f"bit_depth={spec}")
    vals = expand("bit_depth", items, n, "m")
    if min(vals) <= 0:
        raise CaseError("--bit-depths", spec, "positive depths")
    return GridAxis("bit_depth", vals, "m", "depth", spec)


def case_axis(spec: str, case: Case) -> GridAxis:
    """A case key axis (``fluid.density=1000:1400:3``, ``contact.mu_s=0.2,0.3``): the values as
    the validated case holds them (SI; a plain number is SI)."""
    key, items, n = split_spec(spec)
    vals = [si_value(case, key, t if not _is_number(t) else float(t)) for t in items]
    if n is not None:
        vals = list(np.linspace(vals[0], vals[1], n)) if n > 1 else vals[:1]
    if len(set(vals)) != len(vals):
        raise CaseError(f"--grid {key}", ",".join(items), "distinct values")
    return GridAxis(key, tuple(float(v) for v in vals), si_unit(case, key), "case", spec)


def _is_number(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


def critical_table(crit, orders, n_cross: int) -> dict:
    """The critical speeds of :func:`drillstring.model.campbell.critical_speeds` as padded arrays."""
    out = {k: np.full((len(orders), n_cross), np.nan) for k in VARIABLES}
    counts = np.zeros(len(orders))
    for j, k in enumerate(orders):
        cs = sorted((c for c in crit if c.order == k and c.rpm > 0), key=lambda c: c.rpm)
        counts[j] = len(cs)
        for i, c in enumerate(cs[:n_cross]):
            out["critical_rpm"][j, i] = c.rpm
            out["critical_f_hz"][j, i] = c.f_hz
            out["critical_branch"][j, i] = c.branch
            out["critical_type"][j, i] = TYPES.index(c.type) if c.type in TYPES else np.nan
    out["n_critical"] = counts
    return out


def campbell_point(case: Case, depth: float, values: dict, speeds_rpm, n_modes: int, orders, n_cross: int) -> dict:
    """One point on a worker: ``{"values": {...}, "error": text}`` (a quasi-static state that does
    not converge, a bad case variant: the error text, NaN values)."""
    from threadpoolctl import threadpool_limits

    from drillstring.model.campbell import campbell
    from drillstring.model.linearize import linearize
    from drillstring.model.pipeline import build_model, solve_model_static

    t0 = time.perf_counter()
    try:
        with threadpool_limits(1):
            c = case_at_depth(with_values(case, values), depth)
            model = build_model(c)
            static = solve_model_static(model)
            lm = linearize(c, model.mesh, model.matrices, model.dofs, static)
            r = campbell(lm, speeds_rpm, n_modes, orders=orders)
        vals = critical_table(r.critical_speeds, orders, n_cross)
        vals["n_dofs"] = float(model.mesh.n_dofs)
        err = ""
    except Exception as exc:  # ConvergenceError, CaseError of the variant, ...
        vals, err = {}, f"{type(exc).__name__}: {exc}"
    vals["wall_time"] = time.perf_counter() - t0
    return {"values": vals, "error": err}


def run_campbell_sweep(case: Case, depths: GridAxis, axes: tuple[GridAxis, ...], out_dir, client, *,
                       case_name: str = "", speeds_rpm=None, n_modes: int = 10, orders=(1,), n_cross: int | None = None,
                       retries: int = 2, progress: bool = True, stop=None) -> SweepResult:
    """Run (or resume) a Campbell sweep into ``out_dir/campbell_sweep.zarr`` and ``.csv``.

    ``speeds_rpm``: the Campbell speed grid [rpm] (default 0..300 rpm, 121 speeds);
    ``n_cross``: crossing slots kept per order (default ``2 n_modes``).
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    speeds = np.linspace(0.0, 300.0, 121) if speeds_rpm is None else np.asarray(speeds_rpm, float)
    orders = tuple(int(k) for k in orders)
    n_cross = 2 * n_modes if n_cross is None else n_cross
    all_axes = (depths, *axes)
    coords = {a.key: (a.values, a.unit) for a in all_axes}
    extra = (("order", len(orders)), ("crossing", n_cross))
    variables = {k: (u, d, extra) for k, (u, d) in VARIABLES.items()}
    variables["n_critical"] = ("1", "number of crossings per order", (extra[0],))
    variables["n_dofs"] = ("1", "dofs of the case at that depth", ())
    variables["wall_time"] = ("s", "wall time of the point on its worker", ())
    identity = {"case": case.model_dump(mode="json"), "grid": {a.key: list(a.values) for a in all_axes},
                "speeds_rpm": speeds.tolist(), "n_modes": n_modes, "orders": list(orders), "n_cross": n_cross}
    attrs = {"case": case_name or case.name, "package_version": _version(), "n_modes": n_modes,
             "speeds_rpm": f"{speeds[0]:g}:{speeds[-1]:g}:{speeds.size}",
             "grid": " ".join([f"bit_depth={depths.spec}", *(a.spec for a in axes)]),
             "critical_type_codes": json.dumps(dict(enumerate(TYPES)))}
    with Lock(out):
        store = PointStore(out / "campbell_sweep.zarr", coords, variables, attrs, identity,
                           extra_coords={"order": (list(orders), "1"), "crossing": (list(range(n_cross)), "1")})
        stored0 = int(np.count_nonzero(store.status))
        tasks = {}
        pending = store.pending()
        if pending:
            case_f = client.scatter(case, broadcast=True)
            for idx in pending:
                vals = {a.key: a.values[i] for a, i in zip(axes, idx[1:])}
                tasks[idx] = (campbell_point, case_f, depths.values[idx[0]], vals, speeds, n_modes, orders, n_cross)
        computed, n_failed, interrupted = drive(client, store, tasks, retries=retries, progress=progress,
                                                stop=stop, desc="campbell-sweep")
        store.write_csv(out / "campbell_sweep.csv")
        ds = store.dataset()
    return SweepResult(out / "campbell_sweep.zarr", tuple(computed), n_failed, stored0, interrupted,
                       time.perf_counter() - t0, ds)


def critical_at_case(case: Case, speeds_rpm, n_modes: int = 10, orders=(1,)) -> dict:
    """Critical speeds of the case as it is (its own bit depth), for the stick-slip map's lines:
    ``{"orders": [...], "critical": [{"order", "rpm", "type"}]}``."""
    res = campbell_point(case, case.string_length, {}, speeds_rpm, n_modes, orders, 4 * n_modes)
    if res["error"]:
        return {"orders": list(orders), "critical": [], "error": res["error"]}
    v = res["values"]
    crit = [{"order": int(k), "rpm": float(v["critical_rpm"][j, i]), "type": TYPES[int(v["critical_type"][j, i])]}
            for j, k in enumerate(orders) for i in range(v["critical_rpm"].shape[1])
            if math.isfinite(v["critical_rpm"][j, i])]
    return {"orders": list(orders), "critical": crit}
