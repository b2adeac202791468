"""The Python API: what ``import cdyn`` offers, and what the command line is built on.

The API layer owns the public, typed entry points, one per ``cdyn`` command (load a
spec, check it, run it, find its equilibria, sweep it, open a result, ...) and the
result objects they return (numpy arrays and plain data). It sits above every engine
stage and may import all of them (spec, run, analysis, batch, io, ...); only ``cli``
(and the ``cdyn`` root package, whose ``__init__`` lives in :mod:`.root`) imports it. It
adds no numerics of its own: each function hands the engine's own objects (``Spec``,
``RunRequest``, ``simulate``, ``analyze``, ``run_sweep``, ``open_result``) the values a
user gave.

Modules:

- :mod:`.loading`: :func:`~.loading.load`, :func:`~.loading.check` and
  :func:`~.loading.equations`, override values;
- :mod:`.result`: :class:`~.result.Result` (one run, in memory or read from its file),
  :func:`~.result.open_result` and ``Result.to_xarray``;
- :mod:`.running`: :func:`~.running.run`; :mod:`.options`: the run options (the records of
  ``engine/contract/run_options.py``) as its keywords;
- :mod:`.equilibria`: :func:`~.equilibria.equilibria` and its :class:`~.equilibria.Equilibria`;
- :mod:`.sweeping`: :func:`~.sweeping.sweep`, :func:`~.sweeping.batch` and their
  :class:`~.sweeping.SweepResult`;
- :mod:`.workprecision`: :func:`~.workprecision.workprecision` (and the study's
  defaults), its :class:`~.workprecision.WorkPrecision`;
- :mod:`.figures`: :func:`~.figures.plot`, :func:`~.figures.plots`, :func:`~.figures.animate`;
- :mod:`.cache`: :func:`~.cache.cache_info`, :func:`~.cache.clear_cache`;
- :mod:`.root`: the ``cdyn`` package itself (a lazy facade over the modules above).
"""
