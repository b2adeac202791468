"""A body's ``draw`` key: what `cdyn animate` draws of a rigid body (declarative only).

.. code-block:: yaml

    bodies:
      top:
        draw: {disk: {radius: 0.25, thickness: 0.04}}    # a cylinder along body z
      crate:
        draw: {box: [a, b, c], at: [0, 0, 0], axes: 1.5}  # side lengths along body x, y, z

At most one of ``box`` (three side lengths along the body axes x, y, z), ``disk``
(``radius`` and ``thickness``, a cylinder whose axis is the body z axis) and ``sphere``
(its radius; drawn as its three great circles in the body planes) may be given, or
none (the axes triad alone); ``at`` is the shape's centre in the body frame (default:
the body's `centre_of_mass`); ``axes`` the length of the drawn axes triad (default: from
the shape's size, else from the body's radius of gyration). Every entry is an expression
of parameters, evaluated at the run's values; a size must be positive (a disk's
thickness may be 0). Reading a body with a ``draw`` key changes nothing of its model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cdyn.engine.spec.reader import SpecReader
from cdyn.engine.spec.yaml_source import Node

#: The keys of a body's `draw`, and of its `disk`.
DRAW_KEYS = ("box", "disk", "sphere", "at", "axes")
DISK_KEYS = ("radius", "thickness")
SHAPES = ("box", "disk", "sphere")


@dataclass(frozen=True)
class BodyDrawing:
    """How one body is drawn (every length in the body frame, at the run's values).

    Attributes
    ----------
    shape : str or None
        ``"box"``, ``"disk"``, ``"sphere"`` or None (the axes triad alone).
    size : tuple of float
        The box's side lengths (a, b, c) along body x, y, z, or the disk's
        (radius, thickness), or the sphere's (radius,); empty without a shape.
    at : tuple of 3 float
        The shape's centre in the body frame; None: the body's centre of mass.
    axes : float or None
        The triad's length; None: derived from the shape or the inertia.
    """

    shape: str | None = None
    size: tuple[float, ...] = ()
    at: tuple[float, float, float] | None = None
    axes: float | None = None

    def half_extent(self) -> float | None:
        """Largest distance of the shape's surface from its centre along a body axis
        (None without a shape)."""
        if self.shape == "box":
            return max(self.size) / 2
        if self.shape == "disk":
            return max(self.size[0], self.size[1] / 2)
        if self.shape == "sphere":
            return self.size[0]
        return None


def read_body_drawing(reader: SpecReader, node: Node, path: str, constants: dict,
                      substitution: dict) -> BodyDrawing | None:
    """`bodies.<b>.draw` (problems recorded in ``reader``, None then).

    Parameters
    ----------
    node : Node
        The `draw` key's value.
    path : str
        Its field, ``bodies.<b>.draw``.
    constants : dict of str to sympy.Symbol
        The parameters an entry may use.
    substitution : dict of sympy.Symbol to sympy.Expr
        Their values.
    """
    if not reader.expect_map(node, path, DRAW_KEYS):
        return None
    items = node.items
    given = [k for k in SHAPES if k in items]
    if len(given) > 1:
        reader.fail(path, f"gives {' and '.join(given)}: give one shape", node)
        return None
    before = len(reader.problems)
    shape, size = (given[0] if given else None), ()
    if shape == "box":
        size = _triple(reader, items["box"], f"{path}.box", "side lengths [a, b, c] (along "
                       "body x, y, z)", lambda x, at: _length(reader, x, at, constants,
                                                             substitution))
        if size is None:
            return None
    elif shape == "disk":
        disk = items["disk"]
        if not reader.expect_map(disk, f"{path}.disk", DISK_KEYS):
            return None
        missing = [k for k in DISK_KEYS if k not in disk.items]
        if missing:
            reader.fail(f"{path}.disk", f"needs {' and '.join(missing)} (a cylinder along "
                        "body z: {radius: r, thickness: h})", disk)
            return None
        size = (_length(reader, disk.items["radius"], f"{path}.disk.radius", constants,
                        substitution),
                _length(reader, disk.items["thickness"], f"{path}.disk.thickness",
                        constants, substitution, zero=True))
    elif shape == "sphere":
        size = (_length(reader, items["sphere"], f"{path}.sphere", constants, substitution),)
    at = None
    if "at" in items:
        at = _triple(reader, items["at"], f"{path}.at", "expressions (the shape's centre "
                     "in the body frame)", lambda x, where: _value(reader, x, where, constants,
                                                                    substitution))
        if at is None:
            return None
    axes = _length(reader, items["axes"], f"{path}.axes", constants, substitution) \
        if "axes" in items else None
    if len(reader.problems) > before:
        return None
    return BodyDrawing(shape, size, at, axes)


def _value(reader: SpecReader, node: Node, field_name: str, constants: dict,
           substitution: dict) -> float | None:
    """An expression of parameters at their values, or None after recording why not."""
    expr = reader.expression(node, field_name, constants)
    if expr is None:
        return None
    try:
        value = float(expr.subs(substitution))
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value):
        reader.fail(field_name, f"'{node.text}' has no finite value at the parameters' "
                    "values", node)
        return None
    return value


def _triple(reader, node, path: str, what: str, read_entry):
    """The three entries of a list ``node`` read by ``read_entry(entry, its path)``, or
    None after one problem at ``path`` ("must be a list of 3 WHAT")."""
    if node.kind != "seq" or len(node.items) != 3:
        reader.fail(path, f"must be a list of 3 {what}, got {node.describe()}", node)
        return None
    return tuple(read_entry(x, f"{path}[{i}]") for i, x in enumerate(node.items))


def _length(reader: SpecReader, node: Node, field_name: str, constants: dict,
            substitution: dict, zero: bool = False) -> float | None:
    """A positive length (or >= 0 with ``zero``), or None after recording why not."""
    value = _value(reader, node, field_name, constants, substitution)
    if value is None:
        return None
    if value < 0 or (value == 0 and not zero):
        want = "at least 0" if zero else "positive"
        reader.fail(field_name, f"must be {want} (a length), got {value:g}", node)
        return None
    return value


@dataclass(frozen=True)
class DrawnBody:
    """One body as `cdyn animate` places it (:func:`read_bodies` records one per body).

    Attributes
    ----------
    name : str
    drawing : BodyDrawing
        Its `draw` key (an empty one without).
    origin : sympy.Matrix, shape (3, 1)
        The body frame's origin in the world frame at the parameters' values: of the
        coordinates (a free body: its ``_x, _y, _z``), of t (a given position), or
        constant (a fixed one).
    centre_of_mass : tuple of 3 float
        Body frame.
    gyration : float
        sqrt(largest principal moment / mass): the body's size when it draws no shape.
    fixed : bool
        Whether the origin is a fixed point (position `fixed`).
    """

    name: str
    drawing: BodyDrawing
    origin: object
    centre_of_mass: tuple[float, float, float]
    gyration: float
    fixed: bool


@dataclass(frozen=True)
class JointMark:
    """A joint's point on its first body (body frame): drawn as a marker."""

    kind: str
    body: str
    at: tuple[float, float, float]
