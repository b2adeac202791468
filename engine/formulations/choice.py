"""`simulate.formulation: auto` (the default): the formulation that keeps drift controlled.

The `standard` formulation integrates phi_ddot = 0 and psi_dot = 0 instead of phi = 0 and
psi = 0: their "shadow" solutions are Lyapunov-unstable (the paper, Sec. 2), so each local
error in phi_dot is integrated once more into phi and the holonomic residual grows like
t^2 (the 3-link chain at rtol 1e-8: max |phi| 7.8e-4 after 700 s, position error 1e-1).
`auto` therefore chooses `projection` (each accepted step's end moved back onto phi = 0,
[phi_dot; psi] = 0 in the mass-matrix norm; in C on the compiled backend) for a system
with constraints, and `standard` for one without (nothing can drift). A method that
cannot take a corrected state (its record's restart kind is a new solver: LSODA, whose
state lives in Fortran) gets `standard` and says so. An explicit `--formulation standard`
is never changed (the paper's Fig. 2 shows its drift).
"""

from __future__ import annotations

from cdyn.engine.contract.methods import METHODS, correcting_methods, spoken_list

#: The value of `simulate.formulation` that chooses by the system.
AUTO = "auto"


#: The formulations that take unilateral rows: their state is [q, q_dot] (and W), which
#: an impact's velocity jump restarts from.
UNILATERAL_FORMULATIONS = ("standard", "projection")


def choose_formulation(requested: str, method: str, h: int, m: int, unilateral: int = 0,
                       line: int | None = None, source: str = "") -> tuple[str, str]:
    """The formulation a run uses and the reason recorded with it.

    Parameters
    ----------
    requested : str
        `simulate.formulation` after ``--formulation``.
    method : str
        `simulate.method` (``auto`` resolves later, to a method that takes a corrected
        state).
    h, m : int
        Holonomic and all constraints of the model.
    unilateral : int
        Rows of `constraints.unilateral` (they count as constraints).
    line : int, optional
    source : str
        `simulate.formulation`'s YAML line and the spec's file (for the refusal of a
        formulation that does not take unilateral rows).

    Returns
    -------
    (name, reason) : (str, str)
        A registered formulation name; ``reason`` is "" for an explicit request.
    """
    if unilateral and requested not in (AUTO, *UNILATERAL_FORMULATIONS):
        from cdyn.engine.errors import Problem, SpecError

        raise SpecError(source, [Problem("simulate.formulation", f"'{requested}' does not take "
                                     "unilateral rows (constraints.unilateral); use "
                                     f"{spoken_list(UNILATERAL_FORMULATIONS)} or auto", line)])
    if requested != AUTO:
        return requested, ""
    if m + unilateral == 0:
        return "standard", "auto: standard (no constraints, nothing to drift)"
    kinds = ", ".join(f"{k} {what}" for k, what in ((h, "holonomic"), (m - h, "nonholonomic"),
                                                    (unilateral, "unilateral")) if k)
    if method in METHODS and not METHODS[method].takes_corrected_state:
        return "standard", (f"auto: standard, constraints NOT enforced ({kinds}): {method} "
                            "cannot take the projection's corrected state (its solver keeps "
                            "its state out of reach, LSODA's in Fortran); "
                            f"use {spoken_list(correcting_methods())} for controlled drift")
    return "projection", (f"auto: projection after each accepted step ({kinds} "
                          "constraint(s); --formulation standard integrates without it)")
