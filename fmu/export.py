"""Export a drillstring case as an FMI 2.0 or 3.0 Co-Simulation FMU.

``export_fmu`` runs the chain load_case -> mesh -> assemble -> static -> linearize -> reduce,
and ``package_fmu`` packages any ReducedModel: ``resources/`` (``drillstring.bin`` for the C
core, ``profile.npz`` for Python-side reconstruction of profiles), the generic drillstring core
``fmu/c/drillstring_model.c`` and the FMU toolchain of :mod:`drillstring.fmu.build` (model
description, sources, binary, documentation, licence, reproducible archive).
"""
from __future__ import annotations

import hashlib
import io
from html import escape
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .build import C_DIR, FmuSpec, package
from .documentation import index_html
from .model_description import MODEL_IDENTIFIER
from .reduce import reduce_case
from .reduced import DEFAULT_MODES, ReducedModel, to_bytes
from .variables import c_header, variable_table

#: The drillstring model core (compiled with the generic FMI layer).
CORE_FILES = (C_DIR / "drillstring_model.c", C_DIR / "ds_core_common.h", C_DIR / "ds_log.h", C_DIR / "ds_laws.h", C_DIR / "ds_resources.h", C_DIR / "ds_state.h", C_DIR / "ds_ssi.h")
#: DefaultExperiment of every export: 10 s at the integrator's default tolerance (rtol) and a
#: 1 ms communication step (the step of the project's scenarios).
EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "tolerance": 1.0e-4, "stepSize": 1.0e-3}

EQUATIONS = """<p>Reduced nonlinear drillstring in modal coordinates q (n modes) about the quasi-static
state, in the frame turning at the top-drive speed &Omega;:</p>
<pre>m q'' + (s_d c0 + &Omega; g) q' + (k0 + &Omega;^2 k2) q + r_theta d&Omega;/dt
     = f_bias + sum_j P_j^T F_j(P_j q, P_j q', &Omega;) + P_bit^T F_bit
d&Omega;/dt = (omega_td_set - &Omega;)/tau_td               (drive_mode 0)
         = (torque_motor - T_td(q))/J_td               (drive_mode 1)</pre>
<p>F_j: wall contact at candidate node j (penalty normal force with damping, regularised Coulomb
friction); F_bit: bit-rock contact (axial penalty around the rock position set by wob_set, torque
on bit by bit_law 0 or 1). Integrator: trapezoidal rule (Newmark average acceleration) with adaptive
internal steps (local error control with rtol, largest step h_max) inside each communication step.
An integrator failure returns Discard with the state rolled back to the start of the step.
Full equations: docs/fmu.md of the drillstring toolkit.</p>"""


def defaults_of(rm: ReducedModel) -> dict[str, float]:
    """Case-dependent start values of the variable table."""
    return {"Omega0": rm.Omega0, "surface_torque": rm.T_s, "wob_static": rm.WOB_s, "k_bit": rm.k_bit,
            "c_bit": rm.c_bit}


def resource_id(data: bytes) -> int:
    """Identity of ``drillstring.bin``: its FNV-1a 64 checksum, the file's last 8 bytes (the C core
    verifies it against the content when it loads the file)."""
    return int.from_bytes(data[-8:], "little")


def _annotation(rm: ReducedModel, case_hash: str, res_sha: str, profile: dict | None) -> str:
    md = None if profile is None or "md" not in profile else np.asarray(profile["md"])
    cand = np.asarray(rm.cand_nodes, int)
    attrs = (f'case={quoteattr(rm.name)} caseHash="{case_hash}" resourcesSha256="{res_sha}" nModes="{rm.n}" '
             f'nCandidates="{rm.nc}" nOutputNodes="{rm.n_out}" drivemodes="0: speed set-point, 1: motor torque" '
             f'omega0="{rm.Omega0!r}" surfaceTorque="{rm.T_s!r}" wobStatic="{rm.WOB_s!r}" hookLoad="{rm.H_s!r}" '
             f'discardRollsBack="true"')
    parts = [f'<drillstring xmlns="urn:drillstring:fmu" {attrs}>']
    if "omega2" in (profile or {}):
        f = np.sqrt(np.maximum(np.asarray(profile["omega2"], float), 0.0)) / (2 * np.pi)
        parts.append(f'<modes frequenciesHz="{" ".join(f"{x:.6g}" for x in f)}"/>')
    if cand.size == rm.nc:
        parts.append(f'<candidates nodes="{" ".join(str(int(j)) for j in cand)}"'
                     + (f' md="{" ".join(f"{md[j]:.6g}" for j in cand)}"' if md is not None else "") + "/>")
        out = cand[np.asarray(rm.out_idx, int)] if rm.n_out else np.zeros(0, int)
        parts.append(f'<outputNodes nodes="{" ".join(str(int(j)) for j in out)}"/>')
    parts.append("</drillstring>")
    return "".join(parts)


