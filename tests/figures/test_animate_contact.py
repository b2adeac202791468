"""`cdyn animate` shows contact: the impact markers of the bouncing ball at the
closed-form impact times, and every shipped contact spec animates.

The ball dropped from h onto the floor y >= 0 first hits it at t1 = sqrt(2 h / g) and,
with restitution e, again at t1 (1 + 2 e). Played at 10 frames per second (real time),
the first frame showing an impact marker is the first at or after t1, and the frames
before it show none: counted in the GIF's pixels of the impact colour.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cdyn.engine.figures.contact_marks import EVENT_COLOURS, MARK_FRAMES
from tests.helpers import cli_ok

ROOT = Path(__file__).resolve().parents[2]
G, H, E = 9.81, 1.0, 0.5  # specs/contact/bouncing_ball.yaml's parameters
FPS = 10.0


def _magenta(rgba: np.ndarray) -> int:
    """Pixels of the impact marker's colour (#ff00ff) in a frame."""
    assert EVENT_COLOURS["impact"] == "#ff00ff"
    a = rgba[..., :3].astype(int)
    return int(np.sum((a[..., 0] > 230) & (a[..., 1] < 40) & (a[..., 2] > 230)))


def test_impact_marker_appears_at_the_closed_form_impact_time(tmp_path):
    result, movie = tmp_path / "ball.h5", tmp_path / "ball.gif"
    cli_ok("run", ROOT / "specs" / "contact" / "bouncing_ball.yaml", "-o", result, "-q",
           "--t-end", "1.2")
    cli_ok("animate", result, "-o", movie, "--fps", f"{FPS:g}", "--size", "240x240")
    t1 = math.sqrt(2 * H / G)
    t2 = t1 * (1 + 2 * E)
    first = math.ceil(t1 * FPS)          # first frame at or after the impact
    second = math.ceil(t2 * FPS)
    assert first + MARK_FRAMES <= second + 1  # the two windows are told apart below
    counts = []
    with Image.open(movie) as im:
        for k in range(im.n_frames):
            im.seek(k)
            counts.append(_magenta(np.asarray(im.convert("RGB"))))
    # The palette swatches (top left corner) are in no frame but the palette image.
    assert all(c == 0 for c in counts[:first]), counts
    assert all(c > 0 for c in counts[first:first + MARK_FRAMES]), counts
    assert counts[second] > 0, counts


@pytest.mark.parametrize("name", ["bouncing_ball", "sphere_slide",
                                  pytest.param("string_pendulum", marks=pytest.mark.slow),
                                  pytest.param("chain_drop", marks=pytest.mark.slow)])
def test_shipped_contact_specs_animate(tmp_path, name):
    result, movie = tmp_path / f"{name}.h5", tmp_path / f"{name}.gif"
    cli_ok("run", ROOT / "specs" / "contact" / f"{name}.yaml", "-o", result, "-q",
           "--t-end", "1")
    cli_ok("animate", result, "-o", movie, "--fps", "4", "--size", "240x240")
    with Image.open(movie) as im:
        assert im.n_frames == 5  # t = 0, 0.25, ..., 1


BALL_3D = """cdyn: 1
name: ball3d
parameters: {m: 1, r: 0.1, g: 9.81, h: 1, e: 0.5}
bodies:
  ball:
    mass: m
    inertia: [2*m*r**2/5, 2*m*r**2/5, 2*m*r**2/5]
    position: free
    draw: {sphere: r}
    initial:
      position: [0, 0, h]
      velocity: [0.3, 0, 0]
potential: m*g*ball_z
constraints:
  unilateral:
    - {gap: ball_z - r, restitution: e, name: floor}
simulate: {t_end: 0.7, rtol: 1e-10, atol: 1e-12}
output: {samples: 71}
"""


def test_3d_impact_marker_appears_at_the_closed_form_impact_time(tmp_path):
    """A rigid ball (radius r) dropped with its centre at h onto the floor its centre's
    gap z - r >= 0 describes first hits at sqrt(2 (h - r) / g)."""
    spec, result, movie = tmp_path / "b.yaml", tmp_path / "b.h5", tmp_path / "b.gif"
    spec.write_text(BALL_3D)
    cli_ok("run", spec, "-o", result, "-q")
    cli_ok("animate", result, "-o", movie, "--fps", f"{FPS:g}", "--size", "240x240")
    first = math.ceil(math.sqrt(2 * (H - 0.1) / G) * FPS)
    with Image.open(movie) as im:
        counts = []
        for k in range(im.n_frames):
            im.seek(k)
            counts.append(_magenta(np.asarray(im.convert("RGB"))))
    assert all(c == 0 for c in counts[:first]), counts
    assert all(c > 0 for c in counts[first:first + MARK_FRAMES]), counts


def test_linear_gaps_map_to_the_drawn_line_and_others_to_their_points():
    """A wall x - 5 >= 0 of the point P = [x, y] is the line 1 X + 0 Y - 5 = 0 of the
    drawing; a floor 2 y + 1 of a point [0, y] the line 0 X + 2 Y + 1 = 0; a string
    L^2 - x^2 - y^2 is no line but still names P (ringed while active)."""
    import sympy as sp

    from cdyn.engine.figures.contact_marks import ContactData, _map_row
    from cdyn.engine.spec.draw_section import DrawOptions

    x, y = sp.symbols("x y", real=True)
    draw = DrawOptions(("O", "P", "B"), ((0.0, 0.0), ("x", "y"), (0.0, "y")))
    data = ContactData(["wall", "string", "floor"], np.zeros((1, 3)))
    _map_row(data, 0, x - 5, (x, y), draw)
    _map_row(data, 1, 1 - x**2 - y**2, (x, y), draw)
    _map_row(data, 2, 2 * y + 1, (y,), DrawOptions(("B",), ((0.0, "y"),)))
    assert data.lines[0] == pytest.approx((1.0, 0.0, -5.0)) and data.points[0] == [1]
    assert 1 not in data.lines and data.points[1] == [1, 2]
    assert data.lines[2] == pytest.approx((0.0, 2.0, 1.0)) and data.points[2] == [0]
