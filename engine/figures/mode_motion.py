"""The motion of one mode of a ``cdyn modes`` file, as a run that ``cdyn animate`` plays.

Mode K of equilibrium E with eigenvalue λ and eigenvector q part w = shape + i shape_imag
(:mod:`cdyn.engine.analysis.modes`) moves as the linearised motion

    q(t) = q* + a Re(w e^{λ t}),   q_dot(t) = a Re(λ w e^{λ t}),

over :data:`PERIODS` periods 2π/|Im λ| of an oscillatory mode (its decay or growth
included), or over ``1/|λ|`` times :data:`REAL_SPAN` for a real root. The amplitude a is
:data:`AMPLITUDE` times (1 + max |q*|), in the coordinates' units: a picture of the mode's
shape and timing; the linearised motion leaves nonlinear constraints to second order in a.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.figures._common import Run, _attr_text
from cdyn.engine.io.hdf5 import open_result, root_format

#: Periods of an oscillatory mode shown.
PERIODS = 3.0
#: A real root's motion is shown over this many time constants 1/|λ|.
REAL_SPAN = 2.0
#: Displacement amplitude, relative to 1 + the largest coordinate of the equilibrium.
AMPLITUDE = 0.1
#: Samples of the motion (the animation interpolates between them).
SAMPLES = 600


def is_modes_file(path: Path) -> bool:
    """Whether ``path`` is a ``cdyn modes`` HDF5 file."""
    return root_format(Path(path)) == "cdyn.modes"


def mode_run(path: Path, mode: int, equilibrium: int = 0, command: str = "animate") -> Run:
    """Mode ``mode`` of equilibrium ``equilibrium`` of a modes file as a :class:`Run`.

    Raises
    ------
    UsageError
        Not a complete modes file, or no such equilibrium or mode (the message says how
        many there are).
    """
    path = Path(path)
    with open_result(path, "cdyn.modes", command) as f:
        names = [_attr_text(n) for n in f["coordinates"][()]]
        count = len(f["equilibria"]) if "equilibria" in f else 0
        if not 0 <= equilibrium < count:
            raise UsageError(f"{command}: --equilibrium {equilibrium}: {path} has "
                             f"{count} equilibrium point(s) (0 to {count - 1})")
        g = f[f"equilibria/{equilibrium}"]
        modes = g["frequency"].shape[0]
        if not 0 <= mode < modes:
            raise UsageError(f"{command}: --mode {mode}: equilibrium {equilibrium} of {path} "
                             f"has {modes} mode(s) (0 to {modes - 1})" if modes else
                             f"{command}: --mode {mode}: equilibrium {equilibrium} of {path} "
                             "has no mode (every root is zero)")
        q_star = g["q"][()]
        lam = complex(*g["eigenvalue"][mode])
        w = g["shape"][mode] + 1j * g["shape_imag"][mode]
        parameters = json.loads(_attr_text(f.attrs.get("parameters", "{}")))
        spec_name = _attr_text(f.attrs.get("spec_name", ""))
        spec_source = _attr_text(f.attrs.get("spec_source", ""))
    span = PERIODS * 2 * np.pi / abs(lam.imag) if lam.imag else REAL_SPAN / abs(lam)
    t = np.linspace(0.0, span, SAMPLES)
    a = AMPLITUDE * (1.0 + float(np.max(np.abs(q_star), initial=0.0)))
    motion = np.exp(lam * t)[:, None] * w[None, :]
    q = q_star[None, :] + a * motion.real
    q_dot = a * (lam * motion).real
    return Run(path=path, spec_name=spec_name, spec_source=spec_source, status="ok",
               message=f"mode {mode} of equilibrium {equilibrium} (linearised, amplitude "
                       f"{a:.3g})", parameters=parameters, t=t, q=q, q_dot=q_dot,
               names=names, holonomic=None, nonholonomic=None)
