"""Building a model's library: generate the C source, compile it, keep it in the cache.

The cache key hashes the expressions, the drivers' digest, the compiler and its flags and
cdyn's version, so a later run of the same model loads the library (milliseconds) instead
of compiling it. A model's library holds only its generated functions and their
descriptor (~60 lines for Example 1: ~0.05 s of gcc at -O2); the drivers that integrate
it (DOP853, RK45, Radau, the formulations: ~2200 lines) are one library compiled once for
every model (:mod:`.drivers`: at install time, else once into the cache). The two are
joined by function pointers in the descriptor, not by linking the model against the
drivers: a model library then needs nothing but libm, loads wherever the drivers came
from (installed or cached) and is checked against them by the digest it reports.

Why C and not numba (both measured on this machine, Example 1): a cold build here is one gcc
call where numba needs ~3.5 s of JIT for the same code and adds a 0.36 s import to every
warm run; gcc is present on every machine of this project's kind, and when no compiler is
found the Python backend runs instead.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from pathlib import Path

from cdyn.engine.compiled.cache import cache_dir
from cdyn.engine.compiled.constants import CFLAGS, CODEGEN_VERSION, Unsupported
from cdyn.engine.compiled.drivers import drivers, source_digest
from cdyn.engine.compiled.library import CompiledLibrary, load, loaded
from cdyn.engine.compiled.toolchain import compile_library, compiler, toolchain_text


def build(model, jacobian: bool = False) -> CompiledLibrary:
    """Generate, compile (or find in the cache) and load the library of ``model``.

    Parameters
    ----------
    model : LambdifiedModel
    jacobian : bool
        Also generate the analytic Jacobian of the acceleration (a check of the one runs
        use; only for n <= ANALYTIC_JACOBIAN_MAX_N).

    Raises
    ------
    Unsupported
        No C compiler, an expression without a C translation, or a failed compilation.
    """
    # sympy: only when the cache has to be consulted by model (a warm run loads by key)
    from cdyn.engine.compiled.codegen import ModelSource

    return build_source(lambda: ModelSource(model, jacobian), model)


def build_source(make_source, model, model_of=None) -> CompiledLibrary:
    """The one pipeline of every model library: its key (the source's ``key_text()``,
    the drivers' digest, the toolchain and the flags), the library loaded in this process
    under that key, else the cached file, else ``source.generate(digest)`` compiled into
    the cache; then loaded for ``model``.

    Parameters
    ----------
    make_source : callable
        () -> the source (a ModelSource or one like it: ``key_text()``,
        ``generate(digest)``, ``jacobian`` when it has one), made after the compiler is
        found (so a machine without one is told so first).
    model
        What :func:`~cdyn.engine.compiled.library.load` reads the sizes and names from.
    model_of : callable, optional
        source -> what load reads instead of ``model`` (an active set's sizes).

    Raises
    ------
    Unsupported
        No C compiler, a failed compilation, or a library that does not load.
    """
    started = time.perf_counter()
    cc = compiler()
    if cc is None:
        raise Unsupported("no C compiler found (cc, gcc or clang on PATH, or $CC)")
    source = make_source()
    digest = source_digest()
    key_text = "\n".join([source.key_text(), f"drivers {digest}", toolchain_text(cc),
                          " ".join(CFLAGS)])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:32]
    if loaded(key) is not None:
        return loaded(key)
    drivers(digest)  # found or compiled once, before the model (whose build is then ~0.05 s)
    lib_path = cache_dir() / "models" / f"{key}.so"
    hit = lib_path.is_file()
    if not hit:
        _compile(cc, source.generate(digest), key)
    if model_of is not None:
        model = model_of(source)
    library = load(model, key, getattr(source, "jacobian", False), hit, started)
    if library is None:
        raise Unsupported(f"cannot load {lib_path}")
    return library


def build_family(model) -> CompiledLibrary:
    """Generate, compile (or find in the cache) and load the library of a templated family
    (:class:`~cdyn.engine.numeric.family_model.FamilyModel`). Its key hashes the templates,
    never N: every N of the family loads the same file (see :mod:`.family_codegen`).

    Raises
    ------
    Unsupported
        As :func:`build`.
    """
    from cdyn.engine.compiled.family_codegen import FamilySource

    started = time.perf_counter()
    cc = compiler()
    if cc is None:
        raise Unsupported("no C compiler found (cc, gcc or clang on PATH, or $CC)")
    digest = source_digest()
    # the derivation's and the generators' sources, as a model's key (codegen.py's)
    engine = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for package in ("model", "compiled"):
        for path in sorted((engine / package).glob("*.py")):
            h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    key_text = "\n".join([f"family codegen {CODEGEN_VERSION} sources {h.hexdigest()}",
                          model.template.key_text(),
                          f"drivers {digest}", toolchain_text(cc), " ".join(CFLAGS)])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:32]
    if loaded(key, model.n) is not None:
        return loaded(key, model.n)
    drivers(digest)
    lib_path = cache_dir() / "models" / f"{key}.so"
    hit = lib_path.is_file()
    if not hit:
        _compile(cc, FamilySource(model.template).generate(digest), key)
    library = load(model, key, False, hit, started)
    if library is None:
        raise Unsupported(f"cannot load {lib_path}")
    return library


def _compile(cc: str, code: str, key: str) -> None:
    """Compile ``code`` into the cache as ``models/<key>.so`` (and keep ``<key>.c``)."""
    folder = cache_dir() / "models"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", suffix=".c", dir=folder, delete=False) as src:
            src.write(code)
    except OSError as exc:  # e.g. $CDYN_CACHE_DIR names a file, or a read-only disk
        raise Unsupported(f"cannot write the cache folder {folder}: "
                          f"{exc.strerror or exc}") from None
    try:
        compile_library(cc, list(CFLAGS), Path(src.name), folder / f"{key}.so")
        # the source stays for inspection
        os.replace(src.name, folder / f"{key}.c")
    finally:
        if os.path.exists(src.name):
            os.unlink(src.name)


def build_sensitivities(model) -> CompiledLibrary:
    """The sensitivity library of ``model`` (LambdifiedModel): its own library's code and
    the derivatives of its forward sensitivities (:mod:`.sens_codegen`), generated,
    compiled (or found in the cache) and loaded; a library apart from the model's plain
    one, which stays as it is.

    Raises
    ------
    Unsupported
        As :func:`build`.
    """
    from cdyn.engine.compiled.sens_codegen import SensitivitySource

    # a fit runs one model object many times: its library is looked up once (hashing
    # the generator's sources for the key costs ~10 ms a run)
    known = model.__dict__.get("sensitivity_library")
    if known is not None:
        return known
    library = build_source(lambda: SensitivitySource(model), model)
    if library.sens_model is None:
        raise Unsupported(f"cannot load the sensitivity library {library.path.name}")
    model.__dict__["sensitivity_library"] = library
    return library
