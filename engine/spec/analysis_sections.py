"""The sections of a spec that set up its studies: ``equilibria``, ``reference``,
``workprecision`` and ``sweep``.

Each reader takes the :class:`~cdyn.engine.spec.reader.SpecReader`, records its problems
there and returns a plain dict of only the keys given (the commands fill in defaults).
The named limits bound the work a number in a spec may ask for: without them a typo was
a hang, a MemoryError or an internal error.
"""

from __future__ import annotations

import difflib
import math

import sympy as sp

from cdyn.engine.spec.options import FORMULATION_NAMES, METHOD_NAMES
from cdyn.engine.spec.reader import VELOCITY_SUFFIX, SpecReader, clip, unknown_key_message
from cdyn.engine.spec.sweep_syntax import TASK_KINDS, variable
from cdyn.engine.spec.yaml_source import Node

#: Most starting points of one equilibrium search (`equilibria.starts`).
MAX_STARTS = 100_000
#: Longest symbolic equilibrium solve, in seconds (`equilibria.symbolic_timeout`): one day.
MAX_SYMBOLIC_TIMEOUT = 86_400.0
#: Largest |low| and |high| of an equilibrium search box (`equilibria.bounds`).
MAX_BOUND = 1e100
#: Most repetitions of each timed work-precision run (`workprecision.repeat`, `--repeat`).
MAX_REPEAT = 1_000
#: Most tolerances one work-precision study may have.
MAX_TOLERANCES = 200
#: Methods a work-precision study may compare: every method name but the last, "auto".
_STUDY_METHODS = METHOD_NAMES[:-1]
#: Work axes of a work-precision plot (`workprecision.work`, `--work`; the first is the default).
WORK_AXIS_NAMES = ("stepping", "integrate", "nfev", "steps")


def read_equilibria(reader: SpecReader, coordinates: list[str]) -> dict:
    """`equilibria`: search box per coordinate, number of starts, seed, symbolic timeout."""
    node = reader.section("equilibria")
    if node is None:
        return {}
    allowed = ("bounds", "starts", "seed", "symbolic_timeout")
    if not reader.expect_map(node, "equilibria", allowed):
        return {}
    out: dict = {}
    items = node.items
    if "bounds" in items:
        out["bounds"] = _read_bounds(reader, items["bounds"], coordinates)
    reader.numbers(items, "equilibria", ("starts",), out, positive=True, integer=True)
    reader.numbers(items, "equilibria", ("seed",), out, integer=True)
    reader.numbers(items, "equilibria", ("symbolic_timeout",), out, positive=True)
    if out.get("seed", 0) < 0:
        reader.fail("equilibria.seed", "must be >= 0", items["seed"])
    reader.at_most(items, "equilibria.starts", out, "starts", MAX_STARTS)
    reader.at_most(items, "equilibria.symbolic_timeout", out, "symbolic_timeout",
                   MAX_SYMBOLIC_TIMEOUT)
    return out


def _read_bounds(reader: SpecReader, child: Node, coordinates: list[str]
                 ) -> dict[str, tuple[float, float]]:
    """`equilibria.bounds`: coordinate -> [low, high] with low < high."""
    bounds = {}
    if not reader.expect_map(child, "equilibria.bounds", tuple(coordinates)):
        return bounds
    for key, pair in child.items.items():
        path = f"equilibria.bounds.{key}"
        if key not in coordinates:
            continue
        if pair.kind != "seq" or len(pair.items) != 2:
            reader.fail(path, "must be [low, high]", pair)
            continue
        lo = reader.number(pair.items[0], path)
        hi = reader.number(pair.items[1], path)
        if lo is not None and hi is not None:
            if hi <= lo:
                reader.fail(path, "high must exceed low", pair)
            elif max(abs(lo), abs(hi)) > MAX_BOUND:
                reader.fail(path, f"is too wide (|low|, |high| at most {MAX_BOUND:g})", pair)
            bounds[key] = (lo, hi)
    return bounds


