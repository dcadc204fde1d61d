"""Case files: TOML (or a built-in example) -> :class:`drillstring.model.case.Case`, with one-line errors.

:func:`load_case` reads a file or an example name, :func:`case_from_dict` validates a parsed
table (a survey may come from a CSV or WITSML file next to the case, :mod:`drillstring.model.survey_file`). Any bad input raises
:class:`CaseError` with the one-line message ``"<field path>: got <value>; expected <what>"``,
built from pydantic's validation errors.
"""
from __future__ import annotations

import tomllib
import warnings
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from drillstring.model.case import _MISSING, Case, Survey
from drillstring.model.survey import trajectory_from_stations
from drillstring.model.survey_file import cross_check, read_survey_file
from drillstring.model.errors import SurveyCheckWarning
from drillstring.model.units import CaseError, Text

EXAMPLES_DIR = Path(__file__).with_name("examples")

_EXPECTED = {
    "missing": "a value (required key)",
    "float_parsing": "a number", "float_type": "a number", "finite_number": "a finite number",
    "int_parsing": "an integer", "int_type": "an integer", "int_from_float": "an integer",
    "bool_parsing": "true or false", "bool_type": "true or false", "string_type": "a string",
    "list_type": "a list", "tuple_type": "a list", "model_type": "a table", "dict_type": "a table",
    "model_attributes_type": "a table",
}


def _path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "literal[", "tuple[")):
            continue  # union-member tags of pydantic
        else:
            out += f".{part}" if out else str(part)
    return out


def _allowed_keys(loc: tuple) -> list[str]:
    model: Any = Case
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = getattr(model, "model_fields", {}).get(part)
        if field is None:
            return []
        ann, model = field.annotation, None
        for cand in (ann, *getattr(ann, "__args__", ())):
            for c in (cand, *getattr(cand, "__args__", ())):
                if isinstance(c, type) and issubclass(c, BaseModel):
                    model = c
        if model is None:
            return []
    return list(getattr(model, "model_fields", {}))


def _case_error(err: ValidationError) -> CaseError:
    errors = err.errors()
    # drop errors on a parent that only repeat a child's failure (e.g. a list left too short)
    errors = [e for e in errors if not any(o is not e and o["loc"][:len(e["loc"])] == e["loc"] for o in errors)]
    e, more = errors[0], len(errors) - 1
    path, ctx = _path(e["loc"]), e.get("ctx", {})
    inner = ctx.get("error")
    if isinstance(inner, CaseError):
        return inner.at(path, more)
    typ, value = e["type"], e.get("input")
    if typ == "missing":
        value = _MISSING
    if typ == "extra_forbidden":
        keys = _allowed_keys(e["loc"])
        expected = "no such key" + (f" (allowed: {', '.join(keys)})" if keys else "")
    elif typ in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[typ]
        bound = next(iter(ctx.values()))
        expected = f"a value {op} {bound:g}" if isinstance(bound, float) else f"a value {op} {bound}"
    elif typ == "literal_error":
        expected = f"one of {ctx.get('expected')}"
    elif typ == "too_short":
        expected = f"at least {ctx.get('min_length')} item(s)"
    else:
        expected = _EXPECTED.get(typ, e["msg"])
    if isinstance(value, dict):
        value = Text("{" + ", ".join(value) + "}")
    return CaseError(path, value, expected, more)


def _survey_from_file(name: str, base_dir: str | Path | None) -> dict:
    """``well.survey`` table from the file ``name`` (CSV or WITSML), its errors located in the file.

    The stations are validated here (so that an error names the line or element) and the
    file's TVD/N/S/E/W/DLS columns are cross-checked against the minimum-curvature trajectory;
    each disagreement is a :class:`SurveyCheckWarning`.
    """
    sf = read_survey_file(Path(base_dir or ".") / name, name)
    table = sf.survey_table()
    try:
        Survey.model_validate(table)
    except ValidationError as err:
        raise sf.locate(_case_error(err)) from None
    try:
        traj = trajectory_from_stations(sf.md, sf.inc, sf.azi)
    except CaseError as err:
        raise sf.locate(err) from None
    for line in cross_check(sf, traj.xyz, traj.dogleg):
        warnings.warn(line, SurveyCheckWarning, stacklevel=3)
    return table


def case_from_dict(data: dict, base_dir: str | Path | None = None) -> Case:
    """Validate a parsed case file (``dict`` as from :func:`tomllib.load`).

    Parameters
    ----------
    data : dict
        The case tables.
    base_dir : path, optional
        Directory that ``well.survey_file`` is relative to (default: the working directory).

    Raises
    ------
    CaseError
        The first problem found, as one line naming the field, the value and what was expected.
    """
    data = dict(data)
    well = data.get("well")
    if isinstance(well, dict) and "survey_file" in well:
        if "survey" in well:
            raise CaseError("well.survey_file", well["survey_file"], "either well.survey or well.survey_file, not both")
        if not isinstance(well["survey_file"], str):
            raise CaseError("well.survey_file", well["survey_file"], "a survey file path (string)")
        data["well"] = {**well, "survey": _survey_from_file(well["survey_file"], base_dir)}
    try:
        return Case.model_validate(data)
    except ValidationError as err:
        raise _case_error(err) from None
    except CaseError as err:  # raised outside pydantic's wrapping (wrap validators)
        raise err from None


def list_examples() -> list[str]:
    """Names of the built-in example cases (files ``model/examples/NAME.toml``)."""
    return sorted(p.stem for p in EXAMPLES_DIR.glob("*.toml"))


def case_path(path_or_name: str | Path) -> Path:
    """The case file of a path or a built-in example name; raises CaseError when there is none."""
    name = str(path_or_name)
    path = Path(path_or_name)
    if not path.is_file() and name in list_examples():
        path = EXAMPLES_DIR / f"{name}.toml"
    if not path.is_file():
        raise CaseError("case", name, f"a case file path or a built-in example ({', '.join(list_examples())})")
    return path


def load_case(path_or_name: str | Path) -> Case:
    """Load a case file, or a built-in example by name (see :func:`list_examples`).

    Raises
    ------
    CaseError
        File missing or not TOML, or any invalid value (one-line message).
    """
    name, path = str(path_or_name), case_path(path_or_name)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"case file {path.name}", "invalid TOML", f"valid TOML ({err})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise CaseError("case", name, f"a readable text file ({err})") from None
    return case_from_dict(data, path.parent)


def case_files(path_or_name: str | Path) -> list[Path]:
    """The files a case is made of: the case file itself and every file it references
    (``well.survey_file``), resolved as :func:`load_case` resolves them. Used to key caches.

    Raises
    ------
    CaseError
        As :func:`load_case` for a missing or unreadable case file.
    """
    path = case_path(path_or_name)
    files = [path]
    try:
        well = tomllib.loads(path.read_text()).get("well", {})
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
        return files  # load_case reports it
    ref = well.get("survey_file") if isinstance(well, dict) else None
    if isinstance(ref, str) and (path.parent / ref).is_file():
        files.append(path.parent / ref)
    return files
