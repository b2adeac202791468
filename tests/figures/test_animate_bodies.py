"""`cdyn animate` of rigid bodies in 3-D: the axes triad where the quaternion puts it,
the `draw` key of a body checked with its field and line, every shipped body spec
animated.

The triad test renders one frame of a body turned a quarter turn about z and looks at
the pixels where the body axes' tips project: the tips are computed in the test from
the stored quaternion by hand (a rotation by theta = 2 atan2(p3, p0) about z takes body
x to (cos theta, sin theta, 0) and body y to (-sin theta, cos theta, 0)), projected with
the frame's own view (mplot3d's projection of the axes the frame was drawn in).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cdyn.engine.figures._common import load_run
from cdyn.engine.figures.animate_bodies import BodyFrames
from cdyn.engine.spec.body_scene import read_body_scene
from tests.helpers import cli_code_out, cli_ok

ROOT = Path(__file__).resolve().parents[2]
#: The drawn triad's length (the spec's `axes`).
AXES = 1.0
QUARTER = """cdyn: 1
name: quarter
parameters: {m: 1}
bodies:
  b:
    mass: m
    inertia: [1, 1, 1]
    position: free
    draw: {axes: 1}
    initial:
      orientation: {axis: [0, 0, 1], angle: pi/2}
      position: [0, 0, 0]
simulate: {t_end: 0.1}
output: {samples: 3}
"""


@pytest.fixture(scope="module")
def quarter(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("quarter")
    spec = folder / "quarter.yaml"
    spec.write_text(QUARTER)
    out = folder / "quarter.h5"
    cli_ok("run", spec, "-o", out, "-q", "--backend", "python")
    return out


def _pixels_near(rgba: np.ndarray, xy: tuple[float, float], colour: str, half: int = 3
                 ) -> int:
    """How many pixels of ``colour`` ("red" or "green") are within ``half`` pixels."""
    col, row = int(round(xy[0])), int(round(xy[1]))
    box = rgba[max(row - half, 0):row + half + 1, max(col - half, 0):col + half + 1, :3]
    box = box.astype(int)
    if colour == "red":
        return int(np.sum((box[..., 0] > 180) & (box[..., 1] < 80) & (box[..., 2] < 80)))
    return int(np.sum((box[..., 1] > 100) & (box[..., 0] < 80) & (box[..., 2] < 80)))


def test_quarter_turn_about_z_draws_body_x_along_world_y(quarter):
    from mpl_toolkits.mplot3d import proj3d

    run = load_run(quarter, "animate", command="animate")
    p = run.q[0, [run.names.index(f"b_p{k}") for k in range(4)]]
    assert abs(p[1]) < 1e-12 and abs(p[2]) < 1e-12  # a turn about z alone
    theta = 2 * math.atan2(p[3], p[0])
    assert theta == pytest.approx(math.pi / 2, abs=1e-12)
    body_x = AXES * np.array([math.cos(theta), math.sin(theta), 0.0])   # world y
    body_y = AXES * np.array([-math.sin(theta), math.cos(theta), 0.0])  # world -x
    scene = read_body_scene(QUARTER, "quarter.yaml")
    frames = BodyFrames(scene, run.t, run.q, run.names, np.array([0.0]), (320, 320), 100,
                        "quarter", lambda t: f"t = {t:.3f}")
    try:
        rgba = frames.render(0)
        height = rgba.shape[0]

        def pixel(point):
            x, y, _ = proj3d.proj_transform(*point, frames.ax.get_proj())
            px, py = frames.ax.transData.transform((x, y))
            return px, height - py

        # 0.9 of the way to each tip: inside the line, clear of its anti-aliased end
        assert _pixels_near(rgba, pixel(0.9 * body_x), "red") > 0
        assert _pixels_near(rgba, pixel(0.9 * body_y), "green") > 0
        # where body x would be unturned (world x) nothing is red
        assert _pixels_near(rgba, pixel(0.9 * AXES * np.array([1.0, 0, 0])), "red") == 0
    finally:
        frames.close()


@pytest.mark.parametrize(("draw", "field", "words"), [
    ("{box: [1, -2, 1]}", "bodies.b.draw.box[1]", "must be positive"),
    ("{box: [1, 2]}", "bodies.b.draw.box", "list of 3 side lengths"),
    ("{disk: {radius: 1}}", "bodies.b.draw.disk", "needs thickness"),
    ("{disk: {radius: 1, thickness: 0.1}, box: [1, 1, 1]}", "bodies.b.draw",
     "give one shape"),
    ("{cone: 1}", "bodies.b.draw.cone", "unknown key"),
    ("{sphere: nope}", "bodies.b.draw.sphere", "nope"),
])
def test_bad_body_draw_exits_2_with_field_and_line(tmp_path, draw, field, words):
    text = QUARTER.replace("draw: {axes: 1}", f"draw: {draw}")
    line = text.splitlines().index(f"    draw: {draw}") + 1
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    code, out = cli_code_out("check", spec)
    assert code == 2, out
    assert field in out and words in out, out
    assert f":{line}:" in out, out
    assert "Traceback" not in out


#: All but one shipped body spec are in the slow suite: each run derives and compiles a
#: model (2-3 s of CPU, tens of seconds of wall time on a loaded machine); torque_free
#: stands for them in the default suite.
SLOW = pytest.mark.slow


@pytest.mark.parametrize("name", ["torque_free",
                                  pytest.param("ball_on_turntable", marks=SLOW),
                                  pytest.param("heavy_top", marks=SLOW),
                                  pytest.param("rolling_coin", marks=SLOW),
                                  pytest.param("double_pendulum_3d", marks=SLOW)])
def test_shipped_body_specs_animate_in_3d(tmp_path, name):
    result, movie = tmp_path / f"{name}.h5", tmp_path / f"{name}.gif"
    cli_ok("run", ROOT / "specs" / "bodies" / f"{name}.yaml", "-o", result, "-q",
           "--t-end", "0.4")
    out = cli_ok("animate", result, "-o", movie, "--fps", "5", "--size", "160x160")
    assert "(3-D)" in out, out
    with Image.open(movie) as im:
        assert im.n_frames == 3  # t = 0, 0.2, 0.4
