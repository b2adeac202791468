"""The spec layer: a YAML spec file read, checked and turned into a validated ``Spec``.

It owns the spec language: strict YAML reading with lines, safe expression parsing (no
``eval``), every section's rules and messages, the run and output options and the sweep
syntax. It may import only :mod:`cdyn.engine.errors` and sympy, PyYAML and numpy, never a
layer above it (model, numeric, run, batch, ...), also not inside functions. ``options`` and
``sweep_syntax`` import no sympy: a warm run reads them without loading sympy.

Modules
-------
document
    ``Spec`` and the loaders ``load_spec``, ``load_spec_text``, ``build_spec``.
reader
    ``SpecReader``: reads YAML nodes and collects every problem with its line.
model_sections
    coordinates, parameters, definitions, forces, potential, constraints, invariants
    and ``initial`` (``InitialData``).
unilateral_section
    ``constraints.unilateral``: gaps g(q, t) >= 0 with restitution and name.
mass_section
    ``mass``: identity, diagonal or full; symmetric and positive definite when constant.
run_sections
    ``simulate`` and ``output``.
analysis_sections
    ``equilibria``, ``reference``, ``workprecision`` and ``sweep``.
options
    ``SimulateOptions``, ``OutputOptions`` and the accepted method/formulation names.
sweep_syntax
    grid axes, distributions and swept variables of ``sweep:`` and ``cdyn sweep``.
expressions
    spec text to sympy, through a whitelist of AST nodes.
yaml_source
    strict YAML composition into ``Node`` objects that keep lines.
bodies_section
    ``bodies`` and ``joints``: rigid bodies with unit quaternions expanded into
    coordinates, the unit-norm rows, their kinetic energy and named body quantities.
rigid_body
    the quaternion kinematics (R(p), E(p), G(p), conversions to a quaternion and p_dot).
body_layout
    ``BodyLayout``: where a body's coordinates are (no sympy: the run layer reads it).
body_drawing
    a body's ``draw`` key (box, disk, sphere, at, axes) for `cdyn animate`.
body_scene
    the bodies of a stored spec text as `cdyn animate` places them (origins, drawings).
"""
