"""``drillstring tnd``: torque and drag along bit depth to ``tnd.json``, ``tnd.csv`` and PNGs.

Keys and units are documented in ``docs/tnd.md``. Everything in the files is SI (N, N m, m,
m/s, rev/min for speeds of rotation); the plots show forces and torques in the case's
``[display]`` units (default kN and kN m).
"""
from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from drillstring.model.case import Case
from drillstring.model.case_load import load_case
from drillstring.model.errors import CaseError
from drillstring.model.survey import build_trajectory
from drillstring.model.tnd import MODELS, OPERATIONS, TndInputs, TndResult, fe_sweep, soft_sweep
from drillstring.model.units import to_si

PROFILE_KEYS = ("md", "tension", "torque", "side_md", "side_force", "buckling_sinusoidal", "buckling_helical",
                "buckling_margin")
COLOURS = {"trip-out": "tab:red", "trip-in": "tab:blue", "rotate-off": "tab:green", "drill": "tab:purple",
           "slide": "tab:orange"}
STYLES = ("-", "--", ":", "-.")
MARKERS = {"fe": "o", "soft": None}
LABELS = {"fe": "FE stiff string", "soft": "soft string"}
BIN = 10.0  # [m] bin of the side-force plot


def _binned(md: np.ndarray, f: np.ndarray, top: float, bottom: float, width: float):
    """Side force per length averaged over MD bins of ``width`` [m]: ``(bin centres, mean)``; the
    integral of the force over each bin divided by the bin length (profiles at nodes or
    elements alike, weighted by their own spacing)."""
    edges = np.arange(top, bottom + width, width)
    spacing = np.gradient(md) if md.size > 1 else np.ones(1)
    total = np.histogram(md, edges, weights=f * np.abs(spacing))[0]
    return 0.5 * (edges[:-1] + edges[1:]), total / width


