"""The `events` section: zero crossings of an expression that are recorded or stop a run.

::

    events:
      - {name: apex, when: y_dot, direction: falling, action: record}
      - {name: landed, when: "y - 0.2", direction: falling, action: stop}

``when`` is an expression of q, q_dot, t and the parameters, read by the spec's own
expression parser (:meth:`~cdyn.engine.spec.reader.SpecReader.expression`); ``direction``
defaults to ``both``, ``action`` to ``record``, ``name`` to ``events[K]``. Refused (with
the field and line): an unknown key, direction or action, a repeated name, a ``when``
that is constant (it depends on none of q, q_dot, t: it never crosses zero). The
vocabulary is :mod:`cdyn.engine.spec.event_kinds`.
"""

from __future__ import annotations

import re

import sympy as sp

from cdyn.engine.spec.event_kinds import (
    ACTIONS,
    BOTH,
    DIRECTIONS,
    EVENT_KEYS,
    RECORD,
    EventSpec,
)
from cdyn.engine.spec.reader import SpecReader, clip, unknown_key_message

#: An event's name: a word (it names the event in results and messages).
_EVENT_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_.-]*")
#: Longest event name.
MAX_EVENT_NAME_LENGTH = 64


def read_events(reader: SpecReader, names: dict[str, sp.Basic], q: tuple[sp.Symbol, ...],
                q_dot: tuple[sp.Symbol, ...], t: sp.Symbol) -> tuple[EventSpec, ...]:
    """`events`: a list of {name, when, direction, action} (see the module).

    Parameters
    ----------
    names : dict of str to sympy.Basic
        Every name an expression may use (coordinates, velocities, parameters, t,
        definitions).
    q, q_dot : tuple of sympy.Symbol, length n
    t : sympy.Symbol

    Returns
    -------
    tuple of EventSpec
        The entries that could be read (problems are recorded in ``reader``).
    """
    node = reader.section("events")
    if node is None:
        return ()
    if node.kind != "seq":
        reader.fail("events", "must be a list of events ({name, when, direction, action}), "
                    f"got {node.describe()}", node)
        return ()
    state = set(q) | set(q_dot) | {t}
    events: list[EventSpec] = []
    first_of: dict[str, str] = {}
    for k, child in enumerate(node.items):
        path = f"events[{k}]"
        reader.lines[path] = child.line
        if not reader.expect_map(child, path, EVENT_KEYS):
            continue
        items = child.items
        name = _read_name(reader, items, path) if "name" in items else path
        if name is not None and name in first_of:
            reader.fail(f"{path}.name", f"duplicate event name '{name}' (also "
                        f"{first_of[name]})", items.get("name", child))
        elif name is not None:
            first_of[name] = path
        direction = _read_choice(reader, items, path, "direction", DIRECTIONS, BOTH)
        action = _read_choice(reader, items, path, "action", ACTIONS, RECORD)
        if "when" not in items:
            reader.fail(path, "missing key 'when' (the expression whose zero crossings are "
                        "the events)", child)
            continue
        when = reader.expression(items["when"], f"{path}.when", names)
        if when is None:
            continue
        if not (when.free_symbols & state):
            reader.fail(f"{path}.when", f"'{clip(items['when'].text)}' is constant (it "
                        "depends on none of the coordinates, velocities or t), so it never "
                        "crosses zero", items["when"])
            continue
        if None not in (name, direction, action):
            events.append(EventSpec(name, when, items["when"].text, direction, action,
                                    child.line))
    return tuple(events)


def _read_name(reader: SpecReader, items: dict, path: str) -> str | None:
    """``events[K].name``: a word of at most MAX_EVENT_NAME_LENGTH characters."""
    value = reader.string(items["name"], f"{path}.name")
    if value is None:
        return None
    if not _EVENT_NAME_RE.fullmatch(value) or len(value) > MAX_EVENT_NAME_LENGTH:
        reader.fail(f"{path}.name", f"'{clip(value)}' is not an event name (a word of "
                    f"letters, digits, _ . -, starting with a letter, at most "
                    f"{MAX_EVENT_NAME_LENGTH} characters)", items["name"])
        return None
    return value


def _read_choice(reader: SpecReader, items: dict, path: str, key: str,
                 choices: tuple[str, ...], default: str) -> str | None:
    """``events[K].<key>``: one of ``choices`` (``default`` when absent; None: refused)."""
    if key not in items:
        return default
    value = reader.string(items[key], f"{path}.{key}")
    if value is not None and value not in choices:
        reader.fail(f"{path}.{key}", unknown_key_message(value, choices, what=key),
                    items[key])
        return None
    return value
