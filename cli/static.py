"""``drillstring static CASE --out DIR``: quasi-static state to ``static.json`` and PNGs."""
from __future__ import annotations

from pathlib import Path

from drillstring.cli.paths import output_dir


def add_parser(sub) -> None:
    p = sub.add_parser("static", help="quasi-static state of the string in the well")
    p.add_argument("case", help="case TOML file or built-in example name (see `drillstring examples`)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--torque-readings", action="store_true",
                   help="also solve in the other torque reading ('bend'/'paper') and plot both torques")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.report.static_report import run_static

    output_dir(args.out)
    data = run_static(args.case, args.out, plots=not args.no_plots, both_readings=args.torque_readings)
    s = data["solver"]
    n_contact = int(sum(bool(c) for c in data["nodes"]["in_contact"]))
    print(
        f"{data['case']}: {len(data['nodes']['md'])} nodes, {n_contact} in contact, "
        f"hook load {data['reactions']['hook_load']:.6g} N, surface torque {data['reactions']['surface_torque']:.6g} N m, "
        f"Newton {s['iterations']} iterations, residual {s['residual']:.2e} -> {Path(args.out) / 'static.json'}"
    )
    return 0
