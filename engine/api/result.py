"""One run's result as numpy arrays and plain data: :class:`Result`, :func:`open_result`.

A :class:`Result` comes from :func:`cdyn.run` (held in memory, or written to a file and
read back on first use of an array) or from :func:`open_result` (a ``cdyn run`` HDF5
file, see docs/results-format.md). Arrays have one row per output sample: ``t`` shape
(N,), ``q`` and ``q_dot`` shape (N, n) with columns in ``coordinates`` order.
:meth:`Result.to_xarray` gives the same data as an ``xarray.Dataset`` when xarray is
installed, with the run file's ``long_name``/``units`` attributes; the attributes never
depend on what is installed. :attr:`Result.units` is the spec's `units` section.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cdyn.engine.errors import EXIT_INTERNAL, EXIT_NUMERICAL, EXIT_OK, EXIT_SIGINT, UsageError
from cdyn.engine.io.units import coordinate_units, parameter_units, ratio, with_units
from cdyn.engine.numeric.initial import constraint_labels
from cdyn.engine.numeric.rigid_body_frames import body_datasets
from cdyn.engine.run.result_file import DESCRIPTIONS

if TYPE_CHECKING:
    import xarray

    from cdyn.engine.integrate.trajectory import FailureCause, WorkLimit

#: The residual datasets of a run: name -> which constraint rows they hold.
RESIDUALS = ("holonomic", "holonomic_rate", "nonholonomic")
#: Datasets a run holds only when ``output.include`` asks for them (each shape (N, n),
#: but ``multipliers`` (N, m)).
EXTRAS = ("q_ddot", "constraint_force", "multipliers", "q_recovered", "unilateral_gap",
          "unilateral_active", "unilateral_force")
#: The energy balance of a run with a potential or a kinetic energy, each (N,).
BALANCE = ("energy", "work", "energy_balance")
#: The install command named when ``to_xarray`` finds no xarray.
XARRAY_EXTRA = "pip install 'cdyn[xarray]'"


@dataclass(frozen=True)
class Events:
    """The events of a run (the result file's group ``events``), in time order.

    Attributes
    ----------
    t : ndarray (n_events,)
    name : tuple of str, length n_events
    kind : tuple of str, length n_events
        ``record`` or ``stop`` (the event's action); ``impact``, ``contact`` or
        ``release`` (a unilateral row's transition).
    q, q_dot : ndarray (n_events, n)
        The state at each event.
    """

    t: np.ndarray
    name: tuple[str, ...]
    kind: tuple[str, ...]
    q: np.ndarray
    q_dot: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def from_records(cls, records, n: int) -> Events:
        """From a Trajectory's EventRecords (a run held in memory)."""
        return cls(np.array([e.t for e in records], dtype=float),
                   tuple(e.name for e in records), tuple(e.kind for e in records),
                   np.array([e.q for e in records], dtype=float).reshape(-1, n),
                   np.array([e.q_dot for e in records], dtype=float).reshape(-1, n))


@dataclass
class RunData:
    """The names, arrays and tables of one run (what :class:`Result` reads lazily)."""

    coordinates: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    residuals: dict[str, np.ndarray]
    residual_labels: dict[str, list[str]]
    invariants: dict[str, np.ndarray]
    extras: dict[str, np.ndarray]
    metrics: dict[str, float]
    solver: dict[str, Any]
    initial: dict[str, Any]
    notes: list[str]
    parameters: dict[str, float]
    balance: dict[str, np.ndarray] = field(default_factory=dict)
    #: The spec's `units` (``t``, coordinate and parameter names to unit texts); empty
    #: without a `units` section.
    units: dict[str, str] = field(default_factory=dict)
    #: The run's events (with the unilateral rows' impacts, contacts and releases);
    #: None for a spec without `events` or unilateral rows (its file has no group).
    events: Events | None = None
    #: Forward sensitivities (N, k, 2n) and their targets' names; None without.
    sensitivities: np.ndarray | None = None
    sensitivity_names: tuple[str, ...] = ()
    #: Per rigid body of a `bodies` section: ``quaternion`` (N, 4), ``omega_body``,
    #: ``omega_world``, ``euler_angles`` (N, 3); empty without bodies.
    bodies: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)


@dataclass
class Result:
    """A run: how it ended, its samples and its measurements.

    Attributes
    ----------
    spec_name : str
    status : {"ok", "failed", "interrupted"}
    message : str
        Why the run stopped ("reached t_end", or where and why it failed).
    exit_code : int
        What ``cdyn run`` exits with for this run (0 ok, 3 numerical failure, 130/143).
    output : Path or None
        The result file, None for a run held only in memory.
    summary : dict
        What ``cdyn run --json`` prints (status, metrics, solver, initial data).
    limit : WorkLimit or None
        The budget a failed run used up (``simulate.max_steps`` / ``max_wall_time``).
    cause : FailureCause or None
        Why a failed run failed, when known.

    The names of q's columns (``coordinates``, a tuple of str), the arrays and tables
    (``t``, ``q``, ``q_dot``, ``residuals``, ``invariants``, ``balance``, ``extras``,
    ``metrics``, ``solver``, ``initial``, ``notes``, ``parameters``, ``units``,
    ``events``, ``bodies``) are
    properties; a result backed by a file reads them on first use.
    """

    spec_name: str
    status: str
    message: str
    exit_code: int
    output: Path | None = None
    summary: dict = field(default_factory=dict, repr=False)
    limit: WorkLimit | None = None
    cause: FailureCause | None = None
    _data: RunData | None = field(default=None, repr=False)

    def _loaded(self) -> RunData:
        if self._data is None:
            if self.output is None:  # never: an in-memory result is built with its data
                raise UsageError("result: no data and no file to read it from")
            self._data = read_run_data(self.output)
        return self._data

    @property
    def ok(self) -> bool:
        """Whether the run ended well: it reached t_end, or a `stop` event ended it."""
        return self.status == "ok"

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The names of q's columns, in order."""
        return self._loaded().coordinates

    @property
    def t(self) -> np.ndarray:
        """Sample times, shape (N,)."""
        return self._loaded().t

    @property
    def q(self) -> np.ndarray:
        """Coordinates at the samples, shape (N, n), columns as ``coordinates``."""
        return self._loaded().q

    @property
    def q_dot(self) -> np.ndarray:
        """Velocities at the samples, shape (N, n)."""
        return self._loaded().q_dot

    @property
    def residuals(self) -> dict[str, np.ndarray]:
        """Constraint residuals: ``holonomic`` phi (N, h), ``holonomic_rate`` phi_dot
        (N, h), ``nonholonomic`` psi (N, u); only the kinds the system has."""
        return self._loaded().residuals

    @property
    def invariants(self) -> dict[str, np.ndarray]:
        """Each monitored invariant (``energy`` with a potential) along the run, (N,)."""
        return self._loaded().invariants

    @property
    def balance(self) -> dict[str, np.ndarray]:
        """``energy`` E, ``work`` W and ``energy_balance`` B = E - E(0) - W, (N,) each
        (empty without a potential or kinetic energy)."""
        return self._loaded().balance

    @property
    def extras(self) -> dict[str, np.ndarray]:
        """The datasets ``output.include`` asked for (q_ddot, constraint_force, ...)."""
        return self._loaded().extras

    @property
    def bodies(self) -> dict[str, dict[str, np.ndarray]]:
        """Per rigid body: ``quaternion`` (N, 4, scalar first), ``omega_body``,
        ``omega_world`` and ``euler_angles`` (N, 3); empty for a spec without bodies."""
        return self._loaded().bodies

    @property
    def metrics(self) -> dict[str, float]:
        """Drift measurements: max/final |phi|, |phi_dot|, |psi|, invariant drifts and
        growth exponents (the keys ``cdyn run`` prints)."""
        return self._loaded().metrics

    @property
    def solver(self) -> dict[str, Any]:
        """Method, formulation, backend, tolerances, steps, evaluations, timings."""
        return self._loaded().solver

    @property
    def initial(self) -> dict[str, Any]:
        """The initial data: ``q0``, ``q_dot0`` (consistent, what was integrated),
        ``q_given``, ``q_dot_given`` (NaN where not given), ``solved`` (list of str)."""
        return self._loaded().initial

    @property
    def notes(self) -> list[str]:
        return self._loaded().notes

    @property
    def parameters(self) -> dict[str, float]:
        """Parameter values of the run (overrides applied)."""
        return self._loaded().parameters

    @property
    def events(self) -> Events | None:
        """The spec's events that happened (:class:`Events`: ``t``, ``name``, ``kind``,
        ``q``, ``q_dot``, in time order; empty when none did), None for a spec without
        an `events` section."""
        return self._loaded().events

    @property
    def units(self) -> dict[str, str]:
        """The units the spec names (its `units` section): ``t``, coordinate and
        parameter names to unit texts as written (``{"t": "s", "x": "m", "g":
        "m/s^2"}``); empty when the spec names none. A velocity's unit is its
        coordinate's over t's (:meth:`unit`)."""
        return dict(self._loaded().units)

    def unit(self, name: str) -> str | None:
        """The unit of ``t``, a coordinate, a velocity (``x_dot``: ``m/s``) or a
        parameter; None when the spec does not name it."""
        units = self._loaded().units
        base = name.removesuffix("_dot")
        if name.endswith("_dot") and base in self.coordinates:
            return (ratio(units[base], units["t"]) if base in units and "t" in units
                    else None)
        return units.get(name)

    @property
    def sensitivity_names(self) -> tuple[str, ...]:
        """The parameters and initial values whose sensitivities the run integrated."""
        return self._loaded().sensitivity_names

    def sensitivity(self, name: str) -> np.ndarray:
        """d[q, q_dot]/d ``name`` at the samples, shape (N, 2n): the coordinates' columns,
        then the velocities' (a run with ``--sensitivities NAME``)."""
        data = self._loaded()
        if name not in data.sensitivity_names:
            raise KeyError(f"no sensitivities of '{name}' in this run (it integrated: "
                           f"{', '.join(data.sensitivity_names) or 'none'}; run with "
                           f"--sensitivities {name})")
        return data.sensitivities[:, data.sensitivity_names.index(name), :]

    def coordinate(self, name: str) -> np.ndarray:
        """The column of q for coordinate ``name``, shape (N,); ``x1_dot`` gives q_dot's."""
        base = name.removesuffix("_dot")
        if base not in self.coordinates:
            raise KeyError(f"no coordinate '{base}' (coordinates: "
                           f"{', '.join(self.coordinates)})")
        column = self.coordinates.index(base)
        return (self.q_dot if name.endswith("_dot") else self.q)[:, column]

    def to_xarray(self) -> xarray.Dataset:
        """The run as an ``xarray.Dataset`` over ``t`` (and ``coordinate``, ``constraint``).

        Raises
        ------
        ImportError
            xarray is not installed (``pip install 'cdyn[xarray]'``).
        """
        try:
            import xarray
        except ImportError:
            raise ImportError("Result.to_xarray needs xarray, which is not installed: "
                              f"{XARRAY_EXTRA}") from None
        d = self._loaded()
        names = list(self.coordinates)
        coords: dict[str, Any] = {"t": ("t", d.t, _described("t", d.units, names)),
                                  "coordinate": names}
        per_coordinate = coordinate_units(d.units, names)
        if per_coordinate is not None:
            coords["coordinate_units"] = ("coordinate", per_coordinate)
        variables: dict[str, Any] = {
            "q": (("t", "coordinate"), d.q, _described("q", d.units, names)),
            "q_dot": (("t", "coordinate"), d.q_dot, _described("q_dot", d.units, names))}
        for key, values in d.residuals.items():
            dim = f"{key}_row"
            coords[dim] = d.residual_labels[key]
            variables[f"residual_{key}"] = (("t", dim), values,
                                            _described(f"residuals/{key}", d.units, names))
        for key, values in d.invariants.items():
            variables[f"invariant_{key}"] = (("t",), values, {"units": "[I]"})
        for key, values in d.balance.items():
            variables[key] = (("t",), values, _described(key, d.units, names))
        for key, values in d.extras.items():
            dim = "constraint_row" if key == "multipliers" else "unilateral" if \
                key.startswith("unilateral") else "coordinate"
            variables[key] = (("t", dim), values, _described(key, d.units, names))
        attrs = {"spec_name": self.spec_name, "status": self.status, "message": self.message,
                 "parameters": json.dumps(d.parameters, sort_keys=True),
                 **{f"metric_{k}": v for k, v in d.metrics.items()},
                 **{f"solver_{k}": v for k, v in d.solver.items()
                    if isinstance(v, str | int | float)}}
        given = parameter_units(d.units, d.parameters)
        if given:
            attrs["parameter_units"] = json.dumps(given, sort_keys=True)
        return xarray.Dataset(variables, coords=coords, attrs=attrs)


def _described(path: str, units: dict[str, str], names) -> dict[str, str]:
    """``long_name`` and ``units`` of a variable, as the run file has them."""
    long_name, bracketed = DESCRIPTIONS[path]
    unit = with_units(bracketed, units, names)
    return {"long_name": long_name, **({"units": unit} if unit else {})}


def read_run_data(path: Path) -> RunData:
    """Every array and table of a ``cdyn run`` file (see docs/results-format.md).

    Raises
    ------
    UsageError
        Not a complete ``cdyn.run`` file.
    """
    return _read_file(Path(path))[0]


def open_result(path: str | Path) -> Result:
    """Open a ``cdyn run`` result file (arrays read now; the file is closed again).

    ``exit_code`` is what ``cdyn run`` exited with: 0 ok, 3 failed, 130 interrupted (the
    file does not say which signal).

    Raises
    ------
    UsageError
        The file is missing, not HDF5, of another format, or incomplete.
    """
    path = Path(path)
    data, root = _read_file(path)
    code = {"ok": EXIT_OK, "failed": EXIT_NUMERICAL, "interrupted": EXIT_SIGINT}.get(
        root["status"], EXIT_INTERNAL)
    return Result(root["spec_name"], root["status"], root["message"], code, output=path,
                  _data=data)


def _read_file(path: Path) -> tuple[RunData, dict]:
    """The file's RunData and its root fields (spec_name, status, message, coordinates)."""
    from cdyn.engine.io.hdf5 import open_result as open_file

    with open_file(path, "cdyn.run", "open_result") as f:
        try:
            residuals = {k: f["residuals"][k][()] for k in RESIDUALS if k in f["residuals"]}
            labels = {k: [_text(n) for n in f["residuals"][k].attrs.get("names", [])]
                      for k in residuals}
            init = f["initial"]
            initial = {k: init[k][()] for k in ("q0", "q_dot0", "q_given", "q_dot_given")}
            initial["solved"] = _split(init.attrs.get("solved", ""))
            data = RunData(
                coordinates=tuple(_text(n) for n in f["q"].attrs.get("names", [])),
                t=f["t"][()], q=f["q"][()], q_dot=f["q_dot"][()], residuals=residuals,
                residual_labels=labels,
                invariants={k: f["invariants"][k][()] for k in f["invariants"]},
                extras={k: f[k][()] for k in EXTRAS if k in f},
                metrics=_attrs(f["metrics"]), solver=_attrs(f["solver"]), initial=initial,
                notes=_split(init.attrs.get("notes", "")),
                parameters=json.loads(_text(f.attrs.get("parameters", "{}"))),
                balance={k: f[k][()] for k in BALANCE if k in f}, units=_file_units(f),
                events=_file_events(f["events"]) if "events" in f else None,
                sensitivities=f["sensitivities"][()] if "sensitivities" in f else None,
                sensitivity_names=tuple(_text(v) for v in f["parameter"][()])
                if "sensitivities" in f else (),
                bodies={b: {k: f["bodies"][b][k][()] for k in f["bodies"][b]}
                        for b in f["bodies"]} if "bodies" in f else {})
            root = {k: _text(f.attrs.get(k, "")) for k in ("spec_name", "status", "message")}
        except (KeyError, ValueError) as exc:
            raise UsageError(f"open_result: {path}: not a whole cdyn run result ({exc})") \
                from None
    return data, root


def _file_events(g) -> Events:
    """The group ``events`` of a run file."""
    return Events(g["t"][()], tuple(_text(v) for v in g["name"][()]),
                  tuple(_text(v) for v in g["kind"][()]), g["q"][()], g["q_dot"][()])


def _file_units(f) -> dict[str, str]:
    """The spec's units as the run file keeps them: ``t``'s ``units`` attribute (unless in
    bracket notation: none given), ``coordinate_units``, ``parameter_units``."""
    units = {}
    t_unit = _text(f["t"].attrs.get("units", ""))
    if t_unit and not t_unit.startswith("["):
        units["t"] = t_unit
    if "coordinate_units" in f:
        names = [_text(n) for n in f["q"].attrs.get("names", [])]
        given = [_text(u) for u in f["coordinate_units"][()]]
        units.update({n: u for n, u in zip(names, given, strict=True) if u})
    units.update(json.loads(_text(f.attrs.get("parameter_units", "{}")) or "{}"))
    return units


def _split(value) -> list[str]:
    """A "; "-joined attribute (the file's notes, solved values) as a list."""
    return [s for s in _text(value).split("; ") if s]


def from_simulation(sim, output: Path | None = None, summary: dict | None = None) -> Result:
    """The :class:`Result` of an in-memory :class:`~cdyn.engine.run.simulate.Simulation`."""
    traj, model, state = sim.traj, sim.model, sim.state
    data = sim.data
    h_labels, v_labels = constraint_labels(model.h, model.u, sim.spec.constraint_names())
    labels = {"holonomic": h_labels, "holonomic_rate": v_labels[:model.h],
              "nonholonomic": v_labels[model.h:]}
    residuals = {k: np.asarray(data[k]) for k in RESIDUALS if labels[k]}
    inv = np.asarray(data["invariants"])
    initial = {"q0": np.asarray(state.q0), "q_dot0": np.asarray(state.q_dot0),
               "q_given": np.asarray(state.q_given),
               "q_dot_given": np.asarray(state.q_dot_given), "solved": list(state.solved)}
    run_data = RunData(
        coordinates=tuple(sim.spec.coordinates), t=np.asarray(data["t"]),
        q=np.asarray(data["q"]), q_dot=np.asarray(data["q_dot"]),
        residuals=residuals, residual_labels={k: labels[k] for k in residuals},
        invariants={name: inv[:, j] for j, name in enumerate(model.invariant_names)},
        extras={k: np.asarray(data[k]) for k in EXTRAS if k in data},
        metrics=dict(sim.metrics), solver=dict(sim.solver_info), initial=initial,
        notes=list(sim.notes), parameters=dict(sim.spec.parameter_floats),
        balance={k: np.asarray(data[k]) for k in BALANCE if k in data},
        units=dict(sim.spec.units),
        events=Events.from_records(traj.events, model.n)
        if sim.spec.events or sim.spec.unilateral else None,
        sensitivities=np.asarray(data["sensitivities"]) if "sensitivities" in data else None,
        sensitivity_names=tuple(traj.sensitivity_names),
        bodies=_bodies(sim.spec, np.asarray(data["q"]), np.asarray(data["q_dot"])))
    return Result(sim.spec.name, traj.status, traj.message, sim.exit_code, output=output,
                  summary=summary or {}, limit=traj.limit, cause=traj.cause, _data=run_data)


def _bodies(spec, q: np.ndarray, q_dot: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """The per-body datasets of an in-memory run (as its file would hold them)."""
    index = {c: k for k, c in enumerate(spec.coordinates)}
    return {b.name: body_datasets(q, q_dot, [index[c] for c in b.quaternion])
            for b in spec.bodies}


def _attrs(group) -> dict[str, Any]:
    out = {}
    for key, value in group.attrs.items():
        if isinstance(value, bytes | str):
            out[key] = _text(value)
        elif isinstance(value, np.generic):
            out[key] = value.item()
        else:
            out[key] = value
    return out


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)
