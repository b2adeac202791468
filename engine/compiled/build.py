"""Building a model's library: generate the C source, compile it, keep it in the cache.

The cache key hashes the expressions, the templates, the compiler and cdyn's version, so a
later run of the same model loads the library (milliseconds) instead of compiling it. Why
C and not numba (both measured on this machine, Example 1): a cold build here is one gcc
call (~0.3 s for Example 1) where numba needs ~3.5 s of JIT for the same code and adds a
0.36 s import to every warm run (a warm cdyn run of Example 1 has ~1 s in all); gcc is
present on every machine of this project's kind, and when no compiler is found the Python
backend runs instead.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import time

from cdyn.engine.compiled.cache import cache_dir
from cdyn.engine.compiled.constants import CFLAGS, TEMPLATES, Unsupported
from cdyn.engine.compiled.library import CompiledLibrary, load, loaded
from cdyn.engine.compiled.toolchain import compiler, toolchain_text

#: Seconds a compilation may take before it is given up (Unsupported).
COMPILE_TIMEOUT_S = 600
#: Characters of the compiler's error output kept in the message.
COMPILER_ERROR_CHARS = 2000
#: Models with at most this many coordinates are compiled at -O1 instead of -O2. Their
#: source is mostly the fixed drivers (1870 lines for Example 1), so the compilation costs
#: the same for every small model: measured on Example 1 (gcc 12, user CPU), -O2 1.15 s,
#: -O1 0.65 s, -O0 0.21 s, about half of a cold run's CPU; integration at -O1 took 1.1 x
#: the time of -O2 (0.35 s vs 0.31 s for its 15358 steps), at -O0 3.5 x. IEEE semantics
#: are kept at either level (-ffp-contract=off -fno-fast-math): the same numbers.
SMALL_MODEL_MAX_N = 8
#: The flags of a small model's library.
SMALL_MODEL_CFLAGS = tuple("-O1" if flag == "-O2" else flag for flag in CFLAGS)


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

    started = time.perf_counter()
    cc = compiler()
    if cc is None:
        raise Unsupported("no C compiler found (cc, gcc or clang on PATH, or $CC)")
    source = ModelSource(model, jacobian)
    flags = SMALL_MODEL_CFLAGS if model.n <= SMALL_MODEL_MAX_N else CFLAGS
    key_text = "\n".join([source.key_text(), *(path.read_text() for path in TEMPLATES),
                          toolchain_text(cc), " ".join(flags)])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:32]
    if loaded(key) is not None:
        return loaded(key)
    lib_path = cache_dir() / "models" / f"{key}.so"
    hit = lib_path.is_file()
    if not hit:
        _compile(cc, source.generate(), key, flags)
    library = load(model, key, source.jacobian, hit, started)
    if library is None:
        raise Unsupported(f"cannot load {lib_path}")
    return library


def _compile(cc: str, code: str, key: str, flags: tuple[str, ...] = CFLAGS) -> None:
    """Compile ``code`` into the cache as ``models/<key>.so`` (and keep ``<key>.c``)."""
    folder = cache_dir() / "models"
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=folder)
        os.close(fd)
        with tempfile.NamedTemporaryFile("w", suffix=".c", dir=folder, delete=False) as src:
            src.write(code)
    except OSError as exc:  # e.g. $CDYN_CACHE_DIR names a file, or a read-only disk
        if tmp is not None:
            os.unlink(tmp)
        raise Unsupported(f"cannot write the cache folder {folder}: "
                          f"{exc.strerror or exc}") from None
    try:
        proc = subprocess.run([cc, *flags, "-o", tmp, src.name, "-lm"],
                              capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S)
        if proc.returncode != 0:
            raise Unsupported(f"C compilation failed: "
                              f"{proc.stderr.strip()[:COMPILER_ERROR_CHARS]}")
        # atomic: a concurrent run sees all or nothing; the source stays for inspection
        os.replace(src.name, folder / f"{key}.c")
        os.replace(tmp, folder / f"{key}.so")
    finally:
        for leftover in (tmp, src.name):
            if os.path.exists(leftover):
                os.unlink(leftover)
