"""The compiled backend: Eq. (5), DOP853 and Radau IIA in C, generated per model and cached.

From the symbolic M, Q, A, b (and phi, [phi_dot; psi], the invariants) :mod:`.codegen`
writes C source with common subexpressions eliminated (``sympy.cse``; structurally zero
entries are never computed) and prepends it to the templates in ``csrc/`` (``uk_dop853.c``:
the Udwadia-Kalaba acceleration with a hand-written Cholesky and a Jacobi-SVD fallback, and
a port of scipy's DOP853 with dense output; ``uk_radau5.c``: Radau IIA of order 5 after
Hairer & Wanner; ``uk_cvel.c``: the constraint-velocity formulation's dependent velocities
and its re-partition check) and compiles it with the system C compiler into a shared library
kept in the user cache folder (``cdyn cache clear`` empties it), keyed by a hash of the
expressions, the template, the compiler and cdyn's version. A later run of the same model
loads the library with ctypes (milliseconds) instead of compiling it; this module itself
needs no sympy (:func:`load` is what a warm run, engine/warm.py, calls).

Why C and not numba (both measured on this machine, Example 1): a cold build here is one
gcc call (~0.3 s for Example 1) where numba needs ~3.5 s of JIT for the same code and adds a
0.36 s import to every warm run (a warm cdyn run of Example 1 has ~1 s in all); gcc is
present on every machine of this project's kind, and when no compiler is found the Python
backend runs instead.

The driver (:func:`integrate`) mirrors :func:`cdyn.engine.integrate.driver.integrate`: every
accepted state is checked for NaN/Inf, ``max_steps`` is exact, ``max_wall_time`` and
SIGINT/SIGTERM are honoured between chunks of steps (each chunk is sized to take ~0.1 s), the
samples come from each step's dense output and the same :class:`Trajectory` is returned with
the same failure messages.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from cdyn.engine.formulations.constraint_velocity import REPARTITION_RATIO as CV_REPARTITION_RATIO
from cdyn.engine.integrate.driver import (
    PENDING_SIGNALS,
    Interrupted,
    Trajectory,
    work_limit_message,
)
from cdyn.engine.numeric.dynamics import DynamicsError, RankLossError, SingularMassError, _fmt_vec
from cdyn.engine.spec.options import ANALYTIC_JACOBIAN_MAX_N  # noqa: F401  (codegen reads it here)

#: Bump when the generated code changes meaning (part of the cache key).
CODEGEN_VERSION = 5
#: The hand-written C, in the order it follows the generated code: Eq. (5) and DOP853, then
#: Radau IIA (it uses the first file's workspace and right-hand side), then the
#: constraint-velocity formulation (it uses the LU of the second).
TEMPLATES = tuple(Path(__file__).with_name("csrc") / name
                  for name in ("uk_dop853.c", "uk_radau5.c", "uk_cvel.c"))
TEMPLATE = TEMPLATES[0]
#: -z defs: a library with an unresolved symbol fails to link (and is never cached) instead
#: of failing when it is loaded.
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=gnu99", "-ffp-contract=off", "-fno-fast-math",
          "-Wl,-z,defs")
#: Formulations the C code evaluates itself (Baumgarte adds its b correction in C;
#: constraint-velocity solves its dependent velocities in C, and its dependent set is
#: chosen by the Python formulation object at the start and at each restart).
FORMULATIONS = {"standard": 0, "baumgarte": 1, "constraint-velocity": 2}
#: Methods each formulation runs with in C.
FORMULATION_METHODS = {"standard": ("DOP853", "Radau"), "baumgarte": ("DOP853", "Radau"),
                       "constraint-velocity": ("DOP853", "Radau")}
METHODS = ("DOP853", "Radau")
#: Target wall time of one chunk of steps (the signal / wall-time check interval).
CHUNK_SECONDS = 0.1

ST_DONE, ST_PAUSE, ST_TOO_SMALL, ST_STATE_NONFINITE = 0, 1, 2, 3
ST_ACC_NONFINITE, ST_M_NONFINITE, ST_M_NOT_PD, ST_NO_MEMORY = 4, 5, 6, 7
ST_DEP_NONFINITE, ST_RESTART = 8, 9


class Unsupported(Exception):
    """The compiled backend does not apply (the message says why)."""


class _Run(ctypes.Structure):
    _fields_ = [(k, ctypes.c_double) for k in
                ("t", "t1", "h_abs", "rtol", "atol", "alpha", "beta", "err_t")] + \
               [(k, ctypes.c_long) for k in
                ("nfev", "n_steps", "max_steps", "chunk_end", "next_sample", "n_samples",
                 "n_logged")] + \
               [("formulation", ctypes.c_int), ("have_f", ctypes.c_int)] + \
               [(k, ctypes.c_long) for k in ("njev", "nlu", "n_jac_fallback")] + \
               [("ny", ctypes.c_int)]


# --- the cache folder ---------------------------------------------------------------------
def cache_dir() -> Path:
    """``$CDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/cdyn``, else ``~/.cache/cdyn``."""
    if os.environ.get("CDYN_CACHE_DIR"):
        return Path(os.environ["CDYN_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cdyn"


def cache_entries() -> list[Path]:
    folder = cache_dir() / "models"
    return sorted(folder.glob("*.so")) if folder.is_dir() else []


def clear_cache() -> tuple[int, int]:
    """Remove every cached build and every warm-run manifest (engine/warm.py); returns
    (files removed, bytes freed)."""
    count = size = 0
    for name in ("models", "runs"):
        folder = cache_dir() / name
        if folder.is_dir():
            for path in folder.iterdir():
                if path.is_file():
                    size += path.stat().st_size
                    path.unlink()
                    count += 1
            shutil.rmtree(folder, ignore_errors=True)
    return count, size


def compiler() -> str | None:
    """The C compiler: ``$CC`` or the first of cc, gcc, clang on PATH (None if none)."""
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    return None


# --- building and loading -------------------------------------------------------------------
class CompiledBackend:
    """A loaded shared library for one model (see the module docstring).

    Attributes
    ----------
    path : Path
        The cached library.
    cache_hit : bool
        True when the library was found in the cache (no compilation in this process).
    has_jacobian : bool
        Whether the library has the analytic Jacobian of the acceleration (Radau).
    build_s : float
        Time spent generating and compiling (0 on a cache hit, apart from hashing).
    """

    def __init__(self, model, lib: ctypes.CDLL, path: Path, cache_hit: bool, build_s: float,
                 jacobian: bool = False):
        self.model = model
        self.has_jacobian = jacobian
        self.n, self.m, self.h = model.n, model.m, model.h
        self.n_invariants = len(model.invariant_names)
        self.lib, self.path, self.cache_hit, self.build_s = lib, path, cache_hit, build_s
        self.key = Path(path).stem  # the cache key (the library's file name)
        sizes = np.zeros(6, dtype=np.intc)
        lib.cdyn_sizes(sizes.ctypes.data_as(ctypes.c_void_p))
        expected = [self.n, self.m, self.h, len(model.p), self.n_invariants]
        if sizes[:5].tolist() != expected:  # a stale or foreign library: never trust it
            raise Unsupported(f"cached library {path} has sizes {sizes[:5].tolist()}, "
                              f"expected {expected}")
        vp, dbl, lng = ctypes.c_void_p, ctypes.c_double, ctypes.c_long
        lib.cdyn_dop853.argtypes = [vp] * 11
        lib.cdyn_radau5.argtypes = [vp] * 12
        lib.cdyn_radau5.restype = ctypes.c_int
        lib.cdyn_radau_new.argtypes = []
        lib.cdyn_radau_new.restype = vp
        lib.cdyn_radau_free.argtypes = [vp]
        lib.cdyn_radau_free.restype = None
        lib.cdyn_set_stream_pause.argtypes = [ctypes.c_int]
        lib.cdyn_set_stream_pause.restype = None
        lib.cdyn_cv_set_ratio.argtypes = [dbl]
        lib.cdyn_cv_set_ratio.restype = None
        lib.cdyn_set_jacobian_callback.argtypes = [JACOBIAN_CALLBACK]
        lib.cdyn_set_jacobian_callback.restype = None
        lib.cdyn_jacobian.argtypes = [vp, vp, dbl, vp, ctypes.c_int, vp, vp]
        lib.cdyn_jacobian.restype = ctypes.c_int
        lib.cdyn_rhs.argtypes = [vp, vp, dbl, vp, vp, vp, vp, vp]
        lib.cdyn_terms_dense.argtypes = [dbl] + [vp] * 7
        lib.cdyn_residuals.argtypes = [lng] + [vp] * 7
        for f in (lib.cdyn_dop853, lib.cdyn_rhs, lib.cdyn_terms_dense, lib.cdyn_residuals):
            f.restype = ctypes.c_int
        for f in (lib.cdyn_position_jac, lib.cdyn_velocity_jac):
            f.argtypes = [dbl] + [vp] * 5
            f.restype = None
        # The derivatives of M, Q, A, b for the analytic Jacobian (libraries of n <= 8).
        self._term_derivatives = getattr(lib, "cdyn_term_derivatives", None)
        if self._term_derivatives is not None:
            self._term_derivatives.argtypes = [dbl] + [vp] * 4
            self._term_derivatives.restype = None
            n, m = self.n, self.m
            self._td_shapes = ([(n, n)] * (n + 2) + ([(m, n)] * (2 * n) if m else [])
                               + [(m, n)] * 2)

    def install(self, model) -> None:
        """Let ``model`` evaluate its constraints here (initial data, projections, q
        recovery): the same values as its lambdified functions, without generating them."""
        model.position_constraints = self.position_constraints
        model.velocity_constraints = self.velocity_constraints
        model.mass = self.mass
        if self._term_derivatives is not None and model.has_term_derivatives:
            model.term_derivatives = self.term_derivatives

    @staticmethod
    def uninstall(model) -> None:
        """Undo :meth:`install` (the model's own generated functions are used again)."""
        for name in ("position_constraints", "velocity_constraints", "mass",
                     "term_derivatives"):
            if model.__dict__.get(name) is not None and \
                    getattr(model.__dict__[name], "__self__", None).__class__ is CompiledBackend:
                del model.__dict__[name]

    def mass(self, t, q, q_dot, p):
        """(M (n, n),) — as ``LambdifiedModel.mass``."""
        return (self.terms(t, q, q_dot, p)[0],)

    def position_constraints(self, t, q, q_dot, p):
        """(phi (h,), phi_q (h, n)) — as ``LambdifiedModel.position_constraints``."""
        phi, PJ = np.zeros(self.h), np.zeros((self.h, self.n))
        self._call(self.lib.cdyn_position_jac, t, q, q_dot, p, phi, PJ)
        return phi, PJ

    def velocity_constraints(self, t, q, q_dot, p):
        """([phi_dot; psi] (m,), its q_dot-Jacobian (m, n))."""
        g, J = np.zeros(self.m), np.zeros((self.m, self.n))
        self._call(self.lib.cdyn_velocity_jac, t, q, q_dot, p, g, J)
        return g, J

    def term_derivatives(self, t, q, q_dot, p) -> list[np.ndarray]:
        """The list ``LambdifiedModel.term_derivatives`` returns (same order and shapes),
        evaluated by the library."""
        sizes = [r * c for r, c in self._td_shapes]
        D = np.zeros(sum(sizes))
        with np.errstate(all="ignore"):
            self._term_derivatives(float(t), _ptr(np.ascontiguousarray(q, dtype=float)),
                                   _ptr(np.ascontiguousarray(q_dot, dtype=float)),
                                   _ptr(np.ascontiguousarray(p, dtype=float)), _ptr(D))
        out, k = [], 0
        for (r, c), size in zip(self._td_shapes, sizes, strict=True):
            out.append(D[k:k + size].reshape(r, c))
            k += size
        return out

    def _call(self, fn, t, q, q_dot, p, out1, out2):
        with np.errstate(all="ignore"):
            fn(float(t), _ptr(np.ascontiguousarray(q, dtype=float)),
               _ptr(np.ascontiguousarray(q_dot, dtype=float)),
               _ptr(np.ascontiguousarray(p, dtype=float)), _ptr(out1), _ptr(out2))

    # --- Python-callable evaluations (same values as the C integrator uses) --------------
    def terms(self, t, q, q_dot, p):
        """(M (n,n), Q (n,), A (m,n), b (m,)) — a drop-in for ``LambdifiedModel.dynamics``."""
        n, m = self.n, self.m
        M, Q = np.empty((n, n)), np.empty(n)
        A, b = np.empty((m, n)), np.empty(m)
        self.lib.cdyn_terms_dense(float(t), _ptr(np.ascontiguousarray(q, dtype=float)),
                                  _ptr(np.ascontiguousarray(q_dot, dtype=float)),
                                  _ptr(np.ascontiguousarray(p, dtype=float)),
                                  _ptr(M), _ptr(Q), _ptr(A), _ptr(b))
        return M, Q, A, b

    def rhs_function(self, p, formulation: str = "standard", alpha: float = 1.0,
                     beta: float = 1.0, partition=None
                     ) -> Callable[[float, np.ndarray], np.ndarray]:
        """f(t, y) of the first-order system; raises DynamicsError like the Python RHS.

        ``partition`` is the constraint-velocity formulation object (its current dependent
        set and last dependent velocities are read at each call); required for that
        formulation."""
        run = _Run(formulation=FORMULATIONS[formulation], alpha=alpha, beta=beta)
        p = np.ascontiguousarray(p, dtype=float)
        err = np.empty(2 * self.n)
        if formulation != "constraint-velocity":
            partition = None
        elif partition is None:
            raise ValueError("the constraint-velocity right-hand side needs its partition")

        def rhs(t, y):
            y = np.ascontiguousarray(y, dtype=float)
            f = np.empty(2 * self.n)
            index, qd_dep = _partition_arrays(partition, self.n)
            run.ny = len(y)
            st = self.lib.cdyn_rhs(ctypes.byref(run), _ptr(p), float(t), _ptr(y), _ptr(f),
                                   _ptr(err), _ptr(index), _ptr(qd_dep))
            if st:
                raise DynamicsError(self._dynamics_message(st, run.err_t, err, p))
            if partition is not None:
                partition._qd_dep = qd_dep[:len(partition.dependent)].copy()
            return f[:len(y)]

        return rhs

    def jacobian(self, t, y, p, analytic: bool = True, formulation: str = "standard",
                 alpha: float = 1.0, beta: float = 1.0) -> np.ndarray:
        """d f/d y (2n, 2n) as the C Radau computes it: analytic where this library has it
        (formulation ``standard``) and it is finite, else column-wise finite differences.

        Raises
        ------
        DynamicsError
            The right-hand side fails at (t, y) or a perturbed state.
        """
        run = _Run(formulation=FORMULATIONS[formulation], alpha=alpha, beta=beta)
        J = np.empty((2 * self.n, 2 * self.n))
        err = np.empty(2 * self.n)
        p = np.ascontiguousarray(p, dtype=float)
        st = self.lib.cdyn_jacobian(ctypes.byref(run), _ptr(p), float(t),
                                    _ptr(np.ascontiguousarray(y, dtype=float)), int(analytic),
                                    _ptr(J), _ptr(err))
        if st:
            raise DynamicsError(self._dynamics_message(st, run.err_t, err, p))
        return J

    def residuals(self, t, q, q_dot, p):
        """phi (N,h), [phi_dot; psi] (N,m), invariants (N,k) at N samples."""
        t = np.ascontiguousarray(t, dtype=float)
        N = len(t)
        q = np.ascontiguousarray(q, dtype=float).reshape(N, self.n)
        q_dot = np.ascontiguousarray(q_dot, dtype=float).reshape(N, self.n)
        phi, g = np.empty((N, self.h)), np.empty((N, self.m))
        inv = np.empty((N, self.n_invariants))
        with np.errstate(all="ignore"):
            self.lib.cdyn_residuals(N, _ptr(t), _ptr(q), _ptr(q_dot),
                                    _ptr(np.ascontiguousarray(p, dtype=float)),
                                    _ptr(phi), _ptr(g), _ptr(inv))
        return phi, g, inv

    def _dynamics_message(self, status: int, t: float, y: np.ndarray, p) -> str:
        n = self.n
        q, q_dot = y[:n], y[n:]
        if status == ST_M_NONFINITE:
            return f"mass matrix is not finite at t={t:.17g}, q={_fmt_vec(q)}"
        if status == ST_M_NOT_PD:
            M = self.terms(t, q, q_dot, p)[0]
            return (f"mass matrix is not positive definite at t={t:.17g}, q={_fmt_vec(q)} "
                    f"(smallest eigenvalue {np.linalg.eigvalsh((M + M.T) / 2).min():.3e})")
        if status == ST_NO_MEMORY:
            return "out of memory in the compiled backend"
        if status == ST_DEP_NONFINITE:  # the Python formulation's message
            return f"dependent velocities are not finite at t={t:.17g}"
        return (f"the acceleration is not finite (NaN/Inf) at t={t:.17g}, q={_fmt_vec(q)}, "
                f"q_dot={_fmt_vec(q_dot)}")


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.c_void_p)