def read_measured(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Measured hook loads: CSV with header ``md,hook_load`` (units in brackets, e.g.
    ``md[ft],hook_load[klbf]``; default m and N), one point per line, ``#`` lines comments.

    Returns ``(md [m], hook_load [N])``; one-line CaseError naming the file, line and column.
    """
    field = "measured"
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise CaseError(field, str(p), f"a readable CSV file ({err.strerror})") from None
    rows = [r for r in csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#"))]
    if len(rows) < 2:
        raise CaseError(field, str(p), "a CSV file with a header md,hook_load and at least one point")
    cols = {}
    for j, head in enumerate(rows[0]):
        name, _, unit = head.strip().partition("[")
        cols[name.strip().lower()] = (j, unit.rstrip("]").strip() or None)
    if set(cols) != {"md", "hook_load"}:
        raise CaseError(f"{field} {p.name} header", ",".join(rows[0]), "columns md, hook_load (e.g. md[m],hook_load[kN])")
    out = {}
    for name, dim, default in (("md", "length", "m"), ("hook_load", "force", "N")):
        j, unit = cols[name]
        scale = to_si(f"1 {unit or default}", dim, f"{field} {p.name} header {name}")
        vals = []
        for k, row in enumerate(rows[1:], start=2):
            try:
                vals.append(float(row[j]) * scale)
            except (ValueError, IndexError):
                raise CaseError(f"{field} {p.name} line {k} column {name}", row[j] if j < len(row) else "",
                                "a number") from None
            if not np.isfinite(vals[-1]):
                raise CaseError(f"{field} {p.name} line {k} column {name}", row[j], "a finite number")
        out[name] = np.array(vals)
    return out["md"], out["hook_load"]


def parse_depths(text: str | None, case: Case, n_default: int = 20) -> np.ndarray:
    """``A:B:N`` (N bit depths from A to B [m], units allowed: ``1000ft:2000ft:11``), a comma list,
    or None: ``n_default`` depths from the BHA top to the string's length."""
    from drillstring.model.tnd import bha_length

    if text is None:
        return np.linspace(bha_length(case), case.string_length, n_default)
    parts = text.split(":")
    if len(parts) == 3:
        a, b = (to_si(x.strip(), "length", "depths") for x in parts[:2])
        try:
            n = int(parts[2])
        except ValueError:
            raise CaseError("depths", text, "A:B:N with an integer N >= 1") from None
        if n < 1:
            raise CaseError("depths", text, "A:B:N with an integer N >= 1")
        return np.linspace(a, b, n)
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise CaseError("depths", text, "A:B:N or a comma-separated list of bit depths")
    return np.array([to_si(x, "length", f"depths[{k}]") for k, x in enumerate(items)])


def parse_friction(text: str | None) -> tuple:
    """``0.2,0.3,0.4`` -> factors (>= 0) applied to every wall section; None -> (None,) the case's
    per-section ``mu_s``."""
    if text is None:
        return (None,)
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise CaseError("friction", text, "a comma-separated list of friction factors >= 0, e.g. 0.2,0.3,0.4")
    out = []
    for k, x in enumerate(items):
        try:
            v = float(x)
        except ValueError:
            raise CaseError(f"friction[{k}]", x, "a friction factor (number >= 0)") from None
        if not np.isfinite(v) or v < 0:
            raise CaseError(f"friction[{k}]", x, "a friction factor >= 0")
        out.append(v)
    return tuple(out)


def parse_operations(text: str | None) -> tuple:
    if text is None:
        return OPERATIONS
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    if not items:
        raise CaseError("operations", text, f"a comma-separated list of {', '.join(OPERATIONS)}")
    for x in items:
        if x not in OPERATIONS:
            raise CaseError("operations", x, f"one of {', '.join(OPERATIONS)}")
    return items


def tnd_to_dict(case: Case, inputs: TndInputs, results: dict[str, TndResult]) -> dict:
    """The documented ``tnd.json`` content (docs/tnd.md)."""
    first = next(iter(results.values()))
    out = {
        "case": case.name,
        "models": list(results),
        "depths_md": first.depths.tolist(),
        "operations": list(first.operations),
        "friction": [None if f is None else float(f) for f in first.friction],
        "inputs": {"trip_speed": inputs.trip_speed, "rpm": inputs.rpm, "trip_rpm": inputs.trip_rpm,
                   "rop": inputs.rop, "wob": inputs.wob, "tob": inputs.tob, "gravity": inputs.gravity},
        "hook_load": {}, "surface_torque": {}, "profiles": {}, "solver": {},
    }
    out["no_equilibrium"] = {}
    for name, r in results.items():
        out["hook_load"][name] = {op: _json_list(r.hook_load[i]) for i, op in enumerate(r.operations)}
        out["surface_torque"][name] = {op: _json_list(r.surface_torque[i]) for i, op in enumerate(r.operations)}
        out["profiles"][name] = {
            op: [None if (op, j) not in r.profiles else
                 {k: np.asarray(getattr(r.profiles[(op, j)], k)).tolist() for k in PROFILE_KEYS}
                 for j in range(len(r.friction))] for op in r.operations}
        fails = r.info.get("no_equilibrium", [])
        out["no_equilibrium"][name] = [
            {"depth_md": float(d), "operation": op, "friction": None if mu is None else float(mu), "reason": why}
            for d, op, mu, why in fails]
        out["solver"][name] = {k: v for k, v in r.info.items() if k != "no_equilibrium"}
    out["profiles_depth_md"] = float(first.depths[-1])
    return out


def _json_list(a: np.ndarray) -> list:
    """Nested lists of ``a`` with NaN (a state with no equilibrium) as None (JSON ``null``)."""
    return np.where(np.isnan(a), None, a).tolist()


def write_csv(path: Path, results: dict[str, TndResult]) -> None:
    """One row per model, operation, friction and depth (SI)."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["model", "operation", "friction", "depth_md[m]", "hook_load[N]", "surface_torque[N*m]"])
        for name, r in results.items():
            for i, op in enumerate(r.operations):
                for j, f in enumerate(r.friction):
                    for k, d in enumerate(r.depths):
                        w.writerow([name, op, "case" if f is None else f"{f:g}", f"{d:.6g}",
                                    f"{r.hook_load[i, j, k]:.8g}", f"{r.surface_torque[i, j, k]:.8g}"])


def _friction_label(f) -> str:
    return "case mu_s" if f is None else f"mu = {f:g}"


def _legend(ax, results: dict[str, TndResult], ops, extra=()):
    from matplotlib.lines import Line2D

    first = next(iter(results.values()))
    h = [Line2D([], [], color=COLOURS[op], lw=2, label=op) for op in ops]
    if len(first.friction) > 1:
        h += [Line2D([], [], color="k", ls=STYLES[j % 4], label=_friction_label(f)) for j, f in enumerate(first.friction)]
    if len(results) > 1:
        h += [Line2D([], [], color="k", marker=MARKERS[m], ms=4, lw=1.4 if m == "soft" else 0.8, label=LABELS[m])
              for m in results]
    h += list(extra)
    ax.legend(handles=h, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)


def _curves(ax, results, key, ops, scale) -> bool:
    """The curves of ``key``; states with no equilibrium (NaN) as crosses on the zero line in the
    operation's colour. Returns whether there were any."""
    gaps = False
    for name, r in results.items():
        data = getattr(r, key)
        every = max(1, r.depths.size // 25)
        for i, op in enumerate(r.operations):
            if op not in ops:
                continue
            for j in range(len(r.friction)):
                ax.plot(data[i, j] / scale, r.depths, color=COLOURS[op], ls=STYLES[j % 4],
                        lw=0.8 if name == "fe" else 1.4, marker=MARKERS[name], ms=3, markevery=every)
                nan = np.isnan(data[i, j])
                if nan.any():
                    gaps = True
                    ax.plot(np.zeros(nan.sum()), r.depths[nan], ls="none", marker="X", ms=6, color=COLOURS[op],
                            mec="k", mew=0.5)
    return gaps


def _gap_handle():
    from matplotlib.lines import Line2D

    return Line2D([], [], color="0.5", marker="X", mec="k", mew=0.5, lw=0, label="no equilibrium (lock-up)")


def plot_tnd(case: Case, results: dict[str, TndResult], out: Path, measured=None) -> list[Path]:
    """Broomstick, surface torque against depth and the profiles at the deepest depth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fu, tu = case.display.force, case.display.torque
    fs, ts = to_si(f"1 {fu}", "force"), to_si(f"1 {tu}", "torque")
    tu_txt = tu.replace("*", " ").replace(".", " ")
    first = next(iter(results.values()))
    files = []

    fig, ax = plt.subplots(figsize=(9, 6))
    extra = [_gap_handle()] if _curves(ax, results, "hook_load", first.operations, fs) else []
    if measured is not None:
        ax.plot(measured[1] / fs, measured[0], "kx", ms=6, mew=1.5)
        extra.append(Line2D([], [], color="k", marker="x", lw=0, label="measured"))
    ax.axvline(0, color="0.6", lw=0.8)
    one = "" if len(first.friction) > 1 else f", {_friction_label(first.friction[0])}"
    ax.set(xlabel=f"hook load [{fu}]", ylabel="bit depth MD [m]", title=f"{case.name}: hook load (broomstick){one}")
    ax.invert_yaxis()
    ax.grid(alpha=0.3)
    _legend(ax, results, first.operations, extra)
    files.append(_save(fig, out / "broomstick.png"))

    rotating = [op for op in first.operations if op in ("rotate-off", "drill")] or list(first.operations)
    fig, ax = plt.subplots(figsize=(9, 6))
    gaps = _curves(ax, results, "surface_torque", rotating, ts)
    ax.set(xlabel=f"surface torque [{tu_txt}]", ylabel="bit depth MD [m]",
           title=f"{case.name}: surface torque (rotating operations){one}")
    ax.set_xlim(left=0)
    ax.invert_yaxis()
    ax.grid(alpha=0.3)
    _legend(ax, results, rotating, [_gap_handle()] if gaps else [])
    if "fe" in results:
        fig.text(0.01, 0.005, "FE: the geometrically linear model's torque does not follow the bend; in a curved "
                 "well it is below TOB + the wall friction torques (docs/tnd.md)", fontsize=7, color="0.3")
    files.append(_save(fig, out / "surface_torque.png"))

    for name, r in results.items():
        for j, f in enumerate(r.friction):
            ops = [op for op in r.operations if (op, j) in r.profiles]  # no equilibrium: no profile
            if not ops:
                continue
            fig, axs = plt.subplots(1, 4, figsize=(13, 6), sharey=True)
            for op in ops:
                p = r.profiles[(op, j)]
                c = COLOURS[op]
                axs[0].plot(p.tension / fs, p.md, color=c)
                axs[1].plot(p.torque / ts, p.md, color=c)
                sm, sf = _binned(p.side_md, p.side_force, p.md.min(), p.md.max(), BIN)
                axs[2].step(sf / fs, sm, color=c, lw=0.9, where="mid")
                axs[3].plot(p.buckling_margin / fs, p.md, color=c)
            axs[3].axvline(0, color="k", lw=0.8)
            margins = np.concatenate([r.profiles[(op, j)].buckling_margin for op in ops])
            lo, hi = min(margins.min(), 0.0), np.percentile(margins, 90)  # BHA in gauge: loads off scale
            axs[3].set_xlim((lo - 0.05 * (hi - lo)) / fs, (hi + 0.1 * (hi - lo)) / fs)
            axs[0].axvline(0, color="0.6", lw=0.8)
            axs[0].set(xlabel=f"effective tension [{fu}]", ylabel="MD [m]")
            axs[1].set(xlabel=f"torque [{tu_txt}]")
            axs[2].set(xlabel=f"side force per length [{fu}/m]\n(mean over {BIN:g} m)")
            axs[3].set(xlabel=f"buckling margin [{fu}]\n(tension + sinusoidal load; < 0: buckled)")
            for a in axs:
                a.grid(alpha=0.3)
            axs[0].invert_yaxis()
            h = [Line2D([], [], color=COLOURS[op], label=op) for op in ops]
            h += [Line2D([], [], color=COLOURS[op], ls=":", label=f"{op}: no equilibrium")
                  for op in r.operations if op not in ops]
            axs[3].legend(handles=h, loc="upper left", bbox_to_anchor=(1.04, 1.0), fontsize=8, frameon=False)
            fig.suptitle(f"{case.name}: {LABELS[name]}, {_friction_label(f)}, bit at {r.depths[-1]:.6g} m MD")
            tag = "case" if f is None else f"mu{f:g}"
            files.append(_save(fig, out / f"profiles_{name}_{tag}.png"))
    return files


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_tnd(case_name: str, out_dir: str | Path, depths: str | None = None, friction: str | None = None,
            operations: str | None = None, model: str = "both", measured: str | None = None,
            plots: bool = True, warm_iter: int = 0, jobs: int = 1, progress=None, no_equilibrium: str = "stop",
            **overrides) -> dict:
    """Load ``case_name``, sweep the depths with the chosen models, write ``tnd.json``,
    ``tnd.csv`` and the PNGs into ``out_dir``. ``overrides``: trip_speed [m/s], rpm, trip_rpm
    [rev/min], rop [m/s], wob [N], tob [N m] replacing the case's ``[loads]``.
    ``no_equilibrium``: ``"stop"`` raises the FE's BucklingError of a state with no equilibrium
    (nothing written); ``"record"`` keeps it as NaN with its reason (``fe_sweep(buckled="record")``)."""
    from drillstring.model.tnd import check_depths

    t0 = time.perf_counter()
    case = load_case(case_name)
    if model not in ("fe", "soft", "both"):
        raise CaseError("model", model, "fe, soft or both")
    if no_equilibrium not in ("stop", "record"):
        raise CaseError("no_equilibrium", no_equilibrium, "stop or record")
    models = MODELS if model == "both" else (model,)
    inputs = TndInputs.from_case(case, **overrides)
    d = check_depths(case, parse_depths(depths, case))
    mus = parse_friction(friction)
    ops = parse_operations(operations)
    if any(op in ("rotate-off", "drill") for op in ops) and inputs.rpm <= 0:
        raise CaseError("loads.rpm", inputs.rpm, "> 0 rev/min for the rotating operations rotate-off and drill")
    meas = read_measured(measured) if measured else None
    traj = build_trajectory(case)
    results = {}
    for name in models:
        if name == "soft":
            results[name] = soft_sweep(case, d, ops, mus, inputs, trajectory=traj)
        else:
            results[name] = fe_sweep(case, d, ops, mus, inputs, trajectory=traj, progress=progress,
                                     warm_iter=warm_iter, jobs=jobs,
                                     buckled="record" if no_equilibrium == "record" else "raise")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = tnd_to_dict(case, inputs, results)
    if meas is not None:
        data["measured"] = {"md": meas[0].tolist(), "hook_load": meas[1].tolist()}
    data["seconds"] = time.perf_counter() - t0
    (out / "tnd.json").write_text(json.dumps(data))
    write_csv(out / "tnd.csv", results)
    if plots:
        data["plots"] = [str(p) for p in plot_tnd(case, results, out, meas)]
    return data
