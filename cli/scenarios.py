"""``drillstring scenarios``: the built-in co-simulation scenarios, one per line with its description."""
from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("scenarios", help="list the built-in scenarios of `drillstring run --scenario`")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.cosim.scenario import describe_scenarios

    for name, description in describe_scenarios():
        print(f"{name:24s} {description}")
    return 0
