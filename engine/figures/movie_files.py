"""Writing frames (RGBA pixel arrays) into a GIF (Pillow) or an MP4 (ffmpeg), atomically.

Both writers write a temporary in the destination folder, published
(:class:`cdyn.engine.io.publish.Publication`) only when every frame is in: a reader never
sees half an animation and an earlier file survives a failed write. GIF frames are reduced
to a shared 256-colour palette as they come (a quarter of their RGBA size in memory); the
GIF is written at the end by Pillow. MP4 frames are piped raw to an ``ffmpeg`` process as
they come (H.264, yuv420p: what browsers and players read).
"""

from __future__ import annotations

import contextlib
import shutil
import subprocess
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.io.publish import Publication, write_error

FORMATS = (".gif", ".mp4")
#: Colours of a GIF frame (the format's maximum).
GIF_COLOURS = 256


#: Where a missing ffmpeg comes from: the `video` extra ships a static ffmpeg binary.
VIDEO_EXTRA = "pip install 'cdyn[video]'"
#: The message of an MP4 without any ffmpeg (the command and -o name come first).
NO_FFMPEG = ("MP4 needs the ffmpeg program, which is not on the PATH (and imageio-ffmpeg, "
             f"which ships one, is not installed); install ffmpeg, {VIDEO_EXTRA}, or "
             "write a .gif")


def ffmpeg_program() -> str | None:
    """The ffmpeg to write MP4 with: the one on the PATH, else the static binary of the
    ``imageio-ffmpeg`` package (the `video` extra), else None.

    cdyn pipes frames to the program itself (no matplotlib animation writer), so this is
    the one place that chooses it.
    """
    found = shutil.which("ffmpeg")
    if found is not None:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:  # the package is there but its binary is not (an sdist install)
        return None


class MovieFile:
    """A movie being written: ``add`` frames, then ``close`` (or ``discard``).

    Parameters
    ----------
    output : Path
        The final name; its extension chooses the format (.gif or .mp4).
    fps : float
        Frames per second of playback.
    command : str
        The command's name, for messages.
    """

    def __init__(self, output: Path, fps: float, command: str):
        self.output, self.fps, self.command = Path(output), float(fps), command
        self.suffix = self.output.suffix.lower()
        if self.suffix not in FORMATS:
            raise UsageError(f"{command}: -o {output}: expected a file name ending in .gif "
                             "or .mp4")
        self.ffmpeg = ffmpeg_program() if self.suffix == ".mp4" else None
        if self.suffix == ".mp4" and self.ffmpeg is None:
            raise UsageError(f"{command}: -o {output}: {NO_FFMPEG}")
        self.publication = Publication(self.output, self.suffix)
        self.tmp = self.publication.tmp
        self.frames: list = []
        self.proc: subprocess.Popen | None = None
        self.count = 0
        self.palette = None

    def set_palette(self, rgba: np.ndarray) -> None:
        """Use the colours of this frame for every GIF frame (one shared palette: the
        frames differ only where something moved, which keeps the file small)."""
        if self.suffix == ".gif":
            from PIL import Image

            self.palette = Image.fromarray(rgba[..., :3].copy(), "RGB").quantize(
                GIF_COLOURS)

    def add(self, rgba: np.ndarray) -> None:
        """Append one frame, shape (H, W, 4), dtype uint8."""
        if self.suffix == ".gif":
            from PIL import Image

            image = Image.fromarray(rgba[..., :3].copy(), "RGB")
            self.frames.append(image.quantize(GIF_COLOURS) if self.palette is None else
                               image.quantize(palette=self.palette,
                                              dither=Image.Dither.NONE))
        else:
            if self.proc is None:
                self.proc = self._start(rgba.shape[1], rgba.shape[0])
            try:
                self.proc.stdin.write(np.ascontiguousarray(rgba).tobytes())
            except OSError:
                self._fail_ffmpeg()
        self.count += 1

    def close(self) -> None:
        """Finish the file and rename it onto the final name."""
        try:
            if self.suffix == ".gif":
                duration = round(1000.0 / self.fps)  # ms per frame (GIF: 10 ms steps)
                self.frames[0].save(self.tmp, format="GIF", save_all=True,
                                    append_images=self.frames[1:], duration=duration,
                                    loop=0, optimize=False)
            elif self.proc is not None:
                self.proc.stdin.close()
                if self.proc.wait() != 0:
                    self._fail_ffmpeg()
                self.proc.stderr.close()
        except OSError as exc:
            self.discard()
            raise write_error(self.output, exc) from None
        except BaseException:
            self.discard()
            raise
        self.publication.commit()

    def discard(self) -> None:
        """Remove the temporary file (and stop ffmpeg)."""
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            for pipe in (self.proc.stdin, self.proc.stderr):
                with contextlib.suppress(OSError, ValueError):
                    pipe.close()
        self.publication.discard()

    def _start(self, width: int, height: int) -> subprocess.Popen:
        # H.264 needs even sizes; the pad filter adds at most one pixel.
        args = [self.ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo",
                "-pix_fmt", "rgba", "-s", f"{width}x{height}", "-framerate",
                f"{self.fps:g}", "-i", "pipe:0", "-vf",
                "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
                "-f", "mp4", self.tmp]
        try:
            return subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE)
        except OSError as exc:
            raise UsageError(f"{self.command}: cannot start {self.ffmpeg}: "
                             f"{exc.strerror or exc}") from None

    def _fail_ffmpeg(self):
        err = b""
        if self.proc is not None:
            with contextlib.suppress(OSError, ValueError):
                self.proc.kill()
                err = self.proc.stderr.read() or b""
                self.proc.stderr.close()
        self.discard()
        text = err.decode(errors="replace").strip().splitlines()
        raise UsageError(f"{self.command}: ffmpeg failed writing {self.output}"
                         + (f": {text[-1]}" if text else ""))
