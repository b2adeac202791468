"""The layering of the code: imports run one way, and each cross-cutting job has one home.

Read from the source with :mod:`ast` (nothing is imported), so every import counts: the
module level, inside functions, inside ``try`` blocks. Only ``if TYPE_CHECKING:`` blocks
are left out (they never run). docs/architecture.md draws the same layers.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

#: This file, and the repository root it sits two folders below (tests/architecture/).
THIS_FILE = Path(__file__).resolve()
ROOT = THIS_FILE.parents[2]
PACKAGES = {"engine": "cdyn.engine", "cli": "cdyn.cli"}

#: The stages from the bottom up. A module may import its own package and the packages
#: below it, never one above (docs/architecture.md, "Import rules").
LAYERS = (
    ("cdyn.engine.contract",),
    ("cdyn.engine", "cdyn.engine.errors", "cdyn.engine.interrupts"),
    ("cdyn.engine.io",),
    ("cdyn.engine.spec",),
    ("cdyn.engine.model",),
    ("cdyn.engine.numeric",),
    ("cdyn.engine.formulations",),
    ("cdyn.engine.integrate",),
    ("cdyn.engine.compiled",),
    ("cdyn.engine.run",),
    ("cdyn.engine.fit",),
    ("cdyn.engine.analysis",),
    ("cdyn.engine.batch",),
    ("cdyn.engine.figures",),
    ("cdyn.engine.api",),
    ("cdyn.cli",),
)
#: A module over this many lines does several jobs (the C sources are not counted).
MAX_MODULE_LINES = 520


def _modules() -> dict[str, Path]:
    found = {}
    for folder, package in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join((package, *parts))] = path
    return found


MODULES = _modules()


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for n in ast.walk(node))
    return skipped


def _imports(name: str, path: Path) -> list[tuple[str, int]]:
    """(imported module, line) for every import in the module; project modules resolved to
    the module (``from pkg import submodule`` counts as importing the submodule)."""
    tree = ast.parse(path.read_text())
    skipped = _type_checking_nodes(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            out.extend((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                full = f"{module}.{alias.name}"
                out.append((full if full in MODULES else module, node.lineno))
    return out


def _layer(module: str) -> int | None:
    best = None
    for rank, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if module == prefix or (prefix != "cdyn.engine" and module.startswith(prefix + ".")):
                best = rank
    return best


def _package(module: str) -> str:
    for prefixes in LAYERS:
        for prefix in prefixes:
            if prefix != "cdyn.engine" and (module == prefix or module.startswith(prefix + ".")):
                return prefix
    return module


GRAPH = {name: sorted({m for m, _ in _imports(name, path) if m in MODULES and m != name})
         for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    assert [m for m in MODULES if _layer(m) is None] == []


def test_no_import_circle():
    """Tarjan's strongly connected components of the project's import graph."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert circles == []


def test_imports_run_down_the_layers():
    upward = []
    for name, path in MODULES.items():
        for module, line in _imports(name, path):
            if module not in MODULES or _package(module) == _package(name):
                continue
            if _layer(module) > _layer(name):
                upward.append(f"{path.relative_to(ROOT)}:{line}: {name} imports {module}")
    assert upward == []


@pytest.mark.parametrize(("library", "allowed"), [
    ("typer", "cdyn.cli"),      # only the command line knows typer
    ("click", "cdyn.cli"),
    ("h5py", "cdyn.engine.io"),  # only the io layer opens HDF5 files
])
def test_library_imported_by_one_layer_only(library, allowed):
    offenders = [f"{path.relative_to(ROOT)}:{line}"
                 for name, path in MODULES.items() if not name.startswith(allowed)
                 for module, line in _imports(name, path)
                 if module == library or module.startswith(library + ".")]
    assert offenders == []


def test_executors_do_not_import_the_batch_driver():
    """The executors get their worker initialiser as an argument: a new executor is
    written against the executor interface alone."""
    name = "cdyn.engine.batch.executors"
    assert [m for m in GRAPH[name] if m.startswith("cdyn.engine.batch.")] == []


def test_only_the_interrupt_module_installs_signal_handlers():
    offenders = []
    for name, path in MODULES.items():
        if name == "cdyn.engine.interrupts":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "signal" and ast.unparse(node.func.value) == "signal"):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


def test_exit_codes_are_named_constants():
    """130, 143 (and the other exit codes) are written once, in engine/errors.py."""
    offenders = []
    for name, path in MODULES.items():
        if name == "cdyn.engine.errors":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and type(node.value) is int \
                    and node.value in (130, 143):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value}")
    assert offenders == []


def test_package_docstrings_say_what_they_own_and_import():
    missing = []
    for name, path in MODULES.items():
        if path.name != "__init__.py":
            continue
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        if name.count(".") >= 2 and "import" not in doc.lower():
            missing.append(str(path.relative_to(ROOT)))
    assert missing == []


def test_modules_do_one_job():
    long = [f"{path.relative_to(ROOT)}: {n} lines" for path in MODULES.values()
            if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES]
    assert long == []


#: A reader of the repository has no issue tracker: comments say what they guard in words.
_ISSUE_REFERENCE = re.compile(r"\bissues?\s+#\d+|\(#\d+\)|\(issue\s+\d+\)")


def test_no_comment_cites_an_issue_number():
    offenders = []
    for folder in ("engine", "cli", "tests"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix not in (".py", ".c") or path == THIS_FILE:
                continue
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if _ISSUE_REFERENCE.search(line):
                    offenders.append(f"{path.relative_to(ROOT)}:{number}")
    assert offenders == []
