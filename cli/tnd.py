"""``drillstring tnd CASE --out DIR``: torque and drag along bit depth to ``tnd.json``, ``tnd.csv``, PNGs."""
from __future__ import annotations

import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("tnd", help="torque and drag: hook loads and surface torque along bit depth (FE and soft string)")
    p.add_argument("case", help="case TOML file or built-in example name (see `drillstring examples`)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--depths", help="bit depths A:B:N (m, or with units: 500ft:6000ft:12) or a comma list; "
                   "default: 20 from the BHA top to the string length")
    p.add_argument("--friction", help="friction factors applied to every wall section, e.g. 0.2,0.3,0.4; "
                   "default: the case's section mu_s")
    p.add_argument("--operations", help="comma list of trip-out, trip-in, rotate-off, drill, slide (default: all)")
    p.add_argument("--model", default="both", choices=("fe", "soft", "both"), help="default: both")
    p.add_argument("--trip-speed", help="tripping speed magnitude, e.g. '0.3 m/s' or '60 ft/min' (default: loads.trip_speed)")
    p.add_argument("--rpm", help="rotary speed of rotate-off and drill [rev/min] (default: loads.rpm)")
    p.add_argument("--trip-rpm", help="rotation while tripping [rev/min] (default: loads.trip_rpm, 0)")
    p.add_argument("--rop", help="rate of penetration while drilling and sliding, e.g. '20 m/h' (default: loads.rop)")
    p.add_argument("--measured", help="CSV of measured hook loads, header md,hook_load (units in brackets allowed)")
    p.add_argument("--warm-iter", type=int, default=0,
                   help="FE: Newton iterations tried from the neighbouring state before the cold solve (default 0: none)")
    p.add_argument("--jobs", type=int, default=1, help="FE: processes solving the depths in parallel (default 1)")
    p.add_argument("--no-equilibrium", default="stop", choices=("stop", "record"),
                   help="FE: a state with no equilibrium by the buckling diagnosis (the string locks up): "
                   "stop with that diagnosis (exit 1, default) or record it (NaN hook load and torque, null in "
                   "tnd.json, the reason in its no_equilibrium list) and go on")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.model.case import _rpm
    from drillstring.model.errors import CaseError
    from drillstring.model.units import to_si
    from drillstring.report.tnd_report import run_tnd

    over = {}
    for key, dim in (("trip_speed", "velocity"), ("rop", "velocity")):
        v = getattr(args, key)
        if v is not None:
            over[key] = to_si(v, dim, f"--{key.replace('_', '-')}")
    for key in ("rpm", "trip_rpm"):
        v = getattr(args, key)
        if v is not None:
            try:
                over[key] = _rpm(v)
            except CaseError as err:
                raise err.at(f"--{key.replace('_', '-')}") from None
    if args.warm_iter < 0:
        raise CaseError("--warm-iter", args.warm_iter, "an integer >= 0")
    if args.jobs < 1:
        raise CaseError("--jobs", args.jobs, "an integer >= 1")

    def progress(i, n):
        print(f"\rFE: depth {i}/{n}", end="", file=sys.stderr, flush=True)
        if i == n:
            print(file=sys.stderr)

    data = run_tnd(args.case, args.out, depths=args.depths, friction=args.friction, operations=args.operations,
                   model=args.model, measured=args.measured, plots=not args.no_plots, warm_iter=args.warm_iter,
                   jobs=args.jobs, progress=progress if sys.stderr.isatty() else None,
                   no_equilibrium=args.no_equilibrium, **over)
    d = data["depths_md"]
    parts = []
    for name in data["models"]:
        hl = data["hook_load"][name]
        op = data["operations"][0]
        v = hl[op][0][-1]
        parts.append(f"{name}: {op} hook load at {d[-1]:.6g} m "
                     + ("no equilibrium" if v is None else f"{v / 1e3:.6g} kN"))
    print(f"{data['case']}: {len(d)} depths x {len(data['operations'])} operations x {len(data['friction'])} "
          f"friction factors; {'; '.join(parts)}; {data['seconds']:.3g} s -> {Path(args.out) / 'tnd.json'}")
    for name, fails in data["no_equilibrium"].items():
        if fails:
            print(f"{name}: {len(fails)} states with no equilibrium (NaN, null in tnd.json):")
        groups: dict = {}
        for f in fails:
            groups.setdefault((f["operation"], f["friction"]), []).append(f)
        for (op, mu), fs in groups.items():
            ds = sorted(f["depth_md"] for f in fs)
            mu_txt = "case mu_s" if mu is None else f"friction {mu:g}"
            print(f"  {op}, {mu_txt}: {len(ds)} depths {ds[0]:.6g}-{ds[-1]:.6g} m; e.g. {fs[0]['reason']}")
    return 0
