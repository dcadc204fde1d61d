"""The one FMU toolchain: compile a model core with the generic FMI 2 / 3 layers and package it.

An FMU is described by an :class:`FmuSpec`: its variable table (:mod:`drillstring.fmu.variables`
for the drillstring, :mod:`drillstring.cosim.controller_fmu` for the top-drive controller), its
model core (C sources implementing ``fmu/c/model_core.h``) with the generated value-reference
header, its resources, default experiment, vendor annotation and documentation. Everything
else is common to every FMU of the project: the FMI layers ``fmu/c/fmi2_cs.c`` / ``fmi3_cs.c``,
the compiler flags, ``modelDescription.xml`` and ``buildDescription.xml``
(:mod:`drillstring.fmu.model_description`), the instantiation token, the licence and the
reproducible archive.

The instantiation token (FMI 2 GUID) is ``{ssssssss-ssss-ssss-rrrr-rrrrrrrrrrrr}``: ``s`` the 16 hex
digits of :func:`source_id` (SHA-256 of the C sources and the generated headers, compiled in as
``DS_SOURCE_ID``), ``r`` the 64-bit identity of the resources (the drillstring: the FNV-1a
checksum of ``resources/drillstring.bin``, which the binary verifies when it loads the file; 0
for a core without resources). The binary recomputes it at instantiation and refuses a model
description of another build or another export.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from .model_description import build_description, model_description
from .spec import C_DIR, WRAPPER, FmuSpec

HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
           3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
PLATFORM_DIR = {2: "linux64", 3: "x86_64-linux"}
#: The project's compiler flags. The numbers do not depend on them: the sources pin the
#: floating-point contract (model_core.h) and hide the internal symbols, so a plain
#: ``cc -std=gnu99 -O3 -shared -fPIC`` build of ``sources/`` gives the same binary behaviour.
CFLAGS = ("-O3", "-fno-math-errno", "-fno-trapping-math", "-fPIC", "-shared", "-std=c99", "-fvisibility=hidden",
          "-Wall", "-Wl,-Bsymbolic")
#: Fixed date of every archive entry (zip cannot store earlier than 1980): byte-reproducible FMUs.
ZIP_DATE = (1980, 1, 1, 0, 0, 0)

LICENCE = """The drillstring toolkit FMU (model core, FMI layers, generated headers and data)
is distributed under the MIT licence:

Copyright (c) the drillstring toolkit authors

Permission is hereby granted, free of charge, to any person obtaining a copy of this software
and associated documentation files (the "Software"), to deal in the Software without
restriction, including without limitation the rights to use, copy, modify, merge, publish,
distribute, sublicense, and/or sell copies of the Software, and to permit persons to whom the
Software is furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all copies or
substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING
BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.

The FMI headers in sources/ (fmi2*.h, fmi3*.h) are Copyright (C) 2008-2011 MODELISAR consortium,
2012-2024 Modelica Association Project "FMI", under the 2-Clause BSD License stated in them.
"""


class BuildError(RuntimeError):
    """The C compiler failed; the message holds its output."""


def source_id(spec: FmuSpec) -> str:
    """16 hex digits: SHA-256 of the generated header, the core files, ``model_core.h`` and both
    FMI layers (names and contents)."""
    h = hashlib.sha256(spec.header.encode())
    for p in (*spec.core_files, C_DIR / "model_core.h", C_DIR / WRAPPER[2], C_DIR / WRAPPER[3]):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def token(spec: FmuSpec) -> str:
    """Instantiation token / GUID (module docstring); ``ds_token`` in model_core.h writes the same."""
    s, r = source_id(spec), int(spec.resource_id) & (2**64 - 1)
    return f"{{{s[:8]}-{s[8:12]}-{s[12:16]}-{r >> 48:04x}-{r & (2**48 - 1):012x}}}"


def write_sources(spec: FmuSpec, directory: Path, fmi_version: int) -> list[Path]:
    """Copy the core, the FMI layer with its headers and ``model_core.h`` to ``directory`` and
    write the generated ``variables.h`` and ``ds_config.h`` (``DS_SOURCE_ID``)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = [Path(shutil.copyfile(p, directory / p.name)) for p in spec.core_files]
    out.append(Path(shutil.copyfile(C_DIR / "model_core.h", directory / "model_core.h")))
    out.append(Path(shutil.copyfile(C_DIR / WRAPPER[fmi_version], directory / WRAPPER[fmi_version])))
    for name in HEADERS[fmi_version]:
        out.append(Path(shutil.copyfile(C_DIR / f"fmi{fmi_version}" / name, directory / name)))
    (directory / "variables.h").write_text(spec.header)
    (directory / "ds_config.h").write_text(
        "/* Generated by fmu/build.py: identity of these sources (first half of the instantiation token). */\n"
        f'#define DS_SOURCE_ID "{source_id(spec)}"\n')
    return out + [directory / "variables.h", directory / "ds_config.h"]


