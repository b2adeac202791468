"""``cdyn animate MODES.h5 --mode K``: a mode of ``cdyn modes -o`` played as its
linearised motion.

The double pendulum hanging down (unit masses and rods) has the modes
omega^2 = g (2 -+ sqrt2); an undamped mode moves as q* + a shape cos(omega t), so the
played motion is checked against that closed form, and the GIF has the frames of its
three periods.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from cdyn.engine.figures.mode_motion import AMPLITUDE, PERIODS, mode_run
from tests.cases import DOUBLE_PENDULUM_CARTESIAN
from tests.helpers import cli_code_out, cli_ok, write_spec


@pytest.fixture(scope="module")
def modes_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("modes")
    spec = write_spec(folder, DOUBLE_PENDULUM_CARTESIAN, "dp.yaml")
    out = folder / "dp_modes.h5"
    cli_ok("modes", spec, "--at", "x1=0,y1=-1,x2=0,y2=-2", "-o", out)
    return out


def test_played_motion_is_the_linearised_mode(modes_file):
    g = 9.81
    for k, sign in ((0, -1), (1, +1)):
        omega = math.sqrt(g * (2 + sign * math.sqrt(2)))
        run = mode_run(modes_file, k)
        assert run.t[-1] == pytest.approx(PERIODS * 2 * math.pi / omega, rel=1e-12)
        a = AMPLITUDE * (1 + 2.0)  # max |q*| = |y2| = 2
        ratio = 1 / (1 + math.sqrt(2))  # x1 / x2 of the slow mode, x2 / x1 of the fast
        shape = np.array([ratio, 0, 1, 0]) if k == 0 else np.array([1, 0, -ratio, 0])
        expected = np.array([0, -1, 0, -2]) + a * np.outer(np.cos(omega * run.t), shape)
        assert np.max(np.abs(run.q - expected)) < 1e-9


def test_cdyn_animate_plays_a_mode_and_refuses_a_bad_one(modes_file, tmp_path):
    out = tmp_path / "mode.gif"
    text = cli_ok("animate", modes_file, "-o", out, "--mode", "0", "--fps", "10")
    with Image.open(out) as im:
        period = 2 * math.pi / math.sqrt(9.81 * (2 - math.sqrt(2)))
        assert im.n_frames == math.floor(PERIODS * period * 10 * (1 + 1e-12)) + 1, text
    code, text = cli_code_out("animate", modes_file, "-o", tmp_path / "x.gif", "--mode", "5")
    assert code == 2 and "has 2 mode(s)" in text
    code, text = cli_code_out("animate", modes_file, "-o", tmp_path / "y.gif")
    assert code == 2 and "give --mode K" in text
