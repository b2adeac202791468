"""The C compiler, its identity (part of every cache key) and one call of it that publishes
a shared library atomically."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from cdyn.engine.compiled.constants import CFLAGS, Unsupported

#: Compilers tried, in order, when ``$CC`` is not set.
COMPILER_NAMES = ("cc", "gcc", "clang")
#: Seconds a compilation may take before it is given up (Unsupported).
COMPILE_TIMEOUT_S = 600
#: Characters of the compiler's error output kept in the message.
COMPILER_ERROR_CHARS = 2000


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


def compile_library(cc: str, args: list[str], source: Path, target: Path) -> None:
    """Compile ``source`` with ``args`` into the shared library ``target``, atomically: the
    library is written next to ``target`` under a temporary name and renamed, so a
    concurrent run sees all of it or nothing, and a failed compilation leaves nothing.

    Raises
    ------
    Unsupported
        The folder cannot be written, or the compilation failed or timed out.
    """
    folder = target.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=folder)
        os.close(fd)
    except OSError as exc:  # e.g. $CDYN_CACHE_DIR names a file, or a read-only disk
        raise Unsupported(f"cannot write the cache folder {folder}: "
                          f"{exc.strerror or exc}") from None
    try:
        try:
            proc = subprocess.run([cc, *args, "-o", tmp, str(source), "-lm"],
                                  capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise Unsupported(f"C compilation took over {COMPILE_TIMEOUT_S} s") from None
        if proc.returncode != 0:
            raise Unsupported(f"C compilation failed: "
                              f"{proc.stderr.strip()[:COMPILER_ERROR_CHARS]}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
