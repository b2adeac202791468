"""Rest orientations of rigid bodies counted once: a unit quaternion p and -p are one
orientation (the double cover of the rotations), so an equilibrium set and its image
under p -> -p of one or more bodies' quaternions are one set of the mechanism.

The equilibria search (:mod:`.equilibria`) works in the coordinates and finds both; this
keeps the first of each pair, in the search's order.
"""

from __future__ import annotations

import itertools

import sympy as sp

#: Most bodies whose 2^k sign patterns are compared (a spec with more keeps its sets).
MAX_BODIES = 10
#: Parameter value a continuum is sampled at when its range leaves it open (an arbitrary
#: value that is no special angle).
SAMPLE_VALUE = 0.3127


def merge_double_cover(spec, sets: list, on_set) -> tuple[list, str | None]:
    """``sets`` without those that are another's image under p -> -p.

    Parameters
    ----------
    spec : Spec
        Its ``bodies`` say which coordinates are quaternions.
    sets : list of EquilibriumSet
    on_set : callable
        ``on_set(s, point) -> bool``: whether a numeric point (coordinate symbol -> value)
        lies on the set ``s`` (:func:`.equilibria._on_set`).

    Returns
    -------
    sets : list of EquilibriumSet
    note : str or None
        How many were dropped, for the document's notes.
    """
    bodies = getattr(spec, "bodies", ())
    if not bodies or len(bodies) > MAX_BODIES or len(sets) < 2:
        return sets, None
    symbols = {s.name: s for s in spec.q}
    blocks = [[symbols[c] for c in b.quaternion] for b in bodies]
    kept: list = []
    dropped = 0
    for s in sets:
        point = _sample(s)
        twin = None if point is None else next(
            (j for j, k in enumerate(kept) if k.dimension == s.dimension and
             k.kind == s.kind and any(on_set(k, image) for image in _images(point, blocks))),
            None)
        if twin is None:
            kept.append(s)
            continue
        dropped += 1
        # keep the representative with p0 >= 0 (the identity, not its negative)
        if _canonical(point, blocks) and not _canonical(_sample(kept[twin]) or {}, blocks):
            kept[twin] = s
    if not dropped:
        return sets, None
    return kept, (f"{dropped} equilibrium set(s) left out: the image of another under "
                  "p -> -p of a body's quaternion (the same orientation)")


def _sample(s) -> dict | None:
    """A numeric point of the set (coordinate symbol -> float), or None."""
    values = {}
    for p in s.parameters:
        low, high = s.ranges.get(p, (None, None))
        values[p] = (SAMPLE_VALUE if low is None and high is None else
                     (low + high) / 2 if low is not None and high is not None else
                     (low + SAMPLE_VALUE if low is not None else high - SAMPLE_VALUE))
    try:
        return {k: float(sp.sympify(v).xreplace(values))
                for k, v in s.parametrization.items()}
    except (TypeError, ValueError):
        return None


def _canonical(point: dict, blocks: list) -> bool:
    """Whether every body's quaternion in ``point`` has its first component that is not
    zero (to 1e-12) positive."""
    for block in blocks:
        first = next((point[c] for c in block if c in point and abs(point[c]) > 1e-12), 0.0)
        if first < 0:
            return False
    return True


def _images(point: dict, blocks: list) -> list[dict]:
    """The point with the quaternions of each nonempty subset of the bodies negated."""
    out = []
    for signs in itertools.product((1, -1), repeat=len(blocks)):
        if all(x == 1 for x in signs):
            continue
        image = dict(point)
        for sign, block in zip(signs, blocks, strict=True):
            for c in block:
                if c in image:
                    image[c] = sign * image[c]
        out.append(image)
    return out
