"""The package structure: imports point one way (cli -> report -> cosim -> fmu -> model) and no
module imports itself through a circle of imports, function-local imports included."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("model", "fmu", "cosim", "report", "sweep", "cli")
#: layer of each package: a module may import only from its own layer or lower ones
LAYER = {"model": 0, "fmu": 1, "cosim": 2, "report": 3, "sweep": 3, "cli": 4}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return "drillstring." + ".".join(parts)


def _imports(path: Path, name: str) -> set[str]:
    """Every drillstring module imported anywhere in the file (function bodies included)."""
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("drillstring.")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("drillstring."):
                continue
            found.add(mod)
            found |= {f"{mod}.{a.name}" for a in node.names}  # `from pkg import module`
    return found


def import_graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph = {}
    for name, path in files.items():
        graph[name] = {m for m in _imports(path, name) if m in files and m != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_the_modules_and_their_imports():
    g = import_graph()
    assert "drillstring.model.pipeline" in g and "drillstring.cli.main" in g
    assert "drillstring.model.static" in g["drillstring.model.pipeline"]
    # a function-local import counts: cli handlers import their stage inside the function
    assert "drillstring.report.static_report" in g["drillstring.cli.static"]


def test_the_cycle_finder_finds_a_planted_circle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(g) == [["a", "b", "c"]]


def test_no_import_circle_in_any_package():
    assert _cycles(import_graph()) == []


def test_imports_point_one_way_cli_report_cosim_fmu_model():
    bad = []
    for mod, deps in import_graph().items():
        layer = LAYER[mod.split(".")[1]]
        bad += [f"{mod} -> {d}" for d in sorted(deps) if LAYER[d.split(".")[1]] > layer]
    assert bad == []


def test_fmu_and_cosim_have_no_argparse():
    users = [str(p.relative_to(ROOT)) for pkg in ("model", "fmu", "cosim", "report")
             for p in (ROOT / pkg).rglob("*.py") if "argparse" in p.read_text()]
    assert users == []
