"""An FMU cache: export a case once, reuse the file while nothing that shapes it has changed.

The key is a SHA-256 over every file that shapes the FMU: the case file and every file it
references (:func:`drillstring.model.case_load.case_files`, e.g. the survey file), all sources of
``model/`` and ``fmu/`` (Python and C, the build included) and the export options. Editing any of
them gives a new file name, so a stale FMU is never reused.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from drillstring.model.case_load import case_files

from .export import export_fmu

_ROOT = Path(__file__).resolve().parent.parent  # the folder holding model/ and fmu/
_SOURCE_GLOBS = ("model/**/*.py", "fmu/**/*.py", "fmu/c/**/*.[ch]")


def cache_inputs(case: str | Path) -> list[Path]:
    """Every file the key covers: the case's files, then the sources of ``model/`` and ``fmu/``."""
    sources = sorted({p for pattern in _SOURCE_GLOBS for p in _ROOT.glob(pattern)})
    return case_files(case) + sources


def cache_key(case: str | Path, **options) -> str:
    """Hex digest over :func:`cache_inputs` (names and contents) and the export ``options``."""
    h = hashlib.sha256()
    for f in cache_inputs(case):
        name = str(f.relative_to(_ROOT)) if f.is_relative_to(_ROOT) else f.name
        h.update(name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(repr(sorted(options.items())).encode())
    return h.hexdigest()


def cached_fmu(case: str | Path, cache_dir: str | Path, fmi_version: int = 2, n_modes: int | None = None,
               model: str = "reduced", element_length: float | None = None) -> Path:
    """The case's FMU in ``cache_dir``, exported there first if no FMU with the same key exists.

    ``model`` ("reduced" or "full") and ``element_length`` (full order: a coarser transient mesh)
    are part of the key and of the file name.

    Raises
    ------
    CaseError
        Unknown or unreadable case.
    """
    stem = case_files(case)[0].stem
    opts = dict(fmi_version=fmi_version, n_modes=n_modes)
    if model != "reduced" or element_length is not None:  # the reduced FMU keeps its key
        opts.update(model=model, element_length=element_length)
    key = cache_key(case, **opts)
    cache = Path(cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    kind = "" if model == "reduced" else f"-{model}"
    path = cache / f"{stem}{kind}-fmi{fmi_version}-{key[:12]}.fmu"
    if not path.is_file():
        tmp = path.with_suffix(".tmp.fmu")
        kw = {} if model == "reduced" else {"model": model, "element_length": element_length}
        if n_modes is None:
            export_fmu(case, tmp, fmi_version, **kw)
        else:
            export_fmu(case, tmp, fmi_version, n_modes, **kw)
        tmp.replace(path)
    return path
