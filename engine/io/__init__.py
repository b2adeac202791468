"""The io layer: every file cdyn writes or reads back, and nothing else.

Owns the one atomic publish step every writer goes through (:mod:`.publish`: temporary,
fsync, the umask's mode from :mod:`.permissions`, rename), the HDF5 files (:mod:`.hdf5`:
the atomic writer, the ``complete`` attribute written last, :func:`~.hdf5.open_result`
which refuses incomplete or foreign files, the disk spool of streamed runs;
:mod:`.records`: the sweep's per-task records and summaries; :mod:`.netcdf`: the
dimension-scale conventions; :mod:`.units`: the ``units`` attributes of a run file's
quantities from a spec's unit texts, which the run's writer, the API, sweeps and plots
share), the atomic text writer, and the versions of the installed
stack (:mod:`.versions`) that every result records. Only this package imports h5py.

May import: :mod:`cdyn.engine.errors` only (it sits under the spec layer, so every stage
above can write through it).
"""
