"""The HDF5 layout of a run's result (format ``cdyn.run``): what goes where. The file
itself is opened and written by cdyn.engine.io.hdf5 only.

The file is also a netCDF-4 file (:mod:`cdyn.engine.io.netcdf`): every dataset's axes are
attached to dimension scales of the root group (``t``, ``coordinate`` and the constraint
labels), each carries ``long_name`` and ``units``, and the groups (``residuals``,
``invariants``, ``initial``; ``metrics`` and ``solver`` hold attributes only) are netCDF
groups, so ``xarray.open_datatree(path, engine="h5netcdf")`` reads all of it and
``xarray.open_dataset`` the root: ``q(t, coordinate)`` and ``q_dot(t, coordinate)``.
"""

from __future__ import annotations

import hashlib
import json
import platform

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.interrupts import raise_pending
from cdyn.engine.io import units as result_units
from cdyn.engine.io.hdf5 import (
    ArraySpool,
    data_digest,
    preload,
    put_attr,
    set_attrs,
    write_atomic,
    write_dataset,
    write_dataset_chunked,
    write_string_dataset,
)
from cdyn.engine.io.netcdf import attach, describe, label_scale, make_scale
from cdyn.engine.io.versions import installed_version
from cdyn.engine.numeric.initial import constraint_labels
from cdyn.engine.numeric.rigid_body_frames import body_datasets
from cdyn.engine.spec.float_values import float_values

FORMAT = "cdyn.run"
FORMAT_VERSION = 1

#: A spec carries no units: every quantity is in the spec's own consistent units, named in
#: the ``units`` attributes by dimension brackets ([t] the spec's time unit, [q] the unit of
#: each coordinate, ...). The root attribute says so to a reader who sees only the file.
UNITS_CONVENTION = ("the spec's own units: [t] time, [q] each coordinate's unit, [Q] the "
                    "generalized force conjugate to it, [phi]/[psi] a constraint's unit, "
                    "[I] an invariant's unit, [E] the unit of energy (of V)")
#: (long_name, units) of the datasets of a run, by path.
DESCRIPTIONS = {
    "t": ("time", "[t]"),
    "coordinate": ("generalized coordinate", None),
    "holonomic_constraint": ("holonomic constraint (spec field)", None),
    "nonholonomic_constraint": ("nonholonomic constraint (spec field)", None),
    "constraint": ("constraint (spec field): holonomic rows, then nonholonomic", None),
    "q": ("generalized coordinates q", "[q]"),
    "q_dot": ("generalized velocities q_dot", "[q]/[t]"),
    "q_ddot": ("generalized accelerations q_ddot (Eq. 5)", "[q]/[t]^2"),
    "constraint_force": ("constraint force A^T lambda = M q_ddot - Q", "[Q]"),
    "q_recovered": ("coordinates with the dependent ones recomputed from phi = 0", "[q]"),
    "multipliers": ("Lagrange multipliers lambda (constraint force A^T lambda)",
                    "[Q]/([phi]/[q]) or [Q]/([psi]/([q]/[t]))"),
    "residuals/holonomic": ("holonomic constraint residual phi(q, t)", "[phi]"),
    "residuals/holonomic_rate": ("holonomic constraint rate d/dt phi(q, t)", "[phi]/[t]"),
    "residuals/nonholonomic": ("nonholonomic constraint residual psi(q, q_dot, t)", "[psi]"),
    "energy": ("energy E = q_dot^T M q_dot / 2 + V", "[E]"),
    "work": ("work W of all forces but -dV/dq, with the explicit rates of M and V "
             "(integrated as a state)", "[E]"),
    "energy_balance": ("energy balance B = E - E(t_start) - W (zero along the true motion)",
                       "[E]"),
    "initial/q_given": ("initial coordinates as the spec gives them", "[q]"),
    "initial/q_dot_given": ("initial velocities as the spec gives them", "[q]/[t]"),
    "initial/q0": ("consistent initial coordinates (the run's start)", "[q]"),
    "initial/q_dot0": ("consistent initial velocities (the run's start)", "[q]/[t]"),
    "unilateral": ("unilateral row (spec constraints.unilateral: its name)", None),
    "unilateral_gap": ("unilateral gap g(q, t) (>= 0)", "[q]"),
    "unilateral_active": ("1 where the unilateral row is active (held at g = 0)", None),
    "unilateral_force": ("contact force (multiplier >= 0) of each unilateral row: its "
                         "generalized force is G^T force", "[Q]/([g]/[q])"),
    "events/event": ("event (index, in time order)", None),
    "events/t": ("time of the event (a zero crossing of its `when`)", "[t]"),
    "events/name": ("the event's name (spec events[K].name)", None),
    "events/kind": ("what the event did: impact, contact, release, record or stop", None),
    "events/q": ("generalized coordinates q at the event", "[q]"),
    "events/q_dot": ("generalized velocities q_dot at the event", "[q]/[t]"),
}