def _partition_arrays(partition, n: int) -> tuple[np.ndarray, np.ndarray]:
    """([r, dependent..., independent...] as C ints, the last dependent velocities (n,))
    of a constraint-velocity formulation object (zeros when there is none)."""
    index = np.zeros(1 + n, dtype=np.intc)
    qd_dep = np.zeros(max(n, 1))
    if partition is not None:
        dep = np.asarray(partition.dependent, dtype=int)
        ind = np.asarray(partition.independent, dtype=int)
        index[0] = len(dep)
        index[1:1 + len(dep)] = dep
        index[1 + len(dep):1 + n] = ind
        qd_dep[:len(dep)] = np.asarray(partition._qd_dep, dtype=float)[:len(dep)]
    return index, qd_dep


_LOADED: dict[str, CompiledBackend] = {}


def build(model, jacobian: bool = False) -> CompiledBackend:
    """Generate, compile (or find in the cache) and load the library of ``model``.

    Parameters
    ----------
    model : LambdifiedModel
    jacobian : bool
        Also generate the analytic Jacobian of the acceleration (used by Radau; only for
        n <= :data:`ANALYTIC_JACOBIAN_MAX_N`, else Radau differentiates numerically).

    Raises
    ------
    Unsupported
        No C compiler, an expression without a C translation, or a failed compilation.
    """
    from cdyn.engine.compiled.codegen import (
        ModelSource,  # sympy: only when the cache has to be consulted by model
    )

    started = time.perf_counter()
    cc = compiler()
    if cc is None:
        raise Unsupported("no C compiler found (cc, gcc or clang on PATH, or $CC)")
    source = ModelSource(model, jacobian)
    key_text = "\n".join([source.key_text(), *(path.read_text() for path in TEMPLATES),
                          toolchain_text(cc)])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:32]
    if key in _LOADED:
        return _LOADED[key]
    folder = cache_dir() / "models"
    lib_path = folder / f"{key}.so"
    hit = lib_path.is_file()
    if not hit:
        code = source.generate()
        tmp = None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(suffix=".so", dir=folder)
            os.close(fd)
            with tempfile.NamedTemporaryFile("w", suffix=".c", dir=folder,
                                             delete=False) as src:
                src.write(code)
        except OSError as exc:  # e.g. $CDYN_CACHE_DIR names a file, or a read-only disk
            if tmp is not None:
                os.unlink(tmp)
            raise Unsupported(f"cannot write the cache folder {folder}: "
                              f"{exc.strerror or exc}") from None
        try:
            proc = subprocess.run([cc, *CFLAGS, "-o", tmp, src.name, "-lm"],
                                  capture_output=True, text=True, timeout=600)
            if proc.returncode != 0:
                raise Unsupported(f"C compilation failed: {proc.stderr.strip()[:2000]}")
            # atomic: a concurrent run sees all or nothing; the source stays for inspection
            os.replace(src.name, folder / f"{key}.c")
            os.replace(tmp, lib_path)
        finally:
            for leftover in (tmp, src.name):
                if os.path.exists(leftover):
                    os.unlink(leftover)
    backend = load(model, key, source.jacobian, hit, started)
    if backend is None:
        raise Unsupported(f"cannot load {lib_path}")
    return backend


