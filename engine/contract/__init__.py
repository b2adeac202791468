"""The declarations every layer agrees on, each stated once: the integration methods, the
formulations' names and C codes, the run outcomes and the Python<->C contract.

Plain standard-library data (frozen dataclasses, tuples, dicts), so that ``setup.py``
(loading the modules by path, before cdyn is installed), the C header generator and every
layer of the engine read the same records. From them come ``METHOD_NAMES``, the CLI's
choices and help, the C constants and the generated header ``compiled/csrc/cdyn_abi.h``.

- ``methods``: :class:`~.methods.Method`, one record per integration method, and
  :data:`~.methods.METHODS`.
- ``formulations``: :class:`~.formulations.FormulationRecord`, one record per
  formulation (its `simulate.formulation` name and its C code), and
  :data:`~.formulations.FORMULATION_RECORDS`.
- ``outcomes``: :class:`~.outcomes.Outcome`, one record per status a C driver or
  evaluation returns, and :data:`~.outcomes.OUTCOMES`.
- ``abi``: the run struct and the drivers' argument structs as data, the layout digest and
  the generator of ``compiled/csrc/cdyn_abi.h`` (``python -m cdyn.engine.contract.abi
  --write``).

May import: the standard library only (it sits below ``errors``).
"""
