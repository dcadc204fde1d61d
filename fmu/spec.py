"""What distinguishes one FMU of the toolchain from another (:class:`FmuSpec`), and the toolchain's
constants shared by :mod:`drillstring.fmu.build` and :mod:`drillstring.fmu.model_description`."""
from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from .variables import UNITS, Variable

C_DIR = Path(__file__).resolve().parent / "c"
WRAPPER = {2: "fmi2_cs.c", 3: "fmi3_cs.c"}
REPO_ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class FmuSpec:
    """Everything that distinguishes one FMU of the toolchain from another.

    Attributes
    ----------
    model_identifier : str
        FMI ``modelIdentifier`` (name of the shared library).
    model_name, description : str
    variables : tuple of Variable
        The variable table, value references 1, 2, ... (its ``min``/``max``/``depends`` give the
        ranges and the ModelStructure dependencies).
    core_files : tuple of Path
        The model core: its ``.c`` files (compiled) and headers (copied), next to the generic layer.
    header : str
        The generated ``variables.h`` of the core.
    units : dict
        Unit name -> SI base-unit exponents (only the units the variables use are written).
    resources : dict
        ``resources/`` files: name -> bytes.
    resource_id : int
        64-bit identity of the resources the core checks at instantiation (0: none).
    experiment : dict
        ``startTime``, ``stopTime``, ``tolerance``, ``stepSize`` of the DefaultExperiment.
    annotation : str
        Inner XML of the vendor annotation (tool ``drillstring``).
    documentation : str
        ``documentation/index.html``.
    """

    model_identifier: str
    model_name: str
    description: str
    variables: tuple[Variable, ...]
    core_files: tuple[Path, ...]
    header: str
    units: dict = field(default_factory=lambda: dict(UNITS))
    resources: dict = field(default_factory=dict)
    resource_id: int = 0
    experiment: dict = field(default_factory=dict)
    annotation: str = ""
    documentation: str = ""

    @property
    def c_sources(self) -> tuple[str, ...]:
        """Names of the core's ``.c`` files (compiled with the FMI layer)."""
        return tuple(p.name for p in self.core_files if p.suffix == ".c")


def generation_tool() -> str:
    """``drillstring <version> (git <commit>)`` for ``generationTool``; the commit is read from the
    repository the package runs from (``+dirty`` with uncommitted changes), ``unknown`` outside one."""
    try:
        from importlib.metadata import version
        ver = version("drillstring")
    except Exception:  # noqa: BLE001 - not installed: the source tree's version is unknown
        ver = "unknown"
    commit = "unknown"
    if (REPO_ROOT / ".git").exists() and shutil.which("git"):
        r = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                           text=True)
        if r.returncode == 0:
            commit = r.stdout.strip()
            d = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True)
            if d.returncode == 0 and d.stdout.strip():
                commit += "+dirty"
    return f"drillstring {ver} (git {commit})"
