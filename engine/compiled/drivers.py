"""The drivers library: DOP853, RK45, Radau IIA, Eq. (5) and the formulations in C,
compiled once for every model (``csrc/cdyn_drivers.c``; each model's library carries only
its own functions and their descriptor, ``csrc/cdyn_model.h``).

Where it comes from, in order (:func:`drivers`):

1. installed: ``setup.py`` builds it as an optional extension next to this module
   (``_drivers<EXT_SUFFIX>``; loaded with ctypes, never imported), at install time, also
   by an editable install;
2. cached: ``<cache>/drivers/<key>.so``, compiled by an earlier run (key: the digest and
   the compiler's identity);
3. built: compiled now into that cache file (about 1.3 s of gcc at -O2), when there is no
   installed library (an install without a compiler) or its digest is not that of the
   sources on disk (an editable install whose C changed since).

A library is used only when the digest it reports (``cdyn_drivers_digest()``, defined when
it was compiled) is the digest it is asked for: :func:`.sources.drivers_digest` of the
sources for a new model, the digest a cached model was built against (it reports it too)
for a model loaded from the cache, so a warm run hashes no C source. Loaded once per
process and digest.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import hashlib
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

from cdyn.engine.compiled import sources
from cdyn.engine.compiled.cache import cache_dir
from cdyn.engine.compiled.constants import Unsupported
from cdyn.engine.compiled.structs import DRIVER_ARGS, layout_problem
from cdyn.engine.compiled.toolchain import compile_library, compiler, toolchain_text

#: The installed library's module name (setup.py's Extension: cdyn.engine.compiled._drivers).
INSTALLED_NAME = "_drivers"
#: Where the installed library is: next to this module (in the source tree for an
#: editable install, in site-packages otherwise).
PACKAGE_FOLDER = Path(__file__).resolve().parent
#: The three origins of a drivers library (see the module docstring).
INSTALLED, CACHED, BUILT = "installed", "cached", "built"

#: C signature of Radau's Jacobian callback: (t, y (ny,), J (ny*ny, row-major) out) -> 0 if
#: set.
JACOBIAN_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double,
                                     ctypes.POINTER(ctypes.c_double),
                                     ctypes.POINTER(ctypes.c_double))


@dataclasses.dataclass(frozen=True)
class Drivers:
    """A loaded drivers library.

    Attributes
    ----------
    lib : ctypes.CDLL
    path : Path
    digest : str
        The digest of the sources and flags it was compiled from.
    origin : {"installed", "cached", "built"}
        Where this process found it (``built``: compiled by this process).
    """

    lib: ctypes.CDLL
    path: Path
    digest: str
    origin: str


#: Drivers loaded in this process, by digest.
_LOADED: dict[str, Drivers] = {}


@functools.cache
def source_digest() -> str:
    """The digest of the drivers' sources on disk (hashed once per process)."""
    return sources.drivers_digest()


def installed_path(folder: Path = PACKAGE_FOLDER) -> Path | None:
    """The installed drivers library in ``folder``, or None."""
    for suffix in EXTENSION_SUFFIXES:
        path = folder / f"{INSTALLED_NAME}{suffix}"
        if path.is_file():
            return path
    return None


def cached_path(digest: str, cc: str) -> Path:
    """Where the drivers of ``digest`` compiled by ``cc`` are kept in the cache."""
    key = hashlib.sha256(f"{digest}\n{toolchain_text(cc)}".encode()).hexdigest()[:32]
    return cache_dir() / "drivers" / f"{key}.so"


def drivers(digest: str | None = None, installed: Path = PACKAGE_FOLDER) -> Drivers:
    """The drivers library of ``digest`` (default: the sources on disk), loaded; see the
    module docstring for where it is looked for (``installed``: the folder of the
    installed library).

    Raises
    ------
    Unsupported
        No library of that digest and none can be compiled (no C compiler, a failed
        compilation, or a digest that is not the sources' any more).
    """
    digest = digest or source_digest()
    found = _LOADED.get(digest)
    if found is not None:
        return found
    found = _open(installed_path(installed), digest, INSTALLED)
    if found is None:
        cc = compiler()
        if cc is None:
            raise Unsupported("no C compiler found (cc, gcc or clang on PATH, or $CC)")
        path = cached_path(digest, cc)
        found = _open(path, digest, CACHED)
        if found is None:
            if digest != source_digest():
                raise Unsupported(f"no drivers library of digest {digest[:12]} (the C sources "
                                  "changed since)")
            flags = [*sources.DRIVER_COMPILE_FLAGS, *sources.DRIVER_LINK_FLAGS,
                     sources.digest_define(digest)]
            compile_library(cc, flags, sources.CSRC / sources.DRIVERS_UNIT, path)
            found = _open(path, digest, BUILT)
            if found is None:
                raise Unsupported(f"cannot load the drivers library {path}")
    _declare(found.lib)
    _LOADED[digest] = found
    return found


def installed_state(folder: Path = PACKAGE_FOLDER) -> str:
    """What ``cdyn cache info`` says of the installed drivers library: ``none``, or its path
    and whether it is current (its digest is that of the sources on disk) or stale (a
    cached build is used instead)."""
    path = installed_path(folder)
    if path is None:
        return "none (compiled into the cache on first use)"
    try:
        current = library_digest(ctypes.CDLL(str(path))) == source_digest()
    except OSError:
        current = False
    return f"{path} ({'current' if current else 'stale: a cached build is used'})"


