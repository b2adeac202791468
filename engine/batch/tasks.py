"""The tasks of a sweep or a batch: :class:`Task` (plain, picklable data), its input hash
and file name, and building the tasks of a plan or of a list of specs.

Each task writes its own HDF5 result under the sweep folder, named
``<label>-<index>-<hash>.h5`` from its index and :attr:`Task.input_hash` (a SHA-256 of
everything the result depends on, the spec's ``sweep:`` section left out): re-running a
sweep finds a finished result by its hash.

The spec loader, sympy and PyYAML are imported when a task is loaded or hashed, not with
this module: readers of a summary (the stability map) import it and need none of them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

from cdyn.engine import __version__
from cdyn.engine.batch.plan import SweepPlan

#: Format name and version of a sweep's files (the task input hash includes them: a new
#: version recomputes every task).
FORMAT = "cdyn.sweep"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Task:
    """One unit of work: a spec (as text), its overrides, what to compute.

    Plain data (picklable for worker processes and Dask); the spec is carried as text so a
    remote worker needs no access to the spec file.

    Attributes
    ----------
    index : int
        Position in the sweep (0-based).
    kind : {'run', 'equilibria'}
    spec_text, spec_source, spec_name : str
    parameters : dict of str to str
        ``--set`` overrides (values as text; swept floats as ``repr``, which round-trips).
    initial : dict of str to (float, bool)
        ``q.X`` / ``q_dot.X`` -> (value, offset).
    request : dict
        Fields of :class:`~cdyn.engine.run.simulate.RunRequest` (None = the spec's).
    label : str
        File-name stem prefix (``task`` for sweeps, the spec name for batches).
    """

    index: int
    kind: str
    spec_text: str
    spec_source: str
    spec_name: str
    parameters: dict = field(default_factory=dict)
    initial: dict = field(default_factory=dict)
    request: dict = field(default_factory=dict)
    label: str = "task"
    swept: tuple = ()

    @cached_property
    def input_hash(self) -> str:
        """SHA-256 (hex) of everything the task's result depends on (computed once per
        task object: a sweep asks for it several times per task).

        The spec's ``sweep:`` section is left out, so that adding samples or grid points
        to it keeps the results already computed."""
        doc = {"format": f"{FORMAT}-task/{FORMAT_VERSION}", "cdyn": __version__,
               "kind": self.kind, "spec": _spec_digest(self.spec_text),
               "parameters": self.parameters,
               "initial": {k: [repr(float(v)), bool(o)] for k, (v, o) in self.initial.items()},
               "request": {k: v for k, v in self.request.items() if v is not None}}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()

    @property
    def file_name(self) -> str:
        return f"{self.label}-{self.index:05d}-{self.input_hash[:10]}.h5"

    def inputs(self) -> dict:
        """The swept inputs of this task, ``{name: value}`` (for the summary)."""
        out = {k: float(v) for k, v in self.parameters.items() if k in self.swept}
        out.update({k: float(v) for k, (v, _) in self.initial.items()})
        return out

    def load(self):
        """The task's :class:`~cdyn.engine.spec.document.Spec`, overrides and initial values
        applied.

        Raises
        ------
        SpecError
            A parameter value that makes the spec invalid.
        """
        from cdyn.engine.spec.document import build_spec

        # load_spec_text's two steps, the YAML composed once per text in this process: a
        # sweep's tasks share one text (each task validates its own copy of the tree,
        # which the reader may edit)
        text, root = _composed(self.spec_text, self.spec_source)
        spec = build_spec(_copy_tree(root), text, self.spec_source, self.spec_name,
                          dict(self.parameters))
        return _with_initial(spec, self.initial) if self.initial else spec


@lru_cache(maxsize=8)
def _composed(text: str, source: str) -> tuple:
    """(text, root Node) of :func:`~cdyn.engine.spec.yaml_source.parse_spec_text`, kept
    per text (a SpecError is raised again by every call: errors are not cached)."""
    from cdyn.engine.spec.yaml_source import parse_spec_text

    return parse_spec_text(text, source)


def _copy_tree(node):
    """A copy of a composed YAML tree that shares no mutable part with it (the reader
    renames keys under ``initial.q_dot`` in place); a few times cheaper than deepcopy."""
    out = object.__new__(type(node))
    out.__dict__.update(node.__dict__)  # every field, also one added later
    if node.kind == "map":
        out.items = {key: _copy_tree(child) for key, child in node.items.items()}
    elif node.kind == "seq":
        out.items = [_copy_tree(child) for child in node.items]
    out.key_lines = dict(node.key_lines)
    return out


def _with_initial(spec, initial: dict):
    """``spec`` with initial values replaced (or offset) by the task's (see
    :func:`cdyn.engine.spec.initial_values.with_initial`)."""
    from cdyn.engine.spec.initial_values import with_initial

    return with_initial(spec, initial)


def _without_sweep_section(text: str) -> str:
    """The spec text without its top-level ``sweep:`` block.

    The block's exact extent comes from the composed YAML (the ``sweep`` key's first line
    to the last line of its value), not from the look of the lines: a quoted top-level key
    after the block (``"simulate":``) is not part of it. Whole lines are removed,
    so the text left is the same as a line-based cut of an ordinary spec gives. Text that
    does not compose to a mapping with a ``sweep`` key is returned as is."""
    import yaml

    from cdyn.engine.spec.yaml_source import _LOADER

    try:
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.YAMLError:
        return text
    if not isinstance(root, yaml.MappingNode):
        return text
    for key, value in root.value:
        if isinstance(key, yaml.ScalarNode) and key.value == "sweep":
            first = key.start_mark.line
            end = value.end_mark.line + (1 if value.end_mark.column > 0 else 0)
            lines = text.splitlines(keepends=True)
            return "".join(lines[:first] + lines[max(end, first + 1):])
    return text


@lru_cache(maxsize=64)
def _spec_digest(text: str) -> str:
    """SHA-256 of the spec text without its ``sweep:`` section (cached: a sweep's tasks
    share one text, and the hash is asked for often)."""
    return hashlib.sha256(_without_sweep_section(text).encode()).hexdigest()


def make_tasks(spec, plan: SweepPlan, sets: dict[str, str] | None = None,
               request: dict | None = None) -> list[Task]:
    """The tasks of ``plan`` on ``spec`` (``sets``: fixed ``--set`` overrides of all)."""
    tasks = []
    swept = tuple(v.name for v in (*plan.grid, *plan.random) if not v.is_initial)
    for index, point in enumerate(plan.points()):
        parameters = dict(sets or {})
        initial = {}
        for name, (value, offset) in point.items():
            if "." in name:
                initial[name] = (value, offset)
            else:
                parameters[name] = repr(value)
        tasks.append(Task(index=index, kind=plan.task, spec_text=spec.text,
                          spec_source=spec.source, spec_name=spec.name,
                          parameters=parameters, initial=initial,
                          request=dict(request or {}), swept=swept))
    return tasks


def batch_tasks(specs: list, sets: dict[str, str] | None = None,
                request: dict | None = None, kind: str = "run") -> list[Task]:
    """One task per spec (``cdyn batch``); files are named after the specs."""
    return [Task(index=i, kind=kind, spec_text=s.text, spec_source=s.source,
                 spec_name=s.name, parameters=dict(sets or {}), request=dict(request or {}),
                 label=s.name) for i, s in enumerate(specs)]
