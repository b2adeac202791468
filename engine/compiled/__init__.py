"""The compiled backend: Eq. (5), DOP853, RK45 and Radau IIA in C; the drivers compiled
once, each model's functions generated and cached.

The drivers (``csrc/cdyn_drivers.c``, one translation unit of ``uk_dop853.c``: the
Udwadia-Kalaba acceleration with a hand-written Cholesky and a Jacobi-SVD fallback, and a
port of scipy's DOP853 with dense output; ``uk_radau5.c``: Radau IIA of order 5 after
Hairer & Wanner; ``uk_cvel.c``: the constraint-velocity formulation's dependent velocities
and its re-partition check; ``uk_project.c``: the projection formulation; ``uk_rank.c``:
the rank-calibrated solve of dependent constraints; ``uk_rk45.c``: a port of scipy's RK45
with the DOP853 driver's interface) are model-independent: they take every size and model
function from the model's descriptor (``csrc/cdyn_model.h``) at run time, and are built
once, at install time (setup.py) or into the user cache. From the symbolic M, Q, A, b (and
phi, [phi_dot; psi], the invariants) ``codegen`` writes a model's C functions with common
subexpressions eliminated and its descriptor; ``build`` compiles that alone into a shared
library kept in the cache, keyed by a hash of the expressions, the drivers' digest, the
compiler and cdyn's version. Only ``codegen`` (and so ``build``'s first use of a model)
needs sympy. May import: errors, interrupts, io, spec, model, numeric, formulations,
integrate.

- ``constants``: code version, model flags, formulation codes, methods, C status codes,
  Unsupported, applicability
- ``sources``: the drivers' files, flags and digest (standard library only: setup.py)
- ``toolchain``: compiler, toolchain_text, compile_library
- ``cache``: the cache folder (cache_dir, cache_entries, clear_cache, describe)
- ``drivers``: the drivers library (drivers, Drivers, installed_state, source_digest)
- ``codegen``: ModelSource (the generated C; sympy)
- ``build``: build (generate, compile, load)
- ``library``: CompiledLibrary (the loaded library's evaluations), LibraryModel (the
  numeric model they give), load
- ``driver``: CompiledDriver (the C integration loop), integrate_compiled, StreamOverflow,
  StepLog
"""