def library_digest(lib: ctypes.CDLL) -> str | None:
    """The digest a drivers library reports (None when it has none)."""
    try:
        fn = lib.cdyn_drivers_digest
    except AttributeError:
        return None
    fn.argtypes, fn.restype = [], ctypes.c_char_p
    value = fn()
    return value.decode("ascii", "replace") if value else None


def _open(path: Path | None, digest: str, origin: str) -> Drivers | None:
    """The library at ``path`` if it reports ``digest`` and contract/abi.py's struct layout;
    None when it is missing, foreign or stale (a damaged or stale cache file is removed;
    the installed one is left alone).

    Raises
    ------
    Unsupported
        A library this process just compiled (``origin`` BUILT) from the sources on disk
        has another struct layout than abi.py's: the committed header is stale, and no
        rebuild can help (the message says how to regenerate it).
    """
    if path is None or not path.is_file():
        return None
    problem = None
    try:
        lib = ctypes.CDLL(str(path))
        ok = library_digest(lib) == digest
        if ok:
            problem = layout_problem(lib)
            ok = problem is None
    except OSError:
        ok = False
    if not ok and origin != INSTALLED:
        path.unlink(missing_ok=True)
    if problem is not None and origin == BUILT:
        raise Unsupported(f"the drivers library compiled from {sources.CSRC} cannot be "
                          f"used: {problem}")
    return Drivers(lib, path, digest, origin) if ok else None


def _declare(lib: ctypes.CDLL) -> None:
    """The argument and result types of the drivers' exported functions (each takes the
    model's descriptor first; cdyn_radau5 finds it in its workspace)."""
    vp, dbl, lng = ctypes.c_void_p, ctypes.c_double, ctypes.c_long
    lib.cdyn_sizes.argtypes = [vp, vp]
    for entry in DRIVER_ARGS:  # (descriptor, run struct, its argument struct)
        getattr(lib, entry).argtypes = [vp, vp, vp]
    lib.cdyn_radau_new.argtypes = [vp]
    lib.cdyn_radau_new.restype = vp
    lib.cdyn_radau_free.argtypes = [vp]
    lib.cdyn_radau_free.restype = None
    lib.cdyn_set_stream_pause.argtypes = [ctypes.c_int]
    lib.cdyn_set_stream_pause.restype = None
    lib.cdyn_set_envelope_min_m.argtypes = [ctypes.c_int]
    lib.cdyn_set_envelope_min_m.restype = ctypes.c_int
    lib.cdyn_radau_set_band_min.argtypes = [ctypes.c_int]
    lib.cdyn_radau_set_band_min.restype = ctypes.c_int
    lib.cdyn_band_solve_test.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, vp, vp,
                                         ctypes.c_int]
    lib.cdyn_band_solve_test.restype = ctypes.c_int
    lib.cdyn_band_jacobian_test.argtypes = [vp, vp, vp, dbl, vp, vp, vp]
    lib.cdyn_band_jacobian_test.restype = ctypes.c_int
    lib.cdyn_cv_set_ratio.argtypes = [dbl]
    lib.cdyn_cv_set_ratio.restype = None
    lib.cdyn_set_jacobian_callback.argtypes = [JACOBIAN_CALLBACK]
    lib.cdyn_set_jacobian_callback.restype = None
    lib.cdyn_jacobian.argtypes = [vp, vp, vp, dbl, vp, ctypes.c_int, vp, vp]
    lib.cdyn_rhs.argtypes = [vp, vp, vp, dbl, vp, vp, vp, vp, vp]
    lib.cdyn_terms_dense.argtypes = [vp, dbl] + [vp] * 7
    lib.cdyn_constraint_nonzeros.argtypes = [vp, dbl] + [vp] * 4
    # the workspace's bytes (its block; with a formulation's own buffers): [block, total]
    lib.cdyn_ws_bytes.argtypes = [vp, ctypes.c_int, vp]
    lib.cdyn_residuals.argtypes = [vp, lng] + [vp] * 7
    lib.cdyn_energy.argtypes = [vp, dbl] + [vp] * 4
    lib.cdyn_energy_samples.argtypes = [vp, lng] + [vp] * 5
    # forward sensitivities (csrc/uk_sens.c): a descriptor's copy with them attached
    lib.cdyn_sens_attach.argtypes = [vp, vp, ctypes.c_int, vp, dbl]
    lib.cdyn_sens_attach.restype = vp
    lib.cdyn_sens_detach.argtypes = [vp]
    lib.cdyn_sens_detach.restype = None
    for f in (lib.cdyn_sizes, lib.cdyn_dop853, lib.cdyn_rk45, lib.cdyn_radau5, lib.cdyn_rhs,
              lib.cdyn_jacobian, lib.cdyn_terms_dense, lib.cdyn_constraint_nonzeros,
              lib.cdyn_residuals, lib.cdyn_energy,
              lib.cdyn_energy_samples, lib.cdyn_ws_bytes):
        f.restype = ctypes.c_int
