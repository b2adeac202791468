"""A warm ``cdyn run`` imports neither sympy nor yaml: read from the source with :mod:`ast`.

tests/run/test_warm.py checks it by running: a fresh process runs a spec twice and the
second (warm) run must leave sympy and yaml out of ``sys.modules``. That covers the paths
those runs take. This test covers every module a warm run *could* load by importing it:
every module of ``cdyn.engine.run`` and of the command line's entry, their packages, and
everything those import when they are imported (module level, ``try`` blocks and class
bodies; not function bodies, which are what keeps sympy and yaml on the cold path; not
``if TYPE_CHECKING:`` blocks, which never run). None of those may import sympy or yaml.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tests.architecture.test_import_rules import MODULES, ROOT

#: What a warm run must not import (sympy: 0.3 s; yaml: the spec is not parsed).
FORBIDDEN = ("sympy", "yaml")
#: Where a warm run starts: the command line's entry point and the run engine. Everything
#: else it loads is imported from these.
ROOTS = ("cdyn.cli.main", *sorted(m for m in MODULES if m == "cdyn.engine.run"
                                  or m.startswith("cdyn.engine.run.")))
#: `import cdyn` is engine/api/root/__init__.py (pyproject.toml's package-dir).
FILES = {**MODULES, "cdyn": ROOT / "engine" / "api" / "root" / "__init__.py"}


def import_time_imports(name: str, path: Path) -> list[tuple[str, int]]:
    """(module, line) of every import that runs when module ``name`` is imported: its body
    and the bodies of its ``if``/``try``/``with``/class blocks, never a function's body or
    an ``if TYPE_CHECKING:`` block. ``from package import module`` names the module."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []

    def visit(statements):
        for node in statements:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                visit(node.orelse)
                continue
            if isinstance(node, ast.Import):
                found.extend((alias.name, node.lineno) for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                for alias in node.names:
                    full = f"{module}.{alias.name}"
                    found.append((full if full in FILES else module, node.lineno))
            for field in ("body", "orelse", "finalbody", "handlers"):
                block = getattr(node, field, None)
                if isinstance(block, list) and block and isinstance(block[0], ast.AST):
                    visit(block)

    visit(ast.parse(path.read_text()).body)
    return found


def with_packages(module: str) -> list[str]:
    """The module and every package above it (importing a.b.c runs a and a.b first)."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def loaded_by_importing(roots: tuple[str, ...]) -> dict[str, str]:
    """Every project module importing ``roots`` loads, each with the module that imports
    it first (the root itself for a root)."""
    seen: dict[str, str] = {}
    todo = [(m, root) for root in roots for m in with_packages(root)]
    while todo:
        module, by = todo.pop()
        if module in seen or module not in FILES:
            continue
        seen[module] = by
        for imported, _ in import_time_imports(module, FILES[module]):
            todo.extend((m, module) for m in with_packages(imported))
    return seen


def test_the_closure_reaches_the_run_engine_and_its_layers():
    """The walk must see what a warm run loads, or the next test checks nothing: the warm
    module, the run engine's writer and the compiled library loader."""
    loaded = loaded_by_importing(ROOTS)
    for module in ("cdyn", "cdyn.engine.run.warm", "cdyn.engine.run.simulate",
                   "cdyn.engine.io.hdf5", "cdyn.engine.compiled.library",
                   "cdyn.engine.spec.options"):
        assert module in loaded, module


def test_no_module_a_warm_run_imports_imports_sympy_or_yaml_at_import_time():
    loaded = loaded_by_importing(ROOTS)
    offenders = [f"{FILES[name].relative_to(ROOT)}:{line}: imports {module} "
                 f"(loaded by a warm run through {loaded[name]})"
                 for name in sorted(loaded)
                 for module, line in import_time_imports(name, FILES[name])
                 if module.split(".")[0] in FORBIDDEN]
    assert offenders == []


def test_the_walk_sees_a_module_level_import_and_skips_a_functions(tmp_path):
    """The reader itself: an import at module level, in a ``try`` and in a class body
    counts; one in a function or under ``if TYPE_CHECKING:`` does not."""
    source = tmp_path / "probe.py"
    source.write_text(
        "from typing import TYPE_CHECKING\n"
        "import sympy\n"
        "try:\n    import yaml\nexcept ImportError:\n    pass\n"
        "class C:\n    import json\n"
        "if TYPE_CHECKING:\n    import scipy\n"
        "def f():\n    import numpy\n")
    names = [m for m, _ in import_time_imports("cdyn.probe", source)]
    assert names == ["typing", "sympy", "yaml", "json"]