def versions() -> dict:
    """The versions of the stack (a warm run imports neither scipy nor sympy: their
    versions come from the installed distributions)."""
    return {"numpy_version": np.__version__, "scipy_version": installed_version("scipy"),
            "sympy_version": installed_version("sympy"), "h5py_version": preload(),
            "python_version": platform.python_version()}


def write_result(path, spec, model, state, traj, data, metrics, solver_info, notes,
                 provenance: dict | None = None) -> None:
    """Write a run's result file atomically (an earlier file stays until the rename).

    Parameters
    ----------
    spec, model, state, traj
        The run's spec, numeric model (sizes and names), initial state and Trajectory.
    data : dict
        Post-processed datasets (arrays, or ArraySpool objects of a streamed run).
    metrics, solver_info : dict
        Attributes of the ``metrics`` and ``solver`` groups.
    notes : list of str
    provenance : dict, optional
        Further root attributes (inputs, command line, platform, checkpointing).
    """
    names = list(spec.coordinates)
    vnames = [c + "_dot" for c in names]
    # the spec's names: an expanded family row is constraints.holonomic[i=3]
    h_labels, v_labels = constraint_labels(model.h, model.u, spec.constraint_names())

    def put(group, name, key, labels=None, column=None):
        """data[key] (or its column) as dataset ``name``: in memory, or block by block
        from a spool (streamed runs)."""
        src = data[key]
        if not isinstance(src, ArraySpool):
            write_dataset(group, name, src if column is None else src[:, column], labels)
            return
        if key == "t":
            column = 0
        read = src.read if column is None else (lambda a, b: src.read(a, b)[:, column])
        write_dataset_chunked(group, name, len(src), src.width if column is None else None,
                              read, labels)

    def fill(f):
        set_attrs(f, {
            "format": FORMAT, "format_version": FORMAT_VERSION, "status": traj.status,
            "message": traj.message, "cdyn_version": __version__, "spec_name": spec.name,
            "spec_sha256": hashlib.sha256(spec.text.encode()).hexdigest(),
            "spec_text": spec.text, "spec_source": spec.source,
            "parameters": json.dumps(float_values(spec.parameter_values), sort_keys=True),
            **versions(), **(provenance or {}),
        })
        given = result_units.parameter_units(spec.units, spec.parameter_values)
        if given:
            put_attr(f, "parameter_units", json.dumps(given, sort_keys=True))
        put(f, "t", "t")
        put(f, "q", "q", names)
        put(f, "q_dot", "q_dot", vnames)
        res = f.create_group("residuals")
        h = model.h
        if h:
            put(res, "holonomic", "holonomic", h_labels)
            put(res, "holonomic_rate", "holonomic_rate", v_labels[:h])
        if model.u:
            put(res, "nonholonomic", "nonholonomic", v_labels[h:])
        for name in ("energy", "work", "energy_balance"):
            if name in data:  # (N,): a streamed spool of width 1 is read by its column
                put(f, name, name, column=0 if isinstance(data[name], ArraySpool) else None)
        inv = f.create_group("invariants")
        for j, name in enumerate(model.invariant_names):
            put(inv, name, "invariants", column=j)
        for extra in ("q_ddot", "constraint_force", "q_recovered"):
            if extra in data:
                put(f, extra, extra, names)
        if "multipliers" in data:
            put(f, "multipliers", "multipliers", h_labels + v_labels[h:])
        if spec.bodies:  # (a spec without bodies: no group, the file as before)
            write_bodies(f, spec, data)
        for key in ("unilateral_gap", "unilateral_active", "unilateral_force"):
            if key in data:  # rows of constraints.unilateral, by their names
                put(f, key, key, [r.name for r in spec.unilateral])
        if spec.events or spec.unilateral:  # (else no group, as before)
            write_events(f, traj.events, names)
        set_attrs(f.create_group("metrics"), metrics)
        set_attrs(f.create_group("solver"), solver_info)
        g = f.create_group("initial")
        write_dataset(g, "q_given", state.q_given, names)
        write_dataset(g, "q_dot_given", state.q_dot_given, vnames)
        write_dataset(g, "q0", state.q0, names)
        write_dataset(g, "q_dot0", state.q_dot0, vnames)
        set_attrs(g, {"position_correction_norm": state.position_correction,
                      "velocity_correction_norm": state.velocity_correction,
                      "consistency": spec.initial.consistency,
                      "solved": "; ".join(state.solved), "notes": "; ".join(notes)})
        netcdf_layout(f, names, h_labels, v_labels[h:], model.invariant_names, spec.units)
        if "sensitivities" in data:
            write_sensitivities(f, data["sensitivities"], traj.sensitivity_names, names)
        # Over the datasets only (no timings): equal for bit-identical reruns.
        f.attrs["data_sha256"] = data_digest(f)

    write_atomic(path, fill, check=raise_pending)


