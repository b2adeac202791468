"""Regression tests for features that meet in one spec or one command: each case was a
crash, an internal error or a silently wrong number before it was guarded.

- forward sensitivities by a parameter that an indexed initial entry (``"x[i]": 2*a``) or
  a rigid body's initial orientation uses: S(0) silently missed that dependence (S = 0);
  now refused, naming the entry;
- unilateral rows with ``simulate.atol`` given per coordinate: the per-state vector was
  added to the per-row gap tolerance (a broadcast error mid-run, an IndexError);
- a warm (cached) spec run with ``--sensitivities q0.X``: the warm spec has no symbolic
  initial data (an AttributeError);
- ``cdyn sweep --store`` over a size parameter N: tasks of different widths cannot share
  the store's variables (a broadcast error after every task had run); refused up front;
- ``cdyn continue`` on a spec with unilateral rows: the branches of the bilateral rows
  alone were reported as if they were the system's (0 branches for a resting ball).
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from tests.helpers import cli_code_out, cli_ok, write_spec

G = 9.81


def test_sensitivity_by_a_parameter_of_an_indexed_initial_entry_is_refused(tmp_path):
    spec = write_spec(tmp_path, """\
        cdyn: 1
        name: osc_a
        indices: {i: 1..1}
        coordinates: ["x[i]"]
        parameters: {k: 4, a: 1}
        forces: {"x[i]": "-k*x[i]"}
        initial: {q: {"x[i]": "2*a"}, q_dot: {"x[i]": 0}}
        simulate: {t_end: 1, sensitivities: [a]}
        """)
    code, out = cli_code_out("run", spec, "-o", tmp_path / "out.h5")
    assert code == 2, out
    assert "simulate.sensitivities" in out and "initial.q.x[i]" in out and "line 7" in out
    assert not (tmp_path / "out.h5").exists()


def test_sensitivity_by_a_parameter_of_a_body_orientation_is_refused(tmp_path):
    out_file = tmp_path / "top.h5"
    code, out = cli_code_out("run", "specs/bodies/heavy_top.yaml", "--sensitivities", "th0",
                             "--t-end", "0.1", "-o", out_file)
    assert code == 2, out
    assert "th0" in out and "bodies.top.initial" in out
    assert not out_file.exists()


def test_bouncing_ball_with_an_atol_per_coordinate(tmp_path):
    """The ball's first impact at sqrt(2h/g) with atol given per coordinate (the gap
    tolerance takes the smallest entry)."""
    spec = write_spec(tmp_path, """\
        cdyn: 1
        name: ball
        parameters: {g: 9.81, h: 1, e: 0.5}
        coordinates: [y]
        potential: g*y
        constraints:
          unilateral:
            - {gap: y, restitution: e, name: floor}
        initial: {q: {y: h}, q_dot: {y: 0}}
        simulate: {t_end: 1, rtol: 1e-10, atol: {default: 1e-12, y: 1e-11}}
        output: {samples: 11}
        """)
    out = tmp_path / "ball.h5"
    cli_ok("run", spec, "-o", out)
    with h5py.File(out, "r") as f:
        kinds = [k.decode() if isinstance(k, bytes) else str(k) for k in f["events/kind"][()]]
        times = f["events/t"][()]
    first = float(times[kinds.index("impact")])
    assert abs(first - np.sqrt(2 * 1.0 / G)) < 1e-8


def test_warm_spec_with_sensitivities_of_an_initial_value(tmp_path):
    """x'' = -k x from x(0) = x0: dx/dx0 = cos(sqrt(k) t), also when the spec is cached."""
    spec = write_spec(tmp_path, """\
        cdyn: 1
        name: osc
        coordinates: [x]
        parameters: {k: 4}
        forces: ["-k*x"]
        initial: {q: {x: 1}, q_dot: {x: 0}}
        simulate: {t_end: 1, rtol: 1e-10, atol: 1e-12}
        output: {samples: 3}
        """)
    for _ in range(2):  # the second run is warm (the first remembers the spec)
        cli_ok("run", spec, "--backend", "compiled", "-o", tmp_path / "plain.h5")
    out = tmp_path / "sens.h5"
    cli_ok("run", spec, "--sensitivities", "q0.x", "-o", out)
    with h5py.File(out, "r") as f:
        t, S = f["t"][()], f["sensitivities"][()][:, 0, 0]
    assert np.allclose(S, np.cos(2.0 * t), atol=1e-7)


def test_store_sweep_over_a_size_parameter_is_refused(tmp_path):
    code, out = cli_code_out("sweep", "specs/families/chain.yaml", "--grid", "N=2,3",
                             "--store", "-o", tmp_path / "sweep")
    assert code == 2, out
    assert "--store" in out and "N" in out
    assert not (tmp_path / "sweep" / "trajectories.h5").exists()


def test_continue_refuses_unilateral_rows(tmp_path):
    code, out = cli_code_out("continue", "specs/contact/bouncing_ball.yaml", "--param",
                             "g=5:10")
    assert code == 2, out
    assert "unilateral" in out


OSCILLATORS = """\
    cdyn: 1
    name: oscillators
    indices: {i: 1..N}
    coordinates: ["x[i]"]
    parameters: {N: 3, k: 4}
    forces: {"x[i]": "-k*x[i]"}
    initial: {q: {"x[i]": 1}, q_dot: {"x[i]": 0}}
    simulate: {t_end: 1, rtol: 1e-10, atol: 1e-12, sensitivities: [k]}
    output: {samples: 5}
    """


def _oscillator_sensitivities(t, k):
    """dx/dk and dx_dot/dk of x'' = -k x from x(0) = 1 at rest: x = cos(w t), w = sqrt(k),
    so dx/dk = -t sin(w t) / (2 w) and dx_dot/dk = -(sin(w t)/w + t cos(w t)) / 2."""
    w = np.sqrt(k)
    return -t * np.sin(w * t) / (2 * w), -(np.sin(w * t) / w + t * np.cos(w * t)) / 2


@pytest.mark.parametrize("N, backend", [(3, "python"), (21, "compiled")])
def test_sensitivities_of_a_templated_family(tmp_path, N, backend):
    """N uncoupled oscillators x_i'' = -k x_i, each with the closed-form sensitivities
    (N = 21 is read lazily, N = 3 on the template path)."""
    spec = write_spec(tmp_path, OSCILLATORS)
    out = tmp_path / "out.h5"
    cli_ok("run", spec, "--set", f"N={N}", "--backend", backend, "-o", out)
    with h5py.File(out, "r") as f:
        t, S = f["t"][()], f["sensitivities"][()][:, 0, :]
        assert f["solver"].attrs["backend"] == backend
    dx, dv = _oscillator_sensitivities(t, 4.0)
    assert S.shape == (5, 2 * N)
    assert np.allclose(S[:, :N], dx[:, None], atol=1e-8)
    assert np.allclose(S[:, N:], dv[:, None], atol=1e-8)


def test_sweep_of_a_templated_family_with_sensitivities(tmp_path):
    """The sweep's workers derive their models themselves (batch.reuse): each task's
    sensitivities at its own k."""
    spec = write_spec(tmp_path, OSCILLATORS)
    folder = tmp_path / "sweep"
    cli_ok("sweep", spec, "--grid", "k=4,9", "-o", folder, "--workers", "1", "-q")
    files = sorted(folder.glob("task-*.h5"))
    assert len(files) == 2
    for path, k in zip(files, (4.0, 9.0), strict=True):
        with h5py.File(path, "r") as f:
            t, S = f["t"][()], f["sensitivities"][()][:, 0, :]
        dx, dv = _oscillator_sensitivities(t, k)
        assert np.allclose(S[:, :3], dx[:, None], atol=1e-8)
        assert np.allclose(S[:, 3:], dv[:, None], atol=1e-8)


def test_banded_newton_solve_refuses_a_state_with_sensitivities():
    """spring_chain's family library has a band (acc_band1 > 0); the same descriptor with
    the sensitivities of one target attached (its expanded model's sensitivity library,
    the same sizes) has ny = 2n + 2n: the banded path must not apply there (the test
    entry returns 1 for "no usable band", 0 after computing a banded Jacobian)."""
    import ctypes

    from cdyn.engine.compiled.build import build_family, build_sensitivities
    from cdyn.engine.compiled.library import FORMULATIONS
    from cdyn.engine.compiled.structs import RunState
    from cdyn.engine.model.family_template import templated_family
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.family_model import FamilyModel
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.spec.document import load_spec
    from tests.helpers import SPECS

    N = 6
    spec = load_spec(SPECS / "families" / "spring_chain.yaml", overrides={"N": str(N)})
    template, why = templated_family(spec)
    assert template is not None, why
    family = FamilyModel(spec, template)
    library = build_family(family)
    expanded = LambdifiedModel(ConstrainedSystem(spec))
    sens = build_sensitivities(expanded)
    lib = library.lib
    P = np.ascontiguousarray(np.ones((len(family.p), 1)))
    md = lib.cdyn_sens_attach(library.md, sens.sens_model, 1, P.ctypes.data, 1.0)
    assert md
    n = 2 * N
    p = np.ascontiguousarray(family.p, dtype=float)
    i = np.arange(1, N + 1)
    q = np.column_stack([i * 0.9, -i * 0.5]).ravel()
    previous = lib.cdyn_radau_set_band_min(1)  # the band wherever it applies
    try:
        def band_status(descriptor, ny):
            y = np.zeros(ny)
            y[:n] = q
            J, err = np.zeros((ny, ny)), np.zeros(ny)
            state = RunState(formulation=FORMULATIONS["standard"])
            return lib.cdyn_band_jacobian_test(descriptor, ctypes.byref(state), p.ctypes.data,
                                               0.0, y.ctypes.data, J.ctypes.data,
                                               err.ctypes.data)

        assert band_status(library.md, 2 * n) == 0  # the plain descriptor: banded
        assert band_status(ctypes.c_void_p(md), 2 * n + 2 * n) == 1  # with S: dense
    finally:
        lib.cdyn_radau_set_band_min(previous)
        lib.cdyn_sens_detach(md)
