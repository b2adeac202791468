"""The Python<->C seam of the compiled backend, declared once: the run struct, each
driver's argument struct, the status codes and the formulation codes, as data, and the
generator of the C header ``engine/compiled/csrc/cdyn_abi.h`` that the drivers include.

The ctypes side (``compiled/structs.py``) builds its Structures from the same field lists,
and checks at load time that the drivers library it opens was compiled from this layout:
the sizes C reports (``cdyn_abi_struct_size``) against ``ctypes.sizeof`` and the digest C
reports (``cdyn_abi_digest``, the header's ``CDYN_ABI_DIGEST``) against
:func:`layout_digest`. The header is committed; after a change here, regenerate it::

    python -m cdyn.engine.contract.abi --write

(``--check`` exits 1 when the committed header is not what this module generates;
tests/compiled/test_abi.py does the same.)

Standard library only.
"""

from __future__ import annotations

import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

from cdyn.engine.contract.formulations import FORMULATION_RECORDS
from cdyn.engine.contract.outcomes import OUTCOMES

#: The generated header (next to the C sources that include it).
HEADER_PATH = Path(__file__).resolve().parents[1] / "compiled" / "csrc" / "cdyn_abi.h"
#: The include guard and the prefix of the header's macros.
GUARD = "CDYN_ABI_H"


@dataclass(frozen=True)
class Field:
    """One member of a C struct shared with ctypes.

    Attributes
    ----------
    name : str
        The member's name, in C and in the ctypes Structure.
    c_type : str
        Its C type: ``double``, ``long``, ``int``, a pointer (ends with ``*``; ctypes
        sees every pointer as ``c_void_p``) or a struct declared before (its ``c_name``).
    comment : str
        What it holds (the header's comment).
    """

    name: str
    c_type: str
    comment: str = ""


@dataclass(frozen=True)
class Struct:
    """A C struct shared with ctypes: its typedef name, its members in order."""

    c_name: str
    summary: str
    fields: tuple[Field, ...]


#: The run struct: one integration's settings, position and counters (the order is the
#: layout's; the drivers read and update it in place, Python reads the counters back).
RUN = Struct("cdyn_run_t", "one integration's settings, position and counters", (
    Field("t", "double", "the current time"),
    Field("t1", "double", "the end time"),
    Field("h_abs", "double", "the next step size (0: the driver chooses the first)"),
    Field("rtol", "double", "relative tolerance"),
    Field("atol", "double", "absolute tolerance"),
    Field("alpha", "double", "Baumgarte's alpha"),
    Field("beta", "double", "Baumgarte's beta"),
    Field("err_t", "double", "time of the failing evaluation / end of the failing step"),
    Field("nfev", "long", "right-hand side evaluations"),
    Field("n_steps", "long", "accepted steps"),
    Field("max_steps", "long", "the step budget (ST_PAUSE when reached)"),
    Field("chunk_end", "long", "n_steps at which this call pauses (ST_PAUSE)"),
    Field("next_sample", "long", "the next row of the sample window to fill"),
    Field("n_samples", "long", "rows of the sample window"),
    Field("n_logged", "long", "entries of this call's step log"),
    Field("formulation", "int", "CDYN_FORMULATION_* of the run"),
    Field("have_f", "int", "f holds f(t, y)"),
    Field("calibrated_rank", "int",
          "dependent constraints: rank r0 of A at the start (uk_rank.c), 0 otherwise"),
    Field("rank_scale", "double", "dependent constraints: sigma_1 of A M^-1/2 at the start"),
    Field("njev", "long", "Radau: Jacobian evaluations"),
    Field("nlu", "long", "Radau: LU factorizations"),
    Field("n_jac_fallback", "long",
          "Radau: analytic Jacobians replaced by finite differences"),
    Field("ny", "int", "state size: 2n (+ nw), or n + (n - r) (+ nw) for constraint-velocity"),
    Field("n_projections", "long", "projection: projections done"),
    Field("n_proj_failed", "long", "projection: projections whose iteration did not converge"),
    Field("work_scale", "double", "sigma: y holds W / sigma (formulations/base.py says why)"),
    Field("step_s", "double", "seconds inside the stepping (all chunks; see cdyn_clock)"),
    Field("have_g", "int", "events: ev_g holds the event functions at the step's start"),
    Field("ev_capacity", "long",
          "events: rows of the event buffer (a call pauses before a step that might "
          "overflow it)"),
    Field("n_events", "long", "events: rows of the event buffer filled by this call"),
    Field("chunk_s", "double",
          "wall seconds after which a call pauses (ST_PAUSE) between steps; 0: no limit"),
    Field("atol_y", "const double *",
          "absolute tolerance of each state entry (ny), or NULL: atol for every entry"),
    Field("n_envelope_solves", "long",
          "A M^-1 A^T solves by the envelope (banded) Cholesky over A's nonzeros"),
    Field("n_dense_solves", "long", "A M^-1 A^T solves by the dense Cholesky"),
    Field("n_svd_solves", "long",
          "A M^-1 A^T solves by the dense rank-revealing SVD (redundant or ill-conditioned)"),
    Field("newton_banded", "int",
          "Radau: 1 when the Newton systems are solved banded (uk_banded.c), 0: dense"),
    Field("newton_bandwidth", "int",
          "Radau: the half-bandwidth b of the banded Newton solve's n x n matrix"),
))

