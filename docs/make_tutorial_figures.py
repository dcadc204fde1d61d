"""Regenerate the pictures of docs/tutorial.md by running the tutorial's commands.

    python docs/make_tutorial_figures.py [--out /tmp/tutorial]

Runs, in ``--out``: ``static``, ``campbell``, ``export-fmu``, ``run --fmu`` (docs/tutorial/low-rpm.toml),
``view --save`` (when the Rerun viewer is installed) and ``compare`` on docs/tutorial/my-well.toml,
prints each command's console output, and writes the PNGs the tutorial shows, shrunk to 720 px
wide, into docs/tutorial/. Takes a few minutes (the FMU is compiled with gcc).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
CASE = HERE / "tutorial" / "my-well.toml"
FIGURES = {  # picture in docs/tutorial/ <- file the commands wrote (relative to --out)
    "static_axial_force_torque.png": "static/axial_force_torque.png",
    "static_contact_forces.png": "static/contact_forces.png",
    "campbell.png": "campbell/campbell.png",
    "compare_spectrum.png": "compare/compare.png",
}


def drillstring(*args: str) -> str:
    """Run ``python -m drillstring.cli ARGS``; echo and return its standard output."""
    cmd = [sys.executable, "-m", "drillstring.cli", *args]
    print("$ drillstring " + " ".join(args), flush=True)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")})
    print(out.stdout, end="", flush=True)
    return out.stdout


def shrink(src: Path, dst: Path, width: int = 720) -> None:
    """Copy ``src`` to ``dst`` scaled to ``width`` pixels (PNG, palette of 256 colours)."""
    from PIL import Image

    im = Image.open(src).convert("RGB")
    h = round(im.height * width / im.width)
    im.resize((width, h), Image.LANCZOS).quantize(256).save(dst, optimize=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="/tmp/drillstring-tutorial")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    case = str(CASE)
    drillstring("static", case, "--out", str(out / "static"))
    drillstring("campbell", case, "--out", str(out / "campbell"), "--orders", "1,2")
    drillstring("export-fmu", case, "--out", str(out / "my-well.fmu"))
    drillstring("run", case, "--fmu", str(out / "my-well.fmu"), "--scenario", str(HERE / "tutorial" / "low-rpm.toml"),
                "--out", str(out / "logs" / "my-well.mcap"), "--campbell", str(out / "campbell"), "--no-progress")
    try:
        import rerun  # noqa: F401

        drillstring("view", str(out / "logs" / "my-well.mcap"), "--save", str(out / "my-well.rrd"))
    except ImportError:
        print("(rerun-sdk not installed: view skipped)")
    drillstring("compare", str(out / "logs" / "my-well.mcap"), "--campbell", str(out / "campbell"),
                "--out", str(out / "compare"))
    for name, src in FIGURES.items():
        shrink(out / src, HERE / "tutorial" / name)
        print(f"docs/tutorial/{name} <- {out / src}")


if __name__ == "__main__":
    main()
