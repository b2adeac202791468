"""The sections of a spec that say how to run it: ``simulate`` and ``output``.

Each reader takes the :class:`~cdyn.engine.spec.reader.SpecReader`, records its problems
there and returns the options (:mod:`cdyn.engine.spec.options`) it could read.
"""

from __future__ import annotations

from cdyn.engine.contract.run_options import request_options
from cdyn.engine.spec.options import (
    DEFAULT_SAMPLES,
    OUTPUT_EXTRAS,
    OutputOptions,
    SimulateOptions,
)
from cdyn.engine.spec.reader import SpecReader, clip, unknown_key_message

#: Most output samples one run may ask for (by `output.samples` or `output.every`): more
#: would not fit in memory, and asking for them was a hang or a MemoryError.
MAX_SAMPLES = 10_000_000
#: Largest `simulate.max_steps`: a larger bound asks for a run that would never finish.
MAX_STEPS_LIMIT = 10**12


#: The key of `simulate.atol`'s mapping for the coordinates it does not name.
ATOL_DEFAULT_KEY = "default"
#: Coordinates an unknown name's message lists (a family may have thousands).
ATOL_NAMES_SHOWN = 8


def read_simulate(reader: SpecReader, coordinates: tuple[str, ...] | None = None
                  ) -> SimulateOptions:
    """`simulate`: time span, method, tolerances, formulation, limits and backend.
    ``coordinates``: the names `simulate.atol` may give a tolerance each (None: the
    names are not known yet, none is checked)."""
    node = reader.section("simulate")
    if node is None:
        return SimulateOptions()
    allowed = ("t_start", "t_end", "method", "rtol", "atol", "formulation", "baumgarte",
               "max_steps", "max_wall_time", "backend", "sensitivities",
               "sensitivity_error_control")
    if not reader.expect_map(node, "simulate", allowed):
        return SimulateOptions()
    values: dict = {}
    items = node.items
    if "atol" in items and items["atol"].kind == "map":
        values["atol_coordinates"] = _read_atol_map(reader, items["atol"], coordinates,
                                                    values)
        items = {k: v for k, v in items.items() if k != "atol"}
    # The keys a run option replaces take their ranges and choices from its record
    # (cdyn.engine.contract.run_options), the others are the section's own.
    records = [o for o in request_options() if o.spec_key.startswith("simulate.")]
    numbers = [o for o in records if o.kind is float]
    reader.numbers(items, "simulate", ("t_start", *(o.spec_field for o in numbers
                                                    if not o.positive)), values)
    reader.numbers(items, "simulate", (*(o.spec_field for o in numbers if o.positive),
                                       "max_wall_time"), values, positive=True)
    reader.numbers(items, "simulate", ("max_steps",), values, positive=True, integer=True)
    reader.at_most(items, "simulate.max_steps", values, "max_steps", MAX_STEPS_LIMIT)
    for key, choices in ((o.spec_field, o.choices) for o in records if o.choices):
        if key in items:
            v = reader.string(items[key], f"simulate.{key}")
            if v is not None and v not in choices:
                reader.fail(f"simulate.{key}", unknown_key_message(v, choices, what=key),
                            items[key])
            elif v is not None:
                values[key] = v
    if "baumgarte" in items:
        child = items["baumgarte"]
        if reader.expect_map(child, "simulate.baumgarte", ("alpha", "beta")):
            for key in ("alpha", "beta"):
                if key in child.items:
                    v = reader.number(child.items[key], f"simulate.baumgarte.{key}")
                    if v is not None:
                        if v < 0:
                            reader.fail(f"simulate.baumgarte.{key}", "must be >= 0",
                                        child.items[key])
                        values[f"baumgarte_{key}"] = v
    if "sensitivities" in items:
        values["sensitivities"] = _read_sensitivities(reader, items["sensitivities"])
    if "sensitivity_error_control" in items:
        child = items["sensitivity_error_control"]
        if child.kind == "scalar" and child.tag == "bool":
            values["sensitivity_error_control"] = child.text.lower() in ("true", "yes", "on")
        else:
            reader.fail("simulate.sensitivity_error_control",
                        f"must be true or false, got {child.describe()}", child)
    options = SimulateOptions(**values)
    if options.t_end <= options.t_start:
        reader.fail("simulate.t_end", f"must be greater than t_start ({options.t_start:g}), "
                    f"got {options.t_end:g}", items.get("t_end", node))
    return options


