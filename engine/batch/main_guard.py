"""A sweep started from a plain script must not be started again by its own workers.

The local pool's workers (a forkserver's children) and a Dask LocalCluster's start by
importing the user's ``__main__`` module again (Python's multiprocessing "safe importing of
main module"): a script saved as ``sweep.py`` that calls ``cdyn.sweep(...)`` at its top
level, without ``if __name__ == "__main__":``, runs its sweep again in every worker. The
tutorial's sweep run that way ended in two tracebacks and 3/3 tasks "not run". Before any
worker starts, :func:`refuse_unguarded_main` reads the main script (with :mod:`ast`:
nothing is run) and refuses such a call, naming its line and the two lines to add; and a
worker that re-imports the script stops at the call (:func:`refuse_in_reimport`) instead
of starting workers of its own.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from cdyn.engine.errors import UsageError

#: The cdyn API functions that start worker processes (multiprocessing or Dask).
PARALLEL_FUNCTIONS = ("sweep",)
#: The package whose functions those are.
PACKAGE = "cdyn"


def _is_main_guard(test: ast.expr) -> bool:
    """``__name__ == "__main__"`` (either order)."""
    if not (isinstance(test, ast.Compare) and len(test.ops) == 1
            and isinstance(test.ops[0], ast.Eq)):
        return False
    sides = [test.left, test.comparators[0]]
    names = [s for s in sides if isinstance(s, ast.Name) and s.id == "__name__"]
    texts = [s for s in sides if isinstance(s, ast.Constant) and s.value == "__main__"]
    return bool(names and texts)


def _aliases(tree: ast.Module) -> tuple[set[str], set[str]]:
    """(names bound to the cdyn package, names bound to its parallel functions) by the
    script's imports."""
    modules, functions = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == PACKAGE:
                    modules.add(alias.asname or PACKAGE)
        elif isinstance(node, ast.ImportFrom) and node.module == PACKAGE:
            for alias in node.names:
                if alias.name in PARALLEL_FUNCTIONS:
                    functions.add(alias.asname or alias.name)
    return modules, functions


def _unguarded_statements(body: list[ast.stmt]) -> list[ast.stmt]:
    """The statements that run when the module is imported: the top level, without the
    bodies of functions, classes and ``if __name__ == "__main__":`` blocks (its ``else``
    runs on import and is kept)."""
    out = []
    for stmt in body:
        if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            continue
        if isinstance(stmt, ast.If) and _is_main_guard(stmt.test):
            out.extend(_unguarded_statements(stmt.orelse))
            continue
        out.append(stmt)
    return out


def unguarded_parallel_call(source: str) -> int | None:
    """The line of the first call of ``cdyn.sweep`` (however imported) that runs when the
    script ``source`` is imported, None when there is none (or it does not parse)."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return None
    modules, functions = _aliases(tree)
    if not (modules or functions):
        return None
    lines = []
    for stmt in _unguarded_statements(tree.body):
        for node in ast.walk(stmt):
            if isinstance(node, ast.Lambda):
                continue
            if not isinstance(node, ast.Call):
                continue
            func = node.func
            if (isinstance(func, ast.Name) and func.id in functions) or (
                    isinstance(func, ast.Attribute) and func.attr in PARALLEL_FUNCTIONS
                    and isinstance(func.value, ast.Name) and func.value.id in modules):
                lines.append(node.lineno)
    return min(lines) if lines else None


def _main_script() -> Path | None:
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    return Path(path) if path else None


def _message(script: Path, line: int | None) -> str:
    where = f"{script}:{line}" if line is not None else str(script)
    return (f"{where}: cdyn.sweep starts worker processes, and each of them imports "
            f"{script.name} again, which would run this sweep again: put it under\n"
            f"    if __name__ == \"__main__\":\n"
            f"(see docs/tutorial.md, 'A sweep from a script')")


def refuse_unguarded_main() -> None:
    """Refuse to start workers when the main script calls ``cdyn.sweep`` unguarded.

    Raises
    ------
    UsageError
        Names the script's line and what to add; no worker has started.
    """
    script = _main_script()
    if script is None or not script.is_file():
        return  # an interactive session or a notebook: nothing is re-imported
    try:
        source = script.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return
    line = unguarded_parallel_call(source)
    if line is not None:
        raise UsageError(_message(script, line))


def refuse_in_reimport() -> None:
    """In a worker that is importing the main script again (multiprocessing names it
    ``__mp_main__``), refuse a sweep: it would start workers of its own."""
    import multiprocessing

    main = sys.modules.get("__main__")
    if multiprocessing.parent_process() is not None and \
            getattr(main, "__name__", "") == "__mp_main__":
        script = _main_script() or Path("the main script")
        raise UsageError(_message(script, None))
