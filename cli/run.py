"""``drillstring run CASE --scenario S --out logs/NAME.mcap``: a co-simulation on fmpy, logged to MCAP.

The case's FMU comes from the cache ``<out folder>/.fmu-cache/`` (:func:`drillstring.fmu.cache.cached_fmu`)
unless ``--fmu`` names one; the master is :func:`drillstring.cosim.run.run_cosim`.
"""
from __future__ import annotations

from pathlib import Path

from drillstring.cli.campbell import CONTACT_MODELS


def _parse_set(items) -> dict:
    from drillstring.fmu.fmi_unit import RunError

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


def _check_live(args) -> None:
    """Before any work: the viewer extra, the display (to spawn a viewer) and the port of ``--live``."""
    if args.connect and not args.live:
        from drillstring.fmu.fmi_unit import RunError
        raise RunError(f"--connect: got {args.connect!r} without --live; expected --live --connect ADDRESS")
    if not args.live:
        return
    try:
        import rerun  # noqa: F401  (an optional extra)
    except ImportError:
        raise ValueError("--live: the Rerun viewer is not installed; expected rerun-sdk 0.41 "
                         "(pip install 'drillstring[viewer]')") from None
    from drillstring.cosim.view import ViewError, check_port, has_display

    if not args.connect:
        if not has_display():
            raise ViewError("--live: no display (DISPLAY is not set); expected one to spawn the viewer: use "
                            "--connect HOST:PORT of a viewer running elsewhere, or replay the log with "
                            "drillstring view --web")
        check_port(args.port)


def _live_sink(args, out: Path, campbell):
    """The factory ``(system, scenario) -> RerunSink`` of ``--live``."""
    from drillstring.cosim.rerun_sink import RerunSink

    return lambda system, sc: RerunSink(system, sc, campbell=campbell, connect=args.connect, port=args.port,
                                        recording_id=out.stem)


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
    p.add_argument("--contact-model", default=None, choices=CONTACT_MODELS,
                   help="with --campbell: the reading of the static contacts (drillstring campbell --contact-model): "
                        "a missing Campbell is computed with it (default isotropic), a given one must have it "
                        "(default: any), as drillstring compare --contact-model")
    p.add_argument("--compare-from", type=float, default=None,
                   help="start of the spectral window [s] after the start (default: half the run, as "
                        "`drillstring compare`; 6 peaks per signal, band up to 1.5 x the highest branch)")
    p.add_argument("--ssp", default=None, help="also write the system as an SSP 1.0 file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="FMU parameter")
    p.add_argument("--controller", choices=("python", "fmu"), default="python",
                   help="top-drive controller of the pi / soft_torque drives: the Python unit "
                        "(default) or the native controller FMU (same law, same torques)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--live", action="store_true",
                   help="stream the run to a Rerun viewer while it goes (spawned; needs a display, "
                        "else use --connect); same layout as drillstring view")
    p.add_argument("--connect", default=None, metavar="ADDRESS",
                   help="with --live: a running viewer's HOST:PORT or rerun+http:// URL instead of spawning one")
    p.add_argument("--port", type=int, default=9876, help="with --live: port of the spawned viewer (default 9876)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``drillstring run``; returns 130 after Ctrl-C, 1 after an FMU failure."""
    from drillstring.cosim.run import RunError, run_cosim
    from drillstring.cosim.scenario import load_scenario
    from drillstring.cosim.compare import summary_line, write_comparison
    from drillstring.cosim.spectra import load_campbell, require_contact_model
    from drillstring.cosim.ssp import write_ssp
    from drillstring.fmu.cache import cached_fmu
    from drillstring.report.campbell_report import run_campbell

    sc = load_scenario(args.scenario)
    out = Path(args.out)
    if out.suffix != ".mcap":
        raise RunError(f"--out: got {str(out)!r}; expected a file name ending in .mcap")
    _check_live(args)
    if args.contact_model and not args.campbell:
        raise RunError(f"--contact-model: got {args.contact_model!r} without --campbell; expected "
                       f"--campbell DIR --contact-model {args.contact_model}")
    cdir = Path(args.campbell) if args.campbell else None
    campbell = None
    if cdir is not None and (cdir / "campbell.json").is_file():  # refused before any export
        campbell = require_contact_model(load_campbell(cdir), args.contact_model)
    fmu_path = Path(args.fmu) if args.fmu else cached_fmu(args.case, out.parent / ".fmu-cache",
                                                          args.fmi, args.modes)
    if cdir is not None and campbell is None:
        run_campbell(args.case, cdir, n_modes=args.modes, contact_model=args.contact_model or "isotropic")
        campbell = load_campbell(cdir)
    params = _parse_set(args.set)
    sinks = ()
    if args.live:
        sinks = (_live_sink(args, out, campbell),)
    if args.ssp:
        write_ssp(args.ssp, fmu_path, sc, parameters={**sc.parameters, **params})
    res = run_cosim(fmu_path, sc, out, parameters=params, case_name=str(args.case),
                    progress=not args.no_progress, campbell=campbell,
                    compare_from=args.compare_from, controller=args.controller, sinks=sinks)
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
