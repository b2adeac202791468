"""The numeric layer: the model as numbers, Eq. (5) evaluated, consistent initial data.

- :mod:`.interface`: :class:`~.interface.NumericModel`, the narrow interface every run-time
  consumer reads a model through (sizes, names, parameters, evaluations of M, Q, phi, A, b
  at ``(t, q, q_dot, p)``);
- :mod:`.lambdified`: :class:`~.lambdified.LambdifiedModel`, that interface generated from
  the symbolic model with ``sympy.lambdify`` (the compiled backend's
  :class:`~cdyn.engine.compiled.library_model.LibraryModel` is the other implementation);
- :mod:`.dynamics`: the explicit equation of constrained motion at one state (Cholesky of
  M, the Gram solve or the Moore-Penrose solution at the calibrated rank), its multipliers
  and its Jacobian;
- :mod:`.initial`: initial data solved, projected or checked against phi = 0,
  phi_dot = 0, psi = 0;
- :mod:`.sensitivity`: the derivatives of Eq. (5) and of the completed initial state
  that forward sensitivities integrate (symbolic, lambdified);
  :mod:`.parameter_chain`: parameters written as expressions of others, followed;
- :mod:`.rigid_body_frames`: the per-body datasets of a run with rigid bodies (quaternion,
  angular velocities, Euler angles), numpy only.

May import: errors, spec (options; the expression parser and the YAML reader in
:mod:`.parameter_chain`), model (symbolic: in :mod:`.lambdified`, :mod:`.sensitivity`);
numpy, scipy (lazily: a compiled warm run imports no scipy), sympy only in
:mod:`.lambdified`, :mod:`.sensitivity` and :mod:`.parameter_chain` (none of which a warm
run imports).
"""
