"""No cdyn module creates a sympy Dummy when it is imported.

sympy numbers its Dummies from one global counter, and the order of the Dummies a
derivation makes later follows that count: a module-level ``sp.Dummy(...)`` (once in the
family floats' module) shifted it, and the first run in a process of
specs/bodies/ball_on_turntable.yaml then rounded differently from every later one and
from the same run before the module existed. Imported in a fresh interpreter, every
module of cdyn.engine and cdyn.cli must leave the counter where sympy's import left it.
"""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import importlib, pkgutil, sympy
before = sympy.Dummy._count
import cdyn.engine, cdyn.cli
for package in (cdyn.engine, cdyn.cli):
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        if info.name.endswith("._drivers"):  # the C extension (absent without a compiler)
            continue
        importlib.import_module(info.name)
        if sympy.Dummy._count != before:
            print(info.name)
            break
"""


def test_importing_cdyn_creates_no_sympy_dummy():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "", f"a Dummy is made at the import of {done.stdout}"
