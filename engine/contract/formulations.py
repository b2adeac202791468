"""The formulations' names and C codes, one :class:`FormulationRecord` each.

The formulation classes live in ``engine/formulations/`` (state layout, right-hand side);
this table is what the spec language, the CLI and the C code agree on: the
`simulate.formulation` name and, for the formulations the C drivers evaluate themselves,
the code the generated header ``csrc/cdyn_abi.h`` names (``CDYN_FORMULATION_*``).

Standard library only: ``setup.py`` and the header generator load this file by path.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FormulationRecord:
    """One formulation of `simulate.formulation`.

    Attributes
    ----------
    name : str
        The spec's and the CLI's name.
    c_code : int or None
        Its code in the C run struct (``CDYN_FORMULATION_<C_NAME>``), None where the C
        drivers do not run it.
    c_name : str or None
        The suffix of its C constant.
    summary : str
        One line for the CLI's help and the docs.
    """

    name: str
    c_code: int | None
    c_name: str | None
    summary: str


#: Every formulation, by name (the codes are the C run struct's and never change meaning:
#: a cached model library of an older version is keyed apart by CODEGEN_VERSION).
FORMULATION_RECORDS: dict[str, FormulationRecord] = {r.name: r for r in (
    FormulationRecord("standard", 0, "STANDARD",
                      "Eq. (5) on (q, q_dot); the constraints drift"),
    FormulationRecord("constraint-velocity", 2, "CONSTRAINT_VELOCITY",
                      "independent velocities; the dependent ones solved from A"),
    FormulationRecord("projection", 3, "PROJECTION",
                      "Eq. (5), each accepted step projected onto the constraints"),
    FormulationRecord("baumgarte", 1, "BAUMGARTE",
                      "Eq. (5) with Baumgarte's feedback on phi and phi_dot"),
)}
#: The choice that picks a formulation from the system (formulations.choice).
AUTO = "auto"


def formulation_names() -> tuple[str, ...]:
    """`simulate.formulation`'s accepted values: ``auto``, then every formulation."""
    return (AUTO, *FORMULATION_RECORDS)


def compiled_formulations() -> dict[str, int]:
    """Name -> C code of the formulations the C drivers evaluate."""
    return {r.name: r.c_code for r in FORMULATION_RECORDS.values() if r.c_code is not None}


def help_text() -> str:
    """The CLI's ``--formulation`` help, from the records."""
    return (f"{AUTO} (the default: projection for a constrained system), "
            + ", ".join(FORMULATION_RECORDS) + ".")