#: DOP853's and RK45's arguments: the arrays every driver reads and writes (the explicit
#: drivers share one step loop and this struct; Radau's struct holds it after its
#: workspace).
EXPLICIT_ARGS = Struct("cdyn_explicit_args_t", "the arrays of a driver call: the arguments "
                       "of cdyn_dop853 and cdyn_rk45", (
    Field("p", "const double *", "the parameters (np)"),
    Field("y", "double *", "the current state (ny), updated in place"),
    Field("f", "double *", "f(t, y) (ny), valid when run->have_f"),
    Field("sample_t", "const double *", "the sample times of the window (n_samples)"),
    Field("samples", "double *", "the sample rows (n_samples x (2n + nw)), [q, q_dot(, W)]"),
    Field("step_t", "double *", "the step log: each accepted step's end time"),
    Field("step_h", "double *", "the step log: each accepted step's size"),
    Field("err_y", "double *",
          "the failing state (2n + nw) on failure, [q, q_dot] on ST_RESTART"),
    Field("cv_index", "const int *",
          "constraint-velocity: [r, dependent..., independent...] (1 + n)"),
    Field("cv_qd_dep", "double *",
          "constraint-velocity: the last dependent velocities (n), read and written back"),
    Field("ev_direction", "const int *",
          "events: CDYN_EVENT_RISING / FALLING / BOTH of each event (descriptor's nev)"),
    Field("ev_action", "const int *", "events: CDYN_EVENT_RECORD / STOP of each event (nev)"),
    Field("ev_g", "double *",
          "events: the event functions at the current step's start (nev), read and "
          "written back (valid when run->have_g)"),
    Field("ev_t", "double *", "the event buffer: each event's located time (ev_capacity)"),
    Field("ev_index", "int *", "the event buffer: each event's index (ev_capacity)"),
    Field("ev_state", "double *",
          "the event buffer: [q, q_dot] at each event (ev_capacity x 2n)"),
))
#: Radau's: its persistent workspace, then the same arrays.
RADAU5_ARGS = Struct("cdyn_radau5_args_t", "the arguments of cdyn_radau5", (
    Field("memory", "struct cdyn_radau *",
          "the persistent state of the integration (cdyn_radau_new)"),
    Field("arrays", EXPLICIT_ARGS.c_name, "the arrays, as the explicit drivers take them"),
))
#: Every shared struct, in the order of cdyn_abi_struct_size(k).
STRUCTS: tuple[Struct, ...] = (RUN, EXPLICIT_ARGS, RADAU5_ARGS)
#: Each C driver's argument struct: cdyn_<driver>(descriptor, run, args).
DRIVER_ARGS: dict[str, Struct] = {"cdyn_dop853": EXPLICIT_ARGS, "cdyn_rk45": EXPLICIT_ARGS,
                                  "cdyn_radau5": RADAU5_ARGS}
#: The C prefix of the status codes (outcomes.py's names follow it).
STATUS_PREFIX = "ST_"
#: The C prefix of the formulation codes (formulations.py's c_name follows it).
FORMULATION_PREFIX = "CDYN_FORMULATION_"
#: The codes of an event's direction and action in ev_direction / ev_action (the spec's
#: words, engine/spec/event_kinds.py; a code never changes meaning). An action other
#: than RECORD ends the call at the located event (ST_EVENT_STOP): the caller decides
#: what happens there.
EVENT_CODES: tuple[tuple[str, int], ...] = (
    ("CDYN_EVENT_BOTH", 0), ("CDYN_EVENT_RISING", 1), ("CDYN_EVENT_FALLING", 2),
    ("CDYN_EVENT_RECORD", 0), ("CDYN_EVENT_STOP", 1),
)


