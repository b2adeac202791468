"""`cdyn cache info` and `cdyn cache clear`: the command-line face of
:func:`cdyn.engine.api.cache.cache_info` and :func:`cdyn.engine.api.cache.clear_cache`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler), so that this module imports nothing of ``cli/main.py``.
"""

from __future__ import annotations

from collections.abc import Callable

import typer


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``cache`` command group to ``app``; ``handle_errors`` maps errors to exit
    codes."""
    cache_app = typer.Typer(help="The cache of compiled models, the compiled drivers and "
                            "warm-run manifests (the user cache folder).",
                            no_args_is_help=True, rich_markup_mode=None)
    app.add_typer(cache_app, name="cache")

    @cache_app.command("info")
    def cache_info() -> None:
        """Show the cache folder, the C compiler, the cached builds and the drivers."""
        with handle_errors():
            from cdyn.engine.api.cache import cache_info as describe

            d = describe()
            typer.echo(f"folder    {d['folder']}\ncompiler  {d['compiler']}\n"
                       f"entries   {d['entries']} ({d['bytes'] / 1e6:.1f} MB)\n"
                       f"drivers   {d['drivers']} cached ({d['drivers_bytes'] / 1e6:.1f} MB); "
                       f"installed: {d['installed']}\n"
                       f"warm runs {d['manifests']} manifests "
                       f"({d['manifest_bytes'] / 1e3:.1f} kB)")

    @cache_app.command("clear")
    def cache_clear() -> None:
        """Remove every compiled model, cached drivers build and warm-run manifest
        (rebuilt on the next run; an installed drivers library stays)."""
        with handle_errors():
            from cdyn.engine.api.cache import clear_cache

            count, size, folder = clear_cache()
            typer.echo(f"removed {count} files ({size / 1e6:.1f} MB) from {folder}")