def write_sensitivities(f, S: np.ndarray, targets, names: list[str]) -> None:
    """The dataset ``sensitivities`` (N, k, 2n): d q/d p then d q_dot/d p of each target
    at each sample, on the dimensions ``t``, ``parameter`` (the targets' names) and
    ``state`` (the coordinates, then ``NAME_dot``), after :func:`netcdf_layout` made
    ``t`` a scale."""
    state = list(names) + [c + "_dot" for c in names]
    write_dataset(f, "sensitivities", S, state)
    parameter = label_scale(f, "parameter", list(targets),
                            {"long_name": "parameter or initial value of the sensitivities"})
    scale = label_scale(f, "state", state, {"long_name": "state entry: coordinates, then "
                                            "velocities"})
    attach(f["sensitivities"], f["t"], parameter, scale)
    describe(f["sensitivities"], {"long_name": "forward sensitivities d(q, q_dot)/dp",
                                  "units": "[state]/[p]"})


#: The labels of each body dataset's second axis (its ``names``; a sweep store's too).
BODY_LABELS = {"quaternion": ["p0", "p1", "p2", "p3"], "omega_body": ["w1", "w2", "w3"],
               "omega_world": ["wx", "wy", "wz"], "euler_angles": ["phi", "theta", "psi"]}


def write_bodies(f, spec, data) -> None:
    """The group ``bodies``: per body ``bodies/<name>/quaternion`` (N, 4, scalar first),
    ``omega_body``, ``omega_world`` (N, 3) and ``euler_angles`` (N, 3: z-x-z phi, theta,
    psi), derived from q and q_dot."""
    def full(key):
        src = data[key]
        return src.read(0, len(src)) if isinstance(src, ArraySpool) else np.asarray(src)

    q, q_dot = full("q"), full("q_dot")
    index = {c: k for k, c in enumerate(spec.coordinates)}
    group = f.create_group("bodies")
    labels = BODY_LABELS
    for body in spec.bodies:
        g = group.create_group(body.name)
        sets = body_datasets(q, q_dot, [index[c] for c in body.quaternion])
        for name, values in sets.items():
            write_dataset(g, name, values, labels[name])


def write_events(f, events, names: list[str]) -> None:
    """The group ``events``: ``t`` (n_events,), ``name`` and ``kind`` (strings), ``q`` and
    ``q_dot`` (n_events, n), on the group's dimension scale ``event`` and the root's
    ``coordinate`` when there is one (a checkpoint's is its own); written empty (shapes
    (0,), (0, n)) when no event happened.

    Parameters
    ----------
    events : sequence of EventRecord
    names : list of str, length n
        The coordinate names (each state dataset's ``names`` attribute).
    """
    n = len(names)
    g = f.create_group("events")
    write_dataset(g, "t", np.array([e.t for e in events], dtype=float))
    write_string_dataset(g, "name", [e.name for e in events])
    write_string_dataset(g, "kind", [e.kind for e in events])
    write_dataset(g, "q", np.array([e.q for e in events], dtype=float).reshape(-1, n), names)
    write_dataset(g, "q_dot", np.array([e.q_dot for e in events], dtype=float).reshape(-1, n),
                  [c + "_dot" for c in names])
    event = label_scale(g, "event", range(len(events)), _attrs("events/event"))
    for key in ("t", "name", "kind"):
        attach(g[key], event)
    for key in ("t", "name", "kind", "q", "q_dot"):
        describe(g[key], _attrs(f"events/{key}"))


