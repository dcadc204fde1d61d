"""``drillstring campbell-sweep CASE --bit-depths A:B:N [--grid fluid.density=...] --out DIR``:
the critical speeds of each order along the drilled depth, one Campbell diagram per point, on
Dask (``docs/sweep.md``)."""
from __future__ import annotations

from pathlib import Path

from drillstring.cli.sweep import add_cluster_options


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("campbell-sweep", help="critical speeds against bit depth (Campbell per depth), on Dask")
    p.add_argument("case", help="case file or built-in example name")
    p.add_argument("--bit-depths", required=True, metavar="A:B:N",
                   help="bit depths (MD): A:B:N or d1,d2,...; units accepted (1000ft:6000ft:6), plain numbers in m")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=A:B:N",
                   help="case key axis (dotted path, e.g. fluid.density=1000:1400:3, contact.mu_s=0.2,0.3)")
    p.add_argument("--speeds", default="0:300:121", help="Campbell speed grid A:B:N [rpm] (default 0:300:121)")
    p.add_argument("--modes", type=int, default=10, help="modal basis size (default 10)")
    p.add_argument("--orders", default="1", help="excitation orders, comma-separated (default 1)")
    p.add_argument("--out", required=True, help="result folder (Zarr store, CSV, PNG, .rrd)")
    add_cluster_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``drillstring campbell-sweep``; 130 after Ctrl-C (the finished points are kept)."""
    import numpy as np

    from drillstring.cli.sweep import _orders
    from drillstring.model.case_load import load_case
    from drillstring.model.errors import CaseError
    from drillstring.sweep.grid import expand, split_spec
    from drillstring.sweep.store import require

    require("dask", "distributed", "xarray", "zarr")
    from drillstring.sweep.campbell_sweep import case_axis, depth_axis, run_campbell_sweep
    from drillstring.sweep.engine import dask_client

    case = load_case(args.case)
    depths = depth_axis(args.bit_depths)
    axes = tuple(case_axis(s, case) for s in args.grid)
    _, items, n = split_spec(f"speeds={args.speeds}")
    speeds = np.asarray(expand("--speeds", items, n, "rpm"))
    if speeds.size < 2 or np.any(np.diff(speeds) <= 0) or speeds[0] < 0:
        raise CaseError("--speeds", args.speeds, "at least 2 increasing speeds >= 0 rpm")
    if args.modes < 1:
        raise CaseError("--modes", args.modes, "at least 1")
    from drillstring.sweep.depth import case_at_depth
    for z in depths.values:  # bad depths fail here, in one line, before any cluster starts
        case_at_depth(case, z)
    with dask_client(args.workers, args.scheduler) as client:
        res = run_campbell_sweep(case, depths, axes, Path(args.out), client, case_name=str(args.case),
                                 speeds_rpm=speeds, n_modes=args.modes, orders=_orders(args.orders),
                                 retries=args.retries, progress=not args.no_progress)
    ds = res.dataset
    done, failed = int((ds["status"] == 1).sum()), int((ds["status"] == 2).sum())
    print(f"campbell-sweep: {len(res.computed)} points computed now ({res.failed} failed), {res.stored} already "
          f"stored; {done + failed}/{ds['status'].size} in {res.path} in {res.wall_time:.1f} s")
    if res.interrupted:
        print("campbell-sweep: interrupted; rerun the same command to compute the missing points")
        return 130
    from drillstring.sweep.plots import log_rrd, plot_critical_depth
    out = Path(args.out)
    png = plot_critical_depth(ds, out / "critical_speeds_depth.png")
    log_rrd(out / "campbell_sweep.rrd", {"critical_speeds_depth": png}, ds, "campbell_sweep")
    print(f"campbell-sweep: -> {out / 'campbell_sweep.csv'}, {png}, {out / 'campbell_sweep.rrd'}")
    return 0
