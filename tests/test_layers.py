"""Data flows one way: no module below the CLI imports it, and the workflow steps import
none of the layers composed on top of them."""

import ast
from pathlib import Path

import newtonian_vae

ROOT = Path(newtonian_vae.__file__).parent


def _imports(path: Path) -> set[str]:
    """Modules of the package that ``path`` imports (relative imports resolved to top-level names)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            parts = path.relative_to(ROOT).with_suffix("").parts[: -node.level] if node.level > 1 else ()
            base = ".".join([*parts, *(node.module.split(".") if node.module else [])])
            names = [base] if node.module else [a.name for a in node.names]
            out |= {n.split(".")[0] for n in names if n}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("newtonian_vae."):
            out.add(node.module.split(".")[1])
    return out


def test_nothing_imports_the_cli_and_workflow_imports_no_composition_layer():
    for path in ROOT.rglob("*.py"):
        if path.parent.name == "cli":
            continue
        assert "cli" not in _imports(path), path
    assert not _imports(ROOT / "workflow.py") & {"pipeline", "compare", "sweep", "demo", "cli"}


def test_reproduce_runs_the_cli_as_child_processes_and_imports_no_command():
    for path in (ROOT / "reproduce").glob("*.py"):
        assert not _imports(path) & {"cli", "compare", "demo", "pipeline", "standin"}, path


def _constants(path: Path) -> set:
    """Literal values in ``path``'s code (docstrings left out)."""
    tree = ast.parse(path.read_text())
    docs = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)}
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and id(n) not in docs}


def test_the_evaluation_protocol_sits_below_everything_and_its_numbers_are_typed_once():
    assert _imports(ROOT / "protocol.py") == set()
    protocol = {"8,2,0.5", 12345, 2718, 777, 2026}
    assert protocol <= _constants(ROOT / "protocol.py")
    for path in ROOT.rglob("*.py"):
        if path.name != "protocol.py":
            assert not _constants(path) & protocol, f"{path.name}: these belong in protocol.py"


def _module_graph() -> dict[str, set[str]]:
    """Every module of the package -> the package modules it imports (at the top or in a function)."""
    mods = {}
    for p in ROOT.rglob("*.py"):
        parts = p.relative_to(ROOT).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p

    def known(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        out = set()
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.ImportFrom) and n.level:
                base = ".".join([*(pkg[: len(pkg) - n.level + 1] if n.level > 1 else pkg),
                                 *(n.module.split(".") if n.module else [])])  # fmt: skip
            elif isinstance(n, ast.ImportFrom) and (n.module or "").startswith("newtonian_vae."):
                base = n.module.removeprefix("newtonian_vae.")
            else:
                continue
            out |= {t for a in n.names if (t := known(f"{base}.{a.name}" if base else a.name) or known(base))}
        graph[m] = out - {m}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
                on.discard(comp[-1])
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles_and_the_environments_import_no_layer_above_them():
    graph = _module_graph()
    assert _cycles(graph) == []
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]  # the check itself
    for m, deps in graph.items():
        if m.startswith("envs"):
            assert all(d.startswith(("envs", "errors", "io", "progress", "protocol")) for d in deps), (m, deps)
