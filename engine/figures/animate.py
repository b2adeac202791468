"""Animations of the mechanism: `cdyn animate RESULT.h5 -o motion.gif|mp4`.

Each frame draws the points of a :class:`~cdyn.engine.spec.draw_section.DrawOptions`
(from the command line or the spec's ``draw`` section) at one time, the bars joining
them, the traced points' paths up to that time and a time stamp (with the unit of time,
and the axis labels with the coordinates' unit, when the result names them: the spec's
`units`). Frames are taken at ``t0 + k * speed / fps``: played at ``fps`` frames per
second, the motion runs ``speed`` times real time (1 = real time). The positions between
the result's samples are interpolated linearly.

A result whose spec has a `bodies` section is drawn in 3-D instead (without
``--points``): :mod:`.animate_bodies`. A result with unilateral rows shows them and their
events over the frames: :mod:`.contact_marks` (planar), :mod:`.body_contact` (3-D).

GIF through Pillow; MP4 through ffmpeg (raw frames piped to it): the ``ffmpeg`` on the
PATH, else the static one of the ``imageio-ffmpeg`` package (the `video` extra), else a
clear error (exit 2); both through
:mod:`.movie_files`, which writes under a temporary name and renames the file onto the
final name when complete.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures import mechanism
from cdyn.engine.figures._common import load_run, new_figure
from cdyn.engine.figures.animate_bodies import BodyFrames
from cdyn.engine.figures.body_contact import BodyContact, body_mapper
from cdyn.engine.figures.contact_marks import ContactOverlay, read_contact
from cdyn.engine.figures.mode_motion import is_modes_file, mode_run
from cdyn.engine.figures.movie_files import FORMATS, NO_FFMPEG, MovieFile, ffmpeg_program
from cdyn.engine.figures.run_panels import with_unit
from cdyn.engine.io.output_guard import refuse_input_as_output
from cdyn.engine.io.records import read_root_attrs
from cdyn.engine.spec.body_scene import read_body_scene
from cdyn.engine.spec.draw_section import DrawOptions

COMMAND = mechanism.COMMAND
#: Most frames one animation may have: a GIF of more is tens of MB and minutes to write;
#: a longer run is shown faster (--speed) or at fewer frames per second (--fps).
MAX_FRAMES = 1500
#: Largest frame rate: GIF frame durations are whole hundredths of a second.
MAX_FPS = 100
#: Margin around the mechanism's bounding box, as a fraction of its larger side.
MARGIN = 0.08
#: Frame size in pixels (width, height) without --size, and the resolution it is drawn
#: at (fonts are in points: a larger frame shows more of the mechanism, not larger text).
DEFAULT_SIZE = (720, 720)
DPI = 100
#: Smallest and largest side of a frame, in pixels (below, the labels do not fit; above,
#: each frame is beyond 4K and a GIF of them gigabytes).
MIN_SIDE, MAX_SIDE = 160, 3840
#: Most pixels a GIF may hold in all its frames: Pillow keeps every frame in memory (one
#: byte a pixel) until it writes the file; 1500 frames of 720 x 720 fit. An MP4 is
#: streamed to ffmpeg frame by frame and has no such bound.
MAX_GIF_PIXELS = 800_000_000
#: Up to this many moving points each is labelled with its name; more (a chain of 40)
#: are drawn unlabelled and smaller, so the mechanism is not hidden under its labels.
LABEL_MAX = 12
#: Marker area (points^2) of a point of a small drawing; a drawing of P points above
#: LABEL_MAX gets MARKER_AREA * LABEL_MAX / P, at least MIN_MARKER_AREA.
MARKER_AREA, MIN_MARKER_AREA = 60.0, 6.0
#: Side in pixels of a palette swatch (:func:`with_swatches`).
SWATCH = 16
#: Longest axis label (the coordinates drawn along the axis).
AXIS_LABEL_LENGTH = 40


@dataclass(frozen=True)
class Playback:
    """Frame rate (frames per second) and speed (simulated per real second)."""

    fps: float = 25.0
    speed: float = 1.0


def frame_times(t0: float, t1: float, playback: Playback) -> np.ndarray:
    """The simulated times of the frames: ``t0 + k * speed / fps`` up to ``t1``.

    Returns
    -------
    ndarray, shape (F,)
        Always includes ``t0``; the last frame is the last multiple not beyond ``t1``.

    Raises
    ------
    UsageError
        When more than :data:`MAX_FRAMES` frames would be needed.
    """
    step = playback.speed / playback.fps
    # A hair of slack so that t1 itself is a frame when (t1 - t0) is a multiple of step;
    # compared as a float first: a span of 1e300 has no int frame count worth making.
    frames = math.floor((t1 - t0) / step * (1 + 1e-12)) + 1 \
        if (t1 - t0) / step < MAX_FRAMES * 2 else math.inf
    count = frames if math.isinf(frames) else int(frames)
    if count > MAX_FRAMES:
        fit = (t1 - t0) * playback.fps / (MAX_FRAMES - 1)
        raise UsageError(f"{COMMAND}: {count:g} frames at --fps {playback.fps:g} and --speed "
                         f"{playback.speed:g} (t in [{t0:g}, {t1:g}]); at most "
                         f"{MAX_FRAMES}: use --speed {fit:.3g} or more, or a lower --fps")
    return t0 + step * np.arange(count)


def parse_size(size: str | tuple[int, int] | None) -> tuple[int, int]:
    """A frame size: ``"WIDTHxHEIGHT"`` in pixels (``"1280x720"``) or a (width, height)
    pair; None or ``""`` is :data:`DEFAULT_SIZE`.

    Raises
    ------
    UsageError
        For another form, or a side outside [MIN_SIDE, MAX_SIDE].
    """
    if size is None or size == "":
        return DEFAULT_SIZE
    if isinstance(size, str):
        width, sep, height = size.strip().lower().partition("x")
        try:
            pair = (int(width), int(height)) if sep else None
        except ValueError:
            pair = None
        if pair is None:
            raise UsageError(f"{COMMAND}: --size: expected WIDTHxHEIGHT in pixels (e.g. "
                             f"1280x720), got '{size}'")
    else:
        pair = tuple(size)
        if len(pair) != 2 or not all(isinstance(v, int) for v in pair):
            raise UsageError(f"{COMMAND}: size: expected (width, height) in whole pixels, "
                             f"got {size!r}")
    if not all(MIN_SIDE <= v <= MAX_SIDE for v in pair):
        raise UsageError(f"{COMMAND}: --size: each side in [{MIN_SIDE}, {MAX_SIDE}] "
                         f"pixels, got {pair[0]}x{pair[1]}")
    return pair[0], pair[1]


def resample(t: np.ndarray, xy: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions (N, P, 2) at the samples ``t`` linearly interpolated at ``times``:
    shape (F, P, 2)."""
    flat = xy.reshape(len(t), -1)
    out = np.column_stack([np.interp(times, t, flat[:, k]) for k in range(flat.shape[1])])
    return out.reshape(len(times), *xy.shape[1:])


