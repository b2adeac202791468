"""The floats of a spec's value mapping (``parameter_values``, ``initial.q``), all at once.

A large family read lazily (:mod:`.family_lazy_values`) makes the floats of its values in
bulk (``floats(keys)``: sympy's float of each exact value, bit for bit, most without
making the sympy value); any other mapping gives ``float()`` of each. Standard library
only: the run layer calls it, and a warm run imports no sympy.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping


def float_values(values: Mapping, keys: Iterable[str] | None = None) -> dict[str, float]:
    """``{key: float(values[key])}`` over ``keys`` (default: all of ``values``, in order).

    Parameters
    ----------
    values : mapping of str to a number (a sympy value, a float)
    keys : iterable of str, optional
        Keys of ``values``.
    """
    keys = list(values) if keys is None else list(keys)
    bulk = getattr(values, "floats", None)
    if bulk is not None:
        return dict(zip(keys, bulk(keys), strict=True))
    return {k: float(values[k]) for k in keys}
