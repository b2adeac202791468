"""The Python API: what ``import cdyn`` offers, and what the command line is built on.

The API layer owns the public, typed entry points (load a spec, check it, run it, find
its equilibria, sweep it, open a result) and the result objects they return (numpy
arrays and plain data). It sits above every engine stage and may import all of them
(spec, run, analysis, batch, io, ...); only ``cli`` (and the ``cdyn`` root package, whose
``__init__`` lives in :mod:`.root`) imports it. It adds no numerics of its own: each
function hands the engine's own objects (``Spec``, ``RunRequest``, ``simulate``,
``analyze``, ``run_sweep``, ``open_result``) the values a user gave.

Modules:

- :mod:`.loading`: :func:`~.loading.load` and :func:`~.loading.check`, override values;
- :mod:`.result`: :class:`~.result.Result` (one run, in memory or read from its file),
  :func:`~.result.open_result` and ``Result.to_xarray``;
- :mod:`.running`: :func:`~.running.run`;
- :mod:`.equilibria`: :func:`~.equilibria.equilibria` and its :class:`~.equilibria.Equilibria`;
- :mod:`.sweeping`: :func:`~.sweeping.sweep` and its :class:`~.sweeping.SweepResult`;
- :mod:`.root`: the ``cdyn`` package itself (a lazy facade over the modules above).
"""
