"""The HDF5 layout of a run's result (format ``cdyn.run``): what goes where. The file
itself is opened and written by cdyn.engine.io.hdf5 only."""

from __future__ import annotations

import hashlib
import json
import platform

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.interrupts import raise_pending
from cdyn.engine.io.hdf5 import (
    ArraySpool,
    data_digest,
    preload,
    set_attrs,
    write_atomic,
    write_dataset,
    write_dataset_chunked,
)
from cdyn.engine.io.versions import installed_version
from cdyn.engine.numeric.initial import constraint_labels

FORMAT = "cdyn.run"
FORMAT_VERSION = 1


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
    h_labels, v_labels = constraint_labels(model.h, model.u)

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
            "parameters": json.dumps({k: float(v) for k, v in spec.parameter_values.items()},
                                     sort_keys=True),
            **versions(), **(provenance or {}),
        })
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
        inv = f.create_group("invariants")
        for j, name in enumerate(model.invariant_names):
            put(inv, name, "invariants", column=j)
        for extra in ("q_ddot", "constraint_force", "q_recovered"):
            if extra in data:
                put(f, extra, extra, names)
        if "multipliers" in data:
            put(f, "multipliers", "multipliers", h_labels + v_labels[h:])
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
        # Over the datasets only (no timings): equal for bit-identical reruns.
        f.attrs["data_sha256"] = data_digest(f)

    write_atomic(path, fill, check=raise_pending)
