"""The ctypes side of the Python<->C seam: the Structures built from
:mod:`cdyn.engine.contract.abi`'s field lists (the header ``csrc/cdyn_abi.h`` is generated
from the same lists), and the load-time check that a drivers library was compiled from
that layout.

No struct is written out by hand here: a member added to ``abi.RUN`` appears in the header
(after ``python -m cdyn.engine.contract.abi --write``) and in :class:`RunState` at once,
and a library compiled from another layout is refused by :func:`layout_problem` before
any call reads a struct through the wrong offsets.
"""

from __future__ import annotations

import ctypes

from cdyn.engine.contract import abi

#: The ctypes type of each scalar C type of the seam (every pointer is c_void_p).
SCALAR_CTYPES = {"double": ctypes.c_double, "long": ctypes.c_long, "int": ctypes.c_int}


def ctype(c_type: str, declared: dict[str, type[ctypes.Structure]] | None = None):
    """The ctypes type of C type ``c_type``: ``double``, ``long``, ``int``, a pointer, or the
    name of a struct in ``declared`` (C name -> Structure).

    Raises
    ------
    KeyError
        A type the seam does not use (add it to :data:`SCALAR_CTYPES`).
    """
    if c_type.endswith("*"):
        return ctypes.c_void_p
    if declared and c_type in declared:
        return declared[c_type]
    return SCALAR_CTYPES[c_type]


#: Every Structure built so far, by its C name (a later struct may hold an earlier one).
_BY_C_NAME: dict[str, type[ctypes.Structure]] = {}


def structure(struct: abi.Struct, name: str, doc: str) -> type[ctypes.Structure]:
    """A ctypes Structure class ``name`` with the members of ``struct``, in order."""
    fields = [(f.name, ctype(f.c_type, _BY_C_NAME)) for f in struct.fields]
    cls = type(name, (ctypes.Structure,), {"_fields_": fields, "__doc__": doc,
                                           "__module__": __name__})
    _BY_C_NAME[struct.c_name] = cls
    return cls


#: The C ``cdyn_run_t``: one integration's settings, position and counters.
RunState = structure(abi.RUN, "RunState",
                     "The C ``run`` struct (cdyn_run_t): one integration's settings, "
                     "position and counters; members: contract.abi.RUN.")
#: The C ``cdyn_explicit_args_t``: the arrays of a driver call (cdyn_dop853's, cdyn_rk45's).
ExplicitArgs = structure(abi.EXPLICIT_ARGS, "ExplicitArgs",
                         "The arrays of a driver call (cdyn_explicit_args_t): the arguments "
                         "of cdyn_dop853 / cdyn_rk45.")
#: The C ``cdyn_radau5_args_t``: Radau's workspace, then the same arrays.
Radau5Args = structure(abi.RADAU5_ARGS, "Radau5Args",
                       "The arguments of cdyn_radau5 (cdyn_radau5_args_t).")
#: The Structure of each of abi.STRUCTS, in the same order (cdyn_abi_struct_size(k)).
STRUCTURES = (RunState, ExplicitArgs, Radau5Args)
#: Each driver's argument Structure, by its exported name.
DRIVER_ARGS = {driver: STRUCTURES[abi.STRUCTS.index(struct)]
               for driver, struct in abi.DRIVER_ARGS.items()}


def layout_problem(lib: ctypes.CDLL) -> str | None:
    """None when the drivers library ``lib`` was compiled from abi.py's layout, else why
    not: it reports no layout (older than the generated header), another digest (its
    cdyn_abi.h was not generated from the records Python has), or a struct whose C sizeof
    is not ctypes.sizeof of its Structure (a C type ctypes maps differently)."""
    try:
        digest_fn, size_fn = lib.cdyn_abi_digest, lib.cdyn_abi_struct_size
    except AttributeError:
        return "it reports no struct layout (built before csrc/cdyn_abi.h)"
    digest_fn.argtypes, digest_fn.restype = [], ctypes.c_char_p
    size_fn.argtypes, size_fn.restype = [ctypes.c_int], ctypes.c_long
    digest = (digest_fn() or b"").decode("ascii", "replace")
    if digest != abi.layout_digest():
        return (f"its struct layout {digest[:12]} is not contract/abi.py's "
                f"{abi.layout_digest()[:12]} (regenerate csrc/cdyn_abi.h: "
                "python -m cdyn.engine.contract.abi --write)")
    for k, (struct, cls) in enumerate(zip(abi.STRUCTS, STRUCTURES, strict=True)):
        c_size = size_fn(k)
        if c_size != ctypes.sizeof(cls):
            return (f"sizeof({struct.c_name}) is {c_size} in C but {ctypes.sizeof(cls)} "
                    "in ctypes")
    return None
