"""Export a drillstring case as an FMI 2.0 or 3.0 Co-Simulation FMU.

``export_fmu`` runs the chain load_case -> mesh -> assemble -> static -> linearize -> reduce,
writes ``resources/`` (``drillstring.bin`` for the C core, ``profile.npz`` for Python-side
reconstruction of profiles), compiles the generic shared library and zips it with the model
description and the C sources.  ``package_fmu`` does the packaging for any ReducedModel.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .build import PLATFORM_DIR, compile_library, guid, write_sources, zip_dir
from .model_description import (MODEL_IDENTIFIER, build_description_fmi3, model_description_fmi2,
                                model_description_fmi3)
from .reduce import reduce_case
from .reduced import DEFAULT_MODES, ReducedModel, write_resources
from .variables import variable_table



def defaults_of(rm: ReducedModel) -> dict[str, float]:
    """Case-dependent start values of the variable table."""
    return {"Omega0": rm.Omega0, "surface_torque": rm.T_s, "wob_static": rm.WOB_s, "k_bit": rm.k_bit,
            "c_bit": rm.c_bit}


def package_fmu(rm: ReducedModel, out_path: str | Path, fmi_version: int = 2, profile: dict | None = None,
                description: str | None = None) -> Path:
    """Write ``rm`` as an FMU archive at ``out_path`` and return the path.

    Parameters
    ----------
    rm : ReducedModel
        Reduced data (written to ``resources/drillstring.bin``).
    out_path : path
        The ``.fmu`` file to write.
    fmi_version : {2, 3}
    profile : dict of arrays, optional
        Written to ``resources/profile.npz`` (mode shapes and mesh for profile reconstruction).
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    variables = variable_table(rm.n, rm.n_out, defaults_of(rm))
    desc = description or f"reduced nonlinear drillstring '{rm.name}' (n = {rm.n} modes, {rm.nc} contact candidates)"
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        write_resources(rm, root / "resources")
        if profile is not None:
            np.savez_compressed(root / "resources" / "profile.npz", **profile)
        g = guid()
        if fmi_version == 2:
            (root / "modelDescription.xml").write_text(model_description_fmi2(variables, g, desc))
        else:
            (root / "modelDescription.xml").write_text(model_description_fmi3(variables, g, desc))
            (root / "sources").mkdir()
            (root / "sources" / "buildDescription.xml").write_text(build_description_fmi3(g))
        write_sources(root / "sources", fmi_version)
        compile_library(fmi_version, root / "binaries" / PLATFORM_DIR[fmi_version] / f"{MODEL_IDENTIFIER}.so")
        return zip_dir(root, Path(out_path))


def export_fmu(case, out_path: str | Path, fmi_version: int = 2, n_modes: int = DEFAULT_MODES, **reduce_kw) -> Path:
    """Build the reduced model of ``case`` (a Case, a file path or a built-in example name) and
    export it as an FMU.

    Returns
    -------
    Path
        ``out_path``.
    """
    rm, profile = reduce_case(case, n_modes=n_modes, **reduce_kw)
    return package_fmu(rm, out_path, fmi_version, profile=profile)
