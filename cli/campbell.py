"""``drillstring campbell CASE --out DIR``: Campbell diagram to JSON, CSV and PNG."""
from __future__ import annotations

from drillstring.cli.paths import output_dir

import time

#: Readings of the static contacts (``--contact-model`` of campbell, compare and run); the same as
#: :data:`drillstring.model.linearize.CONTACT_MODELS` (tests/test_cli.py checks), written here so that
#: ``--help`` does not import the model stage.
CONTACT_MODELS = ("isotropic", "tangent", "transient")


def add_parser(sub) -> None:
    """Register ``drillstring campbell CASE --out DIR [--speeds A:B:N] [--modes N] [--orders 1,3] [--full-order] [--contact-model M]``."""
    p = sub.add_parser("campbell", help="Campbell diagram around the quasi-static state (JSON, CSV, PNG)")
    p.add_argument("case", help="case TOML file or built-in example name (see `drillstring examples`)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--speeds", default=None,
                   help="START:STOP:COUNT in rpm (default 0 to max(4 x the case's rpm, the speed where f = k rpm/60 "
                        "passes the basis), 201 speeds; docs/campbell.md)")
    p.add_argument("--modes", type=int, default=None,
                   help="size of the modal basis (default: 10; with --speeds, every mode below the highest "
                        "excitation frequency asked, 4..40; with --types/--band, at most this many of those)")
    p.add_argument("--types", default=None,
                   help="keep only modes of these types, e.g. T,L for the torsional and axial modes (F bending)")
    p.add_argument("--band", default=None, help="keep only modes in FMIN:FMAX [Hz] (non-rotating frequencies)")
    p.add_argument("--orders", default="1", help="excitation orders k of the lines f = k rpm/60, e.g. 1,3")
    p.add_argument("--full-order", action="store_true", help="also solve the unreduced problem at 3 speeds")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--contact-model", default="isotropic", choices=CONTACT_MODELS,
                   help="reading of the static contacts (docs/campbell.md): isotropic (default, the paper's: held "
                        "in both lateral directions), tangent (radially only), transient (the linearised transient "
                        "wall law: tangent, contact damping and kinetic friction, per speed)")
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


def parse_types(text: str) -> tuple[str, ...]:
    """``T,L`` -> ("T", "L"); raises ValueError naming --types."""
    types = tuple(x.strip().upper() for x in text.split(",") if x.strip())
    if not types or any(t not in ("F", "T", "L") for t in types):
        raise ValueError(f"--types: got {text!r}; expected a comma-separated list of F, T, L")
    return types


def parse_band(text: str) -> tuple[float, float]:
    """``FMIN:FMAX`` [Hz] -> floats; raises ValueError naming --band."""
    try:
        lo, hi = (float(x) for x in text.split(":"))
        ok = 0 <= lo < hi
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"--band: got {text!r}; expected FMIN:FMAX in Hz with 0 <= FMIN < FMAX")
    return lo, hi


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
    from drillstring.model.mode_select import ModeSelection
    from drillstring.report.campbell_report import run_campbell

    t0 = time.perf_counter()
    output_dir(args.out)
    speeds = parse_speeds(args.speeds) if args.speeds else None
    if args.modes is not None and args.modes < 1:
        raise ValueError(f"--modes: got {args.modes}; expected a positive integer")
    selection = None
    if args.types or args.band:
        lo, hi = parse_band(args.band) if args.band else (0.0, None)
        selection = ModeSelection(types=parse_types(args.types) if args.types else ("F", "T", "L"), f_min=lo, f_max=hi)
    r = run_campbell(args.case, args.out, speeds, args.modes, parse_orders(args.orders), args.full_order,
                     plots=not args.no_plots, selection=selection, contact_model=args.contact_model)
    print(f"campbell: {r.f_hz.shape[0]} branches x {r.speeds_rpm.size} speeds "
          f"({r.speeds_rpm[0]:g}-{r.speeds_rpm[-1]:g} rpm), "
          f"{len(r.critical_speeds)} critical speeds, {len(r.unstable_ranges)} unstable ranges "
          f"-> {args.out} ({time.perf_counter() - t0:.2f} s)")
    for c in r.critical_speeds:
        print(f"  critical: {c.rpm:8.2f} rpm  order {c.order}  {c.f_hz:.4f} Hz  ({c.type}, branch {c.branch})")
    for u in r.unstable_ranges:
        print(f"  unstable: {u.from_rpm:8.2f} - {u.to_rpm:8.2f} rpm  (branch {u.branch})")
    for c in r.full_order:
        print(f"  full order at {c.rpm:.0f} rpm: max relative frequency error {c.rel_error.max():.2e}")
    return 0
