"""``documentation/index.html`` of an FMU of the toolchain: the variables (name, causality, unit,
start, range, dependencies, description) from the one variable table, plus the sections the FMU
adds (equations summary, the case it was exported from)."""
from __future__ import annotations

from html import escape

from .variables import Variable


def _fmt(x) -> str:
    return "" if x is None else (f"{x:g}" if isinstance(x, float) else str(x))


def variables_table(variables: tuple[Variable, ...]) -> str:
    """HTML table of ``variables``."""
    rows = ["<table>", "<tr><th>vr</th><th>name</th><th>type</th><th>causality</th><th>variability</th>"
            "<th>unit</th><th>start</th><th>min</th><th>max</th><th>depends on</th><th>description</th></tr>"]
    for v in variables:
        dep = ", ".join(v.depends) if v.causality == "output" else ""
        if v.causality == "output" and not v.depends:
            dep = "(no input)"
        rows.append("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in (
            str(v.vr), v.name, v.kind, v.causality, v.variability, v.unit or "-", _fmt(v.start), _fmt(v.min),
            _fmt(v.max), dep, v.description)) + "</tr>")
    rows.append("</table>")
    return "\n".join(rows)


def index_html(title: str, description: str, variables: tuple[Variable, ...],
               sections: tuple[tuple[str, str], ...] = ()) -> str:
    """The page: title, description, ``sections`` (title, HTML body) and the variable table."""
    body = [f"<h1>{escape(title)}</h1>", f"<p>{escape(description)}</p>"]
    for head, html in sections:
        body += [f"<h2>{escape(head)}</h2>", html]
    body += ["<h2>Variables</h2>",
             "<p>Inputs and parameters outside [min, max] are rejected (Error, logged with the name, the "
             "value and the range). 'depends on': the inputs an output changes with at the same "
             "communication point (FMI ModelStructure).</p>", variables_table(variables)]
    style = "table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px;font-size:90%}"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{escape(title)}</title><style>{style}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")
