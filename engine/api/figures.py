"""``cdyn.plot`` and ``cdyn.animate``: figures and animations drawn from result files
(``cdyn plot``, ``cdyn animate``); neither integrates.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from cdyn.engine.errors import UsageError


def plots() -> dict[str, str]:
    """Every plot ``plot`` draws, by name, with its one-line summary (``cdyn plot --list``):
    the paper's figures and the views of a run result."""
    from cdyn.engine.figures import PLOTS, RESULT_PLOTS

    return {key: (fn.__doc__ or "").strip().splitlines()[0]
            for key, fn in sorted({**PLOTS, **RESULT_PLOTS}.items())}


def plot(name: str, inputs: Sequence[str | os.PathLike], output: str | os.PathLike | None,
         options: Mapping[str, str] | Sequence[str] | None = None) -> str:
    """Draw a figure from result files (``cdyn plot NAME INPUTS... -o OUTPUT``).

    Parameters
    ----------
    name : str
        A plot of :func:`plots`, or a run result ``RESULT.h5`` (its overview; the option
        ``view`` picks timeseries, phase, path or residuals).
    inputs : sequence of paths
        The result files (HDF5/JSON) the plot reads; after ``RESULT.h5``, further results
        overlaid.
    output : path
        The figure to write: .png (run plots also .svg, .pdf), atomically.
    options : mapping of str to str, or list of str, optional
        Values passed to the plot: ``{KEY: VALUE}`` or ``["KEY=VALUE", ...]`` (as
        ``--option KEY=VALUE``).

    Returns
    -------
    str
        The figure's caption.

    Raises
    ------
    UsageError
        No output, an unknown plot, a bad option or input (nothing written).
    """
    from cdyn.engine.figures import draw

    if output is None:
        raise UsageError("plot: -o OUTPUT.png is required")
    if options is None or isinstance(options, Mapping):
        values = dict(options or {})
    else:
        values = {}
        for item in options:
            key, sep, value = item.partition("=")
            if not sep:
                raise UsageError(f"--option: expected KEY=VALUE, got '{item}'")
            values[key.strip()] = value.strip()
    return draw(name, [Path(p) for p in inputs], Path(output), values)


def animate(result: str | os.PathLike, output: str | os.PathLike, *, points: str = "",
            joints: str = "", pivot: str = "", trace: str = "", speed: float = 1.0,
            fps: float = 25.0, size: str | tuple[int, int] | None = None,
            mode: int | None = None, equilibrium: int = 0) -> str:
    """Animate the mechanism of a run result (``cdyn animate``).

    Parameters
    ----------
    result : path
        A ``cdyn run`` result (.h5).
    output : path
        The animation: .gif (Pillow) or .mp4 (needs ffmpeg).
    points : str
        Points as X,Y pairs separated by ';' (coordinates, parameters or numbers), e.g.
        ``"x1,y1;x2,y2"``, or one family template ``"x[i],y[i]"`` (points ``P1`` ..
        ``PN``, and ``P0`` where the spec's ``boundary`` fixes ``x[0]``, ``y[0]``);
        default: the spec's ``draw:`` section.
    joints : str
        Bars between points, e.g. ``"0-1,1-2"`` (index or name; with ``pivot`` it is
        point 0), or templates such as ``"P[i-1]-P[i]"`` (one bar per index value).
    pivot : str
        A fixed point X,Y (numbers), drawn as point 0 'O'.
    trace : str
        Points whose path is drawn, e.g. ``"2"`` or ``"1,2"``.
    speed : float
        Simulated time per second of playback (1 = real time).
    fps : float
        Frames per second.
    size : str or (int, int), optional
        Frame size in pixels, ``"WIDTHxHEIGHT"`` or ``(width, height)``; default
        720x720.
    mode : int, optional
        ``result`` is a ``cdyn modes`` file: animate the linearised motion of its mode
        ``mode`` (``--mode``) at equilibrium ``equilibrium`` (``--equilibrium``).

    Returns
    -------
    str
        The animation's caption.
    """
    from cdyn.engine.figures.animate import Playback
    from cdyn.engine.figures.animate import animate as write_animation

    return write_animation(Path(result), Path(output), points=points, joints=joints,
                           pivot=pivot, trace=trace, playback=Playback(fps=fps, speed=speed),
                           size=size, mode=mode, equilibrium=equilibrium)
