"""The rigid bodies of a stored spec as `cdyn animate` draws them (3-D).

A result file keeps its spec's text and the run's ``--set`` values; this reads the
`bodies` and `joints` sections of that text again (the same reader as the model's, so a
body's origin is exactly the model's) and gives each body's :class:`DrawnBody` and a
function that evaluates the origins on the run's samples. Only the sections the bodies
need are read (parameters, coordinates, families): the spec ran, so it is valid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from cdyn.engine.spec.bodies_section import read_bodies
from cdyn.engine.spec.body_drawing import DrawnBody, JointMark
from cdyn.engine.spec.families import expand_families
from cdyn.engine.spec.model_sections import read_coordinates, read_parameters
from cdyn.engine.spec.reader import VELOCITY_SUFFIX, SpecReader
from cdyn.engine.spec.yaml_source import parse_spec_text


@dataclass(frozen=True)
class BodyScene:
    """The bodies of one spec at the run's parameter values.

    Attributes
    ----------
    bodies : tuple of DrawnBody
        In the spec's order.
    joints : tuple of JointMark
    """

    bodies: tuple[DrawnBody, ...]
    joints: tuple[JointMark, ...]

    def origins(self, t: np.ndarray, q: np.ndarray, names: list[str]) -> np.ndarray:
        """Each body frame's origin at each sample.

        Parameters
        ----------
        t : ndarray, shape (N,)
        q : ndarray, shape (N, n)
            Columns named by ``names`` (the run's coordinates).

        Returns
        -------
        ndarray, shape (N, B, 3)
        """
        out = np.empty((len(t), len(self.bodies), 3))
        columns = {name: q[:, k] for k, name in enumerate(names)}
        for b, body in enumerate(self.bodies):
            for k in range(3):
                expr = body.origin[k]
                used = sorted(expr.free_symbols, key=lambda s: s.name)
                if not used:
                    out[:, b, k] = float(expr)
                    continue
                # Evaluated by sympy's lambdify (numpy), as the Python backend does its
                # model: a given position may be any expression of coordinates and t.
                f = sp.lambdify(used, expr, modules="numpy")
                args = [t if s.name == "t" else columns[s.name] for s in used]
                out[:, b, k] = np.broadcast_to(f(*args), (len(t),))
        return out


def read_body_scene(text: str, source: str, overrides: dict | None = None
                    ) -> BodyScene | None:
    """The bodies of the spec text a result stores (None without a `bodies` section).

    Parameters
    ----------
    overrides : dict of str to str, optional
        The run's ``--set`` values.

    Raises
    ------
    SpecError
        A malformed `draw` key of a body (the field and its line), or any other problem
        of the sections read.
    """
    if not text:
        return None
    _, root = parse_spec_text(text, source)
    if root.kind != "map" or "bodies" not in root.items:
        return None
    reader = SpecReader(root, source)
    overrides = {k: str(v) for k, v in (overrides or {}).items()}
    expand_families(reader, overrides)
    t = sp.Symbol("t", real=True)
    coordinates = read_coordinates(reader) if reader.section("coordinates") is not None \
        else []
    parameters, values = read_parameters(reader, dict(overrides))
    names: dict[str, sp.Basic] = {"t": t, **parameters}
    for c in coordinates:
        names[c] = sp.Symbol(c, real=True)
        names[c + VELOCITY_SUFFIX] = sp.Symbol(c + VELOCITY_SUFFIX, real=True)
    section = read_bodies(reader, names, coordinates, values, t)
    reader.raise_problems()
    return BodyScene(tuple(section.drawn.values()), tuple(section.joint_marks))
