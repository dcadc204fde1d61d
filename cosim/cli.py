"""``drillstring`` command line: one sub-command per stage.

Every command takes data files in and writes data files out; bad input ends with a one-line
message naming the field, the value and what was expected, and exit code 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

# sub-command name -> module providing add_parser(subparsers)
COMMANDS = {
    "examples": "cosim.static_report",
    "static": "cosim.static_report",
    "campbell": "cosim.campbell_report",
    "export-fmu": "fmu.export",
    "run": "cosim.run",
    "view": "cosim.view",
    "compare": "cosim.compare",
}
_ADDERS = {
    "examples": "add_examples_parser",
    "static": "add_static_parser",
    "campbell": "add_campbell_parser",
    "export-fmu": "add_export_parser",
    "run": "add_run_parser",
    "view": "add_view_parser",
    "compare": "add_compare_parser",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drillstring", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module in COMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:  # a stage not installed: say so when called
            p = sub.add_parser(name, help=f"(unavailable: {exc})")
            p.set_defaults(func=lambda args, e=exc: _unavailable(e))
            continue
        getattr(mod, _ADDERS[name])(sub)
    return parser


def _unavailable(exc: Exception) -> int:
    print(f"drillstring: error: command unavailable: {exc}", file=sys.stderr)
    return 2


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line ``drillstring: warning: <text>`` (e.g. a survey cross-check)."""
    text = str(message).replace("\n", " ")
    print(f"drillstring: warning: {text}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _run(args)


def _run(args) -> int:
    from model.units import CaseError
    from model.static import ConvergenceError

    try:
        return int(args.func(args) or 0)
    except (CaseError, ValueError, FileNotFoundError) as exc:
        print(f"drillstring: error: {exc}", file=sys.stderr)
        return 2
    except ConvergenceError as exc:
        print(f"drillstring: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("drillstring: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
