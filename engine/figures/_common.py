"""Shared helpers of the figure batch: reading results, verdict colours, atomic PNG writes.

Figures are drawn from files that `cdyn run` (HDF5) and `cdyn equilibria --json -o`
(JSON) wrote; nothing here integrates. matplotlib and h5py are imported inside the
functions that need them, so that importing :mod:`cdyn.engine.figures` stays cheap.
Every problem with an input is a :class:`~cdyn.engine.errors.UsageError` with a
one-line message.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cdyn.engine.analysis.verdicts import (
    ASYMPTOTIC,
    INCONCLUSIVE,
    STABLE,
    UNSTABLE,
    TheoremResult,
)
from cdyn.engine.errors import ExpressionError, UsageError
from cdyn.engine.figures.output import save_figure
from cdyn.engine.io.hdf5 import open_result

PAPER = "Udwadia & Bulatovic"

# Stability colours. They always come from a verdict of `cdyn equilibria`.
VERDICT_COLOURS = {
    UNSTABLE: "tab:red",
    STABLE: "tab:green",
    ASYMPTOTIC: "tab:green",
    INCONCLUSIVE: "tab:orange",
}
VERDICT_LABELS = {
    UNSTABLE: "unstable (cdyn: conditionally unstable)",
    STABLE: "stable (cdyn: conditionally stable)",
    ASYMPTOTIC: "stable (cdyn: cond. asymptotically stable)",
    INCONCLUSIVE: "undecided (cdyn: inconclusive)",
}
#: Colours of orbits that no energy class colours (cycled).
ORBIT_PALETTE = ["tab:blue", "tab:purple", "tab:cyan", "tab:olive", "tab:brown", "tab:pink",
                 "tab:gray", "navy"]
#: |h - h*| below which (relative to max(1, |h*|)) an orbit counts as lying on the critical
#: energy level h* of the unstable equilibria (a separatrix, homoclinic or heteroclinic).
CRITICAL_LEVEL_TOL = 1e-7
LD_STABLE_LABEL = "undecided by the Main Result; Lagrange-Dirichlet: stable (green rim)"
#: Marker edge of an equilibrium the Lagrange-Dirichlet test proves stable, and of others.
LD_RIM = {"colour": "tab:green", "width": 2.5}
PLAIN_RIM = {"colour": "k", "width": 0.8}


def verdict_colour(verdict: str) -> str:
    try:
        return VERDICT_COLOURS[verdict]
    except KeyError:
        raise UsageError(f"unknown stability verdict '{verdict}' in an equilibria file") from None


def lagrange_dirichlet_stable(entry: dict) -> bool:
    """True when the set's ``lagrange_dirichlet`` field says the theorem proves stability.

    Only the structured field counts, never the reason text: a document written before the
    field existed has none, and then the test is taken as absent (False).
    """
    result = TheoremResult.from_json(entry.get("lagrange_dirichlet"))
    return result is not None and result.proves_stable


def equilibrium_marker(ax, x, y, entry: dict, size=70, zs=None) -> tuple[str, str, bool]:
    """Draw one equilibrium at (x, y) (or (x, y, zs) on 3-D axes), filled with its verdict
    colour and with a green rim where the Main Result is undecided but the
    Lagrange-Dirichlet test proves it stable. Returns (legend label, colour, rimmed)."""
    # Coloured by the paper's Main Result (the linearisation), which documents before the
    # proven verdict existed store as their verdict.
    main_result = entry.get("main_result", entry["verdict"])
    colour = verdict_colour(main_result)
    ld = main_result == INCONCLUSIVE and lagrange_dirichlet_stable(entry)
    rim = LD_RIM if ld else PLAIN_RIM
    kwargs = {"s": size, "color": colour, "zorder": 5, "edgecolors": rim["colour"],
              "linewidths": rim["width"]}
    if zs is not None:
        ax.scatter([x], [y], [zs], depthshade=False, **kwargs)
    else:
        ax.scatter([x], [y], **kwargs)
    return (LD_STABLE_LABEL if ld else VERDICT_LABELS[entry["verdict"]]), colour, ld


def marker_handle(colour: str, rimmed: bool, size: float = 8):
    """A legend handle looking like :func:`equilibrium_marker`'s marker."""
    from matplotlib.lines import Line2D

    rim = LD_RIM if rimmed else PLAIN_RIM
    return Line2D([], [], ls="", marker="o", ms=size, color=colour,
                  markeredgecolor=rim["colour"], markeredgewidth=rim["width"])


