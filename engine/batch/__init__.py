"""The batch layer: `cdyn sweep` and `cdyn batch`, many runs (or equilibria analyses) of
specs, one result file each, a summary of all, resumable after any stop.

May import: the layers below it (errors, interrupts, io, spec, model, numeric, compiled,
run, analysis); never figures or cli. Dask only in :mod:`.executors`, HDF5 only through
:mod:`cdyn.engine.io`.

- :mod:`.plan`: the sweep plan (grid axes, random variables, seed) from flags and spec;
- :mod:`.tasks`: the :class:`~.tasks.Task` of each point, its input hash and file name;
- :mod:`.rows`: a task's summary row, its :class:`~.rows.Status`, how a file carries it;
- :mod:`.worker`: running one task in a worker and publishing its file (or only its row);
- :mod:`.reuse`: what a worker reuses between tasks of one spec (model, library, initial
  state);
- :mod:`.executors`: where tasks run (local process pool, Dask), in chunks; local workers
  that exit with the driver;
- :mod:`.driver`: :func:`~.driver.run_sweep` (dispatch, resume, interrupts);
- :mod:`.folder`: the folder lock, staging files, results moved to another index;
- :mod:`.prebuild`: compiling each distinct model once before dispatch;
- :mod:`.progress`: the progress bar;
- :mod:`.summary`: ``summary.h5`` / ``summary.csv``, written and read;
- :mod:`.journal`: the rows of a summary-only sweep as they arrive (what it resumes from);
- :mod:`.report`: :class:`~.report.SweepOutcome` and the status table.
"""