def animate(result: Path, output: Path, *, points: str = "", joints: str = "",
            pivot: str = "", trace: str = "", playback: Playback = Playback(),
            size: str | tuple[int, int] | None = None, mode: int | None = None,
            equilibrium: int = 0) -> str:
    """Write the animation of ``result`` to ``output`` (.gif or .mp4); return a caption.

    ``size`` is the frame size in pixels (:func:`parse_size`; default
    :data:`DEFAULT_SIZE`). With ``mode``, ``result`` is a ``cdyn modes`` file and its mode
    ``mode`` at equilibrium ``equilibrium`` is played (:mod:`.mode_motion`).

    Raises
    ------
    UsageError
        Bad options, an unsupported extension, no ffmpeg for MP4, an unwritable output.
    SpecError
        A malformed ``draw`` section in the result's spec.
    """
    output = Path(output)
    refuse_input_as_output(output, [result], "-o")
    _check_output(output)
    if not (0 < playback.fps <= MAX_FPS) or not math.isfinite(playback.fps):
        raise UsageError(f"{COMMAND}: --fps: expected a number in (0, {MAX_FPS}], got "
                         f"{playback.fps:g}")
    if not (playback.speed > 0 and math.isfinite(playback.speed)):
        raise UsageError(f"{COMMAND}: --speed: expected a positive number, got "
                         f"{playback.speed:g}")
    frame = parse_size(size)
    if mode is not None:
        run = mode_run(Path(result), mode, equilibrium, COMMAND)
    else:
        try:
            run = load_run(Path(result), COMMAND, command=COMMAND)
        except UsageError:
            if is_modes_file(Path(result)):  # looked at only when it is no run result
                raise UsageError(f"{COMMAND}: {result} is a `cdyn modes` file: give --mode "
                                 "K (0 = the lowest frequency)") from None
            raise
    _check_times(Path(result), np.asarray(run.t, dtype=float))
    scene = _body_scene(run) if mode is None and not (points + joints + pivot + trace
                                                       ).strip() else None
    if scene is not None:
        return _animate_bodies(output, run, scene, playback, frame)
    draw = _drawing(run, points, joints, pivot, trace)
    xy = mechanism.positions(draw, run.names, run.q, run.parameters)
    times = frame_times(float(run.t[0]), float(run.t[-1]), playback)
    _check_gif_size(output, len(times), frame)
    frames = resample(run.t, xy, times)
    _write(output, run, draw, xy, times, frames, playback, frame)
    rate = "real time" if playback.speed == 1 else f"{playback.speed:g} x real time"
    return (f"{len(times)} frames of {frame[0]}x{frame[1]} at {playback.fps:g} fps ({rate}), t in "
            f"[{times[0]:g}, {times[-1]:g}], {len(draw.names)} points, "
            f"{len(draw.joints)} joints")


