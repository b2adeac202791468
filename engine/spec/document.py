"""The spec language, version 1: a composed YAML tree validated into a :class:`Spec`.

:func:`build_spec` reads the sections in order with one
:class:`~cdyn.engine.spec.reader.SpecReader`: the system (:mod:`.model_sections`,
:mod:`.mass_section`), how to run it (:mod:`.run_sections`) and its studies
(:mod:`.analysis_sections`). Every problem is collected (with its field and YAML line) and
reported together in one :class:`~cdyn.engine.errors.SpecError`. Expressions are parsed by
:mod:`cdyn.engine.spec.expressions`; nothing in a spec is executed.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from cdyn.engine.errors import Problem, SpecError
from cdyn.engine.spec.analysis_sections import (
    read_equilibria,
    read_reference,
    read_sweep,
    read_workprecision,
)
from cdyn.engine.spec.bodies_section import read_bodies
from cdyn.engine.spec.body_layout import BodyLayout
from cdyn.engine.spec.draw_section import DrawOptions, read_draw
from cdyn.engine.spec.events_section import EventSpec, read_events
from cdyn.engine.spec.families import expand_families
from cdyn.engine.spec.family_lazy import templated_spec
from cdyn.engine.spec.lagrangian_section import (
    ENERGY,
    JACOBI_INTEGRAL,
    EnergyVerdict,
    energy_verdict,
    read_dissipation,
    read_kinetic_energy,
    refuse_indefinite_dissipation,
    velocity_degree_parts,
)
from cdyn.engine.spec.mass_section import read_mass
from cdyn.engine.spec.model_sections import (
    InitialData,
    read_constraints,
    read_coordinates,
    read_definitions,
    read_forces,
    read_initial,
    read_invariants,
    read_misplaced_constraints,
    read_parameters,
    read_potential,
    refuse_unused_overrides,
)
from cdyn.engine.spec.options import OutputOptions, SimulateOptions
from cdyn.engine.spec.reader import (
    VELOCITY_SUFFIX,
    SpecReader,
    misplaced_key_message,
    unknown_key_message,
)
from cdyn.engine.spec.run_sections import read_output, read_simulate
from cdyn.engine.spec.unilateral_section import UnilateralSpec, read_unilateral
from cdyn.engine.spec.units_section import read_units
from cdyn.engine.spec.yaml_source import Node, parse_spec_text, read_spec_file

#: The spec format version this cdyn reads (the optional top-level `cdyn:` key).
SPEC_VERSION = 1
#: Every top-level section, in the order they are read.
TOP_LEVEL_KEYS = (
    "cdyn", "name", "description", "coordinates", "parameters", "definitions", "mass",
    "kinetic_energy", "dissipation", "forces", "potential", "constraints", "invariants",
    "initial", "simulate", "output", "equilibria", "reference", "workprecision", "sweep",
    "indices", "boundary", "draw", "units", "events", "bodies", "joints",
)
#: Longest spec name (it names output files).
MAX_NAME_LENGTH = 100


@dataclass(frozen=True)
class Spec:
    """A validated spec: names, sympy expressions and options.

    Attributes
    ----------
    q, q_dot : tuple of sympy.Symbol, length n
        Coordinates and their velocities (``x1`` and ``x1_dot``); all real.
    t : sympy.Symbol
    parameters : dict of str to sympy.Symbol
        Parameters stay symbolic in the model; ``parameter_values`` holds their values.
    parameter_values : dict of str to sympy.Expr
        Exact values, ``--set`` overrides applied.
    definitions : dict of str to sympy.Expr
        Named expressions, as substituted into the fields that use them.
    mass : sympy.Matrix, shape (n, n), or None
        None when the spec gives `kinetic_energy` (the model derives M from T).
    mass_kind : str
        "identity", "diagonal" or "full", as written, or "kinetic_energy".
    kinetic_energy : sympy.Expr or None
        T(q, q_dot, t), at most quadratic in the velocities (instead of `mass`).
    dissipation : sympy.Expr or None
        Rayleigh function D(q, q_dot, t); the model adds -dD/dq_dot to the forces.
    forces : sympy.Matrix, shape (n, 1)
        Impressed forces as written (without the potential's contribution).
    potential : sympy.Expr or None
    holonomic, nonholonomic : tuple of sympy.Expr
        phi(q, t) and psi(q, q_dot, t).
    invariants : dict of str to sympy.Expr
        Including, when :attr:`energy_verdict` finds it conserved, ``energy`` (kinetic
        plus potential) for `mass` and a potential, and ``energy`` or ``jacobi_integral``
        with `kinetic_energy`.
    energy_verdict : EnergyVerdict or None
        Whether an energy is conserved and why (None for a `mass` spec without potential).
    initial : InitialData
    simulate, output : SimulateOptions, OutputOptions
    equilibria, reference, workprecision, sweep : dict
        The studies' sections, only the keys given (:mod:`.analysis_sections`).
    lines : dict of str to int
        YAML line of each field, for messages raised after validation.
    warnings : tuple of str
        Complete warning lines, for the commands to print.
    """

    source: str
    text: str
    name: str
    description: str
    coordinates: tuple[str, ...]
    q: tuple[sp.Symbol, ...]
    q_dot: tuple[sp.Symbol, ...]
    t: sp.Symbol
    parameters: dict[str, sp.Symbol]
    parameter_values: dict[str, sp.Expr]
    definitions: dict[str, sp.Expr]
    mass: sp.Matrix | None
    mass_kind: str
    forces: sp.Matrix
    potential: sp.Expr | None
    holonomic: tuple[sp.Expr, ...]
    nonholonomic: tuple[sp.Expr, ...]
    invariants: dict[str, sp.Expr]
    initial: InitialData
    simulate: SimulateOptions
    output: OutputOptions
    equilibria: dict
    lines: dict[str, int]
    reference: dict = field(default_factory=dict)
    workprecision: dict = field(default_factory=dict)
    sweep: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    kinetic_energy: sp.Expr | None = None
    dissipation: sp.Expr | None = None
    energy_verdict: EnergyVerdict | None = None
    #: True when the spec gives neither `mass` nor `kinetic_energy`: M is the default
    #: identity (every force is then an acceleration), which the summaries say.
    mass_defaulted: bool = False
    #: How `cdyn animate` draws the mechanism (:mod:`.draw_section`); None without one.
    draw: DrawOptions | None = None
    #: Unit text of ``t``, coordinates and parameters (:mod:`.units_section`); empty
    #: without a `units` section.
    units: dict[str, str] = field(default_factory=dict)
    #: Parameters whose values the indexed families wrote into the entries (the ``N`` of
    #: ``indices: {i: 1..N}``, range ends and subscripts), in `parameters` order: another
    #: value is another number of coordinates or constraints, so another model.
    index_parameters: tuple[str, ...] = ()
    #: The field each row of `holonomic` and `nonholonomic` was written as, the names
    #: problems use: ``constraints.holonomic[2]``, or an expanded family entry's
    #: ``constraints.holonomic[i=3]`` (:meth:`constraint_names`).
    holonomic_names: tuple[str, ...] = ()
    nonholonomic_names: tuple[str, ...] = ()
    #: The `events` section (:mod:`.events_section`); empty without one.
    events: tuple[EventSpec, ...] = ()
    #: The rigid bodies of the `bodies` section (:mod:`.bodies_section`): where each
    #: body's coordinates are; empty without one.
    bodies: tuple[BodyLayout, ...] = ()
    #: The rows of `constraints.unilateral` (:mod:`.unilateral_section`); empty without.
    unilateral: tuple[UnilateralSpec, ...] = ()

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def parameter_floats(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.parameter_values.items()}

    def constraint_names(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The names of the h holonomic and u nonholonomic rows (positional names
        ``constraints.holonomic[k]`` where the spec's are not recorded)."""
        h, u = len(self.holonomic), len(self.nonholonomic)
        return (self.holonomic_names if len(self.holonomic_names) == h else
                tuple(f"constraints.holonomic[{k}]" for k in range(h)),
                self.nonholonomic_names if len(self.nonholonomic_names) == u else
                tuple(f"constraints.nonholonomic[{k}]" for k in range(u)))

    def parameter_substitution(self) -> dict[sp.Symbol, sp.Expr]:
        """Map each parameter symbol to its (exact) value."""
        return {self.parameters[k]: v for k, v in self.parameter_values.items()}

    def problem(self, field_name: str, message: str) -> SpecError:
        """A SpecError about one field, located at the field's YAML line when known."""
        line = self.lines.get(field_name)
        if line is None:
            head = field_name.split("[")[0].split(".")[0]
            line = self.lines.get(head)
        return SpecError(self.source, [Problem(field_name, message, line)])


def load_spec(path: str | Path, overrides: dict[str, str] | None = None) -> Spec:
    """Read, validate and parse a spec file.

    Parameters
    ----------
    path : str or Path
    overrides : dict of str to str, optional
        ``--set NAME=VALUE`` parameter overrides (values are expressions).

    Raises
    ------
    SpecError
        Listing every problem found.
    """
    path = Path(path)
    text, root = read_spec_file(path)
    return build_spec(root, text, str(path), path.stem, overrides)


def load_spec_text(text: str, source: str = "<spec>", overrides: dict[str, str] | None = None,
                   default_name: str = "spec") -> Spec:
    """Like :func:`load_spec` for YAML text (used by tests and batch tools)."""
    text, root = parse_spec_text(text, source)
    return build_spec(root, text, source, default_name, overrides)


def build_spec(root: Node, text: str, source: str, default_name: str,
               overrides: dict[str, str] | None = None, templated: bool = True) -> Spec:
    """Validate a composed YAML tree into a :class:`Spec`.

    Parameters
    ----------
    root : Node
        The composed tree of ``text``.
    text : str
        The spec's YAML text (kept in the Spec, and so in results).
    source : str
        File name that messages are located in.
    default_name : str
        The spec's name when it gives no `name` (the file's stem).
    overrides : dict of str to str, optional
        ``--set NAME=VALUE`` parameter overrides.
    templated : bool, optional
        Whether a large templated family is read without writing it out
        (:mod:`.family_lazy`; the same Spec, its expanded fields read on first use).
        False: the ordinary read, expanding every family.

    Raises
    ------
    SpecError
        Listing every problem found, in line order.
    """
    if templated and root.kind == "map" and "indices" in root.items:
        spec = templated_spec(root, text, source, default_name, dict(overrides or {}),
                              build_spec)
        if spec is not None:
            return spec
    if root.kind != "map":
        raise SpecError(source, [Problem(
            "spec", f"must be a mapping of sections, got {root.describe()}", root.line)])
    reader = SpecReader(root, source)
    overrides = dict(overrides or {})
    for key, node in root.items.items():
        reader.lines[key] = root.key_lines.get(key, node.line)
        if key not in TOP_LEVEL_KEYS:
            reader.fail(key, misplaced_key_message(key)
                        or unknown_key_message(key, TOP_LEVEL_KEYS), node)
    # Indexed families become ordinary entries before any section is read. When their
    # `indices` or a declaration is refused, every section that names coordinates or
    # parameters waits for it; the sections that name none are still checked.
    try:
        expand_families(reader, overrides)
    except SpecError:
        _read_version(reader)
        _read_name(reader, default_name)
        if (node := reader.section("description")) is not None:
            reader.string(node, "description")
        read_workprecision(reader)
        read_output(reader, read_simulate(reader))
        reader.raise_problems()
        raise

    _read_version(reader)
    name = _read_name(reader, default_name)
    description = ""
    if (node := reader.section("description")) is not None:
        description = reader.string(node, "description") or ""

    # The system: every name an expression may use is declared before it is used.
    t = sp.Symbol("t", real=True)
    with_bodies = reader.section("bodies") is not None
    # A spec of rigid bodies alone has no coordinates of its own (the bodies add theirs).
    coordinates = [] if with_bodies and reader.section("coordinates") is None else \
        read_coordinates(reader)
    q = tuple(sp.Symbol(c, real=True) for c in coordinates)
    q_dot = tuple(sp.Symbol(c + VELOCITY_SUFFIX, real=True) for c in coordinates)
    parameters, parameter_values = read_parameters(reader, overrides)
    names: dict[str, sp.Basic] = {**dict(zip(coordinates, q, strict=True)),
                                   **{v.name: v for v in q_dot}, **parameters, "t": t}
    bodies = read_bodies(reader, names, coordinates, parameter_values, t)
    if with_bodies:
        coordinates = coordinates + bodies.coordinates
        q = tuple(names[c] for c in coordinates)
        q_dot = tuple(names[c + VELOCITY_SUFFIX] for c in coordinates)
    definitions = read_definitions(reader, names)
    names.update(definitions)
    velocities = set(q_dot)
    substitution = {parameters[k]: v for k, v in parameter_values.items()}
    # With bodies, the spec's own T may leave velocities to the bodies' T: the total is
    # checked (read_body_kinetic_energy).
    kinetic_energy = read_kinetic_energy(reader, names, () if with_bodies else q_dot)
    if with_bodies:
        kinetic_energy, mass, mass_kind = _body_kinetic_energy(
            reader, kinetic_energy, bodies.kinetic_energy, q_dot, bodies.refused)
    elif reader.section("kinetic_energy") is not None and reader.section("mass") is None:
        mass, mass_kind = None, "kinetic_energy"
    else:
        mass, mass_kind = read_mass(reader, names, velocities, len(coordinates),
                                    substitution)
    dissipation = read_dissipation(reader, names, q_dot)
    forces = read_forces(reader, names, coordinates)
    potential = read_potential(reader, names, velocities)
    holonomic, nonholonomic, holonomic_names, nonholonomic_names = read_constraints(
        reader, names, velocities)
    holonomic, holonomic_names = holonomic + bodies.holonomic, \
        holonomic_names + bodies.holonomic_names
    read_misplaced_constraints(reader, names)
    invariants = read_invariants(reader, names)
    verdict = None
    if kinetic_energy is not None:
        verdict = energy_verdict(velocity_degree_parts(kinetic_energy, q_dot), potential,
                                 forces, dissipation, holonomic, nonholonomic, q_dot, t,
                                 substitution)
        _add_conserved_invariant(reader, invariants, verdict)
    elif potential is not None:
        if mass is not None:
            T2 = kinetic_energy_of(mass, q_dot)
            verdict = energy_verdict((T2, sp.Integer(0), sp.Integer(0)), potential, forces,
                                     dissipation, holonomic, nonholonomic, q_dot, t,
                                     substitution)
            # Only a conserved energy is an invariant (as with `kinetic_energy`): a damped
            # or driven one is the run's energy balance, and `check` says so.
            if verdict.conserved:
                _add_energy_invariant(reader, invariants, T2, potential)
    initial = read_initial(reader, coordinates, parameter_values)
    if with_bodies:  # the bodies' initial data, where `initial` gives none
        initial = dataclasses.replace(
            initial, q={**bodies.q0, **initial.q}, q_dot={**bodies.q_dot0, **initial.q_dot})

    # How to run it, and its studies.
    simulate = read_simulate(reader, tuple(coordinates))
    refuse_indefinite_dissipation(reader, dissipation, q, q_dot, t, substitution, {
        t: sp.Float(simulate.t_start), **{s: initial.q[s.name] for s in q
                                          if s.name in initial.q},
        **{s: initial.q_dot[s.name] for s in q_dot if s.name in initial.q_dot}})
    output = read_output(reader, simulate)
    equilibria = read_equilibria(reader, coordinates)
    reference = read_reference(reader, coordinates, parameter_values, t)
    workprecision = read_workprecision(reader)
    sweep = read_sweep(reader, coordinates, parameters)
    draw = read_draw(reader, coordinates, parameters)
    units = read_units(reader, coordinates, parameters, VELOCITY_SUFFIX)
    events = read_events(reader, names, q, q_dot, t)
    constraints = reader.section("constraints")
    unilateral = read_unilateral(
        reader, constraints.items.get("unilateral") if constraints is not None and
        constraints.kind == "map" else None, names, q, q_dot, substitution)
    if any(float(row.restitution.subs(substitution)) < 1 for row in unilateral):
        # impacts with e < 1 dissipate: the energy is no invariant (the balance B keeps
        # its honest measure, with the losses as jumps of W); a declared one stays
        for key in (ENERGY, JACOBI_INTEGRAL):
            if key in invariants and key not in reader.declared:
                del invariants[key]
    refuse_unused_overrides(reader, overrides)
    reader.warn_unused()

    reader.raise_problems()
    return Spec(
        source=source, text=text, name=name, description=description,
        coordinates=tuple(coordinates), q=q, q_dot=q_dot, t=t,
        parameters=parameters, parameter_values=parameter_values, definitions=definitions,
        mass=mass, mass_kind=mass_kind, forces=forces, potential=potential,
        holonomic=tuple(holonomic), nonholonomic=tuple(nonholonomic),
        invariants=invariants, initial=initial, simulate=simulate, output=output,
        equilibria=equilibria, lines=dict(reader.lines), warnings=tuple(reader.warnings),
        reference=reference, workprecision=workprecision, sweep=sweep,
        kinetic_energy=kinetic_energy, dissipation=dissipation, energy_verdict=verdict,
        mass_defaulted=kinetic_energy is None and reader.section("mass") is None,
        draw=draw, units=units,
        index_parameters=tuple(k for k in parameters if k in reader.index_parameters),
        holonomic_names=tuple(holonomic_names), nonholonomic_names=tuple(nonholonomic_names),
        events=events, bodies=bodies.layouts, unilateral=unilateral,
    )


def _body_kinetic_energy(reader: SpecReader, own: sp.Expr | None, of_bodies: sp.Expr,
                         q_dot: tuple[sp.Symbol, ...], refused: bool):
    """(T, mass, mass_kind) of a spec with bodies: the spec's own `kinetic_energy` (if
    any) plus the bodies'; every velocity must be in T's quadratic part (not checked
    when a body was refused: its T is missing for a reason already reported)."""
    if reader.section("mass") is not None:
        reader.fail("mass", "is given together with `bodies`: the bodies' kinetic energy "
                    "gives M; write the other coordinates' part as `kinetic_energy`",
                    reader.section("mass"))
    T = of_bodies + (own if own is not None else 0)
    parts = velocity_degree_parts(T, q_dot)
    if refused:
        pass
    elif parts is None:
        reader.fail("kinetic_energy", "with the bodies' kinetic energy must be at most "
                    "quadratic in the velocities")
    else:
        missing = [v.name for v in q_dot if not parts[0].has(v)]
        if missing:
            reader.fail("kinetic_energy", f"has no quadratic term in {', '.join(missing)} "
                        "(nor have the bodies' kinetic energies): M would be singular")
    return T, None, "kinetic_energy"


def _add_conserved_invariant(reader: SpecReader, invariants: dict[str, sp.Expr],
                             verdict: EnergyVerdict) -> None:
    """Add the conserved ``energy`` or ``jacobi_integral`` of a `kinetic_energy` spec to
    ``invariants`` (a warning instead when the spec declares the name itself)."""
    if not verdict.conserved:
        return
    if verdict.name in reader.declared:
        reader.warnings.append(
            f"{reader.source}: the name '{verdict.name}' is declared as a "
            f"{reader.declared[verdict.name]}; the conserved "
            f"{'Jacobi integral' if verdict.name == JACOBI_INTEGRAL else 'energy'} "
            "is not added as an invariant")
    else:
        invariants[verdict.name] = verdict.expression


def _add_energy_invariant(reader: SpecReader, invariants: dict[str, sp.Expr],
                          kinetic: sp.Expr, potential: sp.Expr) -> None:
    """Add the conserved ``energy`` = T + V to ``invariants``, T = q_dot^T M q_dot / 2 (a
    warning instead when the spec declares the name itself)."""
    if ENERGY in reader.declared:
        reader.warnings.append(f"{reader.source}: the name '{ENERGY}' is declared as a "
                               f"{reader.declared[ENERGY]}; the energy invariant is not added")
    else:
        invariants[ENERGY] = kinetic + potential


def kinetic_energy_of(mass: sp.Matrix, q_dot: tuple[sp.Symbol, ...]) -> sp.Expr:
    """q_dot^T M q_dot / 2, expanded, from the nonzero entries of M only.

    Parameters
    ----------
    mass : sympy.Matrix, shape (n, n)
    q_dot : tuple of sympy.Symbol, length n

    Notes
    -----
    The same expression as ``expand((qd.T * M * qd)[0, 0] / 2)``, without its n^2 products:
    a chain of 5,000 masses with a potential spent 14 s here on the identity's zeros.
    """
    half = sp.Rational(1, 2)
    terms = []
    for (i, j), value in mass.todok().items():
        term = half * value * q_dot[i] * q_dot[j]
        # expand is linear, so term by term gives the same Add; a product of numbers and
        # symbols (the identity's 1, a mass m1) is already expanded, and sympy's expand
        # costs milliseconds even there.
        terms.append(term if value.is_Number or value.is_Symbol else sp.expand(term))
    return sp.Add(*terms)


def _read_version(reader: SpecReader) -> None:
    """`cdyn`: the spec format version, if given, must be :data:`SPEC_VERSION`."""
    node = reader.section("cdyn")
    if node is None:
        return
    value = reader.number(node, "cdyn", integer=True)
    if value is not None and value != SPEC_VERSION:
        reader.fail("cdyn", f"unsupported spec format version {value} (this cdyn reads "
                    f"version {SPEC_VERSION})", node)


def _read_name(reader: SpecReader, default_name: str) -> str:
    """`name`: a file-name-safe word (it names output files); ``default_name`` if absent."""
    node = reader.section("name")
    if node is None:
        return default_name
    value = reader.string(node, "name")
    if value is None:
        return default_name
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", value) or len(value) > MAX_NAME_LENGTH:
        reader.fail("name", "must be a file-name-safe word (letters, digits, _ . -)", node)
    return value
