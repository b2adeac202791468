"""`simulate.atol` per coordinate: ``{default: A, x: a_x, ...}``.

A small fast body beside a large slow one is the case it is for: under one atol the fast
body's error is controlled by atol alone (atol >> rtol |x|), so it may be as large as the
body itself; its own atol makes the step-size control resolve it. Both oscillators are in
closed form: x = X0 cos(wx t), y = cos(wy t).
"""

from __future__ import annotations

import numpy as np
import pytest

from cdyn.engine.api.running import run
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.errors import SpecError
from cdyn.engine.spec.document import load_spec_text

X0, WX, WY = 1e-6, 20.0, 1.0
SPEC = f"""
cdyn: 1
name: small_fast_beside_large_slow
coordinates: [x, y]
parameters: {{kx: {WX ** 2:g}, ky: {WY ** 2:g}}}
forces: ["-kx*x", "-ky*y"]
initial: {{q: {{x: {X0:g}, y: 1}}, q_dot: {{x: 0, y: 0}}}}
simulate: {{t_end: 10, method: DOP853, rtol: 1e-6, atol: ATOL}}
output: {{samples: 101}}
"""
BACKENDS = ["python"] + (["compiled"] if compiler() is not None else [])


def errors(result) -> tuple[float, float]:
    t = np.asarray(result.t)
    return (float(np.max(np.abs(result.q[:, 0] - X0 * np.cos(WX * t)))),
            float(np.max(np.abs(result.q[:, 1] - np.cos(WY * t)))))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", ["DOP853", "Radau"])
def test_per_coordinate_atol_is_honoured(tmp_path, backend, method):
    results = {}
    for name, atol in (("scalar", "1e-6"), ("per coordinate", "{default: 1e-6, x: 1e-13}")):
        spec = tmp_path / f"{name.replace(' ', '_')}.yaml"
        spec.write_text(SPEC.replace("ATOL", atol))
        results[name] = run(spec, backend=backend, method=method)
        assert results[name].status == "ok"
    x_scalar, _ = errors(results["scalar"])
    x_own, y_own = errors(results["per coordinate"])
    # one atol of 1e-6 lets x (amplitude 1e-6) be wrong by a tenth of itself or more
    assert x_scalar > 1e-7
    # its own atol of 1e-13: x to ~1e-4 of its amplitude; y (atol 1e-6, rtol 1e-6) as asked
    assert x_own < 1e-3 * X0
    assert y_own < 1e-4
    solver = results["per coordinate"].solver
    assert solver["atol_coordinates"] == {"x": 1e-13} and solver["atol"] == 1e-6
    assert results["scalar"].solver["atol_coordinates"] == {}


def test_a_family_names_its_members_by_template():
    text = (SPEC.replace("coordinates: [x, y]", 'indices: {i: 1..2}\ncoordinates: ["x[i]"]')
            .replace('forces: ["-kx*x", "-ky*y"]', 'forces: {"x[i]": "-kx*x[i]"}')
            .replace("{x: 1e-06, y: 1}", '{"x[i]": 1}').replace("{x: 0, y: 0}", '{"x[i]": 0}')
            .replace("ATOL", '{default: 1e-6, "x[i]": 1e-13}'))
    spec = load_spec_text(text)
    assert spec.simulate.atol_coordinates == (("x1", 1e-13), ("x2", 1e-13))
    assert spec.simulate.atol == 1e-6


@pytest.mark.parametrize("atol, message", [
    ("{default: 1e-6, z: 1e-9}", "simulate.atol.z: 'z' is not a coordinate"),
    ("{x: -1e-9}", "simulate.atol.x: must be positive"),
    ("{x: fast}", "simulate.atol.x: must be a number"),
])
def test_bad_entries_name_the_field_and_line(atol, message):
    with pytest.raises(SpecError, match=message) as info:
        load_spec_text(SPEC.replace("ATOL", atol), source="s.yaml")
    assert "s.yaml:8:" in str(info.value)