def toolchain_text(cc: str) -> str:
    """The compiler's identity (path, size, mtime) and flags: part of every cache key."""
    st = os.stat(cc)
    return "\n".join([cc, str(st.st_size), str(int(st.st_mtime)), " ".join(CFLAGS)])


def load(model, key: str, jacobian: bool, cache_hit: bool = True,
         started: float | None = None) -> CompiledBackend | None:
    """Load the cached library ``key`` for ``model`` (None when it is missing or damaged:
    a damaged entry is removed, never trusted). ``model`` needs only the numeric interface
    (n, m, h, p, invariant_names), so a warm run (engine/warm.py) loads it without sympy."""
    started = time.perf_counter() if started is None else started
    if key in _LOADED:
        return _LOADED[key]
    lib_path = cache_dir() / "models" / f"{key}.so"
    if not lib_path.is_file():
        return None
    try:
        lib = ctypes.CDLL(str(lib_path))
        backend = CompiledBackend(model, lib, lib_path, cache_hit,
                                  time.perf_counter() - started, jacobian)
    except (OSError, AttributeError, Unsupported):
        lib_path.unlink(missing_ok=True)
        return None
    _LOADED[key] = backend
    return backend


def applicability(formulation: str, method: str) -> str | None:
    """None when the compiled backend can run this configuration, else the reason."""
    if formulation not in FORMULATIONS:
        return (f"formulation '{formulation}' runs on the Python backend only "
                f"(compiled: {', '.join(FORMULATIONS)})")
    if method not in FORMULATION_METHODS[formulation]:
        return (f"method '{method}' runs on the Python backend only (compiled, formulation "
                f"{formulation}: {', '.join(FORMULATION_METHODS[formulation])})")
    return None


