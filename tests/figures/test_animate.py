"""`cdyn animate`: the mechanism of a run as a GIF or an MP4 (ffmpeg on the PATH or the
static one of imageio-ffmpeg).

The double pendulum of specs/lagrangian/double_pendulum_cartesian.yaml, run for 2 s,
is drawn from its spec's `draw:` section and from the command line. Checked: the frame
count and frame duration the playback asks for (t_end * fps / speed + 1 frames of
1000 / fps ms, read back with Pillow), the drawn bars keep the rod lengths (the points
come from the right coordinates), the MP4's frame count and duration decoded by ffmpeg,
a missing ffmpeg and bad drawings exit 2 naming what
is wrong and leave no file.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cdyn.engine.figures import mechanism
from cdyn.engine.figures._common import load_run
from cdyn.engine.figures.animate import Playback, axis_label, frame_times, resample, time_stamp
from cdyn.engine.figures.movie_files import ffmpeg_program
from tests.helpers import cli_code_out, cli_ok

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "lagrangian" / "double_pendulum_cartesian.yaml"
T_END = 2.0
L1, L2 = 1.0, 0.8  # the spec's rod lengths
DRAW = """
draw:
  points:
    O: [0, 0]
    A: [x1, y1]
    B: [x2, y2]
  joints: [[O, A], [A, B]]
  trace: [B]
