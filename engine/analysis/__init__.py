"""Analysis of a spec beyond one run: equilibria and their stability, the `cdyn equilibria`
document, the `cdyn check` / `cdyn equations` reports, and work-precision studies.

This layer owns the equilibrium sets, the Main Result's verdicts and the other stability
theorems (as data: :mod:`.verdicts`), the equilibria document (JSON/HDF5) and the text
reports. It may import errors, interrupts, io, spec, model, numeric, formulations,
integrate, compiled and run; batch, figures and the CLI import it, never the reverse.

Modules:

- :mod:`.verdicts`: the four verdict strings and :class:`~.verdicts.TheoremResult` (no sympy);
- :mod:`.equilibria`: the equilibrium sets (symbolic solve with a time limit, numeric check);
- :mod:`.double_cover`: a rigid body's rest orientations once (p and -p of a quaternion);
- :mod:`.stability`: the Main Result on a set (Eq. 125 and its roots; regions of a line);
- :mod:`.lagrange_dirichlet`: the Lagrange-Dirichlet test at an isolated equilibrium;
- :mod:`.classify`: `cdyn equilibria`: one :class:`~.classify.SetVerdict` per set, the
  document, its table and its files;
- :mod:`.report`: the `cdyn check` and `cdyn equations` texts;
- :mod:`.workprecision`: `cdyn workprecision` (error against cost over tolerances).
"""