# --- the driver -----------------------------------------------------------------------------
#: Rows of the sample window of a streamed run (``sink_block``): 2 MB for n = 2.
STREAM_WINDOW_ROWS = 65536


class StreamOverflow(RuntimeError):
    """One step covered more sample times than the stream window holds."""


class StepLog(Sequence):
    """(t, h) of the accepted steps, stored as two arrays (a sequence of tuples to readers)."""

    def __init__(self, t: np.ndarray, h: np.ndarray):
        self.t_values, self.h_values = t, h

    def __len__(self):
        return len(self.t_values)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        return float(self.t_values[k]), float(self.h_values[k])


#: C signature of the Jacobian callback: (t, y (ny,), J (ny*ny, row-major) out) -> 0 if set.
JACOBIAN_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double,
                                     ctypes.POINTER(ctypes.c_double),
                                     ctypes.POINTER(ctypes.c_double))


def _jacobian_callback(jacobian: Callable, ny: int, pending: list):
    """Wrap ``jacobian(t, y) -> (ny, ny) or None`` for the C Radau. An exception cannot
    cross the C frames: numerical trouble returns 1 (C then uses finite differences) and a
    signal's Interrupted is kept in ``pending`` for the driver to raise when C returns."""
    def call(t, y_ptr, J_ptr):
        try:
            y = np.ctypeslib.as_array(y_ptr, shape=(ny,)).copy()
            J = jacobian(t, y)
            if J is None or not np.all(np.isfinite(J)):
                return 1
            np.ctypeslib.as_array(J_ptr, shape=(ny * ny,))[:] = np.asarray(J).ravel()
            return 0
        except (Interrupted, KeyboardInterrupt) as exc:
            pending.append(exc)
            return 1
        except (DynamicsError, ValueError, FloatingPointError, ZeroDivisionError,
                np.linalg.LinAlgError):
            return 1

    return JACOBIAN_CALLBACK(call)


