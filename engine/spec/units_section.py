"""The optional ``units`` section: the units of time, of coordinates and of parameters.

.. code-block:: yaml

    units: {t: s, x: m, y: m, g: m/s^2, m: kg}

Keys are ``t``, coordinate names and parameter names; a velocity's unit follows from its
coordinate's and t's (``x_dot`` is ``m/s`` above), so it is not a key. Values are plain
text, never parsed or converted: cdyn computes in the spec's own numbers and only carries
the units into the result file (``units`` attributes) and into axis labels.
"""

from __future__ import annotations

from cdyn.engine.spec.reader import SpecReader, clip, unknown_key_message

SECTION = "units"
#: The key naming the unit of time.
TIME = "t"
#: Longest unit text: it goes into axis labels and file attributes (``kg*m^2/s^2`` is 11).
MAX_UNIT_LENGTH = 40
#: Characters a unit may not hold: ``$`` starts matplotlib's math text in a label, the
#: brackets are the file's notation for an unnamed unit (``[q]``, ``[t]``).
FORBIDDEN = "$[]"


def read_units(reader: SpecReader, coordinates, parameters,
               velocity_suffix: str = "_dot") -> dict[str, str]:
    """`units`: a unit text for ``t``, coordinates and parameters.

    Parameters
    ----------
    reader : SpecReader
        Problems are recorded there (field ``units.NAME`` with its line).
    coordinates : sequence of str
        The spec's coordinate names.
    parameters : iterable of str
        The spec's parameter names.
    velocity_suffix : str
        The suffix of velocity names (a velocity key is refused with the reason).

    Returns
    -------
    dict of str to str
        Key to unit, ``t`` first, then in the order written; empty when the section is
        absent or has problems.
    """
    node = reader.section(SECTION)
    if node is None:
        return {}
    before = len(reader.problems)
    allowed = (TIME, *coordinates, *parameters)
    if not reader.expect_map(node, SECTION, None):
        return {}
    units: dict[str, str] = {}
    for key, value in node.items.items():
        field_name = f"{SECTION}.{key}"
        if key not in allowed:
            base = str(key)[:-len(velocity_suffix)] if str(key).endswith(velocity_suffix) \
                else None
            if base in coordinates:
                reader.fail(field_name, f"a velocity's unit follows from '{base}' and 't' "
                            f"(give units.{base} and units.t)", value)
            else:
                reader.fail(field_name, unknown_key_message(key, allowed) + " (keys are t, "
                            "coordinate names and parameter names)", value)
            continue
        unit = _unit(reader, value, field_name)
        if unit is not None:
            units[key] = unit
    if len(reader.problems) > before:
        return {}
    return dict(sorted(units.items(), key=lambda kv: kv[0] != TIME))


def _unit(reader: SpecReader, node, field_name: str) -> str | None:
    """One unit's text, refused when empty, too long, not printable or with ``$[]``."""
    if node.kind == "scalar" and node.tag == "bool":
        reader.fail(field_name, f"must be a unit text such as 'm' or 'm/s^2', got "
                    f"{node.describe()} (quote it)", node)
        return None
    text = reader.string(node, field_name)
    if text is None:
        return None
    text = text.strip()
    if not text:
        reader.fail(field_name, "must not be empty", node)
    elif len(text) > MAX_UNIT_LENGTH:
        reader.fail(field_name, f"at most {MAX_UNIT_LENGTH} characters, got {len(text)}",
                    node)
    elif not text.isprintable() or any(c in FORBIDDEN for c in text):
        reader.fail(field_name, f"must be plain printable text without "
                    f"{', '.join(FORBIDDEN)}, got '{clip(text)}'", node)
    else:
        return text
    return None
