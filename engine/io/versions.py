"""Versions of the installed stack, without importing what a run did not need.

A warm run (engine/warm.py) imports neither sympy nor scipy, yet its key includes sympy's
version and its result file records both. ``importlib.metadata`` answers that but costs
~20 ms per process (its import and a scan of every distribution); the ``*.dist-info``
folder next to the package names the version for ~0.3 ms.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def installed_version(name: str, prefer_module: bool = True) -> str:
    """The version of the importable distribution ``name``: its ``__version__`` when the
    module is already imported and ``prefer_module``, else the installed distribution's
    (the same answer whether or not this process imported it: what a cache key needs)."""
    module = sys.modules.get(name) if prefer_module else None
    if module is not None and hasattr(module, "__version__"):
        return str(module.__version__)
    spec = importlib.util.find_spec(name)
    if spec is not None and spec.submodule_search_locations:
        site = Path(list(spec.submodule_search_locations)[0]).parent
        found = sorted(site.glob(f"{name}-*.dist-info"))
        if len(found) == 1:  # name-VERSION.dist-info (one install of it on this path)
            return found[0].name[len(name) + 1:-len(".dist-info")]
    from importlib.metadata import version

    return version(name)


def platform_text() -> str:
    """``platform.platform()`` without the processor field, which on Linux costs a
    ``uname -p`` subprocess (7 ms of every run here) and is blank or repeats the machine
    on the systems cdyn runs on: e.g. ``Linux-6.1.0-x86_64-with-glibc2.36``."""
    import os
    import platform

    u = os.uname()
    if u.sysname != "Linux":
        return platform.platform()
    libc, version = platform.libc_ver()  # os.confstr on glibc: no file is read
    text = "-".join(part.strip() for part in (u.sysname, u.release, u.machine, "with",
                                                libc + version) if part)
    # the file-name clean-up of platform.platform()
    text = text.replace(" ", "_")
    for char in '/\\:;"()':
        text = text.replace(char, "-")
    text = text.replace("unknown", "")
    while "--" in text:
        text = text.replace("--", "-")
    return text.rstrip("-")