def _resources(data: bytes, profile: dict | None) -> tuple[dict, str]:
    """The FMU's resources (``drillstring.bin``, and ``profile.npz`` when a profile is given,
    byte-stable) and the SHA-256 of ``drillstring.bin``."""
    resources = {"drillstring.bin": data}
    if profile is not None:
        buf = io.BytesIO()
        np.savez_compressed(buf, **profile)
        resources["profile.npz"] = _stable_npz(buf.getvalue())
    return resources, hashlib.sha256(data).hexdigest()


def _case_html(d, case_hash: str, res_sha: str, sizes: str) -> str:
    """The "Case" paragraph of the FMU's documentation: name, case hash, ``sizes`` (the model's own
    counts), output nodes, the static state and the resource checksum."""
    return (f"<p>Case <b>{escape(d.name)}</b>{' (sha256 ' + case_hash + ')' if case_hash else ''}: "
            f"{sizes}, {d.n_out} output nodes; static speed "
            f"{d.Omega0:.6g} rad/s, surface torque {d.T_s:.6g} N m, WOB {d.WOB_s:.6g} N, hook load "
            f"{d.H_s:.6g} N. resources/drillstring.bin sha256 {res_sha}.</p>")


def drillstring_spec(rm: ReducedModel, profile: dict | None = None, description: str | None = None,
                     case_hash: str = "") -> FmuSpec:
    """The :class:`FmuSpec` of the drillstring FMU of ``rm``."""
    variables = variable_table(rm.n, rm.n_out, defaults_of(rm))
    desc = description or f"reduced nonlinear drillstring '{rm.name}' (n = {rm.n} modes, {rm.nc} contact candidates)"
    resources, res_sha = _resources(to_bytes(rm), profile)
    case_html = _case_html(rm, case_hash, res_sha, f"n = {rm.n} modes, {rm.nc} wall-contact candidate nodes")
    return FmuSpec(
        model_identifier=MODEL_IDENTIFIER, model_name="drillstring", description=desc, variables=variables,
        core_files=CORE_FILES, header=c_header(), resources=resources, resource_id=resource_id(resources["drillstring.bin"]),
        experiment=EXPERIMENT, annotation=_annotation(rm, case_hash, res_sha, profile),
        documentation=index_html(f"drillstring FMU: {rm.name}", desc, variables,
                                 (("Equations", EQUATIONS), ("Case", case_html))))