def verdict_legend(ax, seen: dict, **kwargs):
    """A legend of equilibrium markers; ``seen`` maps label -> (colour, rimmed)."""
    handles = [marker_handle(colour, ld) for (colour, ld) in seen.values()]
    return ax.legend(handles, list(seen), **kwargs)


# --- options ------------------------------------------------------------------------------
class Options:
    """The --option KEY=VALUE pairs of one plot; unknown keys are refused."""

    def __init__(self, plot: str, options: dict[str, str], known: dict[str, str]):
        self.plot = plot
        unknown = sorted(set(options) - set(known))
        if unknown:
            allowed = ", ".join(sorted(known)) or "none"
            raise UsageError(f"plot {plot}: unknown option '{unknown[0]}' (allowed: {allowed})")
        self.values = {**known, **options}

    def text(self, key: str) -> str:
        return self.values[key]

    def number(self, key: str) -> float:
        try:
            return float(self.values[key])
        except ValueError:
            raise UsageError(f"plot {self.plot}: option {key}: expected a number, got "
                             f"'{self.values[key]}'") from None

    def numbers(self, key: str, count: int, sep: str = ",") -> list[float]:
        raw = self.values[key]
        try:
            out = [float(v) for v in raw.split(sep)]
        except ValueError:
            out = []
        if len(out) != count:
            raise UsageError(f"plot {self.plot}: option {key}: expected {count} numbers "
                             f"separated by '{sep}', got '{raw}'")
        return out


# --- inputs -------------------------------------------------------------------------------
@dataclass
class Run:
    """One `cdyn run` result file."""

    path: Path
    spec_name: str
    spec_source: str
    status: str
    message: str
    parameters: dict
    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    names: list[str]
    holonomic: np.ndarray | None
    nonholonomic: np.ndarray | None
    invariants: dict = field(default_factory=dict)
    q_recovered: np.ndarray | None = None
    solver: dict = field(default_factory=dict)
    holonomic_rate: np.ndarray | None = None
    metrics: dict = field(default_factory=dict)
    #: Unit text of ``t`` and of coordinates the spec names (its `units`), by name.
    units: dict = field(default_factory=dict)
    #: The run's ``--set NAME=VALUE`` overrides (the root attribute `overrides`), by name.
    overrides: dict = field(default_factory=dict)
    #: E, W and B = E - E(t_start) - W (the datasets `energy`, `work`, `energy_balance`;
    #: None when the file has none), each of shape (N,).
    energy: np.ndarray | None = None
    work: np.ndarray | None = None
    energy_balance: np.ndarray | None = None
    #: The run's events (the group `events`): ``t`` (K,), ``name`` and ``kind`` (lists of
    #: K str); None when the file has none (a spec without `events`).
    events: dict | None = None
    #: Forward sensitivities (N, k, 2n) and their targets (a `--sensitivities` run).
    sensitivities: np.ndarray | None = None
    sensitivity_names: list = field(default_factory=list)
    #: A `cdyn fit` file's group `fit`: its datasets by name (data_t, data, fitted, ...).
    fit: dict | None = None

    def coord(self, name: str) -> np.ndarray:
        return self.q[:, self._index(name)]

    def vel(self, name: str) -> np.ndarray:
        return self.q_dot[:, self._index(name)]

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise UsageError(f"{self.path}: no coordinate '{name}' (has: "
                             f"{', '.join(self.names)})") from None

    def param(self, name: str) -> float:
        try:
            return float(self.parameters[name])
        except KeyError:
            raise UsageError(f"{self.path}: the run has no parameter '{name}' (spec "
                             f"{self.spec_name})") from None

    @property
    def formulation(self) -> str:
        return str(self.solver.get("formulation", "?"))

    @property
    def settings(self) -> str:
        """The overrides as given on the command line (``--set N=40 --set g=1``; empty
        without any): what makes this run of a spec differ from its defaults."""
        return " ".join(f"--set {k}={v}" for k, v in sorted(self.overrides.items()))

    def describe(self) -> str:
        """Where the run came from, for captions and the index."""
        t_end = float(self.t[-1]) if len(self.t) else float("nan")
        backend = f", {self.solver['backend']} backend" if self.solver.get("backend") else ""
        settings = f" {self.settings}" if self.overrides else ""
        return (f"{shown_path(self.spec_source)}{settings} (cdyn run, {self.formulation}"
                f"{backend}, "
                f"{self.solver.get('method', '?')}, rtol {float(self.solver.get('rtol', 0)):g}, "
                f"atol {float(self.solver.get('atol', 0)):g}, t in [{float(self.t[0]):g}, "
                f"{t_end:g}], parameters {format_params(self.parameters)})")


