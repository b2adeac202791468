"""Integration of a formulation's first-order system on the Python backend.

Owns the result type of every integration (:class:`~.trajectory.Trajectory`, with its
structured :class:`~.trajectory.FailureCause`), the methods and ``method: auto``, the
drivers' common ending (:class:`~.driver.Driver`) and the Python driver, and the checks
of a finished run. May import: errors, interrupts, contract, spec, model, numeric,
formulations.

- ``trajectory``: Trajectory, FailureCause, CauseKind, WorkLimit, output_times
- ``methods``: METHODS, solver_class, choose_method, fd_jacobian
- ``solvers``: cdyn's subclasses of scipy's solvers, with the ``reset_state`` hook of
  each restart kind (cdyn_solver, StateReset, DifferencesReset, NewSolver)
- ``driver``: Driver (the one ending of a run), PythonDriver, integrate_python
- ``diagnosis``: state_diagnosis, near_singularity (a state singular or near it)
- ``events``: EventFunctions, EventLocator, event_functions (the spec's `events`)
- ``unilateral_rows``, ``contact``, ``lcp``: the unilateral rows as numbers, their
  impacts, contact, release and Zeno sequences on the Python driver (Contacts), and
  Gauss's principle with inequalities (gauss_with_inequalities)
- ``audits``: diagnose_failure, audit_rank (Python replays of a compiled run),
  stiffness_check, tolerance_note
"""