def _stable_npz(data: bytes) -> bytes:
    """``np.savez_compressed`` output with fixed entry dates (byte-reproducible)."""
    import zipfile
    src = zipfile.ZipFile(io.BytesIO(data))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(src.namelist()):
            info = zipfile.ZipInfo(name, (1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, src.read(name))
    return out.getvalue()


def package_fmu(rm: ReducedModel, out_path: str | Path, fmi_version: int = 2, profile: dict | None = None,
                description: str | None = None, case_hash: str = "") -> Path:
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
    case_hash : str, optional
        SHA-256 of the case the model was reduced from (vendor annotation and documentation).
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    return package(drillstring_spec(rm, profile, description, case_hash), out_path, fmi_version)


def case_hash_of(case) -> str:
    """SHA-256 of a case: of its files (case file and survey) for a path or example name, of its
    JSON dump for a Case object."""
    from drillstring.model.case_load import case_files
    h = hashlib.sha256()
    if isinstance(case, (str, Path)):
        for f in case_files(case):
            h.update(f.read_bytes())
    else:
        h.update(case.model_dump_json().encode())
    return h.hexdigest()


#: The model kinds of an export: the reduced core (modal coordinates, the default) and the
#: full-order core (the FE model on its free dofs, banded matrices; docs/fmu.md).
MODELS = ("reduced", "full")
#: The full-order core: the same FMI layers, laws and variable table.
FULL_CORE_FILES = (C_DIR / "full_model.c", C_DIR / "ds_core_common.h", C_DIR / "ds_log.h", C_DIR / "ds_laws.h", C_DIR / "ds_resources.h", C_DIR / "ds_state.h", C_DIR / "ds_ssi.h")

FULL_EQUATIONS = """<p>Full-order nonlinear drillstring: the FE model on its free dofs x (displacements
from the quasi-static state), in the frame turning at the top-drive speed &Omega;:</p>
<pre>M x'' + (s_d C0 + &Omega; G) x' + (K0 + &Omega;^2 K2) x + r_theta d&Omega;/dt
     = f_bias + sum_j S_j^T F_j(S_j x, S_j x', &Omega;) + S_bit^T F_bit</pre>
<p>K0 = K_a + K_geo: every node with a stop carries the nonlinear wall law F_j (no permanent-contact
springs); top drive and bit-rock law as in the reduced FMU. Matrices in band storage (free dofs
ordered node by node). Integrator: HHT-alpha (alpha = 0: trapezoidal rule) with modified Newton
on a banded LU, local error control (rtol, h_max) inside each communication step; Discard with
rollback on failure. Full equations: docs/fmu.md of the drillstring toolkit.</p>"""


def full_spec(fm, profile: dict | None = None, description: str | None = None, case_hash: str = "") -> FmuSpec:
    """The :class:`FmuSpec` of the full-order drillstring FMU of ``fm`` (:class:`drillstring.fmu.full.FullModel`)."""
    from .full import to_bytes as full_bytes
    variables = variable_table(fm.n, fm.n_out, defaults_of(fm), model="full")
    desc = description or (f"full-order nonlinear drillstring '{fm.name}' ({fm.n} free dofs, {fm.nc} nodes with a "
                           f"stop, band half-width {fm.bw})")
    resources, res_sha = _resources(full_bytes(fm), profile)
    cand = np.asarray(fm.cand_nodes, int)
    out = cand[np.asarray(fm.out_idx, int)] if fm.n_out else np.zeros(0, int)
    annotation = (f'<drillstring xmlns="urn:drillstring:fmu" model="full" case={quoteattr(fm.name)} '
                  f'caseHash="{case_hash}" resourcesSha256="{res_sha}" nDofs="{fm.n}" bandwidth="{fm.bw}" '
                  f'nCandidates="{fm.nc}" nOutputNodes="{fm.n_out}" alpha="{fm.alpha!r}" '
                  f'drivemodes="0: speed set-point, 1: motor torque" omega0="{fm.Omega0!r}" '
                  f'surfaceTorque="{fm.T_s!r}" wobStatic="{fm.WOB_s!r}" hookLoad="{fm.H_s!r}" discardRollsBack="true">'
                  f'<outputNodes nodes="{" ".join(str(int(j)) for j in out)}"/></drillstring>')
    case_html = _case_html(fm, case_hash, res_sha, f"{fm.n} free dofs, {fm.nc} nodes with a wall stop")
    return FmuSpec(
        model_identifier=MODEL_IDENTIFIER, model_name="drillstring", description=desc, variables=variables,
        core_files=FULL_CORE_FILES, header=c_header(), resources=resources, resource_id=resource_id(resources["drillstring.bin"]),
        experiment=EXPERIMENT, annotation=annotation,
        documentation=index_html(f"drillstring FMU (full order): {fm.name}", desc, variables,
                                 (("Equations", FULL_EQUATIONS), ("Case", case_html))))


def package_full_fmu(fm, out_path: str | Path, fmi_version: int = 2, profile: dict | None = None,
                     description: str | None = None, case_hash: str = "") -> Path:
    """Write the full-order model ``fm`` as an FMU archive at ``out_path`` (as :func:`package_fmu`)."""
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version: got {fmi_version!r}; expected 2 or 3")
    return package(full_spec(fm, profile, description, case_hash), out_path, fmi_version)


def export_fmu(case, out_path: str | Path, fmi_version: int = 2, n_modes: int = DEFAULT_MODES, *,
               model: str = "reduced", element_length: float | None = None, alpha: float | None = None,
               **reduce_kw) -> Path:
    """Build the reduced (``model="reduced"``, default) or full-order (``model="full"``) model of
    ``case`` (a Case, a file path or a built-in example name) and export it as an FMU.

    ``n_modes`` and ``reduce_kw`` apply to the reduced model; ``element_length`` [m] (a coarser
    transient mesh, :func:`drillstring.fmu.full.coarser_case`) and ``alpha`` (HHT-alpha in
    [-1/3, 0]) to the full-order model.

    Returns
    -------
    Path
        ``out_path``.
    """
    if model not in MODELS:
        raise ValueError(f"model: got {model!r}; expected one of {MODELS}")
    if model == "full":
        from .full import DEFAULT_ALPHA, full_case
        fm, _, profile = full_case(case, alpha=DEFAULT_ALPHA if alpha is None else alpha,
                                   element_length=element_length)
        return package_full_fmu(fm, out_path, fmi_version, profile=profile, case_hash=case_hash_of(case))
    if element_length is not None or alpha is not None:
        raise ValueError("element_length, alpha: apply to model='full' only")
    rm, profile = reduce_case(case, n_modes=n_modes, **reduce_kw)
    return package_fmu(rm, out_path, fmi_version, profile=profile, case_hash=case_hash_of(case))