def _formulation_codes() -> list[tuple[str, int]]:
    """(C name, code) of every formulation the C drivers run, by code."""
    records = [r for r in FORMULATION_RECORDS.values() if r.c_code is not None]
    return sorted(((FORMULATION_PREFIX + r.c_name, r.c_code) for r in records),
                  key=lambda item: item[1])


def layout_text() -> str:
    """The declared layout, one line per item (what :func:`layout_digest` hashes): every
    struct member's name and type, every status and formulation code. The comments are
    left out: rewording one changes no layout."""
    lines = []
    for struct in STRUCTS:
        lines.append(f"struct {struct.c_name}")
        lines.extend(f"  {f.c_type} {f.name}" for f in struct.fields)
    lines.extend(f"status {STATUS_PREFIX}{o.name} = {o.code}" for o in OUTCOMES)
    lines.extend(f"formulation {name} = {code}" for name, code in _formulation_codes())
    lines.extend(f"event {name} = {code}" for name, code in EVENT_CODES)
    return "\n".join(lines) + "\n"


def layout_digest() -> str:
    """SHA-256 (hex) of :func:`layout_text`: the header's ``CDYN_ABI_DIGEST``."""
    return hashlib.sha256(layout_text().encode()).hexdigest()


def _member(f: Field) -> str:
    sep = "" if f.c_type.endswith("*") else " "
    return f"    {f.c_type}{sep}{f.name};" + (f"  /* {f.comment} */" if f.comment else "")


def header_text() -> str:
    """The text of ``cdyn_abi.h``, generated from the records."""
    out = [
        "/* cdyn compiled backend: the Python<->C seam (run struct, argument structs, status",
        " * and formulation codes, layout digest).",
        " *",
        " * GENERATED by engine/contract/abi.py from its records and those of",
        " * engine/contract/outcomes.py and formulations.py: do not edit; regenerate with",
        " *     python -m cdyn.engine.contract.abi --write",
        " * The ctypes Structures (engine/compiled/structs.py) are built from the same",
        " * records, and the drivers library reports sizeof of each struct and",
        " * CDYN_ABI_DIGEST (cdyn_drivers.c), which Python checks when it loads it.",
        " */",
        f"#ifndef {GUARD}",
        f"#define {GUARD}",
        "",
        "/* SHA-256 of the declared layout (abi.layout_text: members, types, codes). */",
        f'#define CDYN_ABI_DIGEST "{layout_digest()}"',
        "",
        "/* Status codes of the drivers and evaluations (0 is also \"no error\"). */",
        "enum {",
    ]
    for k, o in enumerate(OUTCOMES):
        comma = "," if k < len(OUTCOMES) - 1 else ""
        out.append(f"    {STATUS_PREFIX}{o.name} = {o.code}{comma}  /* {o.meaning} */")
    out += ["};", "", "/* The formulations the drivers evaluate (run->formulation). */"]
    out += [f"#define {name} {code}" for name, code in _formulation_codes()]
    out += ["", "/* An event's direction and action (ev_direction, ev_action). */"]
    out += [f"#define {name} {code}" for name, code in EVENT_CODES]
    out += ["", "struct cdyn_radau;  /* Radau's persistent state (uk_radau5.c) */", ""]
    for struct in STRUCTS:
        out.append(f"/* {struct.summary} */")
        out.append("typedef struct {")
        out.extend(_member(f) for f in struct.fields)
        out += [f"}} {struct.c_name};", ""]
    out.append("/* sizeof of each struct above, in order (cdyn_abi_struct_size). */")
    out.append(f"#define CDYN_ABI_STRUCT_COUNT {len(STRUCTS)}")
    sizes = ", ".join(f"sizeof({s.c_name})" for s in STRUCTS)
    out += [f"#define CDYN_ABI_STRUCT_SIZES {{{sizes}}}", "", "#endif", ""]
    return "\n".join(out)


def write_header(path: Path = HEADER_PATH) -> bool:
    """Write the generated header to ``path``; True when its content changed."""
    text = header_text()
    if path.is_file() and path.read_text() == text:
        return False
    path.write_text(text)
    return True


def main(argv: list[str]) -> int:
    """``--write``: regenerate the header; ``--check``: 1 when the committed one differs."""
    if argv == ["--write"]:
        print(f"{HEADER_PATH}: {'written' if write_header() else 'unchanged'}")
        return 0
    if argv == ["--check"]:
        current = HEADER_PATH.read_text() if HEADER_PATH.is_file() else ""
        if current != header_text():
            print(f"{HEADER_PATH} is stale: python -m cdyn.engine.contract.abi --write")
            return 1
        return 0
    print("usage: python -m cdyn.engine.contract.abi --write | --check", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