def shown_path(source: str) -> str:
    """``source`` relative to the current folder when it lies below it (the spec's path
    as the reader would type it there), else as recorded."""
    if not source:
        return source
    path = Path(source)
    with contextlib.suppress(OSError, ValueError):
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    return source


def format_params(params: dict) -> str:
    return "{" + ", ".join(f"{k}={v:.10g}" for k, v in sorted(params.items())) + "}"


def _attr_text(value) -> str:
    if isinstance(value, bytes):
        return value.decode()
    return str(value)


def load_run(path: Path, plot: str, command: str | None = None) -> Run:
    """Read a `cdyn run` HDF5 file, refusing anything else with a one-line message that
    starts with ``command`` (default ``plot PLOT``; `cdyn animate` passes ``animate``)."""
    # open_result refuses a file without the `complete` flag (a half-written result).
    with open_result(Path(path), "cdyn.run", command or f"plot {plot}") as f:
        path = Path(path)
        try:
            q_ds = f["q"]
            names = [_attr_text(n) for n in q_ds.attrs.get("names", [])]
            run = Run(
                path=path,
                spec_name=_attr_text(f.attrs.get("spec_name", "")),
                spec_source=_attr_text(f.attrs.get("spec_source", "")),
                status=_attr_text(f.attrs.get("status", "")),
                message=_attr_text(f.attrs.get("message", "")),
                parameters=json.loads(_attr_text(f.attrs.get("parameters", "{}"))),
                t=f["t"][()],
                q=q_ds[()],
                q_dot=f["q_dot"][()],
                names=names,
                holonomic=f["residuals/holonomic"][()] if "residuals/holonomic" in f else None,
                nonholonomic=(f["residuals/nonholonomic"][()]
                              if "residuals/nonholonomic" in f else None),
                invariants={k: f["invariants"][k][()] for k in f.get("invariants", {})},
                q_recovered=f["q_recovered"][()] if "q_recovered" in f else None,
                solver={k: (_attr_text(v) if isinstance(v, bytes | str) else v)
                        for k, v in f["solver"].attrs.items()} if "solver" in f else {},
                holonomic_rate=(f["residuals/holonomic_rate"][()]
                                if "residuals/holonomic_rate" in f else None),
                metrics={k: (_attr_text(v) if isinstance(v, bytes | str) else v)
                         for k, v in f["metrics"].attrs.items()} if "metrics" in f else {},
                units=_file_units(f, names),
                overrides=_json_attr(f, "overrides"),
                energy=f["energy"][()] if "energy" in f else None,
                work=f["work"][()] if "work" in f else None,
                energy_balance=f["energy_balance"][()] if "energy_balance" in f else None,
                events=_file_events(f["events"]) if "events" in f else None,
                sensitivities=f["sensitivities"][()] if "sensitivities" in f else None,
                sensitivity_names=[_attr_text(v) for v in f["parameter"][()]]
                if "sensitivities" in f else [],
                fit={k: f["fit"][k][()] for k in f["fit"]} if "fit" in f else None,
            )
        except (KeyError, ValueError) as exc:
            raise UsageError(f"plot {plot}: {path}: incomplete result file ({exc})") from None
    if run.q.ndim != 2 or len(run.t) < 2 or run.q.shape[0] != len(run.t):
        raise UsageError(f"plot {plot}: {path}: the result holds fewer than 2 samples")
    return run


