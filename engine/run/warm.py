"""Warm runs: ``cdyn run`` of an input seen before, with no YAML parsing and no sympy.

A run that integrated on the compiled backend leaves a *manifest* in the cache folder
(``runs/<key>.json`` next to ``models/``): what the run read of its spec (name, options,
parameter values, field lines, warnings), the model's sizes and names, the consistent
initial state it computed, and the key of its compiled library. The key hashes everything
those depend on:

- the spec file's bytes, its path as given (messages and warnings name it; its stem is
  the default ``name``) and the ``--set`` overrides;
- cdyn's version and the source of the whole engine package (every ``.py``, ``.c``, ``.h``: a
  change to derivation, initial data or code generation gives new keys);
- sympy's version (it derives the model) and the C toolchain (compiler identity, flags).

A later run of the same input loads the manifest and the library (milliseconds) instead of
importing sympy (0.3 s), parsing every expression and deriving and generating the model:
for the planar chain at N = 50 that setup is most of the whole run. Command-line options
(method, tolerances, t_end, formulation, backend) are not in the key: they are applied to
the manifest's ``simulate`` options exactly as to a parsed spec's.

What a warm run reads of its spec and model is written down once, in
:mod:`cdyn.engine.run.warm_contract` (:class:`~.warm_contract.WarmSpec` and
:class:`~.warm_contract.WarmModel` hold exactly its ``SPEC_CONTRACT`` and
``MODEL_CONTRACT``; :func:`save` writes them). Reading anything else is a miss, named in
the result (``solver`` attribute ``warm``: ``miss: model.system, ...``) and answered by
the full objects derived from the same spec text: such a run is a cold run (the same
result, not faster). A manifest that cannot be read, or whose library is gone, is a miss
of the whole input: the run is cold and writes a new one. ``cdyn cache clear`` removes
them.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import stat
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cdyn.engine import __version__
from cdyn.engine.compiled.cache import cache_dir, library_path
from cdyn.engine.compiled.toolchain import compiler, toolchain_text
from cdyn.engine.errors import UsageError
from cdyn.engine.io.hdf5 import write_text_atomic
from cdyn.engine.io.versions import installed_version
from cdyn.engine.numeric.initial import InitialState, InitialWarning
from cdyn.engine.run.warm_contract import WarmModel, WarmSpec
from cdyn.engine.spec.float_values import float_values

if TYPE_CHECKING:
    from collections.abc import Callable

    from cdyn.engine.run.simulate import RunRequest, RunResult, Simulation
    from cdyn.engine.spec.document import Spec

#: Bump when the manifest's fields change meaning.
MANIFEST_VERSION = 5
#: A spec file larger than this is never looked up warm (the spec language's own limit;
#: yaml_source.MAX_FILE_BYTES, not imported here because that module imports yaml).
MAX_WARM_SPEC_BYTES = 1 << 20


# --- the key ------------------------------------------------------------------------------
@functools.cache
def engine_digest() -> str:
    """SHA-256 of the engine package's source (.py, .c and .h files, by relative path).

    Reading the ~130 files (and Path.rglob's walk) was 50-110 ms of every warm run; an
    os.walk and their stat (size, mtime in ns) are ~2 ms, so the digest is kept in the
    cache under a hash of those stamps (``runs/engine-<stamp>.digest``) and read back
    while no file has changed."""
    root = Path(__file__).resolve().parents[1]  # engine/, this file is engine/run/warm.py
    paths = []
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = [d for d in subfolders if d != "__pycache__"]
        paths += [Path(folder, f) for f in files if f.endswith((".py", ".c", ".h"))]
    paths.sort()
    stamp = hashlib.sha256()
    for path in paths:
        st = path.stat()
        stamp.update(f"{path.relative_to(root)}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    memo = cache_dir() / "runs" / f"engine-{stamp.hexdigest()[:32]}.digest"
    try:
        known = memo.read_text()
        if len(known) == 64:
            return known
    except (OSError, UnicodeDecodeError):
        pass
    h = hashlib.sha256()
    for path in paths:
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    digest = h.hexdigest()
    try:
        write_text_atomic(memo, digest)
    except UsageError:  # a read-only cache: the digest is recomputed next time
        pass
    return digest


def input_key(raw: bytes, source: str, overrides: dict[str, str]) -> str | None:
    """The manifest key of one input (None when there is no C compiler: no warm runs)."""
    cc = compiler()
    if cc is None:
        return None
    try:
        toolchain = toolchain_text(cc)
    except OSError:
        return None
    doc = {"manifest": MANIFEST_VERSION, "cdyn": __version__, "engine": engine_digest(),
           # sympy derives the model; numpy's LAPACK and the C library's libm solve the
           # initial state the manifest keeps
           "sympy": installed_version("sympy", prefer_module=False),
           "numpy": np.__version__, "libc": _libc_version(), "toolchain": toolchain,
           "spec_sha256": hashlib.sha256(raw).hexdigest(), "source": source,
           "overrides": sorted(overrides.items())}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def _libc_version() -> str:
    try:
        return os.confstr("CS_GNU_LIBC_VERSION") or ""
    except (ValueError, OSError, AttributeError):  # not glibc, or no confstr
        return ""


def manifest_path(key: str) -> Path:
    return cache_dir() / "runs" / f"{key}.json"


# --- lookup and save ----------------------------------------------------------------------
@dataclasses.dataclass
class WarmInput:
    """A warm run's spec, model and initial state (see the module docstring)."""

    spec: WarmSpec
    model: WarmModel
    state: InitialState


def lookup(path: Path, overrides: dict[str, str]) -> tuple[str | None, WarmInput | None]:
    """(key, the warm input) for a spec file; the input is None on a miss (no manifest, an
    unreadable or foreign one, its library gone), the key None when no warm run is
    possible (no compiler, an unreadable or oversized file: the cold path reports it)."""
    path = Path(path)
    try:
        st = path.stat()
        # Only regular files: a pipe or /dev/stdin read here could not be read again by
        # the cold path's parser.
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_WARM_SPEC_BYTES:
            return None, None
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError):
        return None, None
    key = input_key(raw, str(path), overrides)
    if key is None:
        return None, None
    try:
        doc = json.loads(manifest_path(key).read_text())
        if not isinstance(doc, dict) or doc.get("manifest") != MANIFEST_VERSION or \
                doc.get("key") != key:
            return key, None
        library = doc["library"]
        if not library_path(library).is_file():
            return key, None
        spec = WarmSpec(str(path), text, overrides, path.stem, doc["spec"])
        model = WarmModel(doc["model"], spec, library)
        state = _state_from(doc["state"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return key, None  # a miss (a manifest of another shape); the cold run rewrites it
    return key, WarmInput(spec, model, state)


def save(key: str, spec: Spec, sim: Simulation) -> None:
    """Keep what a warm run of this input needs (only after a run on the compiled
    backend). The write is atomic: a concurrent run reads all or nothing.

    Not for a spec with events or unilateral rows: their functions (and each active
    set's library) are generated from the spec's expressions (sympy), which a warm run
    never reads; such a run is always cold."""
    if sim.library is None or spec.events or spec.unilateral:
        return
    model = sim.model
    doc = {
        "manifest": MANIFEST_VERSION, "key": key, "library": sim.library,
        "spec": {
            "name": spec.name, "description": spec.description,
            "coordinates": list(spec.coordinates),
            "parameter_values": float_values(spec.parameter_values),
            "simulate": dataclasses.asdict(spec.simulate),
            "output": dataclasses.asdict(spec.output),
            "lines": dict(spec.lines), "warnings": list(spec.warnings),
            "mass_kind": spec.mass_kind, "mass_defaulted": bool(spec.mass_defaulted),
            "initial": {"consistency": spec.initial.consistency,
                        "tolerance": float(spec.initial.tolerance)},
            "units": dict(spec.units),
            "holonomic_names": list(spec.constraint_names()[0]),
            "nonholonomic_names": list(spec.constraint_names()[1]),
            "bodies": [b.to_doc() for b in spec.bodies],
        },
        "model": {"n": model.n, "h": model.h, "u": model.u, "m": model.m,
                  "is_identity_mass": bool(model.is_identity_mass),
                  "parameter_names": list(model.parameter_names),
                  "invariant_names": list(model.invariant_names),
                  "has_term_derivatives": bool(model.has_term_derivatives),
                  "has_energy": bool(model.has_energy)},
        "state": _state_doc(sim.state),
    }
    try:
        write_text_atomic(manifest_path(key), json.dumps(doc))
    except UsageError:
        pass  # an unwritable cache is skipped: it is only a cache


def _state_doc(state: InitialState) -> dict:
    # json writes floats with repr (exact round trip) and NaN as NaN
    return {"t0": float(state.t0), "q0": list(map(float, state.q0)),
            "q_dot0": list(map(float, state.q_dot0)),
            "q_given": list(map(float, state.q_given)),
            "q_dot_given": list(map(float, state.q_dot_given)),
            "solved": list(state.solved),
            "moved": [[name, float(a), float(b)] for name, a, b in state.moved],
            "residuals": {k: float(v) for k, v in state.residuals.items()},
            "notes": list(state.notes),
            "warnings": [w.as_dict() for w in state.warnings]}


def _state_from(doc: dict) -> InitialState:
    def arr(key):
        return np.array(doc[key], dtype=float)

    return InitialState(t0=float(doc["t0"]), q0=arr("q0"), q_dot0=arr("q_dot0"),
                        q_given=arr("q_given"), q_dot_given=arr("q_dot_given"),
                        solved=list(doc["solved"]),
                        moved=[(name, float(a), float(b)) for name, a, b in doc["moved"]],
                        residuals={k: float(v) for k, v in doc["residuals"].items()},
                        notes=list(doc["notes"]),
                        warnings=[InitialWarning.from_dict(w) for w in doc["warnings"]])


# --- the entry point ------------------------------------------------------------------------
def run_file(path: Path, overrides: dict[str, str], output: Path | None = None,
             request: RunRequest | None = None, warn: Callable[[str], None] | None = None,
             **options) -> RunResult:
    """``cdyn run``: :func:`cdyn.engine.run.simulate.run` of a spec file, warm when the cache has
    its input, else cold (and then remembered for the next run).

    Parameters
    ----------
    path : Path
        The spec file.
    overrides : dict of str to str
        ``--set NAME=VALUE``.
    warn : callable, optional
        Called with each of the spec's warnings before the run.
    **options
        Passed to :func:`cdyn.engine.run.simulate.run` (progress, checkpoint_every, resume).
    """
    from cdyn.engine.run.simulate import run

    warn = warn or (lambda _: None)
    path = Path(path)
    key, warm = lookup(path, overrides)
    if warm is not None and request is not None and request.sensitivities:
        # the derivatives are derived from the symbolic model, which a warm run has not
        warm = None
    if warm is not None:
        for warning in warm.spec.warnings:
            warn(warning)
        return run(warm.spec, output, request, model=warm.model, state=warm.state, **options)
    from cdyn.engine.spec.document import load_spec

    spec = load_spec(path, overrides)
    for warning in spec.warnings:
        warn(warning)
    # The key of the text parsed (the file may have changed since the lookup read it).
    key = input_key(spec.text.encode("utf-8"), str(path), overrides) if key else None

    def remember(sim):
        if key is not None:
            save(key, spec, sim)

    return run(spec, output, request, on_simulation=remember, **options)