def _read_sensitivities(reader: SpecReader, child) -> tuple[str, ...]:
    """`simulate.sensitivities`: a list of names (parameters, ``q0.X``, ``q_dot0.X``;
    which of them the spec has is checked with the model, cdyn.engine.run.sensitivity)."""
    if child.kind != "seq" or not child.items:
        reader.fail("simulate.sensitivities", "must be a non-empty list of parameter or "
                    "initial-value names (c, q0.x, q_dot0.x)", child)
        return ()
    names = []
    for i, c in enumerate(child.items):
        v = reader.string(c, f"simulate.sensitivities[{i}]")
        if v is not None and v in names:
            reader.fail(f"simulate.sensitivities[{i}]", f"'{v}' is named twice", c)
        elif v is not None:
            names.append(v)
    return tuple(names)


def _read_atol_map(reader: SpecReader, node, coordinates: tuple[str, ...] | None,
                   values: dict) -> tuple[tuple[str, float], ...]:
    """`simulate.atol` as a mapping: ``default`` (the others' atol, into values["atol"])
    and one positive number per coordinate named."""
    reader.expect_map(node, "simulate.atol", None)
    named: list[tuple[str, float]] = []
    for key, child in node.items.items():
        v = reader.number(child, f"simulate.atol.{key}", positive=True)
        if v is None:
            continue
        if key == ATOL_DEFAULT_KEY:
            values["atol"] = v
        elif coordinates is not None and key not in coordinates:
            shown = coordinates[:ATOL_NAMES_SHOWN] + (("...",) if len(coordinates)
                                                     > ATOL_NAMES_SHOWN else ())
            reader.fail(f"simulate.atol.{key}", f"'{clip(key)}' is not a coordinate "
                        f"({ATOL_DEFAULT_KEY} or one of: {', '.join(shown)})", child)
        else:
            named.append((key, v))
    return tuple(named)


def read_output(reader: SpecReader, simulate: SimulateOptions) -> OutputOptions:
    """`output`: one of samples, every or times (within the simulated span), and extra
    datasets to include."""
    node = reader.section("output")
    if node is None:
        return OutputOptions()
    if not reader.expect_map(node, "output", ("samples", "every", "times", "include")):
        return OutputOptions()
    items = node.items
    chosen = [k for k in ("samples", "every", "times") if k in items]
    if len(chosen) > 1:
        reader.fail("output", f"give only one of samples, every, times (got {', '.join(chosen)})",
                    node)
    samples: int | None = DEFAULT_SAMPLES if not chosen else None
    every = None
    times = None
    if "samples" in items:
        v = reader.number(items["samples"], "output.samples", positive=True, integer=True)
        if v is not None and v < 2:
            reader.fail("output.samples", "must be at least 2", items["samples"])
        samples = int(v) if v is not None else None
    if samples is not None and samples > MAX_SAMPLES:
        reader.fail("output.samples", f"must be at most {MAX_SAMPLES}", items["samples"])
    if "every" in items:
        every = reader.number(items["every"], "output.every", positive=True)
        span = simulate.t_end - simulate.t_start
        if every is not None and span > 0 and span / every > MAX_SAMPLES:
            reader.fail("output.every", f"gives too many samples ({span / every:.3g}; at most "
                        f"{MAX_SAMPLES})", items["every"])
    if "times" in items:
        times = _read_times(reader, items["times"], simulate)
    include = _read_include(reader, items["include"]) if "include" in items else ()
    return OutputOptions(samples=samples, every=every, times=times, include=include)


def _read_times(reader: SpecReader, child, simulate: SimulateOptions
                ) -> tuple[float, ...] | None:
    """`output.times`: strictly increasing times within [t_start, t_end]."""
    if child.kind != "seq" or not child.items:
        reader.fail("output.times", "must be a non-empty list of times", child)
        return None
    vals = [reader.number(c, f"output.times[{i}]") for i, c in enumerate(child.items)]
    if not all(v is not None for v in vals):
        return None
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        reader.fail("output.times", "must be strictly increasing", child)
    elif vals[0] < simulate.t_start or vals[-1] > simulate.t_end:
        reader.fail("output.times", "must lie within [t_start, t_end]", child)
    return tuple(vals)


def _read_include(reader: SpecReader, child) -> tuple[str, ...]:
    """`output.include`: names of extra datasets (:data:`OUTPUT_EXTRAS`)."""
    if child.kind != "seq":
        reader.fail("output.include", "must be a list", child)
        return ()
    names = []
    for i, c in enumerate(child.items):
        v = reader.string(c, f"output.include[{i}]")
        if v is not None and v not in OUTPUT_EXTRAS:
            reader.fail(f"output.include[{i}]",
                        unknown_key_message(v, OUTPUT_EXTRAS, what="dataset"), c)
        elif v is not None:
            names.append(v)
    return tuple(names)