def netcdf_layout(f, names: list[str], h_labels: list[str], u_labels: list[str],
                  invariant_names, units: dict[str, str] | None = None) -> None:
    """Make the written run file a netCDF-4 file: dimension scales in the root group
    (``t``; ``coordinate``, the coordinate names; ``holonomic_constraint``,
    ``nonholonomic_constraint`` and, with multipliers, ``constraint``: the constraints'
    spec fields), every dataset's axes attached to them, ``long_name``/``units`` on each.

    With the spec's ``units`` (:mod:`cdyn.engine.io.units`) the ``units`` attributes carry them
    and ``coordinate_units`` (on ``coordinate``) names each coordinate's unit.

    Only adds: every dataset keeps its path, shape, dtype and ``names`` attribute."""
    units = dict(units or {})
    put_attr(f, "units_convention", UNITS_CONVENTION)
    make_scale(f["t"], "t", _attrs("t", units, names))
    scales = {"t": f["t"], "coordinate": label_scale(f, "coordinate", names,
                                                     _attrs("coordinate"))}
    per_coordinate = result_units.coordinate_units(units, names)
    if per_coordinate is not None:
        write_string_dataset(f, "coordinate_units", per_coordinate)
        attach(f["coordinate_units"], scales["coordinate"])
        describe(f["coordinate_units"], {"long_name": "unit of each coordinate (spec "
                                         "units; empty: not given)"})
    for key, labels in (("holonomic_constraint", h_labels),
                        ("nonholonomic_constraint", u_labels),
                        ("constraint", h_labels + u_labels if "multipliers" in f else [])):
        if labels:
            scales[key] = label_scale(f, key, labels, _attrs(key))
    axes = {"q": ("t", "coordinate"), "q_dot": ("t", "coordinate"),
            "q_ddot": ("t", "coordinate"), "constraint_force": ("t", "coordinate"),
            "q_recovered": ("t", "coordinate"), "multipliers": ("t", "constraint"),
            "residuals/holonomic": ("t", "holonomic_constraint"),
            "residuals/holonomic_rate": ("t", "holonomic_constraint"),
            "residuals/nonholonomic": ("t", "nonholonomic_constraint"),
            "energy": ("t",), "work": ("t",), "energy_balance": ("t",),
            **{f"initial/{key}": ("coordinate",)
               for key in ("q_given", "q_dot_given", "q0", "q_dot0")}}
    if "unilateral_gap" in f:
        scales["unilateral"] = label_scale(f, "unilateral", list(f["unilateral_gap"].attrs[
            "names"]) if "names" in f["unilateral_gap"].attrs else [], _attrs("unilateral"))
        axes.update({key: ("t", "unilateral") for key in (
            "unilateral_gap", "unilateral_active", "unilateral_force") if key in f})
    for path, dims in axes.items():
        # (multipliers of a system without constraint rows: no `constraint` scale)
        if path in f and all(d in scales for d in dims):
            attach(f[path], *(scales[d] for d in dims))
            describe(f[path], _attrs(path, units, names))
    if "events" in f:
        for key in ("q", "q_dot"):
            attach(f[f"events/{key}"], f["events/event"], scales["coordinate"])
            describe(f[f"events/{key}"], _attrs(f"events/{key}", units, names))
        describe(f["events/t"], _attrs("events/t", units, names))
    for name in invariant_names:
        ds = f[f"invariants/{name}"]
        attach(ds, scales["t"])
        describe(ds, {"long_name": f"invariant {name} (spec invariants.{name})",
                      "units": "[I]"})


def _attrs(path: str, units: dict[str, str] | None = None, names=()) -> dict:
    long_name, bracketed = DESCRIPTIONS[path]
    return {"long_name": long_name,
            "units": result_units.with_units(bracketed, units or {}, names)}
