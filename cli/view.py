"""``drillstring view FILE.mcap``: a run log in Rerun with a ready layout."""
from __future__ import annotations

import time


def add_parser(sub) -> None:
    """``drillstring view FILE.mcap [--save FILE.rrd] [--web] [--port N] [--web-port N] [--max-frames N]``."""
    p = sub.add_parser("view", help="open a run log in Rerun",
                       description="Open a run log in Rerun: a spawned native viewer (needs a display), "
                                   "a saved .rrd (--save) or a served web viewer (--web).")
    p.add_argument("log", help="run log (.mcap)")
    p.add_argument("--save", default=None, help="write a .rrd file instead of opening a viewer")
    p.add_argument("--web", action="store_true", help="serve the web viewer (gRPC on --port, page on --web-port)")
    p.add_argument("--port", type=int, default=9876, help="viewer (gRPC) port (default 9876)")
    p.add_argument("--web-port", type=int, default=9090, help="web viewer page port with --web (default 9090)")
    p.add_argument("--max-frames", type=int, default=400, help="3D/profile frames at most (default 400)")
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        import rerun  # noqa: F401  (an optional extra)
    except ImportError:
        raise ValueError("view: the Rerun viewer is not installed; expected rerun-sdk 0.41 "
                         "(pip install 'drillstring[viewer]')") from None
    from drillstring.cosim.view import view

    if args.max_frames < 1:
        raise ValueError(f"--max-frames: got {args.max_frames}; expected a positive integer")
    view(args.log, args.save, args.web, args.max_frames, port=args.port, web_port=args.web_port)
    if args.save:
        print(f"view: recording saved to {args.save}")
    elif args.web:
        print(f"view: web viewer at http://localhost:{args.web_port} (gRPC port {args.port}); press Ctrl-C to stop")
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
    return 0
