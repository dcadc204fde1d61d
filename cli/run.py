"""``drillstring run CASE --scenario S --out logs/NAME.mcap``: a co-simulation on fmpy, logged to MCAP.

The case's FMU comes from the cache ``<out folder>/.fmu-cache/`` (:func:`drillstring.fmu.cache.cached_fmu`)
unless ``--fmu`` names one; the master is :func:`drillstring.cosim.run.run_cosim`.
"""
from __future__ import annotations

from pathlib import Path


def _parse_set(items) -> dict:
    from drillstring.cosim.units import RunError

    out = {}
    for it in items or []:
        name, sep, value = it.partition("=")
        if not sep:
            raise RunError(f"--set: got {it!r}; expected NAME=VALUE")
        try:
            out[name] = int(value) if value.strip().lstrip("-").isdigit() else float(value)
        except ValueError:
            raise RunError(f"--set {name}: got {value!r}; expected a number") from None
    return out


def add_parser(subparsers) -> None:
    """``drillstring run CASE --scenario SCENARIO --out logs/NAME.mcap [...]``."""
    p = subparsers.add_parser("run", help="co-simulate a scenario on the case's FMU, log to MCAP")
    p.add_argument("case", help="case file or built-in example name")
    p.add_argument("--scenario", required=True, help="scenario TOML file or built-in name")
    p.add_argument("--out", required=True, help="output log (.mcap)")
    p.add_argument("--fmu", default=None, help="use this FMU instead of exporting the case")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version to export")
    p.add_argument("--modes", type=int, default=None, help="modes of the exported FMU")
    p.add_argument("--campbell", default=None,
                   help="folder with campbell.json (computed there if missing); enables compare")
    p.add_argument("--compare-from", type=float, default=None,
                   help="start of the spectral window [s] after the start (default: half the run, as "
                        "`drillstring compare`; 6 peaks per signal, band up to 1.5 x the highest branch)")
    p.add_argument("--ssp", default=None, help="also write the system as an SSP 1.0 file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="FMU parameter")
    p.add_argument("--controller", choices=("python", "fmu"), default="python",
                   help="top-drive controller of the pi / soft_torque drives: the Python unit "
                        "(default) or the native controller FMU (same law, same torques)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``drillstring run``; returns 130 after Ctrl-C, 1 after an FMU failure."""
    from drillstring.cosim.run import RunError, run_cosim
    from drillstring.cosim.scenario import load_scenario
    from drillstring.cosim.compare import summary_line, write_comparison
    from drillstring.cosim.spectra import load_campbell
    from drillstring.cosim.ssp import write_ssp
    from drillstring.fmu.cache import cached_fmu
    from drillstring.report.campbell_report import run_campbell

    sc = load_scenario(args.scenario)
    out = Path(args.out)
    if out.suffix != ".mcap":
        raise RunError(f"--out: got {str(out)!r}; expected a file name ending in .mcap")
    fmu_path = Path(args.fmu) if args.fmu else cached_fmu(args.case, out.parent / ".fmu-cache",
                                                          args.fmi, args.modes)
    campbell = None
    if args.campbell:
        cdir = Path(args.campbell)
        if not (cdir / "campbell.json").is_file():
            run_campbell(args.case, cdir, n_modes=args.modes)
        campbell = load_campbell(cdir)
    params = _parse_set(args.set)
    if args.ssp:
        write_ssp(args.ssp, fmu_path, sc, parameters={**sc.parameters, **params})
    res = run_cosim(fmu_path, sc, out, parameters=params, case_name=str(args.case),
                    progress=not args.no_progress, campbell=campbell,
                    compare_from=args.compare_from, controller=args.controller)
    print(f"run: {res.steps} steps to t = {res.t_end:g} s in {res.wall_time:.2f} s "
          f"(logging {res.log_time:.2f} s) -> {out}")
    if res.analysis is not None and not res.failed:  # the run's own analysis, written once
        cmp_dir = out.with_name(out.stem + "-compare")
        r = write_comparison(cmp_dir, str(out), res.signals, *res.surface_speed, res.analysis, campbell)
        print(f"compare: {summary_line(r)} -> {cmp_dir / 'compare.json'}")
    if res.failed:
        print(f"run: stopped: {res.failed}")
        return 1
    return 130 if res.interrupted else 0
