"""The C compiler and its identity (part of every cache key)."""

from __future__ import annotations

import os
import shutil

from cdyn.engine.compiled.constants import CFLAGS

#: Compilers tried, in order, when ``$CC`` is not set.
COMPILER_NAMES = ("cc", "gcc", "clang")


def compiler() -> str | None:
    """The C compiler: ``$CC`` or the first of cc, gcc, clang on PATH (None if none)."""
    names = [os.environ["CC"]] if os.environ.get("CC") else list(COMPILER_NAMES)
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    return None


def toolchain_text(cc: str) -> str:
    """The compiler's identity (path, size, mtime) and flags: part of every cache key."""
    st = os.stat(cc)
    return "\n".join([cc, str(st.st_size), str(int(st.st_mtime)), " ".join(CFLAGS)])
