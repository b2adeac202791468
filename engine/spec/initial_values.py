"""New initial values put into a spec: a sweep's ``--initial`` and ``--verify``'s
perturbed starts share this one way of doing it.

Values go in as exact rationals of the doubles, so that ``float()`` of the spec's value
gives back the same double the caller meant (a decimal rendering would round it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import sympy as sp

from cdyn.engine.errors import UsageError
from cdyn.engine.spec.document import Spec


def with_initial(spec: Spec, values: Mapping[str, tuple[float, bool]], *,
                 project: bool = False) -> Spec:
    """``spec`` with initial values replaced, or offset from the spec's own.

    Parameters
    ----------
    values : mapping of str to (float, bool)
        ``"q.X"`` or ``"q_dot.X"`` (also ``"q_dot.X_dot"``) for a coordinate X, to
        (value, offset): offset True adds the value to the spec's ``initial`` value.
    project : bool
        The values are a state to be projected onto the constraints as given:
        ``initial.consistency`` becomes ``project`` and the spec's ``guess`` is dropped.

    Raises
    ------
    UsageError
        A name that is not ``q.X`` / ``q_dot.X`` of a coordinate, or an offset from a
        value the spec does not give (worded for ``--initial``, where names come from).
    """
    q, q_dot = dict(spec.initial.q), dict(spec.initial.q_dot)
    for name, (value, offset) in values.items():
        group, _, coord = name.partition(".")
        if group == "q_dot" and coord.endswith("_dot"):
            coord = coord[: -len("_dot")]
        if group not in ("q", "q_dot") or coord not in spec.coordinates:
            raise UsageError(f"--initial {name}: no coordinate '{coord}' (coordinates: "
                             f"{', '.join(spec.coordinates)})")
        target, key = (q, coord) if group == "q" else (q_dot, coord + "_dot")
        if offset and key not in target:
            raise UsageError(f"--initial {name}: the spec gives no initial.{group} value "
                             f"for {coord} to perturb; give an absolute value (without '+')")
        x = float(value) + (float(target[key]) if offset else 0.0)
        target[key] = sp.Rational(x)
    initial = dataclasses.replace(spec.initial, q=q, q_dot=q_dot)
    if project:
        initial = dataclasses.replace(initial, consistency="project", guess={})
    return dataclasses.replace(spec, initial=initial)
