"""Compile the FMU shared library from the C sources in ``fmu/c`` and package ``.fmu`` archives.

The binary is generic: it reads the drillstring from ``resources/drillstring.bin``; the GUID
(FMI 2) / instantiation token (FMI 3) is a hash of the C sources and the generated value-reference
header, so a model description and a binary built from the same sources always match.
"""
from __future__ import annotations

import hashlib
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

from .variables import c_header

C_DIR = Path(__file__).resolve().parent / "c"
CORE_SOURCES = ("drillstring_model.c", "model_core.h")
HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
           3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
WRAPPER = {2: "fmi2_cs.c", 3: "fmi3_cs.c"}
PLATFORM_DIR = {2: "linux64", 3: "x86_64-linux"}


class BuildError(RuntimeError):
    """The C compiler failed; the message holds its output."""


def guid() -> str:
    """GUID of the binary: a UUID derived from the C sources and the variable header."""
    h = hashlib.sha256(c_header().encode())
    for name in CORE_SOURCES + ("fmi2_cs.c", "fmi3_cs.c"):
        h.update((C_DIR / name).read_bytes())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"


def write_sources(directory: Path, fmi_version: int) -> list[Path]:
    """Copy the C sources, the FMI headers and the generated headers to ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name in CORE_SOURCES + (WRAPPER[fmi_version],):
        out.append(Path(shutil.copy2(C_DIR / name, directory / name)))
    for name in HEADERS[fmi_version]:
        out.append(Path(shutil.copy2(C_DIR / f"fmi{fmi_version}" / name, directory / name)))
    (directory / "variables.h").write_text(c_header())
    (directory / "ds_config.h").write_text(f'#define DS_GUID "{guid()}"\n')
    out += [directory / "variables.h", directory / "ds_config.h"]
    return out


def compile_library(fmi_version: int, out_file: Path, extra_flags: tuple[str, ...] = ()) -> Path:
    """Compile ``drillstring.so`` for FMI ``fmi_version`` (2 or 3) into ``out_file``.

    Raises
    ------
    BuildError
        When gcc is missing or fails.
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise BuildError("gcc: not found; expected a C99 compiler on PATH")
    out_file = Path(out_file)
    out_file.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp)
        write_sources(src, fmi_version)
        cmd = [gcc, "-O3", "-fno-math-errno", "-fno-trapping-math", "-fPIC", "-shared", "-std=c99", "-fvisibility=hidden", "-Wall", *extra_flags,
               "-I", str(src), str(src / "drillstring_model.c"), str(src / WRAPPER[fmi_version]),
               "-o", str(out_file), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise BuildError(f"gcc failed ({res.returncode}): {res.stderr.strip()}")
    return out_file


def zip_dir(directory: Path, out_path: Path) -> Path:
    """Zip the contents of ``directory`` (paths relative to it) into ``out_path``."""
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out_path, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(directory.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(directory).as_posix())
    return out_path
