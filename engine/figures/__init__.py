"""The paper's figures (Udwadia & Bulatovic, Figs. 1-11), drawn from cdyn result files.

Each entry of :data:`PLOTS` reads HDF5 files written by `cdyn run` and/or JSON documents
written by `cdyn equilibria --json -o`, never integrates, and writes one PNG atomically
(temporary name in the destination folder, then ``os.replace``). The PNG carries a
``cdyn`` text chunk (JSON: what it shows, its sources, the paper's claim and the measured
numbers) from which ``index`` writes ``index.md``. Stability colours always come from the
verdicts of `cdyn equilibria`: red = conditionally unstable, green = conditionally
(asymptotically) stable, orange = inconclusive.

The figures layer owns the drawing of result files; it reads the files (through
:mod:`cdyn.engine.io`) and the verdicts' data types (:mod:`cdyn.engine.analysis.verdicts`),
may import every engine layer to its left (errors, io, spec, ..., analysis, batch) and is
imported only by the CLI. The Lagrange-Dirichlet verdict of a set is read from the
document's structured ``lagrange_dirichlet`` field, never from the reason text. This
``__init__`` holds the plot registries :data:`PLOTS` (the paper's figures, PNG) and
:data:`RESULT_PLOTS` (any result) and :func:`draw`.

Modules:

- :mod:`._common`: reading runs and equilibria documents, options, verdict colours and
  equilibrium markers, atomic PNG writes;
- :mod:`.paper`: the paper's own figures, one module per example (Figs. 1-11) and the
  index of their PNGs (index.md); see its docstring;
- :mod:`.stability_map` (maps over two swept parameters, from `cdyn sweep`'s summary.h5);
- :mod:`.run_plots` and :mod:`.run_panels` (``run``: an overview and named views of any
  run result, several overlaid; PNG, SVG or PDF): what `cdyn plot RESULT.h5 -o FIG`
  draws when a result file stands where a plot name would;
- :mod:`.equilibria_plot` (``equilibria``: the equilibrium sets of any spec in a
  projection of q: what `cdyn plot EQUILIBRIA.json|.h5 -o FIG` draws);
- :mod:`.continuation_plot` (``continuation``: the bifurcation diagram of a `cdyn continue`
  document, or with ``view=campbell`` its frequencies against the parameter: what `cdyn
  plot OUT.json|OUT.h5 -o FIG` draws for such a file);
- :mod:`.sweep_curves` (a one-parameter sweep as curves against the parameter) and
  :mod:`.sweep_columns` (what the sweep plots share);
- :mod:`.animate`, :mod:`.mechanism`, :mod:`.movie_files` (`cdyn animate`: the mechanism
  of a run as a GIF or MP4), :mod:`.animate_bodies` and :mod:`.body_geometry` (its 3-D
  frames of rigid bodies), :mod:`.contact_marks` and :mod:`.body_contact` (the unilateral
  rows and their events drawn over the planar and the 3-D frames);
- :mod:`.workprecision` (`cdyn workprecision --plot`: error against the chosen work, with
  the spread of the repeated runs);
- :mod:`.output` (the atomic figure writer every plot ends with).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from cdyn.engine.errors import UsageError
from cdyn.engine.figures import continuation_plot, equilibria_plot, run_plots, stability_map
from cdyn.engine.figures.paper import (
    equilibrium_maps,
    ex01,
    ex04,
    ex08a,
    ex08b,
    ex08b_views,
    index,
)
from cdyn.engine.io.output_guard import refuse_input_as_output

PlotFn = Callable[[list[Path], Path, dict[str, str]], str]

PLOTS: dict[str, PlotFn] = {
    "fig01a": ex01.fig01a,
    "fig01b": ex01.fig01b,
    "fig02a": ex01.fig02a,
    "fig02b": ex01.fig02b,
    "fig02c": ex01.fig02c,
    "fig02d": ex01.fig02d,
    "fig03": ex04.fig03,
    "fig04": ex08a.fig04,
    "fig05": ex08b.fig05,
    "fig06": ex08b_views.fig06,
    "fig07": ex08b_views.fig07,
    "fig08": ex08b.fig08,
    "fig09": ex08b_views.fig09,
    "fig10": equilibrium_maps.fig10,
    "fig11": equilibrium_maps.fig11,
    "index": index.index,
    "stability-map": stability_map.stability_map,
}
#: Plots of any result (not of one paper figure): PNG, SVG or PDF.
RESULT_PLOTS: dict[str, PlotFn] = {
    "run": run_plots.run_plot,
    "equilibria": equilibria_plot.equilibria_plot,
    "continuation": continuation_plot.continuation_plot,
}
#: A file with one of these extensions where a plot name stands is a run result: the
#: ``run`` plot draws it (and the further inputs, overlaid).
RESULT_SUFFIXES = (".h5", ".hdf5")


def draw(name: str, inputs: list[Path], output: Path, options: dict[str, str]) -> str:
    """Draw plot ``name`` from ``inputs`` into ``output``; return a one-line caption.

    A result file (``.h5``) given as ``name`` is drawn by the ``run`` plot, with
    ``inputs`` overlaid.

    Raises
    ------
    UsageError
        For an unknown plot, missing or wrong inputs, or an unwritable output.
    """
    if name not in PLOTS and Path(name).suffix.lower() == ".json":
        name, inputs = ("continuation" if continuation_plot.is_continuation(Path(name))
                        else "equilibria"), [Path(name), *inputs]
    elif name not in PLOTS and Path(name).suffix.lower() in RESULT_SUFFIXES:
        name, inputs = ("equilibria" if _is_equilibria(Path(name)) else "continuation"
                        if continuation_plot.is_continuation(Path(name)) else "run",
                        [Path(name), *inputs])
    try:
        fn = PLOTS[name] if name in PLOTS else RESULT_PLOTS[name]
    except KeyError:
        raise UsageError(f"plot: unknown plot '{name}' (see cdyn plot --list)") from None
    if not inputs:
        raise UsageError(f"plot {name}: no input files given")
    refuse_input_as_output(output, inputs, "-o")
    return fn([Path(p) for p in inputs], Path(output), dict(options))


def _is_equilibria(path: Path) -> bool:
    """Whether an HDF5 file is a `cdyn equilibria -o` document."""
    from cdyn.engine.io.records import read_root_attrs

    return (read_root_attrs(path, ["format"]) or {}).get("format") == "cdyn.equilibria"


__all__ = ["PLOTS", "RESULT_PLOTS", "draw"]