def read_reference(reader: SpecReader, coordinates: list[str], parameter_values: dict,
                   t: sp.Symbol) -> dict:
    """`reference`: closed-form q(t) (and optionally q_dot(t)) or values at a time."""
    node = reader.section("reference")
    if node is None:
        return {}
    if not reader.expect_map(node, "reference", ("q", "q_dot", "values", "t", "source")):
        return {}
    items = node.items
    out: dict = {}
    known = {**parameter_values, "t": t}
    if "q" in items and "values" in items:
        reader.fail("reference", "give either closed-form `q` or `values`, not both", node)
    for key, names in (("q", coordinates), ("q_dot", [c + VELOCITY_SUFFIX
                                                      for c in coordinates])):
        if key in items:
            exprs = _read_closed_form(reader, items[key], f"reference.{key}", names, known, t)
            if exprs is not None:
                out[key] = exprs
    if "values" in items:
        child = items["values"]
        if reader.expect_map(child, "reference.values", tuple(coordinates)):
            vals = {}
            for name, value in child.items.items():
                v = reader.number(value, f"reference.values.{name}")
                if v is not None and name in coordinates:
                    vals[name] = v
            out["values"] = vals
    if "t" in items:
        v = reader.number(items["t"], "reference.t")
        if v is not None:
            out["t"] = v
    if "source" in items:
        out["source"] = reader.string(items["source"], "reference.source") or ""
    return out


def _read_closed_form(reader: SpecReader, child: Node, path: str, names: list[str],
                      known: dict, t: sp.Symbol) -> dict[str, sp.Expr] | None:
    """A mapping of each of ``names`` to an expression of t and parameters only (None
    when ``child`` is not a mapping)."""
    if not reader.expect_map(child, path, tuple(names)):
        return None
    exprs = {}
    for name, value in child.items.items():
        if name not in names:
            continue
        expr = reader.expression(value, f"{path}.{name}", known)
        if expr is not None:
            if expr.free_symbols - {t}:
                reader.fail(f"{path}.{name}", "may use only t, parameters and constants",
                            value)
            else:
                exprs[name] = expr
    # Missing entries are reported only when nothing else is wrong: a refused entry
    # would otherwise be reported twice.
    if set(exprs) != set(names) and not reader.problems:
        missing = ", ".join(sorted(set(names) - set(exprs)))
        reader.fail(path, f"needs every coordinate (missing {missing})", child)
    return exprs


def read_workprecision(reader: SpecReader) -> dict:
    """`workprecision`: the default study of `cdyn workprecision` for this spec."""
    node = reader.section("workprecision")
    if node is None:
        return {}
    allowed = ("methods", "formulations", "tolerances", "t_end", "repeat", "components",
               "atol_ratio", "work")
    if not reader.expect_map(node, "workprecision", allowed):
        return {}
    items = node.items
    out: dict = {}
    for key, choices in (("methods", _STUDY_METHODS), ("formulations", FORMULATION_NAMES)):
        if key in items:
            values = _read_choices(reader, items[key], f"workprecision.{key}", choices,
                                   what=key[:-1])
            if values is not None:
                out[key] = values
    if "tolerances" in items:
        child = items["tolerances"]
        if child.kind == "scalar" and not child.is_null:
            problem = tolerance_list_problem(child.text)
            if problem:
                reader.fail("workprecision.tolerances", problem, child)
            else:
                out["tolerances"] = child.text
        elif child.kind == "seq" and child.items:
            vals = [reader.number(c, f"workprecision.tolerances[{i}]", positive=True)
                    for i, c in enumerate(child.items)]
            if all(v is not None for v in vals):
                out["tolerances"] = [c.text for c in child.items]
        else:  # a mapping, null or an empty list
            reader.fail("workprecision.tolerances", "must be START:STOP:COUNT, a comma list "
                        "or a list of positive numbers", child)
    reader.numbers(items, "workprecision", ("t_end", "atol_ratio"), out, positive=True)
    reader.numbers(items, "workprecision", ("repeat",), out, positive=True, integer=True)
    reader.at_most(items, "workprecision.repeat", out, "repeat", MAX_REPEAT)
    if "components" in items:
        v = reader.string(items["components"], "workprecision.components")
        if v not in ("q", "q_dot", "all"):
            reader.fail("workprecision.components", "must be q, q_dot or all",
                        items["components"])
        else:
            out["components"] = v
    if "work" in items and (v := reader.string(items["work"], "workprecision.work")):
        if v in WORK_AXIS_NAMES:
            out["work"] = v
        else:
            reader.fail("workprecision.work", f"must be {', '.join(WORK_AXIS_NAMES)}",
                        items["work"])
    return out


def _read_choices(reader: SpecReader, child: Node, path: str, choices: tuple[str, ...],
                  what: str) -> list[str] | None:
    """A list of names each among ``choices`` (refused ones left out); None if not a list."""
    if child.kind != "seq":
        reader.fail(path, "must be a list", child)
        return None
    values = []
    for i, c in enumerate(child.items):
        v = reader.string(c, f"{path}[{i}]")
        if v is not None and v not in choices:
            reader.fail(f"{path}[{i}]", unknown_key_message(v, choices, what=what), c)
        elif v is not None:
            values.append(v)
    return values


