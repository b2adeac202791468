"""A loaded compiled library of one model, and the numeric model it evaluates.

:class:`CompiledLibrary` holds a model's ctypes library (loaded from the cache by
:func:`load`) with the drivers library it runs on (:mod:`.drivers`) and calls its
evaluations: the terms of Eq. (5), the first-order right-hand side and its
Jacobian, the constraints and the residuals at many samples.
:class:`~cdyn.engine.compiled.library_model.LibraryModel` is the
:class:`~cdyn.engine.numeric.interface.NumericModel` those evaluations give: a run on the
compiled backend reads its model through it (initial data, projections, q recovery,
Eq. (5)'s terms), with the same values as the C integrator uses. This module needs no
sympy: a warm run (cdyn.engine.run.warm) loads its library with it.
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cdyn.engine.compiled.cache import library_path
from cdyn.engine.compiled.constants import (
    FORMULATIONS,
    ST_DEP_NONFINITE,
    ST_M_NONFINITE,
    ST_M_NOT_PD,
    ST_M_SINGULAR,
    ST_NO_MEMORY,
    ST_RANK_CHANGED,
    Unsupported,
)
from cdyn.engine.compiled.drivers import Drivers, drivers
from cdyn.engine.compiled.jacobian_max import (
    descriptor_pattern,
    jacobian_max,
    lazy_zeros,
    structural_pattern,
)
from cdyn.engine.compiled.structs import RunState
from cdyn.engine.numeric.dynamics import DynamicsError, RankCalibration, format_vector
from cdyn.engine.numeric.interface import NumericModel
from cdyn.engine.numeric.mass_check import NOT_POSITIVE_DEFINITE, SINGULAR, describe


def rank_fields(calibration: RankCalibration | None) -> dict:
    """The run struct's ``calibrated_rank`` and ``rank_scale`` for a run's calibration:
    (r0, sigma_1 at the start) for dependent constraints (kind "redundant", r0 > 0: C
    solves at rank r0, csrc/uk_rank.c), else zeros (C's own pseudo-inverse, as before)."""
    if calibration is None or calibration.kind != "redundant" or calibration.rank <= 0:
        return {"calibrated_rank": 0, "rank_scale": 0.0}
    return {"calibrated_rank": int(calibration.rank),
            "rank_scale": float(calibration.scale)}


def ptr(a: np.ndarray):
    """The data pointer of a contiguous float64/int array, for ctypes."""
    return a.ctypes.data_as(ctypes.c_void_p)


def partition_arrays(formulation, n: int) -> tuple[np.ndarray, np.ndarray]:
    """([r, dependent..., independent...] as C ints, the last dependent velocities (n,))
    of a constraint-velocity formulation object (zeros when there is none)."""
    index = np.zeros(1 + n, dtype=np.intc)
    qd_dep = np.zeros(max(n, 1))
    if formulation is not None:
        dep = np.asarray(formulation.dependent, dtype=int)
        ind = np.asarray(formulation.independent, dtype=int)
        index[0] = len(dep)
        index[1:1 + len(dep)] = dep
        index[1 + len(dep):1 + n] = ind
        qd_dep[:len(dep)] = np.asarray(formulation.dependent_velocities, dtype=float)[:len(dep)]
    return index, qd_dep



#: A constraint Jacobian of at least this many entries (4 MB) is returned in a lazily
#: zeroed mapping (:func:`~cdyn.engine.compiled.jacobian_max.lazy_zeros`): the generated
#: functions write only its structural nonzeros, so a call costs O(nnz) where np.zeros'
#: huge pages are zeroed whole on the first write (0.1 s for each of the initial checks'
#: Jacobians of the chain of 3000 links, 3000 x 6000, most of which only read phi).
LAZY_JACOBIAN_MIN_ENTRIES = 1 << 19


def _jacobian_zeros(rows: int, n: int) -> np.ndarray:
    """Zeros (rows, n) for a generated Jacobian to write its nonzeros into."""
    if rows * n >= LAZY_JACOBIAN_MIN_ENTRIES:
        return lazy_zeros(rows, n)
    return np.zeros((rows, n))


class CompiledLibrary:
    """A loaded shared library for one model (see the module docstring).

    Attributes
    ----------
    lib : ctypes.CDLL
        The drivers library (every model's; its functions take :attr:`md` first).
    model_lib : ctypes.CDLL
        The model's own library (its functions, its descriptor).
    md : ctypes.c_void_p
        The model's descriptor (``cdyn_model_t *``, csrc/cdyn_model.h).
    drivers : Drivers
        Where the drivers library came from (installed, cached, built).
    path : Path
        The cached model library.
    key : str
        Its cache key (the file's stem).
    cache_hit : bool
        True when the library was found in the cache (no compilation in this process).
    has_jacobian : bool
        Whether the library has the analytic Jacobian of the acceleration (a check of
        the Jacobian runs use; see codegen.ModelSource.acceleration_jacobian).
    build_s : float
        Time spent generating and compiling (0 on a cache hit, apart from hashing).
    """

    def __init__(self, model: NumericModel, drivers: Drivers, model_lib: ctypes.CDLL,
                 path: Path, cache_hit: bool, build_s: float, jacobian: bool = False):
        self.has_jacobian = jacobian
        self.n, self.m, self.h = model.n, model.m, model.h
        self.n_invariants = len(model.invariant_names)
        self.drivers, self.lib, self.model_lib = drivers, drivers.lib, model_lib
        self.path, self.cache_hit, self.build_s = path, cache_hit, build_s
        self.key = Path(path).stem
        #: A's structural pattern in the descriptor's order, read on first use (() when
        #: it cannot be read): see :meth:`constraint_nonzeros`.
        self._pattern: tuple | None = None
        #: N of a templated family's library (its descriptor is made for one N at run
        #: time: compiled/family_codegen.py), else None.
        self.family_size = None
        family = getattr(model_lib, "cdyn_family_descriptor", None)
        if family is not None:
            index = model_lib.cdyn_family_size_index
            index.argtypes, index.restype = [], ctypes.c_long
            family.argtypes, family.restype = [ctypes.c_long], ctypes.c_void_p
            self.family_size = family_size(model, model_lib)
            self.md = ctypes.c_void_p(family(self.family_size))
            if not self.md.value:
                raise Unsupported(f"no descriptor of {path} for N = {self.family_size}")
        else:
            describe = model_lib.cdyn_model_descriptor
            describe.argtypes, describe.restype = [], ctypes.c_void_p
            self.md = ctypes.c_void_p(describe())
        sizes = np.zeros(8, dtype=np.intc)
        if self.lib.cdyn_sizes(self.md, ptr(sizes)) != 0:
            raise Unsupported(f"cached library {path} has another descriptor version")
        #: 1 when the state ends with the work W of the energy balance (NumericModel's
        #: has_energy); ny = 2n + nw is the size of y = [q, q_dot(, W)].
        self.nw = 1 if getattr(model, "has_energy", False) else 0
        self.ny = 2 * self.n + self.nw
        #: The spec's events the library evaluates (the descriptor's nev).
        self.n_events = int(sizes[7])
        expected = [self.n, self.m, self.h, len(model.p), self.n_invariants, sizes[5],
                    self.nw, self.n_events]
        if sizes.tolist() != expected:  # a stale or foreign library: never trust it
            raise Unsupported(f"cached library {path} has sizes {sizes.tolist()}, "
                              f"expected {expected}")
        for f in (model_lib.cdyn_position_jac, model_lib.cdyn_velocity_jac):
            f.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 5
            f.restype = None
        # The derivatives of M, Q, A, b for the analytic Jacobian (libraries of n <= 8
        # whose derivatives have a C translation).
        self._term_derivatives = getattr(model_lib, "cdyn_term_derivatives", None)
        if self._term_derivatives is not None:
            self._term_derivatives.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 4
            self._term_derivatives.restype = None
            n, m = self.n, self.m
            self._td_shapes = ([(n, n)] * (n + 2) + ([(m, n)] * (2 * n) if m else [])
                               + [(m, n)] * 2)

        #: A sensitivity library's functions (``cdyn_sens_model_t *``, compiled/
        #: build.build_sensitivities), None for a plain library.
        #: dI/dy of the invariants (a templated family's library only), else None.
        self._invariant_gradient = getattr(model_lib, "cdyn_invariant_gradient", None)
        if self._invariant_gradient is not None:
            self._invariant_gradient.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 4
            self._invariant_gradient.restype = None
        sens = getattr(model_lib, "cdyn_sens_model_descriptor", None)
        self.sens_model = None
        if sens is not None:
            sens.argtypes, sens.restype = [], ctypes.c_void_p
            self.sens_model = ctypes.c_void_p(sens())

    @property
    def has_term_derivatives(self) -> bool:
        """Whether the library evaluates the derivatives of M, Q, A, b."""
        return self._term_derivatives is not None

    # --- evaluations of the numeric interface (same values as the C integrator's) ------
    def terms(self, t, q, q_dot, p):
        """(M (n,n), Q (n,), A (m,n), b (m,)) -- as ``LambdifiedModel.dynamics``."""
        n, m = self.n, self.m
        M, Q = np.empty((n, n)), np.empty(n)
        A, b = np.empty((m, n)), np.empty(m)
        self.lib.cdyn_terms_dense(self.md, float(t), ptr(np.ascontiguousarray(q, dtype=float)),
                                  ptr(np.ascontiguousarray(q_dot, dtype=float)),
                                  ptr(np.ascontiguousarray(p, dtype=float)),
                                  ptr(M), ptr(Q), ptr(A), ptr(b))
        return M, Q, A, b

    def constraint_nonzeros(self, t, q, q_dot, p
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """A's structural nonzeros at one state: (rows, columns, values), each (nnz,), in
        the descriptor's order; the entries of :meth:`terms`' A (the same values), without
        its m x n array. None when the descriptor's pattern cannot be read or the C
        function fails (its workspace not allocated): the caller's dense path decides."""
        if self._pattern is None:
            self._pattern = descriptor_pattern(self.md, self.n, self.m, self.h) or ()
        if not self._pattern:
            return None
        rows, cols = self._pattern
        values = np.empty(len(rows))
        status = self.lib.cdyn_constraint_nonzeros(
            self.md, float(t), ptr(np.ascontiguousarray(q, dtype=float)),
            ptr(np.ascontiguousarray(q_dot, dtype=float)),
            ptr(np.ascontiguousarray(p, dtype=float)), ptr(values))
        return (rows, cols, values) if status == 0 else None

    def invariant_gradient(self, t, q, q_dot, p) -> np.ndarray | None:
        """dI_k/dy (n_invariants, 2n) at one state -- as ``NumericModel.invariant_gradient``
        (None when the library has no such function)."""
        if self._invariant_gradient is None or not self.n_invariants:
            return None
        G = np.empty((self.n_invariants, 2 * self.n))
        with np.errstate(all="ignore"):
            self._invariant_gradient(float(t), ptr(np.ascontiguousarray(q, dtype=float)),
                                     ptr(np.ascontiguousarray(q_dot, dtype=float)),
                                     ptr(np.ascontiguousarray(p, dtype=float)), ptr(G))
        return G

    def workspace_bytes(self, formulation: str = "standard") -> tuple[int, int]:
        """The bytes of the C drivers' workspace for this model: (its one block, the block
        with the buffers ``formulation`` always adds). A's nonzeros are stored packed
        and A M^-1 A^T on its envelope when M is the identity or diagonal, so both are
        O(n + m + nnz + envelope) there; the dense fallbacks (the SVD's, the projection's
        dense Gram matrix) allocate on top only when a run takes them."""
        out = np.zeros(2, dtype=np.int64)
        self.lib.cdyn_ws_bytes(self.md, FORMULATIONS[formulation], ptr(out))
        return int(out[0]), int(out[1])

    def mass(self, t, q, q_dot, p):
        """(M (n, n),) -- as ``LambdifiedModel.mass``."""
        return (self.terms(t, q, q_dot, p)[0],)

    def position_constraints(self, t, q, q_dot, p):
        """(phi (h,), phi_q (h, n)) -- as ``LambdifiedModel.position_constraints``."""
        phi, PJ = np.zeros(self.h), _jacobian_zeros(self.h, self.n)
        self._call(self.model_lib.cdyn_position_jac, t, q, q_dot, p, phi, PJ)
        return phi, PJ

    def velocity_constraints(self, t, q, q_dot, p):
        """([phi_dot; psi] (m,), its q_dot-Jacobian (m, n))."""
        g, J = np.zeros(self.m), _jacobian_zeros(self.m, self.n)
        self._call(self.model_lib.cdyn_velocity_jac, t, q, q_dot, p, g, J)
        return g, J

    def term_derivatives(self, t, q, q_dot, p) -> list[np.ndarray]:
        """The list ``LambdifiedModel.term_derivatives`` returns (same order and shapes),
        evaluated by the library (only when :attr:`has_term_derivatives`)."""
        sizes = [r * c for r, c in self._td_shapes]
        D = np.zeros(sum(sizes))
        with np.errstate(all="ignore"):
            self._term_derivatives(float(t), ptr(np.ascontiguousarray(q, dtype=float)),
                                   ptr(np.ascontiguousarray(q_dot, dtype=float)),
                                   ptr(np.ascontiguousarray(p, dtype=float)), ptr(D))
        out, k = [], 0
        for (r, c), size in zip(self._td_shapes, sizes, strict=True):
            out.append(D[k:k + size].reshape(r, c))
            k += size
        return out

    def energy(self, t, q, q_dot, p) -> tuple[float, float]:
        """(E, w0) at one state -- as ``NumericModel.energy``."""
        out = np.zeros(2)
        with np.errstate(all="ignore"):
            self.lib.cdyn_energy(self.md, float(t), ptr(np.ascontiguousarray(q, dtype=float)),
                                 ptr(np.ascontiguousarray(q_dot, dtype=float)),
                                 ptr(np.ascontiguousarray(p, dtype=float)), ptr(out))
        return float(out[0]), float(out[1])

    def energy_samples(self, t, q, q_dot, p) -> np.ndarray:
        """E at N samples, (N,)."""
        t = np.ascontiguousarray(t, dtype=float)
        N = len(t)
        E = np.empty(N)
        with np.errstate(all="ignore"):
            self.lib.cdyn_energy_samples(
                self.md, N, ptr(t), ptr(np.ascontiguousarray(q, dtype=float).reshape(N, self.n)),
                ptr(np.ascontiguousarray(q_dot, dtype=float).reshape(N, self.n)),
                ptr(np.ascontiguousarray(p, dtype=float)), ptr(E))
        return E

    def constraint_jacobian_max(self, t, q, q_dot, p) -> tuple[np.ndarray, np.ndarray]:
        """max over K states (t (K,), q and q_dot (K, n)) of |phi_q| (h, n) and of
        |d [phi_dot; psi] / d q_dot| (m, n), elementwise (``np.fmax``, from zeros): what
        the residual tolerances need of :meth:`position_constraints` and
        :meth:`velocity_constraints` at those states (the same C functions on the same
        values, each state's address computed from one conversion of each array).

        Kept over A's structural nonzeros only (:mod:`.jacobian_max`: O(nnz) a state,
        where |J| and the maximum over the whole (m, n) arrays cost O(m n)), bit for bit
        the dense maxima; a large one (SPARSE_MAX_MIN_ENTRIES) as a scipy.sparse
        csr_array of those entries.
        """
        t = np.ascontiguousarray(t, dtype=float)
        K, n, h, m = len(t), self.n, self.h, self.m
        q = np.ascontiguousarray(q, dtype=float).reshape(K, n)
        q_dot = np.ascontiguousarray(q_dot, dtype=float).reshape(K, n)
        p = np.ascontiguousarray(p, dtype=float)
        zeros, phi, g = np.zeros(n), np.zeros(h), np.zeros(m)  # zeros: position_jac's q_dot
        step = 8  # bytes of a float64
        aq, av, ap, az = q.ctypes.data, q_dot.ctypes.data, p.ctypes.data, zeros.ctypes.data
        position, velocity = self.model_lib.cdyn_position_jac, self.model_lib.cdyn_velocity_jac
        pattern = structural_pattern(self.md, n, m, h)
        rows_of, flat = pattern if pattern is not None else (None, None)
        with np.errstate(all="ignore"):
            PJ_max = jacobian_max(lambda k, a: position(float(t[k]), aq + step * n * k, az,
                                                        ap, phi.ctypes.data, a), K, h, n,
                                  None if flat is None else flat[rows_of < h]) \
                if h else np.zeros((h, n))
            GJ_max = jacobian_max(lambda k, a: velocity(float(t[k]), aq + step * n * k,
                                                        av + step * n * k, ap, g.ctypes.data,
                                                        a), K, m, n, flat) \
                if m else np.zeros((m, n))
        return PJ_max, GJ_max

    def _call(self, fn, t, q, q_dot, p, out1, out2):
        # fn's arguments are declared c_void_p, so the arrays' addresses go as plain ints
        # (ptr's data_as costs several microseconds, and the residual tolerances call
        # this 66 times per run); the local names keep any contiguous copy alive
        q = np.ascontiguousarray(q, dtype=float)
        q_dot = np.ascontiguousarray(q_dot, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        with np.errstate(all="ignore"):
            fn(float(t), q.ctypes.data, q_dot.ctypes.data, p.ctypes.data, out1.ctypes.data,
               out2.ctypes.data)

    # --- the first-order system -------------------------------------------------------
    def rhs_function(self, p, name: str = "standard", alpha: float = 1.0, beta: float = 1.0,
                     formulation=None, calibration: RankCalibration | None = None
                     ) -> Callable[[float, np.ndarray], np.ndarray]:
        """f(t, y) of formulation ``name``'s first-order system; raises DynamicsError like
        the Python right-hand side.

        ``formulation`` is the constraint-velocity formulation object (its current
        dependent set and last dependent velocities are read at each call); required for
        that formulation. ``calibration``: the run's rank calibration (dependent
        constraints are solved at its rank, see :func:`rank_fields`)."""
        run = RunState(formulation=FORMULATIONS[name], alpha=alpha, beta=beta,
                       work_scale=getattr(formulation, "work_scale", 1.0),
                       **rank_fields(calibration))
        p = np.ascontiguousarray(p, dtype=float)
        err = np.empty(self.ny)
        if name != "constraint-velocity":
            formulation = None
        elif formulation is None:
            raise ValueError("the constraint-velocity right-hand side needs its formulation")

        def rhs(t, y):
            y = np.ascontiguousarray(y, dtype=float)
            f = np.empty(self.ny)
            index, qd_dep = partition_arrays(formulation, self.n)
            run.ny = len(y)
            st = self.lib.cdyn_rhs(self.md, ctypes.byref(run), ptr(p), float(t), ptr(y), ptr(f),
                                   ptr(err), ptr(index), ptr(qd_dep))
            if st:
                raise DynamicsError(self.dynamics_message(st, run.err_t, err, p))
            if formulation is not None:
                formulation.dependent_velocities = qd_dep[:len(formulation.dependent)]
            return f[:len(y)]

        return rhs

    def jacobian(self, t, y, p, analytic: bool = True, name: str = "standard",
                 alpha: float = 1.0, beta: float = 1.0, work_scale: float = 1.0,
                 calibration: RankCalibration | None = None) -> np.ndarray:
        """d f/d y (ny, ny) as the C Radau computes it: analytic where this library has it
        (formulation ``standard``) and it is finite, else column-wise finite differences.

        Raises
        ------
        DynamicsError
            The right-hand side fails at (t, y) or a perturbed state.
        """
        run = RunState(formulation=FORMULATIONS[name], alpha=alpha, beta=beta,
                       work_scale=work_scale, **rank_fields(calibration))
        J = np.empty((self.ny, self.ny))
        err = np.empty(self.ny)
        p = np.ascontiguousarray(p, dtype=float)
        st = self.lib.cdyn_jacobian(self.md, ctypes.byref(run), ptr(p), float(t),
                                    ptr(np.ascontiguousarray(y, dtype=float)), int(analytic),
                                    ptr(J), ptr(err))
        if st:
            raise DynamicsError(self.dynamics_message(st, run.err_t, err, p))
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
            self.lib.cdyn_residuals(self.md, N, ptr(t), ptr(q), ptr(q_dot),
                                    ptr(np.ascontiguousarray(p, dtype=float)),
                                    ptr(phi), ptr(g), ptr(inv))
        return phi, g, inv

    def dynamics_message(self, status: int, t: float, y: np.ndarray, p,
                         coordinates: tuple[str, ...] | None = None) -> str:
        """The DynamicsError text of a C status code at (t, y = [q, q_dot]); a mass matrix
        that failed the test of numeric.mass_check is described as the Python backend
        does (``coordinates`` name its vanishing rows; default q[0], q[1], ...)."""
        n = self.n
        q, q_dot = y[:n], y[n:2 * n]
        if status == ST_M_NONFINITE:
            return f"mass matrix is not finite at t={t:.17g}, q={format_vector(q)}"
        if status in (ST_M_NOT_PD, ST_M_SINGULAR):
            M = np.asarray(self.terms(t, q, q_dot, p)[0], dtype=float).reshape(n, n)
            names = list(coordinates) if coordinates else [f"q[{i}]" for i in range(n)]
            kind = NOT_POSITIVE_DEFINITE if status == ST_M_NOT_PD else SINGULAR
            return "mass matrix " + describe(M, names, kind).reason(
                f" at t={t:.17g}, q={format_vector(q)}")
        if status == ST_NO_MEMORY:
            return "out of memory in the compiled backend"
        if status == ST_RANK_CHANGED:  # the driver words it by the Python rule when it can
            return (f"the rank of A left its value at the start (dependent constraints) at "
                    f"t={t:.17g}, q={format_vector(q)}")
        if status == ST_DEP_NONFINITE:  # the Python formulation's message
            return f"dependent velocities are not finite at t={t:.17g}"
        return (f"the acceleration is not finite (NaN/Inf) at t={t:.17g}, "
                f"q={format_vector(q)}, q_dot={format_vector(q_dot)}")


#: Libraries loaded in this process, by cache key and n (a templated family's one file
#: serves every N, each with its own descriptor; any other key has one n).
_LOADED: dict[tuple[str, int], CompiledLibrary] = {}


def loaded(key: str, n: int | None = None) -> CompiledLibrary | None:
    """The library of ``key`` (for ``n`` coordinates, a family's) if this process has
    loaded it."""
    if n is None:
        return next((lib for (k, _), lib in _LOADED.items() if k == key), None)
    return _LOADED.get((key, n))


def family_size(model: NumericModel, model_lib: ctypes.CDLL) -> int:
    """N of a templated family's run: the parameter its library names."""
    return int(round(float(model.p[model_lib.cdyn_family_size_index()])))


def load(model: NumericModel, key: str, jacobian: bool, cache_hit: bool = True,
         started: float | None = None) -> CompiledLibrary | None:
    """Load the cached library ``key`` for ``model`` with the drivers it was generated for
    (None when it is missing or damaged, a damaged entry is removed, never trusted; or
    when those drivers cannot be had: the caller builds anew). ``model`` needs only the
    numeric interface (n, m, h, p, invariant_names), so a warm run loads it without sympy
    (and without hashing the drivers' sources: the library names their digest)."""
    started = time.perf_counter() if started is None else started
    if (key, model.n) in _LOADED:
        return _LOADED[(key, model.n)]
    lib_path = library_path(key)
    if not lib_path.is_file():
        return None
    try:
        lib = ctypes.CDLL(str(lib_path))
        digest = lib.cdyn_model_drivers_digest
        digest.argtypes, digest.restype = [], ctypes.c_char_p
        digest = digest().decode("ascii")
    except (OSError, AttributeError, UnicodeDecodeError):
        lib_path.unlink(missing_ok=True)
        return None
    try:
        runs_on = drivers(digest)
    except Unsupported:
        return None
    try:
        library = CompiledLibrary(model, runs_on, lib, lib_path, cache_hit,
                                  time.perf_counter() - started, jacobian)
    except (OSError, AttributeError, Unsupported):
        lib_path.unlink(missing_ok=True)
        return None
    _LOADED[(key, model.n)] = library
    return library
