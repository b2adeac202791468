"""The cache folder of compiled model libraries (``models/``), the drivers library when it
was not installed or is stale (``drivers/``, see :mod:`.drivers`) and warm-run manifests
(``runs/``).

``cdyn cache`` shows it (:func:`describe`), ``cdyn cache clear`` empties it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from cdyn.engine.compiled.toolchain import compiler

#: The cache's subfolders (all emptied by ``cdyn cache clear``).
FOLDERS = ("models", "drivers", "runs")


def cache_dir() -> Path:
    """``$CDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/cdyn``, else ``~/.cache/cdyn``."""
    if os.environ.get("CDYN_CACHE_DIR"):
        return Path(os.environ["CDYN_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cdyn"


def library_path(key: str) -> Path:
    """Where the model library of cache key ``key`` is (or would be) kept."""
    return cache_dir() / "models" / f"{key}.so"


def cache_entries(folder: str = "models") -> list[Path]:
    """The cached libraries of ``folder`` (``models`` or ``drivers``)."""
    path = cache_dir() / folder
    return sorted(path.glob("*.so")) if path.is_dir() else []


def clear_cache() -> tuple[int, int]:
    """Remove every cached build (models and drivers) and every warm-run manifest
    (cdyn.engine.run.warm); returns (files removed, bytes freed). An installed drivers
    library is not part of the cache and stays."""
    count = size = 0
    for name in FOLDERS:
        folder = cache_dir() / name
        if folder.is_dir():
            for path in folder.iterdir():
                if path.is_file():
                    size += path.stat().st_size
                    path.unlink()
                    count += 1
            shutil.rmtree(folder, ignore_errors=True)
    return count, size


def describe() -> dict:
    """What `cdyn cache` shows: folder, compiler, the cached model builds, the cached
    drivers builds and the warm-run manifests (cdyn.engine.run.warm)."""
    entries, drivers = cache_entries(), cache_entries("drivers")
    runs = cache_dir() / "runs"
    manifests = sorted(runs.glob("*.json")) if runs.is_dir() else []
    return {"folder": str(cache_dir()), "compiler": compiler() or "none",
            "entries": len(entries), "bytes": sum(e.stat().st_size for e in entries),
            "drivers": len(drivers), "drivers_bytes": sum(e.stat().st_size for e in drivers),
            "manifests": len(manifests),
            "manifest_bytes": sum(e.stat().st_size for e in manifests)}