def tolerance_list_problem(text: str) -> str | None:
    """What is wrong with a work-precision tolerance list (``1e-4:1e-12:9`` or
    ``1e-6,1e-8``), or None. Checked before any array is made: a COUNT of 10**9 would
    allocate 8 GB."""
    text = str(text).strip()
    parts = text.split(":") if ":" in text else [p for p in text.split(",") if p.strip()]
    try:
        if ":" in text:
            if len(parts) != 3:
                raise ValueError
            values = [float(parts[0]), float(parts[1])]
            count = int(parts[2])
        else:
            values = [float(p) for p in parts]
            count = len(values)
    except ValueError:
        return f"cannot read '{clip(text)}' (use 1e-4:1e-12:9 or 1e-6,1e-8)"
    if not values or any(not (v > 0 and math.isfinite(v)) for v in values) or count < 1:
        return f"must be positive numbers, got '{clip(text)}'"
    if count > MAX_TOLERANCES:
        return f"at most {MAX_TOLERANCES} tolerances, got {count}"
    return None


def read_sweep(reader: SpecReader, coordinates: list[str], parameters: dict) -> dict:
    """`sweep`: the default sweep of `cdyn sweep` for this spec (:mod:`cdyn.engine.batch`).

    Returns ``{"grid": [Variable], "random": [Variable], "initial": [Variable],
    "samples": int, "seed": int, "task": str}`` with only the keys given."""
    node = reader.section("sweep")
    if node is None:
        return {}
    allowed = ("grid", "random", "initial", "samples", "seed", "task")
    if not reader.expect_map(node, "sweep", allowed):
        return {}
    items = node.items
    out: dict = {}
    for key in ("grid", "random", "initial"):
        if key in items and reader.expect_map(items[key], f"sweep.{key}", None):
            out[key] = _read_variables(reader, items[key], key, coordinates, parameters)
    reader.numbers(items, "sweep", ("samples",), out, positive=True, integer=True)
    reader.numbers(items, "sweep", ("seed",), out, integer=True)
    if out.get("seed", 0) < 0:
        reader.fail("sweep.seed", "must be >= 0", items["seed"])
    if "task" in items:
        v = reader.string(items["task"], "sweep.task")
        if v is not None and v not in TASK_KINDS:
            reader.fail("sweep.task", unknown_key_message(v, TASK_KINDS, what="task"),
                        items["task"])
        elif v is not None:
            out["task"] = v
    draws = [v.name for k in ("random", "initial") for v in out.get(k, ())
             if v.distribution is not None]
    if draws and "samples" not in out:
        reader.fail("sweep.samples", f"is required with random variables "
                    f"({', '.join(draws)})", node)
    if "samples" in out and not draws:
        reader.fail("sweep.samples", "there is no random variable to draw",
                    items["samples"])
    return out


def _read_variables(reader: SpecReader, child: Node, key: str, coordinates: list[str],
                    parameters: dict) -> list:
    """The swept variables of `sweep.grid`, `sweep.random` or `sweep.initial` (``key``):
    parameters for the first two, ``q.X`` / ``q_dot.X`` initial values for the third."""
    found = []
    for name, value in child.items.items():
        path = f"sweep.{key}.{name}"
        if key != "initial" and name not in parameters:
            hint = difflib.get_close_matches(name, list(parameters), n=1)
            reader.fail(path, f"no parameter named '{name}'" + (
                f"; did you mean '{hint[0]}'?" if hint else
                f"; parameters are: {', '.join(parameters) or 'none'}"), value)
            continue
        if value.kind == "seq":
            text = ",".join(c.text for c in value.items if c.kind == "scalar")
            if len(value.items) < 1 or any(c.kind != "scalar" for c in value.items):
                reader.fail(path, "must be a list of numbers", value)
                continue
        elif value.kind == "scalar" and not value.is_null:
            text = value.text
        else:
            reader.fail(path, f"must be text such as '0:1:5' or 'uniform(0, 1)', got "
                        f"{value.describe()}", value)
            continue
        try:
            var = variable(name, text, random={"grid": False, "random": True}.get(key),
                           initial=key == "initial")
        except ValueError as exc:
            reader.fail(path, str(exc), value)
            continue
        if key == "initial":
            coord = name.split(".", 1)[1]
            if name.startswith("q_dot.") and coord.endswith(VELOCITY_SUFFIX):
                coord = coord[: -len(VELOCITY_SUFFIX)]
            if coord not in coordinates:
                reader.fail(path, f"no coordinate '{coord}' (coordinates: "
                            f"{', '.join(coordinates)})", value)
                continue
        found.append(var)
    return found
