"""engine/figures/paper/: the paper's own figures in their own package, read from the
source with :mod:`ast` (as tests/architecture/test_import_rules.py reads it).

The package docstring says what it may import; the general plots beside it never import
it (only the registry in engine/figures/__init__.py does), and no plot reaches into the
run layer: plots read result files.
"""

from __future__ import annotations

from tests.architecture.test_import_rules import MODULES, ROOT, _imports

PAPER = "cdyn.engine.figures.paper"
FIGURES = "cdyn.engine.figures"
#: What the paper's figures may import of the project (the package docstring's list).
PAPER_MAY_IMPORT = ("cdyn.engine.figures._common", PAPER, "cdyn.engine.io",
                    "cdyn.engine.errors", "cdyn.engine.analysis.verdicts")
#: The paper's figure modules (their Makefile rules name these files).
PAPER_MODULES = ("ex01", "ex04", "ex08a", "ex08b", "ex08b_views", "equilibrium_maps",
                 "index")


def within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def project_imports(name: str) -> list[tuple[str, int]]:
    return [(m, line) for m, line in _imports(name, MODULES[name])
            if m == "cdyn" or m.startswith("cdyn.")]


def test_the_paper_package_holds_the_paper_figures():
    for module in PAPER_MODULES:
        assert f"{PAPER}.{module}" in MODULES, module
        assert (ROOT / "engine" / "figures" / "paper" / f"{module}.py").is_file()
        assert f"{FIGURES}.{module}" not in MODULES, f"{module} left in engine/figures/"


def test_the_paper_figures_import_only_what_their_docstring_allows():
    offenders = [f"{MODULES[name].relative_to(ROOT)}:{line}: {module}"
                 for name in MODULES if within(name, PAPER)
                 for module, line in project_imports(name)
                 if not any(within(module, allowed) for allowed in PAPER_MAY_IMPORT)]
    assert offenders == []


def test_no_general_plot_imports_the_paper_figures():
    offenders = [f"{MODULES[name].relative_to(ROOT)}:{line}: {module}"
                 for name in MODULES
                 if within(name, FIGURES) and not within(name, PAPER) and name != FIGURES
                 for module, line in project_imports(name) if within(module, PAPER)]
    assert offenders == []


def test_no_plot_imports_the_run_layer():
    """Plots read result files; the unit texts they label axes with are io's."""
    offenders = [f"{MODULES[name].relative_to(ROOT)}:{line}: {module}"
                 for name in MODULES if within(name, FIGURES)
                 for module, line in project_imports(name)
                 if within(module, "cdyn.engine.run")]
    assert offenders == []
