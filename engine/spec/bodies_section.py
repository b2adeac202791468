"""The `bodies` and `joints` sections: rigid bodies in 3-D, expanded before derivation.

Each body adds its coordinates (``<b>_x, <b>_y, <b>_z`` when its position is free, always
the quaternion ``<b>_p0`` .. ``<b>_p3``, scalar first), the holonomic row
``|p|^2 - 1`` (named ``bodies.<b>.unit_quaternion``), its kinetic energy
m |v_c|^2 / 2 + omega_b^T J omega_b / 2 + 2 k (p . p_dot)^2 (the last term makes M positive
definite and vanishes on the motion, :func:`.rigid_body.rotational_kinetic_energy`), and
named body quantities that every later expression may use (:data:`QUANTITIES`). A joint
adds holonomic rows: a spherical joint makes two points coincide (3 rows), a revolute one
also keeps a body axis normal to two axes normal to the other body's hinge axis (2 more).
The body frame's origin is the body's reference point: its position coordinates, its
fixed point, or its given position; `centre_of_mass` and `points` are body-frame vectors
from it. Everything here is symbolic; the model derives M and Q from the total T as for
any `kinetic_energy` spec.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from cdyn.engine.spec import rigid_body as rb
from cdyn.engine.spec.body_drawing import BodyDrawing, DrawnBody, JointMark, read_body_drawing
from cdyn.engine.spec.body_layout import BodyLayout
from cdyn.engine.spec.reader import VELOCITY_SUFFIX, SpecReader, unknown_key_message

#: The keys of one body.
BODY_KEYS = ("mass", "inertia", "centre_of_mass", "position", "points", "initial", "draw")
#: The keys of a body's `initial`.
INITIAL_KEYS = ("orientation", "omega", "omega_body", "euler_rates", "position", "velocity")
#: The keys of a joint.
JOINT_KEYS = ("type", "body", "at", "to", "to_at", "axis", "to_axis")
JOINT_TYPES = ("spherical", "revolute")
#: What the generated names of a body ``b`` mean (the spec reference lists them).
QUANTITIES = {
    "R11..R33": "rotation matrix entries, body frame -> world (column j: body axis j)",
    "w1, w2, w3": "angular velocity, body frame",
    "wx, wy, wz": "angular velocity, world frame",
    "cx, cy, cz": "centre of mass, world frame",
    "vx, vy, vz": "velocity of the centre of mass, world frame",
    "<point>_x, _y, _z": "world position of a body point of `points`",
    "<point>_vx, _vy, _vz": "its velocity",
    "Lx, Ly, Lz": "angular momentum, world frame (about the fixed point, else the centre "
                  "of mass)",
    "L1, L2, L3": "the same angular momentum in body-frame components",
    "T": "the body's kinetic energy (without the regularising term)",
}
#: What declares a generated name (never warned about when unused).
DECLARED_AS = "body quantity"


@dataclass
class BodiesSection:
    """What the `bodies` and `joints` sections add to the system.

    Attributes
    ----------
    coordinates : list of str
        The added coordinates, in body order.
    quantities : dict of str to sympy.Expr
        The generated names of :data:`QUANTITIES`, for every later expression.
    kinetic_energy : sympy.Expr
        Sum of the bodies' T (with the regularising terms); 0 without bodies.
    holonomic, holonomic_names : list
        The unit-quaternion rows, then the joints' rows, with their names.
    q0, q_dot0 : dict of str to sympy.Expr
        Initial values of the added coordinates (and velocities, ``x_dot`` keys).
    layouts : tuple of BodyLayout
    """

    coordinates: list[str] = field(default_factory=list)
    quantities: dict[str, sp.Expr] = field(default_factory=dict)
    kinetic_energy: sp.Expr = sp.Integer(0)
    holonomic: list[sp.Expr] = field(default_factory=list)
    holonomic_names: list[str] = field(default_factory=list)
    q0: dict[str, sp.Expr] = field(default_factory=dict)
    q_dot0: dict[str, sp.Expr] = field(default_factory=dict)
    layouts: tuple[BodyLayout, ...] = ()
    #: per body: (origin, R) for the joints
    frames: dict[str, tuple] = field(default_factory=dict)
    #: per body: how `cdyn animate` draws it (its `draw` key, origin, size)
    drawn: dict[str, DrawnBody] = field(default_factory=dict)
    #: the joints' points, drawn as markers
    joint_marks: list[JointMark] = field(default_factory=list)
    #: Whether a body was refused (its problems are recorded; its T is missing, which
    #: is then no further problem).
    refused: bool = False


def read_bodies(reader: SpecReader, names: dict[str, sp.Basic], coordinates: list[str],
                parameter_values: dict[str, sp.Expr], t: sp.Symbol) -> BodiesSection:
    """Read `bodies` and `joints` (problems recorded in ``reader``).

    Parameters
    ----------
    names : dict
        The names declared so far (coordinates, velocities, parameters, t); updated with
        the bodies' coordinates, velocities and quantities.
    coordinates : list of str
        The spec's own coordinates (their velocities differentiate a given position).
    parameter_values : dict
        Constant values, for the initial data.
    """
    out = BodiesSection()
    node = reader.section("bodies")
    if node is None:
        if reader.section("joints") is not None:
            reader.fail("joints", "needs a `bodies` section (joints join bodies)",
                        reader.section("joints"))
        return out
    if not reader.expect_map(node, "bodies", None):
        return out
    velocity = {names[c]: names[c + VELOCITY_SUFFIX] for c in coordinates}
    layouts = []
    for body, child in node.items.items():
        layout = _read_body(reader, body, child, names, velocity, parameter_values, t, out)
        if layout is not None:
            layouts.append(layout)
        else:
            out.refused = True
    out.layouts = tuple(layouts)
    _read_joints(reader, names, parameter_values, out)
    return out


def total_derivative(expr, velocity: dict, t: sp.Symbol):
    """d expr / dt along the motion: sum of d expr/dq_i q_i_dot, plus d expr/dt."""
    return sum((sp.diff(expr, s) * v for s, v in velocity.items() if expr.has(s)),
               sp.diff(expr, t))


def _read_body(reader, body, node, names, velocity, parameter_values, t, out):
    path = f"bodies.{body}"
    if not reader.expect_map(node, path, BODY_KEYS):
        return None
    items = node.items
    position = items.get("position")
    kind, origin_node = _position_kind(reader, position, path, node)
    if kind is None:
        return None
    coords = ([f"{body}_{a}" for a in rb.AXES] if kind == "free" else []) + \
        [f"{body}_p{k}" for k in range(4)]
    for c in coords:
        if not reader.declare(c, "coordinate", path, node):
            return None
        names[c] = sp.Symbol(c, real=True)
        names[c + VELOCITY_SUFFIX] = sp.Symbol(c + VELOCITY_SUFFIX, real=True)
        velocity[names[c]] = names[c + VELOCITY_SUFFIX]
    out.coordinates.extend(coords)
    p = [names[f"{body}_p{k}"] for k in range(4)]
    p_dot = [velocity[s] for s in p]
    constants = {k: v for k, v in names.items() if reader.declared.get(k) == "parameter"}
    mass = _constant(reader, node, "mass", path, constants, required=True)
    J = _inertia(reader, items.get("inertia"), f"{path}.inertia", constants, node)
    c = _vector(reader, items.get("centre_of_mass"), f"{path}.centre_of_mass", constants)
    if kind == "free":
        origin = sp.Matrix([names[f"{body}_{a}"] for a in rb.AXES])
    elif origin_node is None:
        origin = sp.zeros(3, 1)
    else:
        allowed = constants if kind == "fixed" else names
        origin = _vector(reader, origin_node, f"{path}.position", allowed)
    if mass is None or J is None or c is None or origin is None:
        return None
    R = rb.rotation_matrix(p)
    w_b, w_w = rb.omega_body(p, p_dot), rb.omega_world(p, p_dot)
    r_c = origin + R * c
    v_c = r_c.applyfunc(lambda e: total_derivative(e, velocity, t))
    T_rot, T_reg = rb.rotational_kinetic_energy(p, p_dot, J)
    T = mass * (v_c.T * v_c)[0, 0] / 2 + T_rot
    out.kinetic_energy = out.kinetic_energy + T + T_reg
    L = R * J * w_b
    if kind == "fixed":
        L = L + mass * rb.cross(r_c - origin, v_c)
    quantities = {"T": T}
    for i in range(3):
        for j in range(3):
            quantities[f"R{i + 1}{j + 1}"] = R[i, j]
    L_b = R.T * L
    for k, a in enumerate(rb.AXES):
        quantities.update({f"w{k + 1}": w_b[k], f"w{a}": w_w[k], f"c{a}": r_c[k],
                           f"v{a}": v_c[k], f"L{a}": L[k], f"L{k + 1}": L_b[k]})
    points = items.get("points")
    if points is not None and reader.expect_map(points, f"{path}.points", None):
        for point, pnode in points.items.items():
            r = _vector(reader, pnode, f"{path}.points.{point}", constants)
            if r is None:
                continue
            world = origin + R * r
            for k, a in enumerate(rb.AXES):
                quantities[f"{point}_{a}"] = world[k]
                quantities[f"{point}_v{a}"] = total_derivative(world[k], velocity, t)
    for key, value in quantities.items():
        full = f"{body}_{key}"
        if reader.declare(full, DECLARED_AS, path, node):
            names[full] = value
            out.quantities[full] = value
    out.holonomic.append(sum(x**2 for x in p) - 1)
    out.holonomic_names.append(f"{path}.unit_quaternion")
    out.frames[body] = (origin, R)
    substitution = {names[k]: v for k, v in parameter_values.items() if k in names}
    drawing = BodyDrawing() if "draw" not in items else read_body_drawing(
        reader, items["draw"], f"{path}.draw", constants, substitution)
    if drawing is not None:
        out.drawn[body] = _drawn(body, drawing, origin, c, J, mass, kind, substitution)
    if (init := items.get("initial")) is not None:
        _read_initial(reader, body, init, f"{path}.initial", kind, parameter_values, out)
    else:
        out.q0.update({f"{body}_p0": sp.Integer(1), f"{body}_p1": sp.Integer(0),
                       f"{body}_p2": sp.Integer(0), f"{body}_p3": sp.Integer(0)})
        out.q_dot0.update({f"{body}_p{k}{VELOCITY_SUFFIX}": sp.Integer(0) for k in range(4)})
    return BodyLayout(body, tuple(f"{body}_p{k}" for k in range(4)),
                      tuple(coords[:3]) if kind == "free" else ())


def _drawn(body, drawing, origin, c, J, mass, kind, substitution) -> DrawnBody:
    """What `cdyn animate` needs of a body, at the parameters' values (a value that has
    no float, a symbolic one, draws with a unit size: the drawing reads no problems)."""
    def number(expr, default):
        try:
            return float(expr.subs(substitution))
        except (TypeError, ValueError):
            return default
    moments = [number(J[k, k], 0.0) for k in range(3)]
    m = number(mass, 1.0)
    gyration = (max(moments) / m) ** 0.5 if m > 0 and max(moments) > 0 else 1.0
    return DrawnBody(body, drawing, origin.subs(substitution),
                     tuple(number(x, 0.0) for x in c), gyration, kind == "fixed")


def _position_kind(reader, node, path, body_node):
    """('free' | 'fixed' | 'given', the node of the point or expressions)."""
    if node is None:
        reader.fail(f"{path}.position", "is required: free, fixed, {fixed: [x, y, z]} "
                    "or a list of three expressions", body_node)
        return None, None
    if node.kind == "scalar" and node.text in ("free", "fixed"):
        return node.text, None
    if node.kind == "map" and list(node.items) == ["fixed"]:
        return "fixed", node.items["fixed"]
    if node.kind == "seq":
        return "given", node
    reader.fail(f"{path}.position", "must be free, fixed, {fixed: [x, y, z]} or a list of "
                f"three expressions, got {node.describe()}", node)
    return None, None


def _constant(reader, body_node, key, path, constants, required=False):
    node = body_node.items.get(key)
    if node is None:
        if required:
            reader.fail(f"{path}.{key}", "is required", body_node)
        return None
    value = reader.expression(node, f"{path}.{key}", constants)
    return value


def _vector(reader, node, path, allowed, size=3):
    """A list of ``size`` expressions as a column Matrix; zeros when ``node`` is None."""
    if node is None:
        return sp.zeros(size, 1)
    if node.kind != "seq" or len(node.items) != size:
        reader.fail(path, f"must be a list of {size} expressions, got {node.describe()}", node)
        return None
    values = [reader.expression(x, f"{path}[{i}]", allowed) for i, x in enumerate(node.items)]
    return None if any(v is None for v in values) else sp.Matrix(values)


def _inertia(reader, node, path, constants, body_node):
    """Principal moments [J1, J2, J3] or a symmetric 3 x 3 list of rows, body frame."""
    if node is None:
        reader.fail(path, "is required: the principal moments [J1, J2, J3] or a symmetric "
                    "3 x 3 matrix about the centre of mass, body frame", body_node)
        return None
    if node.kind == "seq" and len(node.items) == 3 and all(x.kind == "seq" for x in node.items):
        rows = [_vector(reader, row, f"{path}[{i}]", constants) for i, row in
                enumerate(node.items)]
        if any(r is None for r in rows):
            return None
        J = sp.Matrix([[rows[i][j] for j in range(3)] for i in range(3)])
        if any(sp.simplify(J[i, j] - J[j, i]) != 0 for i in range(3) for j in range(i)):
            reader.fail(path, "must be symmetric", node)
            return None
        return J
    moments = _vector(reader, node, path, constants)
    return None if moments is None else sp.diag(*moments)


def _read_initial(reader, body, node, path, kind, values, out):
    """Orientation (identity, axis-angle, z-x-z Euler angles or a rotation matrix) and
    angular velocity (world or body frame, or Euler angle rates) -> p and p_dot."""
    if not reader.expect_map(node, path, INITIAL_KEYS):
        return
    known = dict(values)
    items = node.items
    p = (sp.Integer(1), sp.Integer(0), sp.Integer(0), sp.Integer(0))
    euler = None
    if (o := items.get("orientation")) is not None:
        opath = f"{path}.orientation"
        if not reader.expect_map(o, opath, ("axis", "angle", "euler", "matrix")):
            return
        given = set(o.items)
        try:
            if given == {"axis", "angle"}:
                axis = _vector(reader, o.items["axis"], f"{opath}.axis", known)
                angle = reader.expression(o.items["angle"], f"{opath}.angle", known)
                if axis is None or angle is None:
                    return
                p = rb.axis_angle_quaternion(list(axis), angle)
            elif given == {"euler"}:
                euler = _vector(reader, o.items["euler"], f"{opath}.euler", known)
                if euler is None:
                    return
                p = rb.euler_quaternion(*euler)
            elif given == {"matrix"}:
                rows = o.items["matrix"]
                if rows.kind != "seq" or len(rows.items) != 3:
                    reader.fail(f"{opath}.matrix", "must be 3 rows of 3 expressions", rows)
                    return
                m = [_vector(reader, r, f"{opath}.matrix[{i}]", known)
                     for i, r in enumerate(rows.items)]
                if any(r is None for r in m):
                    return
                p = rb.matrix_quaternion([[float(m[i][j]) for j in range(3)]
                                          for i in range(3)])
            else:
                reader.fail(opath, "must give axis and angle, or euler, or matrix", o)
                return
        except ValueError as exc:
            reader.fail(opath, str(exc), o)
            return
    rates = [k for k in ("omega", "omega_body", "euler_rates") if k in items]
    if len(rates) > 1:
        reader.fail(path, f"gives {' and '.join(rates)}: give one angular velocity", node)
        return
    w, frame = (0, 0, 0), "body"
    if rates:
        vec = _vector(reader, items[rates[0]], f"{path}.{rates[0]}", known)
        if vec is None:
            return
        if rates[0] == "euler_rates":
            if euler is None:
                reader.fail(f"{path}.euler_rates", "needs the orientation as `euler` angles",
                            items["euler_rates"])
                return
            w, frame = rb.euler_rates_omega_world(*euler, list(vec)), "world"
        else:
            w, frame = tuple(vec), ("body" if rates[0] == "omega_body" else "world")
    p_dot = rb.p_dot_of_omega(p, w, frame)
    for k in range(4):
        out.q0[f"{body}_p{k}"] = sp.sympify(p[k])
        out.q_dot0[f"{body}_p{k}{VELOCITY_SUFFIX}"] = sp.expand(p_dot[k])
    for key, target in (("position", out.q0), ("velocity", out.q_dot0)):
        if key not in items:
            continue
        if kind != "free":
            reader.fail(f"{path}.{key}", "is for a body whose position is free", items[key])
            continue
        vec = _vector(reader, items[key], f"{path}.{key}", known)
        if vec is not None:
            suffix = VELOCITY_SUFFIX if key == "velocity" else ""
            for a, v in zip(rb.AXES, vec, strict=True):
                target[f"{body}_{a}{suffix}"] = v


def _read_joints(reader, names, values, out):
    node = reader.section("joints")
    if node is None:
        return
    if node.kind != "seq":
        reader.fail("joints", f"must be a list of joints, got {node.describe()}", node)
        return
    constants = {k: v for k, v in names.items() if reader.declared.get(k) == "parameter"}
    for i, joint in enumerate(node.items):
        path = f"joints[{i}]"
        if not reader.expect_map(joint, path, JOINT_KEYS):
            continue
        items = joint.items
        kind = reader.string(items["type"], f"{path}.type") if "type" in items else None
        if kind not in JOINT_TYPES:
            reader.fail(f"{path}.type", f"must be one of {', '.join(JOINT_TYPES)}", joint)
            continue
        ends = []
        for key, at in (("body", "at"), ("to", "to_at")):
            name = reader.string(items[key], f"{path}.{key}") if key in items else (
                "world" if key == "to" else None)
            if name != "world" and name not in out.frames:
                reader.fail(f"{path}.{key}", unknown_key_message(
                    str(name), tuple(out.frames) + ("world",), what="body"), joint)
                break
            r = _vector(reader, items.get(at), f"{path}.{at}", constants)
            if r is None:
                break
            origin, R = out.frames.get(name, (sp.zeros(3, 1), sp.eye(3)))
            ends.append((origin + R * r, R))
            if key == "body":
                try:
                    at_values = tuple(float(x.subs(values)) for x in r.subs(
                        {constants[k]: v for k, v in values.items() if k in constants}))
                    out.joint_marks.append(JointMark(kind, name, at_values))
                except (TypeError, ValueError):
                    pass  # a point without a value draws no marker
        if len(ends) != 2:
            continue
        gap = ends[0][0] - ends[1][0]
        for k, a in enumerate(rb.AXES):
            out.holonomic.append(gap[k])
            out.holonomic_names.append(f"{path}.{a}")
        if kind == "revolute":
            axis = _vector(reader, items.get("axis"), f"{path}.axis", constants)
            to_axis = _vector(reader, items.get("to_axis"), f"{path}.to_axis", constants)
            if axis is None or to_axis is None:
                continue
            normals = _normals(to_axis.subs(values))
            if normals is None:
                reader.fail(f"{path}.to_axis", "must not be the zero vector", joint)
                continue
            a_world = ends[0][1] * axis
            for k, u in enumerate(normals):
                out.holonomic.append((a_world.T * (ends[1][1] * u))[0, 0])
                out.holonomic_names.append(f"{path}.axis[{k}]")


def _normals(axis: sp.Matrix):
    """Two vectors normal to ``axis`` and to each other (crossing it with the coordinate
    axis it is least aligned with), or None for the zero vector."""
    values = [float(abs(a)) for a in axis]
    if max(values) == 0:
        return None
    e = sp.zeros(3, 1)
    e[values.index(min(values))] = 1
    u1 = axis.cross(e)
    return u1, axis.cross(u1)
