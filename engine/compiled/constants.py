"""What the compiled backend's generator, builder, library and driver agree on: the code
version, the model flags, the formulation codes, the methods and the C status
codes; and :class:`Unsupported`, the one way any of them says the backend does not apply.
"""

from __future__ import annotations

from cdyn.engine.contract.formulations import compiled_formulations
from cdyn.engine.contract.methods import compiled_methods
from cdyn.engine.contract.outcomes import OUTCOME_CODES

#: Bump when the generated code changes meaning (part of the cache key).
#: 8: the work W of the energy balance as a state (CDYN_NW); 9: the run struct with both
#: the balance's work_scale and the stepping timer's step_s (after the rank fields); 10: the
#: DOP853 coefficient tables as a file (dop853_tables.c); 11: the model's functions and
#: sizes in a descriptor (csrc/cdyn_model.h), the drivers a library of their own
#: (compiled once, drivers.py), a model library only the generated code.
#: 12: the spec's event functions in the descriptor (nev, events; CDYN_MODEL_ABI 2).
#: 13: the accelerations' bandwidth in the descriptor (acc_band1, Radau's banded Newton
#: solve; CDYN_MODEL_ABI 3).
#: 14: the release functions of an active set of unilateral rows (nrel, rel_event,
#: rel_row; CDYN_MODEL_ABI 4).
#: 15: the descriptor ends with the forward sensitivities' ns and sens (CDYN_MODEL_ABI 5;
#: a sensitivity library adds cdyn_sens_model_descriptor, sens_codegen.py).
#: 16: A packed (its structural nonzeros only, a_packed, a_size, a_slot) for M identity or
#: diagonal, K on its envelope only (CDYN_MODEL_ABI 6).
#: 17: a templated family's library exports cdyn_invariant_gradient (its summands
#: differentiated once), which the relative metrics' scales read instead of 2n forward
#: differences of an O(N) sum.
CODEGEN_VERSION = 17
#: The flags of a model's library (the generated code alone: ~0.05 s of gcc for Example 1
#: at -O2; the drivers' flags are sources.DRIVER_COMPILE_FLAGS, the same IEEE semantics).
#: -z defs: a library with an unresolved symbol fails to link (and is never cached) instead
#: of failing when it is loaded.
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=gnu99", "-ffp-contract=off", "-fno-fast-math",
          "-Wl,-z,defs")
#: Formulations the C code evaluates itself, by their code in the C ``run`` struct
#: (Baumgarte adds its b correction in C; constraint-velocity solves its dependent
#: velocities in C, and its dependent set is chosen by the Python formulation object at
#: the start and at each restart; projection moves each accepted step's end and each
#: sample onto the constraint manifold in C, csrc/uk_project.c).
FORMULATIONS = compiled_formulations()
#: Methods each formulation runs with in C (the records with a C entry).
METHODS = compiled_methods()
FORMULATION_METHODS = dict.fromkeys(FORMULATIONS, METHODS)
#: Target wall time of one chunk of steps (the signal / wall-time check interval).
CHUNK_SECONDS = 0.1
#: Rows of the sample window of a streamed run (``sink_block``): 2 MB for n = 2.
STREAM_WINDOW_ROWS = 65536

#: Status codes the C drivers and evaluations return: contract/outcomes.py's records (the
#: generated csrc/cdyn_abi.h declares the same codes as the C enum ST_*).
ST_DONE = OUTCOME_CODES["DONE"]
ST_PAUSE = OUTCOME_CODES["PAUSE"]
ST_TOO_SMALL = OUTCOME_CODES["TOO_SMALL"]
ST_STATE_NONFINITE = OUTCOME_CODES["STATE_NONFINITE"]
ST_ACC_NONFINITE = OUTCOME_CODES["ACC_NONFINITE"]
ST_M_NONFINITE = OUTCOME_CODES["M_NONFINITE"]
ST_M_NOT_PD = OUTCOME_CODES["M_NOT_PD"]
ST_NO_MEMORY = OUTCOME_CODES["NO_MEMORY"]
ST_DEP_NONFINITE = OUTCOME_CODES["DEP_NONFINITE"]
ST_RESTART = OUTCOME_CODES["RESTART"]
ST_M_SINGULAR = OUTCOME_CODES["M_SINGULAR"]
ST_RANK_CHANGED = OUTCOME_CODES["RANK_CHANGED"]
ST_EVENT_STOP = OUTCOME_CODES["EVENT_STOP"]

class Unsupported(Exception):
    """The compiled backend does not apply (the message says why)."""


def applicability(formulation: str, method: str) -> str | None:
    """None when the compiled backend can run this configuration, else the reason
    (``auto`` is asked as what it chooses for a constrained system, projection: the
    compiled backend runs it, and standard, with the same methods)."""
    if formulation == "auto":
        formulation = "projection"
    if formulation not in FORMULATIONS:
        return (f"formulation '{formulation}' runs on the Python backend only "
                f"(compiled: {', '.join(FORMULATIONS)})")
    if method not in FORMULATION_METHODS[formulation]:
        return (f"method '{method}' runs on the Python backend only (compiled, formulation "
                f"{formulation}: {', '.join(FORMULATION_METHODS[formulation])})")
    return None
