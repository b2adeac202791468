"""``cdyn.cache_info`` and ``cdyn.clear_cache``: the user cache folder of compiled models,
the compiled drivers and warm-run manifests (``cdyn cache info`` / ``cdyn cache clear``).
"""

from __future__ import annotations

from pathlib import Path


def cache_info() -> dict:
    """What the cache holds (``cdyn cache info``).

    Returns
    -------
    dict
        ``folder``, ``compiler``, ``entries`` and ``bytes`` (model libraries),
        ``drivers`` and ``drivers_bytes`` (cached drivers builds), ``installed`` (the
        installed drivers library's state), ``manifests`` and ``manifest_bytes``
        (warm runs).
    """
    from cdyn.engine.compiled.cache import describe
    from cdyn.engine.compiled.drivers import installed_state

    return {**describe(), "installed": installed_state()}


def clear_cache() -> tuple[int, int, Path]:
    """Remove every compiled model, cached drivers build and warm-run manifest
    (``cdyn cache clear``); an installed drivers library stays.

    Returns
    -------
    count, size, folder : int, int, Path
        Files removed, their bytes, and the cache folder.
    """
    from cdyn.engine.compiled.cache import cache_dir
    from cdyn.engine.compiled.cache import clear_cache as clear

    count, size = clear()
    return count, size, cache_dir()