def _file_events(g) -> dict:
    """The times, names and kinds of a run file's group ``events``."""
    return {"t": np.asarray(g["t"][()], dtype=float),
            "name": [_attr_text(v) for v in g["name"][()]],
            "kind": [_attr_text(v) for v in g["kind"][()]]}


def _json_attr(f, key: str) -> dict:
    """A root attribute holding a JSON object (empty when absent or not an object)."""
    try:
        value = json.loads(_attr_text(f.attrs.get(key, "{}")))
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


def _file_units(f, names: list[str]) -> dict[str, str]:
    """The units a run file names: ``t``'s unless in bracket notation (``[t]``, no unit
    given), each coordinate's from ``coordinate_units`` (empty: none given)."""
    units = {}
    t_unit = _attr_text(f["t"].attrs.get("units", ""))
    if t_unit and not t_unit.startswith("["):
        units["t"] = t_unit
    if "coordinate_units" in f:
        given = [_attr_text(u) for u in f["coordinate_units"][()]]
        units.update({n: u for n, u in zip(names, given, strict=True) if u})
    return units


def load_equilibria(path: Path, plot: str) -> dict:
    """Read a `cdyn equilibria --json -o` document."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"plot {plot}: input {path} does not exist")
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        raise UsageError(f"plot {plot}: {path} is not a JSON file") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("sets"), list) or "m" not in doc:
        raise UsageError(f"plot {plot}: {path} is not a `cdyn equilibria` document")
    doc["_path"] = str(path)
    return doc


def split_inputs(plot: str, inputs: list[Path], *, runs: tuple[int, int | None],
                 equilibria: tuple[int, int | None]) -> tuple[list[Run], list[dict]]:
    """Sort inputs into runs (.h5) and equilibria documents (.json), checking the counts.

    ``runs`` and ``equilibria`` are (minimum, maximum or None) counts.
    """
    runs_out, eq_out = [], []
    for path in inputs:
        path = Path(path)
        if path.suffix.lower() == ".json":
            eq_out.append(load_equilibria(path, plot))
        elif path.suffix.lower() in (".h5", ".hdf5"):
            runs_out.append(load_run(path, plot))
        else:
            raise UsageError(f"plot {plot}: input {path}: expected a .h5 run result or a "
                             f".json equilibria document")
    for what, got, (lo, hi) in (("run result (.h5)", runs_out, runs),
                                ("equilibria document (.json)", eq_out, equilibria)):
        if len(got) < lo or (hi is not None and len(got) > hi):
            want = f"{lo}" if hi == lo else (f"at least {lo}" if hi is None else f"{lo}-{hi}")
            raise UsageError(f"plot {plot}: expected {want} {what} input(s), got {len(got)}")
    return runs_out, eq_out


def require_spec(run: Run, plot: str, names: tuple[str, ...], coords: list[str]) -> None:
    """Refuse a run of the wrong system (checked by coordinates and, loosely, by name)."""
    if run.names != coords:
        raise UsageError(f"plot {plot}: {run.path}: expected coordinates {coords}, got "
                         f"{run.names} (spec {run.spec_name})")
    if names and not any(run.spec_name.startswith(n) for n in names):
        raise UsageError(f"plot {plot}: {run.path}: expected a run of {' or '.join(names)}, "
                         f"got spec '{run.spec_name}'")


def require_ok(run: Run, plot: str) -> None:
    if run.status != "ok":
        raise UsageError(f"plot {plot}: {run.path}: the run did not finish ({run.status}: "
                         f"{run.message})")


@dataclass
class Parametrization:
    """A one-parameter equilibrium set: name and symbol of the parameter, the sympy
    expression of each coordinate, and a vectorized evaluator."""

    name: str
    symbol: object
    exprs: dict
    funcs: dict

    def __call__(self, values) -> dict[str, np.ndarray]:
        values = np.asarray(values, dtype=float)
        return {c: np.broadcast_to(np.asarray(f(values), dtype=float), values.shape).copy()
                for c, f in self.funcs.items()}


def set_parametrization(entry: dict, plot: str) -> Parametrization:
    """The parametrization of a set of an equilibria document, parsed by cdyn's own
    expression parser (the strings are sympy output, e.g. {"x": "0", "z": "1/8 - 7*y/4"})."""
    # sympy (and the parser built on it) only when a figure reads a parametrization:
    # importing the figures for `cdyn plot --list` stays cheap.
    import sympy as sp

    from cdyn.engine.spec.expressions import parse_expression

    par = entry.get("parametrization")
    params = entry.get("parameters") or []
    if not isinstance(par, dict) or len(params) != 1:
        raise UsageError(f"plot {plot}: equilibrium set {entry.get('equations')} has no "
                         f"one-parameter parametrization")
    sym = sp.Symbol(params[0], real=True)
    exprs, funcs = {}, {}
    for coord, text in par.items():
        try:
            expr = parse_expression(text, {params[0]: sym})
        except ExpressionError as exc:
            raise UsageError(f"plot {plot}: parametrization {coord} = {text}: {exc}") from None
        exprs[coord] = expr
        funcs[coord] = sp.lambdify(sym, expr, "numpy")
    return Parametrization(params[0], sym, exprs, funcs)


def isolated_points(doc: dict) -> list[dict]:
    return [s for s in doc["sets"] if s.get("kind") == "isolated" and s.get("point")]


# --- output -------------------------------------------------------------------------------
def new_figure(figsize=(8.0, 6.0), **kwargs):
    try:
        import matplotlib
    except ImportError:
        raise UsageError("cdyn plot needs matplotlib (pip install matplotlib)") from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.figure(figsize=figsize, **kwargs)


def save_png(fig, output: Path, plot: str, meta: dict) -> None:
    """Write ``fig`` to ``output`` atomically (temporary name in the folder, os.replace),
    with ``meta`` (JSON) in the PNG text chunk ``cdyn`` for the index."""
    save_figure(fig, output, plot, meta, formats=(".png",), dpi=110)


def read_png_text(path: Path) -> dict[str, str]:
    """The tEXt/iTXt chunks of a PNG (key -> text); raises UsageError for a non-PNG."""
    import struct
    import zlib

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError:
        raise UsageError(f"input {path} does not exist") from None
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise UsageError(f"{path} is not a PNG file")
    out, pos = {}, 8
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"tEXt":
            key, _, value = body.partition(b"\0")
            out[key.decode("latin-1")] = value.decode("latin-1")
        elif kind == b"zTXt":
            key, _, rest = body.partition(b"\0")
            out[key.decode("latin-1")] = zlib.decompress(rest[1:]).decode("latin-1")
        elif kind == b"iTXt":
            key, _, rest = body.partition(b"\0")
            compressed, rest = rest[0], rest[2:]
            _lang, _, rest = rest.partition(b"\0")
            _tkey, _, value = rest.partition(b"\0")
            if compressed:
                value = zlib.decompress(value)
            out[key.decode("latin-1")] = value.decode("utf-8")
        elif kind == b"IEND":
            break
    return out


def make_meta(plot: str, title: str, caption: str, shows: str, claim: str, measured: dict,
         sources: list[str]) -> dict:
    return {"plot": plot, "title": title, "caption": caption, "shows": shows,
            "paper_claim": claim, "measured": measured, "sources": sources}


def find_spec(name: str, root: Path = Path("specs")) -> str | None:
    """The spec file under ``root`` whose `name:` is ``name`` (the equilibria document
    records only the spec's name); None when there is none or several."""
    import re

    pattern = re.compile(rf"^name:\s*['\"]?{re.escape(name)}['\"]?\s*(#.*)?$", re.M)
    hits = []
    with contextlib.suppress(OSError):
        for path in sorted(root.rglob("*.yaml")):
            with contextlib.suppress(OSError, UnicodeDecodeError):
                if pattern.search(path.read_text()):
                    hits.append(str(path))
    return hits[0] if len(hits) == 1 else None


def equilibria_source(doc: dict, parameters: dict | None = None) -> str:
    name = doc.get("spec", "?")
    where = find_spec(name) or f"spec '{name}'"
    text = f"{where} (cdyn equilibria -> {Path(doc['_path']).name}"
    if parameters:
        text += f", checked against the runs' parameters {format_params(parameters)}"
    return text + ")"


def style_axes3d(ax) -> None:
    with contextlib.suppress(Exception):
        ax.set_box_aspect(None, zoom=0.9)
