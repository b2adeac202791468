"""What the expansion of indexed families reads of a spec before expanding it: the
sections whose entries may be templates, the sections whose keys declare families, whether
a spec uses families at all, and the names it declares outside them (for :mod:`.families`).
"""

from __future__ import annotations

from cdyn.engine.spec.yaml_source import Node

#: Sections whose entries may be templates (the others are read as written).
SECTIONS = ("coordinates", "parameters", "definitions", "mass", "kinetic_energy",
            "dissipation", "forces", "potential", "constraints", "invariants", "initial",
            "equilibria")
#: Sections whose keys declare families (``m[i]: ...``).
DECLARING = {"parameters": "parameter", "definitions": "definition", "invariants": "invariant"}


def uses_families(root: Node) -> bool:
    """Whether the spec has indices or boundary sections, or a range ``..`` in a section
    that may hold templates (nothing else can make a template)."""
    if "indices" in root.items or "boundary" in root.items:
        return True
    stack = [root.items[k] for k in SECTIONS if k in root.items]
    while stack:
        node = stack.pop()
        if node.kind == "scalar" and ".." in node.text:
            return True
        if node.kind == "map":
            if any(".." in k for k in node.items):
                return True
            stack.extend(node.items.values())
        elif node.kind == "seq":
            stack.extend(node.items)
    return False


def declared_names(root: Node) -> dict[str, str]:
    """The names the spec declares outside families, by kind: the coordinates written
    as names, and the scalar keys of `parameters`, `definitions` and `invariants`."""
    names: dict[str, str] = {}
    coordinates = root.items.get("coordinates")
    if coordinates is not None and coordinates.kind == "seq":
        names.update((c.text.strip(), "coordinate") for c in coordinates.items
                     if c.kind == "scalar" and "[" not in c.text)
    for section in ("parameters", *DECLARING):
        node = root.items.get(section)
        if node is not None and node.kind == "map":
            names.update((k, DECLARING.get(section, "parameter")) for k in node.items
                         if "[" not in k)
    return names
