"""drillstring command line: one sub-command per stage.

Every command takes data files in and writes data files out; bad input ends with a one-line
message naming the field, the value and what was expected, and exit code 2; a solver that did not
converge ends with its one-line reason and exit code 1.
"""
from __future__ import annotations

import argparse
import sys
from importlib.metadata import PackageNotFoundError, version

from drillstring.cli import campbell, compare, examples, export_fmu, run, static, tnd, view
from drillstring.model.errors import CaseError, ConvergenceError

COMMANDS = (examples, static, tnd, campbell, export_fmu, run, view, compare)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drillstring", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"drillstring {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def package_version() -> str:
    """The installed package's version (``unknown`` when run from a tree that is not installed)."""
    try:
        return version("drillstring")
    except PackageNotFoundError:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
