"""The compiled backend: Eq. (5), DOP853, RK45 and Radau IIA in C, generated per model and
cached.

From the symbolic M, Q, A, b (and phi, [phi_dot; psi], the invariants) ``codegen`` writes
C source with common subexpressions eliminated and prepends it to the templates in
``csrc/`` (``uk_dop853.c``: the Udwadia-Kalaba acceleration with a hand-written Cholesky
and a Jacobi-SVD fallback, and a port of scipy's DOP853 with dense output;
``uk_radau5.c``: Radau IIA of order 5 after Hairer & Wanner; ``uk_cvel.c``: the
constraint-velocity formulation's dependent velocities and its re-partition check;
``uk_project.c``: the projection formulation; ``uk_rank.c``: the rank-calibrated solve of
dependent constraints; ``uk_rk45.c``: a port of scipy's RK45 with the DOP853 driver's
interface);
``build`` compiles it with the system C compiler into a shared library kept in the user
cache folder, keyed by a hash of the expressions, the templates, the compiler and cdyn's
version. Only ``codegen`` (and so ``build``'s first use of a model) needs sympy. May
import: errors, interrupts, io, spec, model, numeric, formulations, integrate.

- ``constants``: code version, templates, flags, formulation codes, methods, C status
  codes, Unsupported, applicability
- ``toolchain``: compiler, toolchain_text
- ``cache``: the cache folder (cache_dir, cache_entries, clear_cache, describe)
- ``codegen``: ModelSource (the generated C; sympy)
- ``build``: build (generate, compile, load)
- ``library``: CompiledLibrary (the loaded library's evaluations), LibraryModel (the
  numeric model they give), load
- ``driver``: CompiledDriver (the C integration loop), integrate_compiled, StreamOverflow,
  StepLog
"""
