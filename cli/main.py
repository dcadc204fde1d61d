"""drillstring command line: one sub-command per stage.

Every command takes data files in and writes data files out; bad input ends with a one-line
message naming the field, the value and what was expected, and exit code 2; a solver that did not
converge, or a figure that could not be drawn, ends with its one-line reason and exit code 1.
"""
from __future__ import annotations

import argparse
import sys
import warnings

from drillstring.cli import (campbell, campbell_sweep, compare, examples, export_fmu, run, scenarios, static, sweep,
                             tnd, view)
from drillstring.model.errors import CaseError, ConvergenceError, SurveyCheckWarning
from drillstring.report.plotting import PlotError

COMMANDS = (examples, scenarios, static, tnd, campbell, export_fmu, run, view, compare, sweep, campbell_sweep)


class _Version(argparse.Action):
    """``--version``: looks the installed version up only when asked (importlib.metadata is slow)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"drillstring {package_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drillstring", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action=_Version, help="show the installed version and exit")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def package_version() -> str:
    """The installed package's version (``unknown`` when run from a tree that is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("drillstring")
    except PackageNotFoundError:
        return "unknown"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line ``drillstring: warning: <text>`` (e.g. a survey cross-check)."""
    text = str(message).replace("\n", " ")
    print(f"drillstring: warning: {text}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("always", SurveyCheckWarning)  # input checks are shown, never errors
        warnings.showwarning = _show_warning
        return _run(args)


def _run(args) -> int:
    try:
        return int(args.func(args) or 0)
    except (CaseError, ValueError, FileNotFoundError) as exc:
        print(f"drillstring: error: {exc}", file=sys.stderr)
        return 2
    except (ConvergenceError, PlotError) as exc:
        print(f"drillstring: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("drillstring: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
