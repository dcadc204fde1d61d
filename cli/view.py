"""``drillstring view FILE.mcap``: a run log in Rerun with a ready layout."""
from __future__ import annotations

import time


def add_parser(sub) -> None:
    """``drillstring view FILE.mcap [--save FILE.rrd] [--web] [--max-frames N]``."""
    p = sub.add_parser("view", help="open a run log in Rerun")
    p.add_argument("log", help="run log (.mcap)")
    p.add_argument("--save", default=None, help="write a .rrd file instead of opening a viewer")
    p.add_argument("--web", action="store_true", help="serve the web viewer")
    p.add_argument("--max-frames", type=int, default=1000, help="profile frames at most")
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        import rerun  # noqa: F401  (an optional extra)
    except ImportError:
        raise ValueError("view: the Rerun viewer is not installed; expected rerun-sdk 0.41 "
                         "(pip install 'drillstring[viewer]')") from None
    from drillstring.cosim.view import view

    view(args.log, args.save, args.web, args.max_frames)
    if args.save:
        print(f"view: recording saved to {args.save}")
    elif args.web:
        print("view: web viewer served; press Ctrl-C to stop")
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
    return 0
