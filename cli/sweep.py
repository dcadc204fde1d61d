"""``drillstring sweep CASE --scenario S --grid rpm=40:200:9 --grid wob=5klbf:40klbf:8 --out DIR``:
an operating map, one co-simulation per grid point, on Dask (``docs/sweep.md``).

The case's FMU comes from the cache ``DIR/.fmu-cache/`` (:func:`drillstring.fmu.cache.cached_fmu`)
unless ``--fmu`` names one; it is exported once and shipped to the workers. Without
``--scheduler`` a ``LocalCluster`` of ``--workers`` processes (default: one per core) runs it.
"""
from __future__ import annotations

from pathlib import Path


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="operating map (stick-slip, whirl) over a grid of set-points, on Dask")
    p.add_argument("case", help="case file or built-in example name")
    p.add_argument("--scenario", required=True, help="scenario TOML file or built-in name")
    p.add_argument("--grid", action="append", required=True, metavar="KEY=A:B:N",
                   help="grid axis: KEY=A:B:N or KEY=v1,v2,...; values may carry units (wob=5klbf:40klbf:8); "
                        "keys: rpm, wob, drive.*, FMU parameters (docs/sweep.md)")
    p.add_argument("--duration", default=None, help="run length per point (e.g. 20, '20 s'; default: the scenario's)")
    p.add_argument("--window-from", default=None,
                   help="start of the metrics window after the scenario start (default: half the run)")
    p.add_argument("--metrics", default=None, help="comma-separated metrics to print (all are stored)")
    p.add_argument("--out", required=True, help="result folder (Zarr store, CSV, PNG, .rrd)")
    p.add_argument("--fmu", default=None, help="use this FMU instead of exporting the case")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version to export")
    p.add_argument("--modes", type=int, default=None, help="modes of the exported FMU and of the Campbell lines")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="fixed FMU parameter")
    p.add_argument("--whirl-threshold", default=None,
                   help="bit lateral displacement marking whirl (default: 1.25 x the bit's radial clearance)")
    p.add_argument("--orders", default="1", help="orders of the Campbell critical-speed lines (default 1)")
    p.add_argument("--no-campbell", action="store_true", help="no Campbell lines on the map")
    p.add_argument("--batch", type=int, default=None,
                   help="points per Dask task (default: guided, up to 8, single points at the end)")
    add_cluster_options(p)
    p.set_defaults(func=run)


def _orders(text: str) -> tuple[int, ...]:
    from drillstring.model.errors import CaseError
    try:
        out = tuple(int(k) for k in text.split(","))
    except ValueError:
        out = ()
    if not out or min(out) < 1:
        raise CaseError("--orders", text, "positive whole numbers, comma-separated (e.g. 1,2,3)")
    return out



def add_cluster_options(p) -> None:
    """Where a sweep runs (``--workers N`` local processes or ``--scheduler ADDRESS``), its Dask
    retries and progress bar: the options shared by ``sweep`` and ``campbell-sweep``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    g.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:8786")
    p.add_argument("--retries", type=int, default=2, help="Dask retries of a point whose worker was lost")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    """Handler of ``drillstring sweep``; 130 after Ctrl-C (the finished points are kept)."""
    import numpy as np

    from drillstring.cli.run import _parse_set
    from drillstring.cosim.scenario import load_scenario
    from drillstring.model.errors import CaseError
    from drillstring.model.units import to_si
    from drillstring.sweep.grid import parse_grid
    from drillstring.sweep.metrics import METRICS
    from drillstring.sweep.store import require

    require("dask", "distributed", "xarray", "zarr")
    axes = parse_grid(args.grid)
    metrics = list(METRICS) if args.metrics is None else [m.strip() for m in args.metrics.split(",")]
    bad = [m for m in metrics if m not in METRICS]
    if bad:
        raise CaseError("--metrics", bad[0], f"one of {', '.join(METRICS)}")
    orders = _orders(args.orders)
    if args.batch is not None and args.batch < 1:
        raise CaseError("--batch", args.batch, "a whole number >= 1 (points per Dask task)")
    from drillstring.sweep.engine import dask_client, run_sweep, with_duration
    sc = with_duration(load_scenario(args.scenario),
                       None if args.duration is None else to_si(args.duration, "time", "--duration"))
    t_from = None if args.window_from is None else to_si(args.window_from, "time", "--window-from")
    if t_from is not None and not 0 <= t_from < sc.duration:
        raise CaseError("--window-from", args.window_from, f"a time in [0, {sc.duration:g}) s")
    thr = None if args.whirl_threshold is None else to_si(args.whirl_threshold, "length", "--whirl-threshold")
    out = Path(args.out)
    from drillstring.fmu.cache import cached_fmu
    fmu_path = Path(args.fmu) if args.fmu else cached_fmu(args.case, out / ".fmu-cache", args.fmi, args.modes)
    if not fmu_path.is_file():
        raise CaseError("--fmu", str(fmu_path), "an existing .fmu file")
    camp = None
    rpm_axis = next((a for a in axes if a.key == "rpm"), None)
    if not args.no_campbell and rpm_axis is not None:
        from drillstring.model.case_load import load_case
        from drillstring.sweep.campbell_sweep import critical_at_case
        hi = max(rpm_axis.values)
        camp = critical_at_case(load_case(args.case), np.linspace(0.0, 1.25 * hi, 101),
                                n_modes=args.modes or 10, orders=orders)
    with dask_client(args.workers, args.scheduler) as client:
        res = run_sweep(fmu_path, sc, axes, out, client, case_name=str(args.case), parameters=_parse_set(args.set),
                        t_from=t_from, whirl_threshold=thr, campbell=camp, retries=args.retries,
                        progress=not args.no_progress, batch=args.batch)
    ds = res.dataset
    n = int(ds["status"].size)
    done, failed = int((ds["status"] == 1).sum()), int((ds["status"] == 2).sum())
    print(f"sweep: {len(res.computed)} points computed now ({res.failed} failed), {res.stored} already stored; "
          f"{done + failed}/{n} in {res.path} ({failed} failed) in {res.wall_time:.1f} s")
    for m in metrics:
        v = ds[m].values
        if np.isfinite(v).any():
            print(f"  {m} [{METRICS[m][0]}]: min {np.nanmin(v):.4g}, max {np.nanmax(v):.4g}")
    if res.interrupted:
        print("sweep: interrupted; rerun the same command to compute the missing points")
        return 130
    from drillstring.sweep.plots import log_rrd, plot_stick_slip_map
    images = {}
    if {"rpm", "wob"} <= set(ds.dims):
        images["stick_slip_map"] = plot_stick_slip_map(ds, out / "stick_slip_map.png")
    log_rrd(out / "sweep.rrd", images, ds, "sweep")
    print(f"sweep: -> {out / 'sweep.csv'}, {', '.join(str(p) for p in images.values()) or 'no map'}, "
          f"{out / 'sweep.rrd'}")
    return 0
