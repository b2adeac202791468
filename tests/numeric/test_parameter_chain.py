"""Parameters written as expressions of earlier ones follow a varied parameter, as a
`--set` of it re-evaluates them (cdyn.engine.numeric.parameter_chain)."""

from __future__ import annotations

import numpy as np
import pytest

import cdyn
from cdyn.engine.numeric.parameter_chain import ParameterChain
from tests.helpers import write_spec

SPEC = """
cdyn: 1
name: chain
coordinates: [x]
parameters: {m: 2, R: 0.5, I: m*R**2/4, J: I + R, c: 3}
mass: [[m + I + J]]
forces: [-c*x]
initial: {q: {x: 1}, q_dot: {x: 0}}
"""


def test_dependent_parameters_follow_and_their_derivatives(tmp_path):
    spec = cdyn.load(write_spec(tmp_path, SPEC))
    names = tuple(spec.parameters)
    chain = ParameterChain(spec, names)
    p = np.array([float(spec.parameter_values[k]) for k in names])
    moved = dict(zip(names, chain.with_values(p, {"R": 2.0}), strict=True))
    # as --set R=2 evaluates them: I = m R^2 / 4 = 2, J = I + R = 4
    reloaded = cdyn.load(write_spec(tmp_path, SPEC, "b.yaml"), overrides={"R": 2})
    for k in names:
        assert moved[k] == pytest.approx(float(reloaded.parameter_values[k]), rel=1e-15)
    P = chain.matrix(["R", None], p)
    # dI/dR = m R / 2 = 0.5, dJ/dR = dI/dR + 1 = 1.5, the initial-value column is zero
    assert P[:, 0] == pytest.approx([0, 1, 0.5, 1.5, 0])
    assert not P[:, 1].any()


def test_a_set_value_is_a_constant(tmp_path):
    spec = cdyn.load(write_spec(tmp_path, SPEC), overrides={"I": 0.7})
    names = tuple(spec.parameters)
    chain = ParameterChain(spec, names)
    p = np.array([float(spec.parameter_values[k]) for k in names])
    P = chain.matrix(["R"], p)
    assert P[names.index("I"), 0] == 0 and P[names.index("J"), 0] == 1
