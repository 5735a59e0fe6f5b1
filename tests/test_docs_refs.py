"""The source's comments and docstrings cite only what the repository holds, and quote no
measured result that belongs in docs/ (a commit hash, a timing)."""

import ast
import io
import re
import tokenize
from pathlib import Path

import newtonian_vae

PACKAGE = Path(newtonian_vae.__file__).parent
REPO = PACKAGE.parent.parent


def _texts(path: Path) -> list[tuple[int, str]]:
    """``(line, text)`` of every comment and every bare string statement (docstrings) in ``path``."""
    src = path.read_text()
    tokens = tokenize.generate_tokens(io.StringIO(src).readline)
    out = [(t.start[0], t.string) for t in tokens if t.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            out.append((node.lineno, node.value.value))
    return out


def _all_texts() -> list[tuple[str, int, str]]:
    return [(str(p.relative_to(REPO)), n, t) for p in sorted(PACKAGE.rglob("*.py")) for n, t in _texts(p)]


def _top_level_names(path: Path) -> set[str]:
    """Names a module defines or imports at its top level (and the members of its classes)."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            if isinstance(node, ast.ClassDef):
                names |= {f"{node.name}.{n}" for n in _top_level_names_of(node.body)}
        names |= _top_level_names_of([node])
    return names


def _top_level_names_of(body: list) -> set[str]:
    names = set()
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
                names |= {e.value for e in getattr(node.value, "elts", []) if isinstance(e, ast.Constant)}
            for target in node.targets:
                for t in ast.walk(target):
                    if isinstance(t, ast.Name):
                        names.add(t.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def _dotted_exists(dotted: str) -> bool:
    """Whether ``newtonian_vae.a.b[.name[.member]]`` names a module of the package or a name in one."""
    parts = dotted.split(".")[1:]
    for k in range(len(parts), -1, -1):
        base = PACKAGE.joinpath(*parts[:k])
        module = base.with_suffix(".py") if k else PACKAGE / "__init__.py"
        if k and base.is_dir() and (base / "__init__.py").exists():
            module = base / "__init__.py"
        if not module.exists():
            continue
        rest = parts[k:]
        return not rest or ".".join(rest[:2]) in _top_level_names(module) or rest[0] in _top_level_names(module)
    return False


def _path_exists(cited: str, source: Path) -> bool:
    """A cited file path, from the repository root, the package or the citing module's folder."""
    return any((base / cited).exists() for base in (REPO, PACKAGE, (REPO / source).parent))


#: Files of the repository: ``docs/*.md``, ``benchmarks/*.py|json``, ``tests/*.py`` and modules
#: (``eval/latent.py``); an upper-case first folder (``RUN/config.json``) is a user's path.
#: A cross-reference: ``:func:`name```, ``:class:`~.module.Name```, ``:mod:`newtonian_vae.x```.
ROLE = re.compile(r":(?:func|class|meth|data|mod|attr|exc|obj):`~?([\w.]+)`")
FILE = re.compile(r"(?<![\w/.])((?:docs|benchmarks|tests)/[\w/.-]*\.(?:md|py|json)|(?:[a-z_]\w*/)*[a-z_]\w*\.py)\b")
DOTTED = re.compile(r"\bnewtonian_vae(?:\.\w+)+")


def _all_names(path: Path) -> set[str]:
    """Every name ``path`` defines or imports anywhere (methods and ``TYPE_CHECKING`` imports included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def _role_exists(target: str, source: Path) -> bool:
    """Whether a cross-reference in ``source`` (a path from the repository root) resolves: absolute
    (``newtonian_vae.x.y``), relative to the module's package (``.x.y``, ``..x``), or a name the module
    defines or imports, or a module of its package or of the top level (``settings.resolve``)."""
    path = REPO / source
    package = list(path.relative_to(PACKAGE).parent.parts)
    if target.startswith("newtonian_vae"):
        return _dotted_exists(target)
    if target.startswith("."):
        up = len(target) - len(target.lstrip("."))
        base = package[: len(package) - (up - 1)] if up > 1 else package
        return _dotted_exists(".".join(["newtonian_vae", *base, target.lstrip(".")]))
    if target.split(".")[0] in _all_names(path):
        return True
    return any(_dotted_exists(".".join(["newtonian_vae", *base, target])) for base in (package, []))


def _missing_refs(texts) -> list[str]:
    out = []
    for source, line, text in texts:
        for cited in FILE.findall(text):
            if not _path_exists(cited, Path(source)):
                out.append(f"{source}:{line}: {cited}")
        for target in ROLE.findall(text):
            if not _role_exists(target.rstrip("."), Path(source)):
                out.append(f"{source}:{line}: {target}")
        for dotted in DOTTED.findall(text):
            if not _dotted_exists(dotted.rstrip(".")):
                out.append(f"{source}:{line}: {dotted}")
    return out


FORBIDDEN = re.compile(r"STYLE\.md|FINDINGS|\.\./shared")


def test_every_file_and_module_a_comment_cites_exists():
    assert _missing_refs(_all_texts()) == []


def test_the_reference_check_sees_a_missing_file_module_and_name():
    texts = [
        ("src/newtonian_vae/x.py", 1, "see docs/nowhere.md and benchmarks/nothing.py, benchmarks/none.json"),
        ("src/newtonian_vae/x.py", 2, "``eval/absent.py`` and newtonian_vae.train.collapse.no_such_function"),
        ("src/newtonian_vae/imitation/mdn.py", 3, ":func:`choose_components` and :func:`~.mdn_fit.no_such`"),
        ("src/newtonian_vae/x.py", 4, "docs/seeds.md, newtonian_vae.train.collapse.early_failures, eval/latent.py"),
        ("src/newtonian_vae/imitation/mdn.py", 5, ":func:`~.mdn_fit.choose_components`, :class:`MDNConfig`"),
        ("src/newtonian_vae/train/trainer.py", 6, ":func:`run_files.data_digest`, :mod:`newtonian_vae.io`"),
    ]
    assert len(_missing_refs(texts)) == 7


def test_no_source_file_cites_a_file_outside_the_repository():
    hits = [f"{p.relative_to(REPO)}" for p in PACKAGE.rglob("*.py") if FORBIDDEN.search(p.read_text())]
    assert hits == []


#: A git commit (7-40 hex digits, at least one a digit) within a few words of "commit".
HEX = r"\b(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b"
COMMIT = re.compile(rf"(?i)\bcommits?\b\W+(?:\w+\W+){{0,2}}?{HEX}|{HEX}\W+(?:\w+\W+){{0,2}}?commits?\b")
#: A timing: a figure in milliseconds, minutes or hours, or frames per second.
TIMING = re.compile(
    r"(?i)\b\d[\d,.]*\s*(?:ms|milliseconds?|minutes?|min|hours?)\b|\d[\d,.]*\s*(?:frames/s|fps)\b|frames/s\W+\d"
)


def _measured(texts) -> list[str]:
    return [f"{s}:{n}: {t.strip()[:80]}" for s, n, t in texts if COMMIT.search(t) or TIMING.search(t)]


def test_no_comment_or_docstring_quotes_a_commit_or_a_timing():
    assert _measured(_all_texts()) == []


def test_the_measured_check_sees_commits_and_timings():
    bad = ["at commit 2ecbbfe", "3f2a9c1d commit", "841 ms on 2 threads", "124 minutes from a clone", "58 frames/s"]
    good = ["``minutes``: its expected wall time", "dt = 0.1 s", "commit early", "a 20 s limit", "decade of data"]
    assert len(_measured([("x", 1, t) for t in bad])) == len(bad)
    assert _measured([("x", 1, t) for t in good]) == []
