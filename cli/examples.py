"""``drillstring examples``: the built-in example cases."""
from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("examples", help="list the built-in example cases")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.model.case_load import list_examples

    print("\n".join(list_examples()))
    return 0
