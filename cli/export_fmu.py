"""``drillstring export-fmu CASE --out FILE.fmu``: the case as an FMI 2.0/3.0 Co-Simulation FMU."""
from __future__ import annotations

#: Modes of the exported FMU when ``--modes`` is not given; the same as
#: :data:`drillstring.fmu.reduced.DEFAULT_MODES` (tests/test_cli.py checks), written here so that
#: ``--help`` does not import the FMU stage.
DEFAULT_MODES = 16
#: Reduced bases of ``--basis``, with the export keywords each stands for (``fmu.reduce.BASIS`` the
#: default; the interface basis with every stop a candidate, as docs/fmu-validation.md §7 measures it).
BASES = ("modes", "interface")
BASIS_KW = {"modes": {"basis": "modes"}, "interface": {"basis": "interface", "margin": 1e9}}


def add_parser(sub) -> None:
    """Add ``export-fmu CASE --out FILE.fmu [--fmi 2|3] [--modes N] [--model reduced|full] [--basis modes|interface]
    [--element-length M]``."""
    p = sub.add_parser("export-fmu", help="export a case as an FMI 2.0/3.0 Co-Simulation FMU")
    p.add_argument("case", help="case file or built-in example name")
    p.add_argument("--out", required=True, help="output .fmu file")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    p.add_argument("--modes", type=int, default=DEFAULT_MODES, help=f"number of modes (default {DEFAULT_MODES})")
    p.add_argument("--model", choices=("reduced", "full"), default="reduced",
                   help="reduced (modal, default) or full (the FE model on its free dofs, every stop nonlinear)")
    p.add_argument("--basis", choices=BASES, default=None,
                   help="reduced model: the basis (default modes: lowest modes, lift-off and contact-zone vectors; "
                        "interface: Craig-Bampton with the stops' normal motion as interface and every stop a "
                        "contact candidate, closer to the full order but slower, docs/fmu.md 'Reduced basis')")
    p.add_argument("--element-length", type=float, default=None, metavar="M",
                   help="full model: coarser transient mesh, element lengths raised to at least M metres "
                        "(recompute the Campbell diagram on it)")
    p.set_defaults(func=run)


def run(args) -> int:
    from drillstring.fmu.export import export_fmu

    if args.modes < 1:
        raise ValueError(f"--modes: got {args.modes}; expected an integer >= 1")
    if args.element_length is not None and args.model != "full":
        raise ValueError(f"--element-length: got {args.element_length}; expected only with --model full")
    if args.element_length is not None and not args.element_length > 0:
        raise ValueError(f"--element-length: got {args.element_length}; expected a length > 0 (m)")
    if args.basis is not None and args.model != "reduced":
        raise ValueError(f"--basis: got {args.basis}; expected only with --model reduced")
    if args.model == "reduced":
        kw = BASIS_KW[args.basis] if args.basis is not None else {}
    else:
        kw = {"model": "full", "element_length": args.element_length}
    path = export_fmu(args.case, args.out, fmi_version=args.fmi, n_modes=args.modes, **kw)
    print(path)
    return 0
