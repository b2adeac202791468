"""The drivers' C sources, their flags and their digest: what the installed drivers
library (``setup.py``, at install time) and a cached one (:mod:`.drivers`, at run time) are
compiled from.

Standard library only, and no cdyn import: ``setup.py`` loads this file by its path before
cdyn is installed, so that both builds embed the same digest (:func:`drivers_digest`) and a
library is used only when its digest is that of the sources on disk.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: The folder of the hand-written C.
CSRC = Path(__file__).resolve().with_name("csrc")
#: The one translation unit of the drivers (it includes the other files, in their order).
DRIVERS_UNIT = "cdyn_drivers.c"
#: The model descriptor: the drivers include it, every generated model source starts with it.
MODEL_HEADER = "cdyn_model.h"
#: Every file the drivers are compiled from (all of them are hashed).
DRIVER_FILES = (DRIVERS_UNIT, MODEL_HEADER, "dop853_tables.c", "uk_dop853.c", "uk_radau5.c",
                "uk_cvel.c", "uk_project.c", "uk_rank.c", "uk_rk45.c")
#: Compilation flags of the drivers: -O2, and IEEE semantics (no contraction into fused
#: multiply-adds, no fast-math), the flags of every model library too
#: (constants.CFLAGS). At install time setuptools puts Python's own CFLAGS before them
#: (-g, warnings, an -O level and -fwrapv, which the -O2 and -fno-wrapv here override:
#: with -fwrapv the stepping of Example 1 took ~4% longer, as signed index arithmetic
#: must then wrap), so that both builds compile the same code. -funroll-loops: the loops'
#: trip counts (n, m, nnz) are known only at run time now; unrolled, the planar chain at
#: N = 30 steps as fast as with its sizes compiled in (median of 7: 0.0441 s vs 0.0452 s;
#: 0.0491 s without), and unrolling keeps each sum's order: the same numbers.
DRIVER_COMPILE_FLAGS = ("-O2", "-funroll-loops", "-fno-wrapv", "-std=gnu99",
                        "-ffp-contract=off", "-fno-fast-math")
#: Link flags of the cached build (-z defs: an unresolved symbol fails the link).
DRIVER_LINK_FLAGS = ("-fPIC", "-shared", "-Wl,-z,defs")
#: The preprocessor macro that carries the digest into the library (cdyn_drivers_digest()).
DIGEST_MACRO = "CDYN_DRIVERS_DIGEST"


def drivers_digest(folder: Path = CSRC) -> str:
    """SHA-256 (hex) of the drivers' files (by name) and their compilation flags."""
    h = hashlib.sha256()
    for name in DRIVER_FILES:
        h.update(name.encode() + b"\0" + (folder / name).read_bytes() + b"\0")
    h.update(" ".join(DRIVER_COMPILE_FLAGS).encode())
    return h.hexdigest()


def digest_define(digest: str) -> str:
    """The compiler argument that defines :data:`DIGEST_MACRO` as the string ``digest``."""
    return f'-D{DIGEST_MACRO}="{digest}"'
