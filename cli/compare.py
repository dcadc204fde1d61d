"""``drillstring compare RUN.mcap --campbell DIR --out DIR2``: run spectra against Campbell."""
from __future__ import annotations

from pathlib import Path

from drillstring.cli.paths import output_dir


def add_parser(sub) -> None:
    """``drillstring compare RUN.mcap --campbell DIR --out DIR2 [--from T] [--fmax F]``."""
    p = sub.add_parser("compare", help="spectra of a run vs the Campbell frequencies")
    p.add_argument("run", help="run log (.mcap)")
    p.add_argument("--campbell", required=True, help="folder with campbell.json")
    p.add_argument("--out", required=True, help="output folder for compare.json / compare.png")
    p.add_argument("--from", dest="t_start", type=float, default=0.0,
                   help="analyse from this simulated time [s]")
    p.add_argument("--fmax", type=float, default=None,
                   help="highest frequency analysed [Hz] (default 1.5 x the highest branch)")
    p.add_argument("--peaks", type=int, default=6, help="peaks per signal")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.cosim.compare import compare

    output_dir(args.out)
    res = compare(args.run, args.campbell, args.out, args.t_start, args.fmax, args.peaks)
    matched = [p for p in res["peaks"] if p["branch"] >= 0]
    print(f"compare: {len(res['peaks'])} peaks, {len(matched)} matched at {res['rpm']:.1f} rpm "
          f"-> {Path(args.out) / 'compare.json'}")
    return 0
