"""`units` keys may be family templates.

Before, ``units: {"x[i]": m}`` was refused (an unknown key), and listing x1..x8 instead
broke ``--set N=2`` (units.x3: unknown key). A key ``x[i]`` (or ``m[i]`` of a parameter
family) now gives every member its unit, at every N; the unit texts are copied as written.
"""

from __future__ import annotations

import pytest

from tests.spec.helpers import errors, load, only

FAMILY_UNITS = """\
parameters: {N: 3, "m[i]": 1}
indices: {i: 1..N}
coordinates: ["x[i]", y]
units: {t: s, "x[i]": "m", y: "m/s^2", "m[i]": kg}
potential: "sum(m[i]*x[i]**2 for i in 1..N) + y**2"
"""


@pytest.mark.parametrize("n", [2, 3, 5])
def test_family_unit_key_names_every_member_at_every_size(n: int):
    spec = load(FAMILY_UNITS, {"N": str(n)})
    expected = {"t": "s", **{f"x{i}": "m" for i in range(1, n + 1)}, "y": "m/s^2",
                **{f"m{i}": "kg" for i in range(1, n + 1)}}
    assert spec.units == expected


def test_velocity_family_unit_key_gives_the_velocity_reason():
    only(errors(FAMILY_UNITS.replace('"x[i]": "m"', '"x_dot[i]": "m"')), 4,
         "units.x_dot[i=1]", r"^a velocity's unit follows from 'x1' and 't'")
