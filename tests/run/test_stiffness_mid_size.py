"""The stiffness audit of a mid-size system never forms its Jacobian.

Between STIFFNESS_DENSE_MAX and 2000 first-order states the audit used to build the
dense finite-difference Jacobian (2n + 1 evaluations, (2n)^2 entries) and ask ARPACK for
its spectral radius: 0.3 to 1.4 s of CPU at the chain of 300 links (most of its warm
run), 1.4 to 2 s at 500, growing like n^2. This guards, by counting (no timing), that
above STIFFNESS_DENSE_MAX the audit only takes Jacobian-vector products (a bounded
number of evaluations per sample, whatever n), and that its indicator is the dense
eigenvalues' (computed here from the compiled backend's finite-difference Jacobian at the
same states) to 2 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.compiled.toolchain import compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

CHAIN = Path(__file__).resolve().parents[2] / "specs" / "families" / "chain.yaml"
N_LINKS = 150  # 2n = 600 first-order states: above STIFFNESS_DENSE_MAX
#: Evaluations ARPACK may take per sample (it took about 60 at 2n = 600 to 6000).
MAX_PRODUCTS_PER_SAMPLE = 400


def test_mid_size_audit_uses_products_only_and_matches_the_dense_radius(monkeypatch):
    import cdyn
    from cdyn.engine.integrate import audits
    from cdyn.engine.run import simulate

    seen = {}

    def spy(formulation, method, traj, rhs=None, fd_jacobian_of_rhs=None):
        seen.update(formulation=formulation, method=method, traj=traj, rhs=rhs,
                    fd=fd_jacobian_of_rhs)
        return audits.stiffness_check(formulation, method, traj, rhs=rhs,
                                      fd_jacobian_of_rhs=fd_jacobian_of_rhs)

    monkeypatch.setattr(simulate, "stiffness_check", spy)
    result = cdyn.run(CHAIN, overrides={"N": N_LINKS}, t_end=1, backend="compiled")
    assert result.status == "ok"
    formulation, traj = seen["formulation"], seen["traj"]
    ny = 2 * len(traj.q[0])
    assert audits.STIFFNESS_DENSE_MAX < ny <= 2000

    calls = []

    def counted_rhs(t, y):
        calls.append(t)
        return seen["rhs"](t, y)

    def no_jacobian(t, y):
        raise AssertionError("the mid-size audit formed the Jacobian")

    indicator, _, _ = audits.stiffness_check(formulation, seen["method"], traj,
                                             rhs=counted_rhs, fd_jacobian_of_rhs=no_jacobian)
    samples = 3  # STIFFNESS_FEW_SAMPLES_ABOVE < ny: 3 samples instead of 12
    assert 0 < len(calls) <= samples * MAX_PRODUCTS_PER_SAMPLE
    assert indicator == result.solver["stiffness_indicator"]

    # the reference: dense eigenvalues of the finite-difference Jacobian, same samples
    boundary = audits.STABILITY_BOUNDARY[seen["method"]]
    times = np.asarray(traj.t)
    picks = np.linspace(len(traj.steps) // 10, len(traj.steps) - 1, samples).astype(int)
    ratios = []
    for k in picks:
        t_k, h_k = traj.steps[k]
        i = int(np.clip(np.searchsorted(times, t_k), 0, len(times) - 1))
        y = formulation.initial(times[i], traj.q[i], traj.q_dot[i])
        J = seen["fd"](times[i], y)
        ratios.append(h_k * np.abs(np.linalg.eigvals(J)).max() / boundary)
    want = float(np.median(ratios))
    assert abs(indicator - want) <= 0.02 * want
