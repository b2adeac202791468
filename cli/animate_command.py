"""`cdyn animate`: the command-line face of :func:`cdyn.engine.api.figures.animate`.

Registered on the application by :func:`register` (``cli/main.py`` calls it with its
error handler), so that this module imports nothing of ``cli/main.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer, handle_errors: Callable) -> None:
    """Add the ``animate`` command to ``app``; ``handle_errors`` maps errors to exit codes."""

    @app.command()
    def animate(
        result: Annotated[Path, typer.Argument(help="A `cdyn run` result (.h5).",
                                               show_default=False)],
        output: Annotated[Path, typer.Option(
            "-o", "--output", help="Animation to write: .gif (Pillow) or .mp4 (needs "
            "ffmpeg).", show_default=False)],
        points: Annotated[str, typer.Option(
            "--points", help="Points as X,Y pairs separated by ';' (coordinates, "
            "parameters or numbers), e.g. \"x1,y1;x2,y2\", or a family template "
            "\"x[i],y[i]\" (points P1..PN, P0 from the spec's boundary); default: the "
            "spec's draw: section.")] = "",
        joints: Annotated[str, typer.Option(
            "--joints", help="Bars between points, e.g. \"0-1,1-2\" (index or name; with "
            "--pivot it is point 0), or \"P[i-1]-P[i]\" (one per index value).")] = "",
        pivot: Annotated[str, typer.Option(
            "--pivot", help="A fixed point X,Y (numbers), drawn as point 0 'O'.")] = "",
        trace: Annotated[str, typer.Option(
            "--trace", help="Points whose path is drawn, e.g. \"2\", \"1,2\" or \"P[N]\".")] = "",
        speed: Annotated[float, typer.Option(
            "--speed", help="Simulated time per second of playback (1 = real time).")]
        = 1.0,
        fps: Annotated[float, typer.Option("--fps", help="Frames per second.")] = 25.0,
        size: Annotated[str, typer.Option(
            "--size", help="Frame size WIDTHxHEIGHT in pixels, e.g. 1280x720.")]
        = "720x720",
        mode: Annotated[int | None, typer.Option(
            "--mode", help="RESULT is a `cdyn modes` file: animate its mode K (0 = the "
            "lowest frequency), linearised.")] = None,
        equilibrium: Annotated[int, typer.Option(
            "--equilibrium", help="With --mode: the equilibrium point of the modes file.")]
        = 0,
    ) -> None:
        """Animate the mechanism of a run result (never integrates)."""
        with handle_errors():
            from cdyn.engine.api.figures import animate as write_animation

            caption = write_animation(result, output, points=points, joints=joints,
                                      pivot=pivot, trace=trace, speed=speed, fps=fps,
                                      size=size, mode=mode, equilibrium=equilibrium)
            typer.echo(f"{output}: {caption}")
