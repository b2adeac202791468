"""The ``units`` attributes of a run file when the spec names units (its `units` section).

Without units a quantity's ``units`` attribute names it in dimension brackets (``[q]``,
``[q]/[t]``, ...; the run layer's result writer,
``cdyn.engine.run.result_file.DESCRIPTIONS``). A spec's `units`
replaces ``[t]`` by the unit of time and ``[q]`` by the coordinates' unit when every
coordinate has the same one (a dataset holding several coordinates has one ``units``
attribute); each coordinate's own unit is in the label variable ``coordinate_units``.
Nothing is parsed or converted: unit texts are joined as written.

In the io layer (standard library only) so that the run's writer, the Python API, the
sweep plan and the plots, which read result files and never the run layer, share one
spelling. Imported by a warm run: no sympy, no YAML here.
"""

from __future__ import annotations

import re

#: The brackets replaced: time and (shared) coordinate unit.
TIME_BRACKET, COORDINATE_BRACKET = "[t]", "[q]"
#: A unit joined into a product or ratio without parentheses: one symbol (``m``, ``kg``,
#: ``rad``), no operator or space that would bind differently after the join.
_ATOM = re.compile(r"[^\s*/^()·.-]+")


def atom(unit: str) -> str:
    """``unit`` as an operand: parenthesized unless it is a single symbol."""
    return unit if _ATOM.fullmatch(unit) else f"({unit})"


def ratio(numerator: str, denominator: str, power: int = 1) -> str:
    """``numerator/denominator^power`` of two unit texts (``m``, ``s`` -> ``m/s``).

    Parameters
    ----------
    numerator, denominator : str
        Unit texts as the spec writes them.
    power : int
        The denominator's exponent (2 for an acceleration).
    """
    den = atom(denominator) + (f"^{power}" if power != 1 else "")
    return f"{atom(numerator)}/{den}"


def shared_unit(units: dict[str, str], names) -> str | None:
    """The coordinates' common unit, or None when one has none or two differ."""
    found = {units.get(name) for name in names}
    if len(found) != 1 or None in found:
        return None
    return found.pop()


def with_units(bracketed: str | None, units: dict[str, str], names) -> str | None:
    """A bracket-notation ``units`` attribute with the spec's units put in.

    Parameters
    ----------
    bracketed : str or None
        The attribute without units (``[q]/[t]``); None stays None.
    units : dict of str to str
        The spec's `units` (``t``, coordinate and parameter names to unit texts).
    names : sequence of str, shape (n,)
        The coordinate names.

    Returns
    -------
    str or None
        ``m/s`` for ``[q]/[t]`` with units ``{t: s, x: m, y: m}``; brackets stay for what
        the spec does not name.
    """
    if bracketed is None or not units:
        return bracketed
    parts = {TIME_BRACKET: units.get("t"), COORDINATE_BRACKET: shared_unit(units, names)}
    whole = parts.get(bracketed)
    if whole is not None:  # the unit alone: as written, no parentheses
        return whole

    def put(match: re.Match) -> str:
        unit = parts[match.group(0)]
        return match.group(0) if unit is None else atom(unit)

    return re.sub(r"\[t\]|\[q\]", put, bracketed)


def coordinate_units(units: dict[str, str], names) -> list[str] | None:
    """Each coordinate's unit ("" for one the spec does not name), or None when the spec
    names no coordinate's unit (then the file has no ``coordinate_units``)."""
    if not any(name in units for name in names):
        return None
    return [units.get(name, "") for name in names]


def parameter_units(units: dict[str, str], parameter_names) -> dict[str, str]:
    """The parameters' units the spec names, by parameter name."""
    return {name: units[name] for name in parameter_names if name in units}
