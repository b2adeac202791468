"""The drivers library of the compiled backend, built at install time.

Everything else of the package is declared in pyproject.toml; this file adds one optional
extension: engine/compiled/csrc/cdyn_drivers.c (DOP853, RK45, Radau IIA, Eq. (5), the
formulations) compiled once, so that a cold `cdyn run` compiles only the model's own
functions (engine/compiled/drivers.py). It is a plain shared library that cdyn loads with
ctypes (no Python API, never imported). Optional: without a C compiler the install still
succeeds, and cdyn compiles the drivers into its cache on first use (or, with no compiler
at all, runs on the Python backend). The digest of the sources and flags is compiled in,
so that an editable install whose C sources changed since is detected and passed over.
"""

import importlib.util
from pathlib import Path

from setuptools import Extension, setup

HERE = Path(__file__).resolve().parent
# engine/compiled/sources.py, by its path: the package is not importable before it is
# installed, and this module needs only the standard library.
_spec = importlib.util.spec_from_file_location("cdyn_driver_sources",
                                               HERE / "engine" / "compiled" / "sources.py")
sources = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sources)

CSRC = Path("engine") / "compiled" / "csrc"

setup(ext_modules=[Extension(
    "cdyn.engine.compiled._drivers",
    sources=[str(CSRC / sources.DRIVERS_UNIT)],
    depends=[str(CSRC / name) for name in sources.DRIVER_FILES],
    define_macros=[(sources.DIGEST_MACRO, f'"{sources.drivers_digest()}"')],
    extra_compile_args=list(sources.DRIVER_COMPILE_FLAGS),
    libraries=["m"],
    optional=True,
)])