def _body_scene(run):
    """The bodies of the result's spec (None without a `bodies` section)."""
    attrs = read_root_attrs(run.path, ["spec_text", "spec_source"]) or {}
    source = str(attrs.get("spec_source") or run.spec_name)
    return read_body_scene(str(attrs.get("spec_text", "")), source, run.overrides)


def _animate_bodies(output: Path, run, scene, playback: Playback,
                    frame: tuple[int, int]) -> str:
    """The 3-D movie of a result with rigid bodies (:mod:`.animate_bodies`)."""
    times = frame_times(float(run.t[0]), float(run.t[-1]), playback)
    _check_gif_size(output, len(times), frame)
    rate = "real time" if playback.speed == 1 else f"{playback.speed:g}x real time"
    settings = f" {run.settings}" if run.settings else ""
    movie = MovieFile(output, playback.fps, COMMAND)
    frames = None
    try:
        frames = BodyFrames(scene, run.t, run.q, run.names, times, frame, DPI,
                            f"{run.spec_name}{settings} ({rate})",
                            lambda t: time_stamp(t, run.units))
        attrs = read_root_attrs(run.path, ["spec_text", "spec_source"]) or {}
        data = read_contact(run, None, str(attrs.get("spec_text", "")),
                            str(attrs.get("spec_source") or run.spec_name),
                            body_mapper(scene))
        if data is not None:
            frames.overlays.append(BodyContact(frames, data, run))
        movie.set_palette(with_swatches(frames.render(len(times) - 1),
                                        frames.overlays[0].swatches()
                                        if frames.overlays else []))
        for k in range(len(times)):
            movie.add(frames.render(k))
        movie.close()
    except BaseException:
        movie.discard()
        raise
    finally:
        if frames is not None:
            frames.close()
    rate = "real time" if playback.speed == 1 else f"{playback.speed:g} x real time"
    return (f"{len(times)} frames of {frame[0]}x{frame[1]} at {playback.fps:g} fps ({rate}), "
            f"t in [{times[0]:g}, {times[-1]:g}], {len(scene.bodies)} bodies (3-D), "
            f"{len(scene.joints)} joints")


def _check_times(result: Path, t: np.ndarray) -> None:
    """Refuse sample times that cannot be played: none, not finite, or not in increasing
    order (a hand-edited or foreign file; such ones ended in ValueError, OverflowError
    or IndexError)."""
    if not len(t):
        raise UsageError(f"{COMMAND}: {result}: the result has no samples")
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise UsageError(f"{COMMAND}: {result}: t[{bad}] = {t[bad]} is not a finite time")
    if np.any(np.diff(t) < 0):
        bad = int(np.flatnonzero(np.diff(t) < 0)[0])
        raise UsageError(f"{COMMAND}: {result}: the sample times decrease at t[{bad + 1}] = "
                         f"{t[bad + 1]:g} < t[{bad}] = {t[bad]:g}")


def _check_gif_size(output: Path, count: int, frame: tuple[int, int]) -> None:
    """Refuse a GIF beyond :data:`MAX_GIF_PIXELS`, before any frame is drawn."""
    if output.suffix.lower() != ".gif" or count * frame[0] * frame[1] <= MAX_GIF_PIXELS:
        return
    fit = MAX_GIF_PIXELS // (frame[0] * frame[1])
    raise UsageError(f"{COMMAND}: -o {output}: {count} frames of {frame[0]}x{frame[1]} "
                     f"pixels are more than a GIF may hold ({MAX_GIF_PIXELS:,} pixels in "
                     f"all: {fit} frames of this size); use a smaller --size, a higher "
                     "--speed or a lower --fps, or write an .mp4")