def integrate(backend: CompiledBackend, p: np.ndarray, formulation: str, t0: float,
              y0: np.ndarray, t1: float, sample_times: np.ndarray, *, rtol: float, atol: float,
              max_steps: int, max_wall_time: float, alpha: float = 1.0, beta: float = 1.0,
              progress: Callable[[float], None] | None = None, method: str = "DOP853",
              partition=None, jacobian: Callable | None = None,
              sink_block: Callable | None = None) -> Trajectory:
    """DOP853 or Radau IIA in C from (t0, y0) to t1; same contract as the Python driver.

    Parameters
    ----------
    backend : CompiledBackend
    p : ndarray
        Parameter vector.
    formulation : {"standard", "baumgarte"}
    t0, y0, t1 : float, ndarray, float
        Start, initial state [q, q_dot], end.
    sample_times : ndarray
        Output times (ascending); each sample comes from the step's dense output.
    rtol, atol, max_steps, max_wall_time : float, float, int, float
        As in :func:`cdyn.engine.integrate.driver.integrate`.
    alpha, beta : float
        Baumgarte coefficients.
    progress : callable, optional
        Called with the current t between chunks of steps.
    method : {"DOP853", "Radau"}
        Radau uses the analytic Jacobian of Eq. (5) where the Python path does (formulation
        ``standard``, n <= 8; the library is rebuilt with it if ``backend`` has none), else
        finite differences.
    sink_block : callable, optional
        ``sink_block(t (k,), q (k, n), q_dot (k, n))`` receives the samples block by block
        (C fills a window of STREAM_WINDOW_ROWS rows, emptied after every call) instead of
        the Trajectory holding them: memory stays flat in the number of samples. Raises
        :class:`StreamOverflow` when one step produced more samples than the window holds
        (the caller then runs again without a sink).
    partition : ConstraintVelocity, optional
        The formulation object of a ``constraint-velocity`` run (required for it): its
        dependent set at t0 (from ``initial``) is used, and when the C code reports that the
        set has degraded it is re-chosen by the object's ``restart`` (counted in
        ``n_restarts``, as on the Python driver).

    Returns
    -------
    Trajectory
        Failures (non-finite state or acceleration, step size underflow, work limits)
        are reported in ``status``/``message`` with the time reached, never raised.
    """
    if method not in FORMULATION_METHODS[formulation]:
        raise ValueError(f"the compiled backend has no method {method!r} for {formulation}")
    cv = formulation == "constraint-velocity"
    if cv and partition is None:
        raise ValueError("constraint-velocity needs its formulation object (partition=)")
    traj = Trajectory()
    started = time.perf_counter()
    radau = method == "Radau"
    pending: list = []  # a signal caught inside the Jacobian callback
    callback = None
    if radau:
        traj.jacobian = "finite differences"
        if formulation == "standard" and jacobian is not None:
            callback = _jacobian_callback(jacobian, 2 * backend.n, pending)
            traj.jacobian = "analytic"
    n = backend.n
    sample_times = np.ascontiguousarray(sample_times, dtype=float)
    total = len(sample_times)
    window = total if sink_block is None else max(1, min(total, STREAM_WINDOW_ROWS))
    samples = np.empty((window, 2 * n))
    offset = 0  # index in sample_times of samples[0] (always 0 without a sink)
    y = np.zeros(2 * n)  # the state has n + (n - r) entries for constraint-velocity
    y[:len(y0)] = y0
    f = np.empty(2 * n)
    index, qd_dep = _partition_arrays(partition if cv else None, n)
    err = np.empty(2 * n)
    p = np.ascontiguousarray(p, dtype=float)
    run = _Run(t=t0, t1=t1, h_abs=0.0, rtol=rtol, atol=atol, alpha=alpha, beta=beta,
               max_steps=max_steps, n_samples=window,
               formulation=FORMULATIONS[formulation], have_f=0, ny=len(y0))
    first = 0
    while first < window and sample_times[first] <= t0:
        samples[first] = np.concatenate(partition.state(t0, np.asarray(y0, dtype=float))) \
            if cv else y
        first += 1
    run.next_sample = first
    log_t: list[np.ndarray] = []
    log_h: list[np.ndarray] = []
    chunk = 1000
    t = t0
    memory = None

    def fresh_radau_memory() -> None:
        """A new Radau workspace (new f and J, as the Python driver's make_solver)."""
        nonlocal memory
        if memory:
            backend.lib.cdyn_radau_free(memory)
        memory = backend.lib.cdyn_radau_new()
        if not memory:
            raise DynamicsError("out of memory in the compiled backend")

    def flush() -> None:
        """Hand the window's samples to the sink, then reuse the window from the next
        sample time on; refuse (StreamOverflow) if a step skipped sample times."""
        nonlocal offset
        k = int(run.next_sample)
        if k:
            block_t = sample_times[offset:offset + k].copy()
            if offset == 0:
                block_t[:first] = t0
            sink_block(block_t, samples[:k, :n].copy(), samples[:k, n:].copy())
        offset += k
        run.next_sample = 0
        run.n_samples = min(window, total - offset)
        if offset < total and sample_times[offset] <= run.t and k == window:
            raise StreamOverflow(f"a step at t={run.t:.17g} covered more than {window} "
                                 "sample times")

    try:
        if not np.all(np.isfinite(y)):
            raise DynamicsError("initial state is not finite")
        if cv:
            index, qd_dep = _partition_arrays(partition, n)
            backend.lib.cdyn_cv_set_ratio(CV_REPARTITION_RATIO)
        if radau:
            fresh_radau_memory()
            if callback is not None:
                backend.lib.cdyn_set_jacobian_callback(callback)
            chunk = 100  # Radau steps cost more; the chunk size adapts below
        backend.lib.cdyn_set_stream_pause(1 if sink_block is not None else 0)
        while True:
            limit = work_limit_message(run.n_steps if t < t1 else 0, max_steps, started,
                                       max_wall_time, t)
            if limit:
                traj.status, traj.message = "failed", limit
                break
            run.chunk_end = run.n_steps + chunk
            run.n_logged = 0
            buf_t, buf_h = np.empty(chunk), np.empty(chunk)
            times_view = sample_times[offset:] if offset else sample_times
            tick = time.perf_counter()
            if radau:
                status = backend.lib.cdyn_radau5(ctypes.byref(run), memory, _ptr(p), _ptr(y),
                                                 _ptr(f), _ptr(times_view), _ptr(samples),
                                                 _ptr(buf_t), _ptr(buf_h), _ptr(err),
                                                 _ptr(index), _ptr(qd_dep))
            else:
                status = backend.lib.cdyn_dop853(ctypes.byref(run), _ptr(p), _ptr(y),
                                                 _ptr(f), _ptr(times_view), _ptr(samples),
                                                 _ptr(buf_t), _ptr(buf_h), _ptr(err),
                                                 _ptr(index), _ptr(qd_dep))
            elapsed = time.perf_counter() - tick
            if sink_block is not None:
                flush()
            if pending:
                raise pending[0]
            log_t.append(buf_t[:run.n_logged])
            log_h.append(buf_h[:run.n_logged])
            t = run.t
            if status == ST_DONE:
                break
            if status == ST_RESTART:
                # The dependent set degraded at t: re-choose it from the full state there
                # (err holds [q, q_dot]) and restart with the last step size, as the Python
                # driver does.
                partition._qd_dep = qd_dep[:len(partition.dependent)].copy()
                # A set that degrades step after step is a rank loss of J = A: the Python
                # driver's rank test, here at each hand-back (raises RankLossError), instead
                # of 10^5 re-partitions into the singular point (issue #5).
                q_now, q_dot_now = err[:n].copy(), err[n:].copy()
                partition.dynamics.rank_margin(t, q_now, q_dot_now)
                keep, ratio = partition.degraded_but_best(t, q_now, q_dot_now)
                if keep:
                    # No better set: keep this one and hand back only if it degrades to
                    # half its present ratio (the Python formulation does not restart here
                    # either). C set have_f = 0: the next call re-evaluates f at (t, y).
                    backend.lib.cdyn_cv_set_ratio(0.5 * ratio)
                    if radau:  # Radau's memory is reset as on a restart
                        fresh_radau_memory()
                    continue
                backend.lib.cdyn_cv_set_ratio(CV_REPARTITION_RATIO)
                y_new = partition.restart(t, q_now, q_dot_now)
                y[:] = 0.0
                y[:len(y_new)] = y_new
                run.ny = len(y_new)
                index, qd_dep = _partition_arrays(partition, n)
                traj.n_restarts += 1
                if radau:  # a new solver, as the Python driver's make_solver: new f and J
                    fresh_radau_memory()
                if progress is not None:
                    progress(t)
                continue
            if status == ST_PAUSE:
                if progress is not None:
                    progress(t)
                chunk = int(min(max(chunk * CHUNK_SECONDS / max(elapsed, 1e-6), 10), 10**6))
                continue
            traj.status = "failed"
            if status == ST_TOO_SMALL:
                traj.message = (f"{method} failed at t={t:.17g}: Required step size is less "
                                "than spacing between numbers.")
            elif status == ST_STATE_NONFINITE:
                bad = np.flatnonzero(~np.isfinite(err[:run.ny]))
                traj.message = (f"state became non-finite (NaN/Inf) in a step from "
                                f"t={t:.17g} to t={run.err_t:.17g} (state entries "
                                f"{bad.tolist()})")
            else:
                traj.message = (f"stopped at t={t:.17g}: "
                                f"{backend._dynamics_message(status, run.err_t, err, p)}")
            break
    except DynamicsError as exc:
        traj.status, traj.message = "failed", f"stopped at t={t:.17g}: {exc}"
        traj.cause = "rank_loss" if isinstance(exc, RankLossError) else (
            "singular_mass" if isinstance(exc, SingularMassError) else "")
    except (KeyboardInterrupt, Interrupted) as exc:
        PENDING_SIGNALS.clear()  # handled: the partial result is the answer
        name = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
        traj.status, traj.message = "interrupted", f"interrupted by {name} at t={t:.17g}"
        traj.interrupt_exit_code = exc.exit_code if isinstance(exc, Interrupted) else 130
    finally:
        backend.lib.cdyn_set_stream_pause(0)
        if callback is not None:  # never leave C holding a pointer into a dead closure
            backend.lib.cdyn_set_jacobian_callback(JACOBIAN_CALLBACK())
        if memory:
            backend.lib.cdyn_radau_free(memory)
        if cv:
            partition._qd_dep = qd_dep[:len(partition.dependent)].copy()
    if not cv:  # y = [q, q_dot] where the run stopped: failure diagnosis (run.py)
        traj.last_state = (y[:n].copy(), y[n:2 * n].copy())
    if sink_block is None:
        count = int(run.next_sample)
        times = sample_times[:count].copy()
        times[:first] = t0
        traj.t = times.tolist()
        # (N, n) arrays, not lists of row views: a view per sample cost ~400 MB at 10^6
        # samples for a 32 MB array (issue #9, measured by the fault campaign).
        traj.q = samples[:count, :n]
        traj.q_dot = samples[:count, n:]
    else:
        if run.next_sample:  # a failure or interruption between flushes
            flush()
        count = offset  # the samples went to the sink; traj.t stays empty
    traj.n_steps = int(run.n_steps)
    traj.nfev = int(run.nfev)
    traj.njev, traj.nlu = int(run.njev), int(run.nlu)
    if run.n_jac_fallback:
        traj.jacobian = (f"analytic (finite differences at {int(run.n_jac_fallback)} of "
                         f"{int(run.njev)} evaluations, where it was not finite)")
    traj.t_last = float(t)
    traj.steps = StepLog(np.concatenate(log_t) if log_t else np.zeros(0),
                         np.concatenate(log_h) if log_h else np.zeros(0))
    if traj.status == "ok" and count < total:
        traj.status, traj.message = "failed", (
            f"integration ended at t={t:.17g} before the last output time")
    return traj


def describe() -> dict:
    """What `cdyn cache` shows: folder, compiler, the cached builds and the warm-run
    manifests (engine/warm.py)."""
    entries = cache_entries()
    runs = cache_dir() / "runs"
    manifests = sorted(runs.glob("*.json")) if runs.is_dir() else []
    return {"folder": str(cache_dir()), "compiler": compiler() or "none",
            "entries": len(entries), "bytes": sum(e.stat().st_size for e in entries),
            "manifests": len(manifests),
            "manifest_bytes": sum(e.stat().st_size for e in manifests)}


__all__ = ["build", "load", "integrate", "applicability", "clear_cache", "cache_dir", "describe",
           "CompiledBackend", "Unsupported"]
