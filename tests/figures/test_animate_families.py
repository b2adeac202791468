"""`cdyn animate` draws an indexed family: the chain's N joints from one template.

The drawing names ``"P[i]": ["x[i]", "y[i]"]`` (spec) or ``--points "x[i],y[i]"``
(command line): one point per value of i at the run's `--set N=...`, plus P0, the pivot
the spec's `boundary` fixes (x[0] = y[0] = 0); ``[P[i-1], P[i]]`` is one bar per link and
``P[N]`` the last mass. Checked: the expanded points name the right coordinates (every
drawn bar has the link length L = 1 at every sample), spec and command line give the same
drawing, periodic families wrap (the ring's bars close it), and the frame has the size
asked for (default 720 x 720). Before, a draw entry was a name only and "x[i]" was refused.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from PIL import Image

from cdyn.engine.figures import mechanism
from cdyn.engine.figures._common import load_run
from cdyn.engine.figures.animate import DEFAULT_SIZE, MAX_GIF_PIXELS, parse_size
from cdyn.engine.io.records import read_root_attrs
from tests.helpers import SPECS, cli_code_out, cli_ok

N = 5
DRAW = """
draw:
  points:
    "P[i]": ["x[i]", "y[i]"]
  joints: [["P[i-1]", "P[i]"]]
  trace: ["P[N]"]
"""


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    folder = tmp_path_factory.mktemp("family_draw")
    spec = folder / "chain.yaml"
    spec.write_text((SPECS / "families" / "chain.yaml").read_text() + DRAW)
    out = folder / "chain.h5"
    cli_ok("run", spec, "--set", f"N={N}", "--t-end", "0.3", "-o", out, "-q",
           "--backend", "python")
    return out


def _spec_drawing(path):
    run = load_run(path, "test")
    attrs = read_root_attrs(path, ["spec_text", "spec_source"])
    return run, mechanism.from_result(attrs["spec_text"], attrs["spec_source"], run.names,
                                      run.parameters, run.overrides)


def test_the_draw_section_expands_over_the_runs_family(chain):
    run, draw = _spec_drawing(chain)
    assert draw.names == tuple(f"P{k}" for k in range(N + 1))
    assert draw.points[0] == (0.0, 0.0)  # the pivot, from boundary x[0], y[0]
    assert draw.points[1:] == tuple((f"x{k}", f"y{k}") for k in range(1, N + 1))
    assert draw.joints == tuple((k - 1, k) for k in range(1, N + 1))
    assert draw.trace == (N,)
    xy = mechanism.positions(draw, run.names, run.q, run.parameters)
    links = np.linalg.norm(np.diff(xy, axis=1), axis=2)  # (samples, N): each bar
    np.testing.assert_allclose(links, 1.0, atol=1e-6)  # L = 1, the constraints hold


def test_the_command_line_template_gives_the_same_drawing(chain):
    run, from_spec = _spec_drawing(chain)
    attrs = read_root_attrs(chain, ["spec_text", "spec_source"])
    families = mechanism.families_of(attrs["spec_text"], attrs["spec_source"],
                                     run.overrides, run.names, run.parameters)
    draw = mechanism.from_command_line("x[i],y[i]", "P[i-1]-P[i]", "", "P[N]", run.names,
                                       run.parameters, families)
    assert draw == from_spec


def test_a_family_animates_from_the_spec_and_the_command_line(chain, tmp_path):
    out = cli_ok("animate", chain, "-o", tmp_path / "a.gif", "--fps", "10")
    assert f"{N + 1} points, {N} joints" in out
    out = cli_ok("animate", chain, "-o", tmp_path / "b.gif", "--fps", "10", "--points",
                 "x[i],y[i]", "--joints", "P[i-1]-P[i]", "--trace", "P[N]")
    assert f"{N + 1} points, {N} joints" in out
    with Image.open(tmp_path / "b.gif") as im:
        assert im.size == DEFAULT_SIZE == (720, 720)


@pytest.mark.parametrize(("args", "words"), [
    (["--points", "x[i],y[i]", "--joints", "P[i]-P[i+1]"],
     "P[6] is outside the range of P (0..5)"),
    (["--points", "x[j],y[j]"], "unknown index 'j'"),
    (["--points", "x[i],y[i];x[i],y[i]"], "at most one family template"),
    (["--points", "x[i],q[i]"], "'q' is not an indexed family"),
])
def test_bad_templates_exit_2_naming_the_problem(chain, tmp_path, args, words):
    gif = tmp_path / "bad.gif"
    code, text = cli_code_out("animate", chain, "-o", gif, *args)
    assert code == 2 and words in text, text
    assert not gif.exists()


def test_check_reads_a_templated_draw_section(tmp_path):
    spec = tmp_path / "chain.yaml"
    spec.write_text((SPECS / "families" / "chain.yaml").read_text() + DRAW)
    cli_ok("check", spec, "--set", "N=3")
    bad = tmp_path / "bad.yaml"
    bad.write_text(spec.read_text().replace('"P[i-1]"', '"P[i-]"'))
    code, text = cli_code_out("check", bad)
    assert code == 2 and "draw.joints[0]" in text and "invalid syntax" in text, text


def test_a_periodic_family_closes_its_drawing(tmp_path):
    """The ring's beads: [P[i], P[i+1]] wraps at i = N to P1, and there is no boundary
    point (the index is periodic)."""
    spec = tmp_path / "ring.yaml"
    shutil.copy(SPECS / "families" / "ring.yaml", spec)
    out = tmp_path / "ring.h5"
    cli_ok("run", spec, "--set", "N=4", "--t-end", "0.2", "-o", out, "-q", "--backend",
           "python")
    run = load_run(out, "test")
    attrs = read_root_attrs(out, ["spec_text", "spec_source"])
    families = mechanism.families_of(attrs["spec_text"], attrs["spec_source"],
                                     run.overrides, run.names, run.parameters)
    draw = mechanism.from_command_line("x[i],y[i]", "P[i]-P[i+1]", "", "", run.names,
                                       run.parameters, families)
    assert draw.names == ("P1", "P2", "P3", "P4")
    assert draw.joints == ((0, 1), (1, 2), (2, 3), (3, 0))


def test_frame_size_option(chain, tmp_path):
    gif = tmp_path / "wide.gif"
    cli_ok("animate", chain, "-o", gif, "--fps", "10", "--size", "640x360")
    with Image.open(gif) as im:
        assert im.size == (640, 360)
    assert parse_size("1280X720") == (1280, 720) and parse_size(None) == DEFAULT_SIZE
    for bad, words in (("640", "expected WIDTHxHEIGHT"), ("10x10", "each side in"),
                       ("axb", "expected WIDTHxHEIGHT")):
        code, text = cli_code_out("animate", chain, "-o", tmp_path / "x.gif", "--size", bad)
        assert code == 2 and words in text, text
    # A GIF keeps every frame in memory: beyond MAX_GIF_PIXELS it is refused up front.
    frames = MAX_GIF_PIXELS // (3840 * 2160) + 1
    code, text = cli_code_out("animate", chain, "-o", tmp_path / "x.gif", "--size",
                              "3840x2160", "--fps", "10", "--speed", f"{0.3 * 10 / frames:.6g}")
    assert code == 2 and "more than a GIF may hold" in text, text
    assert not (tmp_path / "x.gif").exists()
