"""The DOP853 coefficient tables of the C backend (engine/compiled/csrc/dop853_tables.c)
are scipy's, value for value: the file replaced generating them from scipy's module at
every cold build (its import, scipy.integrate, was 0.5-1 s of a cold run)."""

from __future__ import annotations

import re

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as scipy_tables

from cdyn.engine.compiled import sources

TABLES = sources.CSRC / "dop853_tables.c"


def _table(name: str) -> np.ndarray:
    """The values of ``static const double name[...] = {...};`` in file order."""
    text = TABLES.read_text()
    match = re.search(rf"static const double {name}(\[\d+\])+ = \{{(.*?)\}};", text, re.S)
    assert match, name
    return np.array([float.fromhex(x) for x in re.findall(r"-?0x[0-9a-f.]+p[-+]\d+",
                                                          match.group(2))])


def test_tables_equal_scipys_coefficients_bit_for_bit():
    # included before uk_dop853.c, which uses them
    unit = (sources.CSRC / sources.DRIVERS_UNIT).read_text()
    assert unit.index('#include "dop853_tables.c"') < unit.index('#include "uk_dop853.c"')
    for name, ref in (("cdyn_C", scipy_tables.C), ("cdyn_A", scipy_tables.A),
                      ("cdyn_B", scipy_tables.B), ("cdyn_E3", scipy_tables.E3),
                      ("cdyn_E5", scipy_tables.E5), ("cdyn_D", scipy_tables.D)):
        ref = np.asarray(ref, dtype=float).ravel()
        got = _table(name)
        assert got.shape == ref.shape, name
        np.testing.assert_array_equal(got, ref, err_msg=name)


def test_a_cold_build_does_not_import_scipy_integrate(tmp_path):
    """A cold `cdyn run` of Example 1 (DOP853, compiled) in a fresh process and cache."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    spec = Path(__file__).resolve().parents[2] / "specs/paper/ex01_nonautonomous_parabola.yaml"
    probe = (
        "import json, sys\n"
        "from cdyn.cli.main import main\n"
        f"sys.argv = ['cdyn', 'run', {str(spec)!r}, '-o', {str(tmp_path / 'r.h5')!r}, "
        "'--quiet', '--t-end', '1']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('scipy.integrate'))))\n")
    env = dict(os.environ, CDYN_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, env=env)
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [], proc.stderr[-2000:]
    assert (tmp_path / "r.h5").is_file()  # the run (and so the cold build) happened
    assert list((tmp_path / "cache" / "models").glob("*.so"))
