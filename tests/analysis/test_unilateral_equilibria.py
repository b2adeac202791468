"""`cdyn equilibria` with unilateral rows: one search per active set, no point with g < 0,
each set naming its active rows with their (compressive) contact forces at rest.

Expected by hand: a ball on a floor rests at y = 0 held by its weight g (force g, the
gap's gradient being 1); a particle outside a circle x^2 + y^2 >= R^2 rests on top only
(at the bottom the surface would have to pull), held by g/(2R) (G = (2x, 2y)); a mass on
a string L^2 - x^2 - y^2 >= 0 hangs at the bottom only, held by g/(2L).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import cdyn

CONTACT = Path(__file__).resolve().parents[2] / "specs" / "contact"
G = 9.81


@pytest.mark.parametrize(("name", "point", "row", "force"), [
    ("bouncing_ball", {"y": 0.0}, "floor", G),
    ("sphere_slide", {"x": 0.0, "y": 1.0}, "surface", G / 2),
    ("string_pendulum", {"x": 0.0, "y": -1.0}, "string", G / 2),
])
def test_resting_contacts_are_the_equilibria_of_their_active_set(name, point, row, force):
    found = cdyn.equilibria(CONTACT / f"{name}.yaml")
    entries = found.document["sets"]
    assert len(entries) == 1
    entry = entries[0]
    assert entry["point"] == pytest.approx(point, abs=1e-12)
    assert entry["active"] == [row]
    assert entry["contact_force"][row] == pytest.approx(force, rel=1e-12)
    assert found.document["unilateral"] == [row]
