"""Checks of output paths given on the command line (one-line errors, exit code 2)."""
from __future__ import annotations

from pathlib import Path


def output_dir(text: str, flag: str = "--out") -> Path:
    """The output folder ``text``; refused when it names an existing file.

    Raises
    ------
    ValueError
        ``"--out: got 'x.json', an existing file; expected a folder (created if missing)"``.
    """
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{flag}: got {text!r}, an existing file; expected a folder (created if missing)")
    return p