"""


def _spec_text(draw: str = DRAW) -> str:
    text = SPEC.read_text()
    assert "t_end: 10" in text and "samples: 1001" in text  # the edits below apply
    text = text.replace("t_end: 10", f"t_end: {T_END:g}").replace("samples: 1001",
                                                                    "samples: 201")
    return text + draw


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("animate")
    spec = folder / "double_pendulum.yaml"
    spec.write_text(_spec_text())
    out = folder / "dp.h5"
    cli_ok("run", spec, "-o", out, "-q", "--backend", "python")
    return out


def _frames(path: Path) -> tuple[int, int, tuple[int, int]]:
    with Image.open(path) as im:
        assert im.format == "GIF"
        return im.n_frames, im.info["duration"], im.size


def test_gif_from_the_draw_section_has_the_frames_of_real_time_playback(pendulum, tmp_path):
    gif = tmp_path / "motion.gif"
    out = cli_ok("animate", pendulum, "-o", gif)
    fps = 25.0
    expected = math.floor(T_END * fps + 1e-9) + 1  # frames at t = k / fps, k = 0..50
    n, duration, size = _frames(gif)
    assert n == expected == 51
    assert duration == round(1000 / fps)
    assert min(size) > 100
    assert f"{expected} frames" in out
    assert not list(tmp_path.glob(".cdyn-tmp-*"))
    # Each frame differs from the last: the mechanism moves and the time stamp changes.
    with Image.open(gif) as im:
        im.seek(0)
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(n - 1)
        last = np.asarray(im.convert("RGB"))
    assert (first != last).any(axis=2).sum() > 100


def test_command_line_drawing_and_scaled_playback(pendulum, tmp_path):
    gif = tmp_path / "slow.gif"
    speed, fps = 0.5, 10.0
    cli_ok("animate", pendulum, "-o", gif, "--points", "x1,y1;x2,y2", "--pivot", "0,0",
           "--joints", "0-1,1-2", "--trace", "2", "--speed", speed, "--fps", fps)
    n, duration, _ = _frames(gif)
    # Half real time: 2 s of motion take 4 s of playback at 10 frames per second.
    assert n == round(T_END / speed * fps) + 1 == 41
    assert duration == 100


def test_drawn_bars_keep_the_rod_lengths(pendulum):
    """The points come from the coordinates the drawing names: at every frame the bars
    O-A and A-B have the rods' lengths (to the linear interpolation's error between
    samples 0.01 s apart)."""
    run = load_run(pendulum, "test")
    draw = mechanism.from_command_line("x1,y1;x2,y2", "0-1,1-2", "0,0", "2", run.names,
                                       run.parameters)
    xy = mechanism.positions(draw, run.names, run.q, run.parameters)
    times = frame_times(float(run.t[0]), float(run.t[-1]), Playback(fps=25, speed=1))
    np.testing.assert_allclose(times, np.arange(51) / 25.0, atol=1e-12)
    frames = resample(run.t, xy, times)
    rod1 = np.linalg.norm(frames[:, 1] - frames[:, 0], axis=1)
    rod2 = np.linalg.norm(frames[:, 2] - frames[:, 1], axis=1)
    np.testing.assert_allclose(rod1, L1, atol=2e-3)
    np.testing.assert_allclose(rod2, L2, atol=2e-3)
    np.testing.assert_allclose(frames[:, 0], 0.0)


def test_mp4_without_any_ffmpeg_exits_2_with_a_clear_message(pendulum, tmp_path,
                                                            monkeypatch):
    """No ffmpeg on the PATH and no imageio-ffmpeg (its import fails, as when the `video`
    extra is not installed): exit 2, the message says how to get one, nothing is left."""
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    assert shutil.which("ffmpeg") is None and ffmpeg_program() is None
    movie = tmp_path / "motion.mp4"
    code, out = cli_code_out("animate", pendulum, "-o", movie)
    assert code == 2
    assert "MP4 needs the ffmpeg program" in out and "not on the PATH" in out
    assert "pip install 'cdyn[video]'" in out and "Traceback" not in out
    assert not movie.exists() and not list(tmp_path.glob(".cdyn-tmp-*"))


def _decoded(ffmpeg: str, movie: Path) -> tuple[int, float, str]:
    """(frames, duration in s, stream line) of ``movie`` as ffmpeg decodes it."""
    res = subprocess.run([ffmpeg, "-hide_banner", "-i", str(movie), "-map", "0:v:0",
                          "-f", "null", "-"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    frames = int(re.findall(r"frame=\s*(\d+)", res.stderr)[-1])
    h, m, sec = re.search(r"Duration: (\d+):(\d+):([\d.]+)", res.stderr).groups()
    stream = re.search(r"Stream #0:0.*Video: .*", res.stderr).group(0)
    return frames, 3600 * int(h) + 60 * int(m) + float(sec), stream


def test_mp4_without_ffmpeg_on_the_path_uses_imageio_ffmpeg(pendulum, tmp_path, monkeypatch):
    """With the PATH empty, the static ffmpeg of imageio-ffmpeg writes the MP4."""
    pytest.importorskip("imageio_ffmpeg")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    ffmpeg = ffmpeg_program()
    assert ffmpeg is not None and "imageio_ffmpeg" in ffmpeg
    movie = tmp_path / "motion.mp4"
    cli_ok("animate", pendulum, "-o", movie, "--fps", "10")
    assert movie.read_bytes()[4:8] == b"ftyp"
    assert _decoded(ffmpeg, movie)[0] == 21


@pytest.mark.skipif(ffmpeg_program() is None, reason="neither ffmpeg nor imageio-ffmpeg")
def test_mp4_has_the_frames_and_duration_the_playback_asks_for(pendulum, tmp_path):
    """t_end = 2 s at 10 fps, real time: 2 * 10 + 1 = 21 frames of 0.1 s (2.1 s), H.264
    in yuv420p (what players read), decoded back by the same ffmpeg."""
    movie = tmp_path / "motion.mp4"
    cli_ok("animate", pendulum, "-o", movie, "--fps", "10")
    frames, duration, stream = _decoded(ffmpeg_program(), movie)
    assert frames == 21
    assert duration == pytest.approx(2.1, abs=0.05)
    assert "h264" in stream and "yuv420p" in stream
    width, height = map(int, re.search(r", (\d+)x(\d+)", stream).groups())
    assert width % 2 == 0 and height % 2 == 0 and width > 100 and height > 100
    assert not list(tmp_path.glob(".cdyn-tmp-*"))


@pytest.mark.parametrize(("draw", "field", "line", "words"), [
    ("draw:\n  points:\n    A: [x1, y1]\n  joints: [[A, C]]\n", "draw.joints[0][1]", 4,
     "'C' is not a point"),
    ("draw:\n  points:\n    A: [x1, nope]\n", "draw.points.A[1]", 3,
     "'nope' is not a coordinate"),
    ("draw:\n  points:\n    A: [x1]\n", "draw.points.A", 3, "must be [x, y]"),
    ("draw:\n  points:\n    A: [x1, y1]\n  trace: B\n", "draw.trace", 4, "must be a list"),
    ("draw:\n  joints: []\n", "draw", 1, "needs 'points'"),
    ("draw:\n  points:\n    A: [x1, y1]\n  colour: red\n", "draw.colour", 4,
     "unknown key"),
])
def test_bad_draw_section_exits_2_with_field_and_line(tmp_path, draw, field, line, words):
    base = _spec_text("")
    spec = tmp_path / "bad.yaml"
    spec.write_text(base + draw)
    expected_line = base.count("\n") + line
    code, out = cli_code_out("check", spec)
    assert code == 2, out
    assert field in out and words in out, out
    assert f":{expected_line}:" in out or f"line {expected_line}" in out, out
    assert "Traceback" not in out


@pytest.mark.parametrize(("args", "words"), [
    (["--points", "x1,nope"], "--points: 'nope' is not a coordinate"),
    (["--points", "x1,y1", "--joints", "0-3"], "--joints: '3' is not a point"),
    (["--points", "x1,y1", "--joints", "01"], "expected pairs A-B"),
    (["--points", "x1,y1", "--pivot", "l1,0"], "--pivot: 'l1' is not a number"),
    (["--joints", "0-1"], "need --points"),
    (["--points", "x1,y1", "--fps", "0"], "--fps: expected a number in"),
    (["--points", "x1,y1", "--speed", "-1"], "--speed: expected a positive number"),
    (["--points", "x1,y1", "--speed", "0.0001"], "at most 1500: use --speed"),
])
def test_bad_command_line_drawing_exits_2(pendulum, tmp_path, args, words):
    gif = tmp_path / "bad.gif"
    code, out = cli_code_out("animate", pendulum, "-o", gif, *args)
    assert code == 2, out
    assert words in out, out
    assert not gif.exists()


def test_result_without_a_drawing_says_how_to_give_one(tmp_path):
    spec = tmp_path / "plain.yaml"
    spec.write_text(_spec_text(""))
    result = tmp_path / "plain.h5"
    cli_ok("run", spec, "-o", result, "-q", "--backend", "python")
    code, out = cli_code_out("animate", result, "-o", tmp_path / "x.gif")
    assert code == 2
    assert "--points" in out and "draw:" in out


def test_wrong_extension_exits_2(pendulum, tmp_path):
    code, out = cli_code_out("animate", pendulum, "-o", tmp_path / "x.avi")
    assert code == 2 and ".gif or .mp4" in out


def test_time_stamp_and_axis_labels_carry_the_specs_units(tmp_path):
    """With `units: {t: s, x1..y2: m}` the frames say `t = 1.250 s` and the axes
    `x1, x2 [m]` / `y1, y2 [m]`; a coordinate in other units drops the axis's unit;
    without units the labels are bare."""
    spec = tmp_path / "dp_units.yaml"
    spec.write_text(_spec_text() + "units: {t: s, x1: m, y1: m, x2: m, y2: m}\n")
    out = tmp_path / "dp.h5"
    cli_ok("run", spec, "-o", out, "-q", "--backend", "python", "--t-end", "0.2")
    run = load_run(out, "test")
    draw = mechanism.from_command_line("x1,y1;x2,y2", "0-1", "", "", run.names,
                                       run.parameters)
    assert axis_label(draw, 0, run.names, run.units) == "x1, x2 [m]"
    assert axis_label(draw, 1, run.names, run.units) == "y1, y2 [m]"
    assert time_stamp(1.25, run.units) == "t = 1.250 s"
    mixed = {**run.units, "x2": "ft"}
    assert axis_label(draw, 0, run.names, mixed) == "x1, x2"
    assert axis_label(draw, 0, run.names, {}) == "x1, x2" and time_stamp(1.25) == "t = 1.250"
    movie = tmp_path / "dp.gif"
    cli_ok("animate", out, "-o", movie, "--fps", "10")
    assert _frames(movie)[0] == 3  # 0.2 s at 10 fps: 0, 0.1, 0.2


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.__setitem__(5, np.nan), "is not a finite time"),
    (lambda t: t.__setitem__(-1, np.inf), "is not a finite time"),
    (lambda t: t.__setitem__(slice(None), t[::-1].copy()), "sample times decrease"),
    (lambda t: t.__setitem__(-1, 1e300), "frames at --fps"),
])
def test_unplayable_sample_times_exit_2_with_the_sample_named(pendulum, tmp_path, edit,
                                                              message):
    """A complete result whose t is NaN, infinite, descending or absurdly long (a
    hand-edited or foreign file) ended in ValueError, OverflowError or IndexError."""
    import h5py

    broken = tmp_path / "broken.h5"
    shutil.copy(pendulum, broken)
    with h5py.File(broken, "r+") as f:
        t = f["t"][()]
        edit(t)
        f["t"][...] = t
    out = tmp_path / "x.gif"
    code, text = cli_code_out("animate", broken, "-o", out)
    assert code == 2, text
    assert message in text and "internal error" not in text, text
    assert not out.exists()
