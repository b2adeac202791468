"""Where each rigid body of the `bodies` section sits among the coordinates.

Standard library only: the run layer (and a warm run, from its manifest) reads it to write
the per-body datasets without importing sympy.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BodyLayout:
    """One body's coordinates.

    Attributes
    ----------
    name : str
        The body's name (its key in `bodies`; it names the result group
        ``bodies/<name>``).
    quaternion : tuple of 4 str
        The coordinates ``<name>_p0`` .. ``<name>_p3`` (scalar first).
    position : tuple of str
        ``<name>_x, _y, _z`` for a free body; empty when the position is fixed or given.
    """

    name: str
    quaternion: tuple[str, str, str, str]
    position: tuple[str, ...] = ()

    def to_doc(self) -> dict:
        """A JSON-able dict (the warm-run manifest)."""
        return {"name": self.name, "quaternion": list(self.quaternion),
                "position": list(self.position)}

    @classmethod
    def from_doc(cls, doc: dict) -> BodyLayout:
        return cls(str(doc["name"]), tuple(doc["quaternion"]), tuple(doc["position"]))
