"""The paper's own figures (Udwadia & Bulatovic, Figs. 1-11) and their index.

Owns one module per example of the paper and the figures drawn from it, each a
``cdyn plot NAME`` of :data:`cdyn.engine.figures.PLOTS` (the names ``fig01a`` ...
``fig11`` and ``index`` are kept there, so the Makefile's ``figures`` rules and the CLI
name them as before):

- :mod:`.ex01` (Figs. 1-2, Example 1), :mod:`.ex04` (Fig. 3, Example 4A);
- :mod:`.ex08a` (Fig. 4, Example 8A), :mod:`.ex08b` (Figs. 5 and 8, Example 8B in a plane,
  and the 8B geometry), :mod:`.ex08b_views` (Figs. 6, 7 and 9, Example 8B in 3-D);
- :mod:`.equilibrium_maps` (Figs. 10-11, Examples 11 and 12);
- :mod:`.index` (``index.md``, the list of figures read back from the PNGs' ``cdyn``
  text chunks).

Each reads result files and equilibria documents and never integrates. May import: the
shared figure helpers :mod:`cdyn.engine.figures._common`, one another (the 3-D views of 8B
use :mod:`.ex08b`'s geometry), :mod:`cdyn.engine.io`, :mod:`cdyn.engine.errors` and the
verdicts' data types (:mod:`cdyn.engine.analysis.verdicts`); never the run layer, and no
general plot of :mod:`cdyn.engine.figures` imports them (only its ``__init__``'s registry).
"""
