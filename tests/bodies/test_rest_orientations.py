"""Rest orientations of a rigid body are reported once, although the equilibria search
finds both quaternions p and -p of each."""

import pytest
import sympy as sp

import cdyn
from cdyn.engine.analysis.double_cover import merge_double_cover
from cdyn.engine.analysis.equilibria import EquilibriumSet, _on_set

SPEC = """\
cdyn: 1
name: rest
parameters: {k: 1, m: 1}
bodies:
  b:
    mass: m
    inertia: [1, 2, 3]
    position: fixed
potential: k*(3 - b_R11 - b_R22 - b_R33)
equilibria:
  symbolic_timeout: 20
"""


def _point(spec, values):
    return EquilibriumSet("isolated", 0, [], dict(zip(spec.q, map(sp.Float, values),
                                                       strict=True)), [])


def test_the_image_under_minus_p_is_left_out_and_the_positive_one_kept(tmp_path):
    path = tmp_path / "rest.yaml"
    path.write_text(SPEC)
    spec = cdyn.load(path)
    minus, plus = _point(spec, [-1, 0, 0, 0]), _point(spec, [1, 0, 0, 0])
    other = _point(spec, [0, 0.6, 0.8, 0])  # a rotation by pi: its own image is -p
    kept, note = merge_double_cover(spec, [minus, other, plus], _on_set)
    assert kept == [plus, other]
    assert "1 equilibrium set(s) left out" in note
    # two distinct orientations stay two
    assert merge_double_cover(spec, [plus, other], _on_set) == ([plus, other], None)


@pytest.mark.slow  # about 30 s: the symbolic solve on the unit sphere
def test_equilibria_of_a_body_in_a_rotational_spring(tmp_path):
    # V = k (3 - trace R) = 4 k (1 - p0^2) on |p| = 1: the identity (p = +-(1, 0, 0, 0),
    # a strict minimum) and the rotations by pi (p0 = 0: a 2-sphere, p and -p on it)
    path = tmp_path / "rest.yaml"
    path.write_text(SPEC)
    found = cdyn.equilibria(path)
    isolated = [s for s in found.sets if s.kind == "isolated"]
    assert len(isolated) == 1
    assert [round(float(v), 12) for v in isolated[0].point.values()] == [1, 0, 0, 0]
    assert sorted(s.dimension for s in found.sets) == [0, 2]
