"""``drillstring campbell CASE --out DIR``: Campbell diagram to JSON, CSV and PNG."""
from __future__ import annotations

from drillstring.cli.paths import output_dir

import time


def add_parser(sub) -> None:
    """Register ``drillstring campbell CASE --out DIR [--speeds A:B:N] [--modes N] [--orders 1,3] [--full-order]``."""
    p = sub.add_parser("campbell", help="Campbell diagram around the quasi-static state (JSON, CSV, PNG)")
    p.add_argument("case", help="case TOML file or built-in example name (see `drillstring examples`)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--speeds", default=None, help="START:STOP:COUNT in rpm (default: per example, see docs/campbell.md)")
    p.add_argument("--modes", type=int, default=None, help="size of the modal basis (default 8 academic, 10 otherwise)")
    p.add_argument("--orders", default="1", help="excitation orders k of the lines f = k rpm/60, e.g. 1,3")
    p.add_argument("--full-order", action="store_true", help="also solve the unreduced problem at 3 speeds")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=run)


def parse_speeds(text: str):
    """``START:STOP:COUNT`` [rpm] -> linspace; raises ValueError naming --speeds."""
    import numpy as np

    parts = text.split(":")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        ok = len(parts) == 3 and n >= 2 and b > a >= 0
    except (ValueError, IndexError):
        ok = False
    if not ok:
        raise ValueError(f"--speeds: got {text!r}; expected START:STOP:COUNT with 0 <= START < STOP [rpm] and COUNT >= 2")
    return np.linspace(a, b, n)


def parse_orders(text: str) -> tuple[int, ...]:
    """``1,3`` -> (1, 3); raises ValueError naming --orders."""
    try:
        orders = tuple(int(x) for x in text.split(","))
    except ValueError:
        orders = ()
    if not orders or any(k < 1 for k in orders):
        raise ValueError(f"--orders: got {text!r}; expected a comma-separated list of positive integers")
    return orders


def run(args) -> int:
    from drillstring.report.campbell_report import run_campbell

    t0 = time.perf_counter()
    output_dir(args.out)
    speeds = parse_speeds(args.speeds) if args.speeds else None
    if args.modes is not None and args.modes < 1:
        raise ValueError(f"--modes: got {args.modes}; expected a positive integer")
    r = run_campbell(args.case, args.out, speeds, args.modes, parse_orders(args.orders), args.full_order,
                     plots=not args.no_plots)
    print(f"campbell: {r.f_hz.shape[0]} branches x {r.speeds_rpm.size} speeds, "
          f"{len(r.critical_speeds)} critical speeds, {len(r.unstable_ranges)} unstable ranges "
          f"-> {args.out} ({time.perf_counter() - t0:.2f} s)")
    for c in r.critical_speeds[:8]:
        print(f"  critical: {c.rpm:8.2f} rpm  order {c.order}  {c.f_hz:.4f} Hz  ({c.type}, branch {c.branch})")
    for u in r.unstable_ranges[:8]:
        print(f"  unstable: {u.from_rpm:8.2f} - {u.to_rpm:8.2f} rpm  (branch {u.branch})")
    for c in r.full_order:
        print(f"  full order at {c.rpm:.0f} rpm: max relative frequency error {c.rel_error.max():.2e}")
    return 0
