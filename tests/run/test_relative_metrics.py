"""Relative metrics are relative to the motion's own size of the quantity.

The tutorial's first run (a pendulum released at 90 degrees, E(0) = 0) printed
``max_rel_energy_balance 1.000e+00`` for a balance of 8e-9: it divided by max |E| + max |W|,
both ~1e-9 when the energy is conserved at zero. ``max_rel_drift_*`` divided by
max(|I(0)|, 1): the same trap for an invariant that starts at zero, and a figure that
changed with the units. Each expectation below is computed here from the samples, with the
formulas of docs/results-format.md written out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import cdyn
from tests.cases import PENDULUM

#: The unit pendulum with its angular momentum about the pivot as a declared invariant
#: (zero at the release from rest; gravity's torque changes it, so its "drift" is large and
#: physical: a clean check of the scale).
PENDULUM_LZ = PENDULUM.replace("potential: g*y",
                               "potential: g*y\ninvariants: {Lz: x*y_dot - y*x_dot}")
#: The same pendulum in millimetres: every length x 1000, g in mm/s^2.
PENDULUM_LZ_MM = (PENDULUM_LZ.replace("g: 9.81", "g: 9810")
                  .replace("x**2 + y**2 - 1", "x**2 + y**2 - 1000000")
                  .replace("{x: 1, y: 0}", "{x: 1000, y: 0}")
                  .replace("rtol: 1e-11, atol: 1e-12", "rtol: 1e-11, atol: 1e-9"))


def _run(text, tmp_path, name, backend="python"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return cdyn.run(path, backend=backend)


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_energy_balance_of_a_release_at_zero_energy_is_small(tmp_path, backend):
    r = _run(PENDULUM, tmp_path, "p", backend)
    E, W, B = r.balance["energy"], r.balance["work"], r.balance["energy_balance"]
    assert abs(E[0]) < 1e-12  # the trap: E(0) = 0 and E stays ~0
    kinetic = 0.5 * np.sum(r.q_dot ** 2, axis=1)  # M = I
    potential = E - kinetic
    scale_all = kinetic.max() + np.abs(potential - potential[0]).max() + np.abs(W).max()
    # g * (height range 1) + the largest kinetic energy g: about 2 g
    assert scale_all == pytest.approx(2 * 9.81, rel=1e-3)
    rel = r.metrics["max_rel_energy_balance"]
    assert rel < 1e-8
    # T and V are taken at ~64 samples: the scale can only be smaller than over all
    # samples, so the figure is at least the exact ratio (to rounding: T is computed
    # another way here) and not much more
    exact = np.abs(B).max() / scale_all
    assert exact * (1 - 1e-9) <= rel <= 1.5 * exact


def test_drift_of_an_invariant_that_starts_at_zero_is_relative_to_its_gradient_scale(
        tmp_path):
    r = _run(PENDULUM_LZ, tmp_path, "lz")
    x, y = r.q[:, 0], r.q[:, 1]
    xd, yd = r.q_dot[:, 0], r.q_dot[:, 1]
    Lz = x * yd - y * xd
    assert Lz[0] == 0.0
    # sum_j max|dLz/dy_j| * range(y_j): dLz/dx = y_dot, dLz/dy = -x_dot, dLz/dx_dot = -y,
    # dLz/dy_dot = x
    span = np.ptp(np.column_stack([x, y, xd, yd]), axis=0)
    grads = np.abs(np.column_stack([yd, xd, y, x]))
    scale_all = float(np.sum(grads.max(axis=0) * span))
    exact = np.abs(Lz - Lz[0]).max() / scale_all
    rel = r.metrics["max_rel_drift_Lz"]
    assert exact <= rel * (1 + 1e-5) and rel <= 1.5 * exact


def test_relative_drift_does_not_depend_on_the_units(tmp_path):
    """The same motion in metres and in millimetres: L_z scales by 10^6 and so does its
    scale; max(|I(0)|, 1) did not, and the old figure moved by 10^6."""
    metres = _run(PENDULUM_LZ, tmp_path, "m").metrics
    millimetres = _run(PENDULUM_LZ_MM, tmp_path, "mm").metrics
    assert millimetres["max_rel_drift_Lz"] == pytest.approx(metres["max_rel_drift_Lz"],
                                                            rel=1e-4)
    assert millimetres["max_rel_energy_balance"] < 1e-8
