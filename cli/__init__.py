"""The ``drillstring`` command line: one module per sub-command.

Each module has ``add_parser(subparsers)`` (argparse only, so that ``drillstring --help`` answers
without loading the numerics) and ``run(args) -> int`` (the handler; it imports the stage it
drives). :mod:`drillstring.cli.main` strings them together and maps errors to exit codes.
"""
