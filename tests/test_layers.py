"""Data flows one way: every import of the package goes up the layer picture of docs/architecture.md,
which this file reads, so that the picture and the code cannot drift apart."""

import ast
import re
from pathlib import Path

import newtonian_vae

ROOT = Path(newtonian_vae.__file__).parent
ARCHITECTURE = ROOT.parents[1] / "docs" / "architecture.md"
#: The one import down the picture: the package's ``__init__.py`` (on top, its ``__version__`` read by
#: any module) hands out ``load_run`` from api.py on first use, so that ``import newtonian_vae`` stays light.
DOWN = {("", "api")}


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
    """Every module of the package (``""``: its ``__init__.py``) -> the package modules it imports (at
    the top or in a function)."""
    mods = {}
    for p in ROOT.rglob("*.py"):
        parts = p.relative_to(ROOT).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p

    def known(name):
        while name not in mods:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for m, p in mods.items():
        pkg = (m.split(".") if m else []) if p.name == "__init__.py" else m.split(".")[:-1]
        out = set()
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.Import):
                out |= {known(a.name[14:]) for a in n.names if (a.name + ".").startswith("newtonian_vae.")}
                continue
            if isinstance(n, ast.ImportFrom) and n.level:
                base = ".".join([*(pkg[: len(pkg) - n.level + 1] if n.level > 1 else pkg),
                                 *(n.module.split(".") if n.module else [])])  # fmt: skip
            elif isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == "newtonian_vae":
                base = n.module.removeprefix("newtonian_vae").lstrip(".")
            else:
                continue
            out |= {known(f"{base}.{a.name}".lstrip(".")) for a in n.names}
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


def test_no_import_cycles():
    graph = _module_graph()
    assert _cycles({m: deps - {d for a, d in DOWN if a == m} for m, deps in graph.items()}) == []
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]  # the check itself


def _picture() -> list[list[str]]:
    """The layers of docs/architecture.md's picture (its first code block), top to bottom: a line that
    starts in the first column starts a layer, its leading ``name.py``, ``name/`` or ``pkg/name.py``
    are its entries (the rest of the line, indented lines and ``|`` describe them), as module names."""
    block = ARCHITECTURE.read_text().split("```")[1]
    entry = re.compile(r"(?:\w+/)*\w+(?:\.py|/)$")
    layers = []
    for line in block.splitlines()[1:]:
        if line[:1].strip():
            words = line.split()
            names = words[: next((i for i, w in enumerate(words) if not entry.match(w)), len(words))]
            layers.append(
                [w.removesuffix(".py").removesuffix("/").replace("/", ".").removesuffix("__init__") for w in names]
            )
    return layers


def test_every_import_goes_up_the_layer_picture_of_the_architecture_doc():
    """Each module belongs to its longest entry in the picture; it may import a module of its own entry
    (one package: the cycle test guards it) or of an entry on a line above, never one on its own line
    (a line's entries are independent of each other) or below."""
    layers = _picture()
    line = {e: i for i, names in enumerate(layers) for e in names}
    assert len(line) == sum(map(len, layers)), f"an entry placed twice: {layers}"
    graph = _module_graph()

    def entry(m):
        return max((e for e in line if m == e or (e and m.startswith(e + "."))), key=len, default=None)

    unplaced = sorted(m or "__init__" for m in graph if entry(m) is None)
    stale = sorted(e for e in line if not any(entry(m) == e for m in graph))
    wrong = sorted(
        f"{m or '__init__'} -> {d or '__init__'}"
        for m, deps in graph.items()
        for d in deps
        if None not in (entry(m), entry(d))
        and entry(m) != entry(d)
        and line[entry(d)] >= line[entry(m)]
        and (m, d) not in DOWN
    )
    assert not unplaced and not stale and not wrong, (
        f"modules in no layer of the picture: {unplaced}; entries naming no module: {stale}; "
        f"imports of a module on the same line or below: {wrong}"
    )
    assert all(d in graph[m] for m, d in DOWN), "an exception no module needs any more: remove it from DOWN"


def test_training_reads_models_through_the_interface_only():
    """train/ builds a model by name and reads it through models/base.py, never by its class."""
    for path in (ROOT / "train").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level and (node.module or "").startswith("models"):
                assert node.module in ("models", "models.base"), f"{path.name} imports {node.module}"
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
                assert "VAE" not in ast.unparse(node) and "E2C" not in ast.unparse(node), (
                    f"{path.name}: {ast.unparse(node)}"
                )
