"""``drillstring compare RUN.mcap --campbell DIR --out DIR2``: run spectra against Campbell."""
from __future__ import annotations

from pathlib import Path

from drillstring.cli.campbell import CONTACT_MODELS

from drillstring.cli.paths import output_dir


def add_parser(sub) -> None:
    """``drillstring compare RUN.mcap --campbell DIR --out DIR2 [--from T] [--fmax F] [--contact-model M]``."""
    p = sub.add_parser("compare", help="spectra of a run vs the Campbell frequencies",
                       description="Welch spectra of a run's signals labelled against its Campbell result: "
                                   "fundamental and harmonics of a periodic motion, modes within one frequency "
                                   "bin and half the branch spacing, unresolved where the record is too short; "
                                   "for a speed ramp also a waterfall against rotary speed. Same defaults as "
                                   "`drillstring run --campbell`.")
    p.add_argument("run", help="run log (.mcap)")
    p.add_argument("--campbell", required=True, help="folder with campbell.json")
    p.add_argument("--out", required=True, help="output folder for compare.json / compare.png")
    p.add_argument("--from", dest="t_start", type=float, default=None,
                   help="analyse from this simulated time [s] (default: half the run, as `run --campbell`)")
    p.add_argument("--fmax", type=float, default=None,
                   help="highest frequency analysed [Hz] (default 1.5 x the highest branch at the run's speed)")
    p.add_argument("--peaks", type=int, default=6, help="peaks per signal (default 6)")
    p.add_argument("--contact-model", default=None, choices=CONTACT_MODELS,
                   help="require the Campbell to have this reading of the static contacts (drillstring campbell "
                        "--contact-model; transient: the linearised wall law of the FMU, for kicked full-order runs)")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.cosim.compare import compare, summary_line

    output_dir(args.out)
    res = compare(args.run, args.campbell, args.out, args.t_start, args.fmax, args.peaks, args.contact_model)
    print(f"compare: {summary_line(res)} -> {Path(args.out) / 'compare.json'}")
    return 0