def _check_output(output: Path) -> None:
    """Refuse a bad extension or a missing ffmpeg before anything is read."""
    suffix = output.suffix.lower()
    if suffix not in FORMATS:
        raise UsageError(f"{COMMAND}: -o {output}: expected a file name ending in .gif or "
                         ".mp4")
    if suffix == ".mp4" and ffmpeg_program() is None:
        raise UsageError(f"{COMMAND}: -o {output}: {NO_FFMPEG}")


def _drawing(run, points: str, joints: str, pivot: str, trace: str) -> DrawOptions:
    """The command line's drawing when it gives points, else the spec's ``draw``; family
    templates in either are expanded at the run's ``--set`` values."""
    attrs = read_root_attrs(run.path, ["spec_text", "spec_source"]) or {}
    source = str(attrs.get("spec_source") or run.spec_name)
    text = str(attrs.get("spec_text", ""))
    if points.strip():
        families = mechanism.families_of(text, source, run.overrides, run.names,
                                         run.parameters) \
            if "[" in points + joints + trace else None
        return mechanism.from_command_line(points, joints, pivot, trace, run.names,
                                           run.parameters, families)
    if joints.strip() or pivot.strip() or trace.strip():
        raise UsageError(f"{COMMAND}: --joints, --pivot and --trace need --points")
    draw = mechanism.from_result(text, source, run.names, run.parameters, run.overrides)
    if draw is None:
        raise UsageError(f"{COMMAND}: {run.path}: nothing says what to draw: give --points "
                         "\"x1,y1;x2,y2\" (and --joints, --pivot, --trace), or a `draw:` "
                         "section in the spec")
    return draw


def _limits(xy: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    """Equal-scaled square limits holding every point at every sample."""
    lo, hi = np.nanmin(xy, axis=(0, 1)), np.nanmax(xy, axis=(0, 1))
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-9)
    half *= 1 + 2 * MARGIN
    return ((centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half))


