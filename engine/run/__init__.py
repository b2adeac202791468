"""One run of a spec (`cdyn run`): setup, integration on a backend, post-processing, the
result file, checkpoints and warm runs. May import: errors, interrupts, io, spec, model,
numeric, formulations, integrate, compiled.

- ``request``: RunRequest, RunResult, resolve_options, input_digest
- ``backends``: Backend (PythonBackend, CompiledBackend), BackendDecision, select_backend
- ``simulate``: simulate (compute a run), run (and write it), Simulation
- ``checkpoint``: Checkpoint, checkpoint_path, integrate_segments
- ``postprocess``: residuals, invariants, extras, drift metrics and growth exponents
- ``stream``: streamed runs (samples and datasets on disk)
- ``result_file``: the HDF5 layout of a run's result
- ``drift``: GrowthFit (growth exponents of residuals and drifts)
- ``warm``: warm runs (no YAML, no sympy) from the cache's manifests
- ``warm_contract``: what a warm run may read of its spec and model (WarmSpec, WarmModel),
  and its misses (warm_info)
"""