def compile_sources(src: Path, spec: FmuSpec, fmi_version: int, out_file: Path,
                    flags: tuple[str, ...] = CFLAGS) -> Path:
    """Compile the sources written by :func:`write_sources` in ``src`` into ``out_file``.

    Run in ``src`` with relative file names, so the binary does not depend on the folder.

    Raises
    ------
    BuildError
        When gcc is missing or fails.
    """
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise BuildError("gcc: not found; expected a C99 compiler on PATH")
    out_file = Path(out_file).resolve()
    out_file.parent.mkdir(parents=True, exist_ok=True)
    cmd = [gcc, *flags, "-I", ".", *spec.c_sources, WRAPPER[fmi_version], "-o", str(out_file), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=src)
    if res.returncode != 0:
        raise BuildError(f"gcc failed ({res.returncode}): {res.stderr.strip()}")
    return out_file


def compile_library(spec: FmuSpec, fmi_version: int, out_file: Path, extra_flags: tuple[str, ...] = ()) -> Path:
    """Compile the shared library of ``spec`` for FMI ``fmi_version`` (2 or 3) into ``out_file``."""
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    with tempfile.TemporaryDirectory() as tmp:
        write_sources(spec, Path(tmp), fmi_version)
        return compile_sources(Path(tmp), spec, fmi_version, out_file, CFLAGS + tuple(extra_flags))


def zip_dir(directory: Path, out_path: Path) -> Path:
    """Zip the files of ``directory`` (paths relative to it) into ``out_path``, byte-reproducibly:
    entries sorted, fixed date (:data:`ZIP_DATE`) and permissions, fixed compression level."""
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    files = sorted((p.relative_to(directory).as_posix(), p) for p in Path(directory).rglob("*") if p.is_file())
    with zipfile.ZipFile(out_path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        for name, p in files:
            info = zipfile.ZipInfo(name, ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o100755 if os.access(p, os.X_OK) and p.suffix == ".so" else 0o100644) << 16
            info.create_system = 3
            z.writestr(info, p.read_bytes(), compresslevel=9)
    return out_path


def package(spec: FmuSpec, out_path: str | Path, fmi_version: int = 2) -> Path:
    """Build the FMU archive of ``spec`` at ``out_path`` (FMI 2.0 or 3.0 Co-Simulation).

    Holds ``modelDescription.xml``, ``resources/``, ``sources/`` (FMI 3: with
    ``buildDescription.xml``), ``binaries/<platform>/<modelIdentifier>.so``,
    ``documentation/index.html`` and ``documentation/licenses/LICENSE.txt``.

    Raises
    ------
    ValueError
        ``fmi_version`` not 2 or 3.
    BuildError
        gcc missing or failing.
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    tok = token(spec)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "modelDescription.xml").write_text(model_description(spec, fmi_version, tok))
        res = root / "resources"
        res.mkdir()
        for name, data in spec.resources.items():
            (res / name).write_bytes(data)
        src = root / "sources"
        write_sources(spec, src, fmi_version)
        if fmi_version == 3:
            (src / "buildDescription.xml").write_text(build_description(spec))
        doc = root / "documentation"
        (doc / "licenses").mkdir(parents=True)
        (doc / "index.html").write_text(spec.documentation or f"<html><body><h1>{spec.model_name}</h1></body></html>\n")
        (doc / "licenses" / "LICENSE.txt").write_text(LICENCE)
        compile_sources(src, spec, fmi_version, root / "binaries" / PLATFORM_DIR[fmi_version] / f"{spec.model_identifier}.so")
        return zip_dir(root, Path(out_path))