def _write(output: Path, run, draw: DrawOptions, xy: np.ndarray, times: np.ndarray,
           frames: np.ndarray, playback: Playback, frame: tuple[int, int]) -> None:
    """Draw each frame (the static parts once, the moving ones blitted over them)."""
    import matplotlib.pyplot as plt

    movie = MovieFile(output, playback.fps, COMMAND)
    fig = new_figure((frame[0] / DPI, frame[1] / DPI), layout="constrained", dpi=DPI)
    try:
        ax = fig.add_subplot()
        xlim, ylim = _limits(xy)
        # Equal scales; a frame that is not square widens the limits around the square
        # that holds the mechanism (given as data limits: fixed limits could not widen).
        ax.update_datalim([(xlim[0], ylim[0]), (xlim[1], ylim[1])])
        ax.margins(0)
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(axis_label(draw, 0, run.names, run.units))
        ax.set_ylabel(axis_label(draw, 1, run.names, run.units))
        rate = "real time" if playback.speed == 1 else f"{playback.speed:g}x real time"
        # The overrides say which member of a family this is (N = 40, not the default).
        settings = f" {run.settings}" if run.settings else ""
        ax.set_title(f"{run.spec_name}{settings} ({rate})", fontsize=11)
        moving = [i for i, p in enumerate(draw.points)
                  if any(isinstance(e, str) and e in run.names for e in p)]
        fixed = [i for i in range(len(draw.points)) if i not in moving]
        area = MARKER_AREA if len(draw.points) <= LABEL_MAX else max(
            MIN_MARKER_AREA, MARKER_AREA * LABEL_MAX / len(draw.points))
        labelled = len(moving) <= LABEL_MAX
        ax.scatter(frames[0, fixed, 0], frames[0, fixed, 1], marker="s", s=max(area, 30),
                   color="0.3", zorder=4)
        for i in fixed:
            ax.annotate(draw.names[i], frames[0, i], xytext=(6, 6),
                        textcoords="offset points", fontsize=8)
        bars = [ax.plot([], [], "-", color="0.25", lw=2.5, zorder=3, animated=True)[0]
                for _ in draw.joints]
        paths = [ax.plot([], [], "-", lw=1.0, alpha=0.8, zorder=2, animated=True,
                         color=f"C{k}", label=f"path of {draw.names[i]}")[0]
                 for k, i in enumerate(draw.trace)]
        dots = ax.scatter(frames[0, moving, 0], frames[0, moving, 1], s=area,
                          color="tab:blue", edgecolors="k", zorder=5, animated=True,
                          linewidths=1.0 if labelled else 0.5)
        labels = [ax.annotate(draw.names[i], frames[0, i], xytext=(6, 6),
                              textcoords="offset points", fontsize=8, animated=True)
                  for i in (moving if labelled else [])]
        stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=10,
                        family="monospace", animated=True)
        contact = _contact(ax, run, draw, times)
        if paths or (contact is not None and contact.lines):
            ax.legend(loc="upper right", fontsize=8)
        # The layout is solved once, with the static parts drawn into a background the
        # moving parts are drawn over in each frame: a full redraw per frame (ticks,
        # labels, layout) was most of the time an animation took.
        canvas = fig.canvas
        canvas.draw()
        fig.set_layout_engine("none")
        background = canvas.copy_from_bbox(fig.bbox)

        def render(k: int) -> np.ndarray:
            here, tk = frames[k], times[k]
            canvas.restore_region(background)
            past = run.t <= tk
            for line, i in zip(paths, draw.trace, strict=True):
                line.set_data(np.append(xy[past, i, 0], here[i, 0]),
                              np.append(xy[past, i, 1], here[i, 1]))
                ax.draw_artist(line)
            for bar, (a, b) in zip(bars, draw.joints, strict=True):
                bar.set_data([here[a, 0], here[b, 0]], [here[a, 1], here[b, 1]])
                ax.draw_artist(bar)
            dots.set_offsets(here[moving])
            ax.draw_artist(dots)
            for label, i in zip(labels, moving, strict=False):
                label.xy = tuple(here[i])
                ax.draw_artist(label)
            if contact is not None:
                contact.draw(k, here)
            stamp.set_text(time_stamp(tk, run.units))
            ax.draw_artist(stamp)
            return np.asarray(canvas.buffer_rgba())

        # The last frame holds every colour (the traces in full): the palette of all.
        movie.set_palette(with_swatches(render(len(times) - 1),
                                        contact.swatches() if contact else []))
        for k in range(len(times)):
            movie.add(render(k))
        movie.close()
    except BaseException:
        movie.discard()
        raise
    finally:
        plt.close(fig)


def _contact(ax, run, draw: DrawOptions, times: np.ndarray) -> ContactOverlay | None:
    """The unilateral rows and their events drawn over the frames (None without)."""
    attrs = read_root_attrs(run.path, ["spec_text", "spec_source"]) or {}
    source = str(attrs.get("spec_source") or run.spec_name)
    data = read_contact(run, draw, str(attrs.get("spec_text", "")), source)
    return None if data is None else ContactOverlay(ax, data, draw, run, times)


def with_swatches(rgba: np.ndarray, colours: list[str]) -> np.ndarray:
    """A copy of a frame with a small square of each colour in its top left corner: the
    palette image of a GIF whose later frames show colours the last one may not (an
    event's marker), so they keep their colour."""
    from matplotlib.colors import to_rgba

    out = np.array(rgba, copy=True)
    for k, colour in enumerate(colours):
        out[:SWATCH, k * SWATCH:(k + 1) * SWATCH] = np.round(
            np.array(to_rgba(colour)) * 255).astype(out.dtype)
    return out


def axis_label(draw: DrawOptions, j: int, names: list[str],
               units: dict[str, str] | None = None) -> str:
    """The coordinates drawn along axis ``j`` (0: x, 1: y), with their unit when the
    result names one unit for all of them (``x1, x2 [m]``)."""
    used = list(dict.fromkeys(p[j] for p in draw.points if isinstance(p[j], str)
                              and p[j] in names))
    text = ", ".join(used)
    text = text if len(text) <= AXIS_LABEL_LENGTH else text[:AXIS_LABEL_LENGTH - 3] + "..."
    found = {(units or {}).get(name) for name in used}
    unit = found.pop() if len(found) == 1 else None
    return with_unit(text, unit) if text else text


def time_stamp(t: float, units: dict[str, str] | None = None) -> str:
    """A frame's time stamp, ``t = 1.250 s`` when the result names the unit of time."""
    unit = (units or {}).get("t")
    return f"t = {t:.3f}" + (f" {unit}" if unit else "")
