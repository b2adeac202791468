"""Test-session setup shared by every test.

BLAS threads: cdyn.engine makes BLAS single-threaded when it is imported before numpy (see
its __init__); test modules import numpy first, so the same defaults are set here, before
any test module is collected. Subprocesses (`cdyn run ...`) inherit them.

The compiled-model cache: no test may read or write the user's real cache folder
(``~/.cache/cdyn``): a stale or foreign library there would change what a test measures,
and a test run would leave libraries behind. The whole session uses one temporary folder,
set here before collection (subprocesses inherit ``CDYN_CACHE_DIR``) and re-asserted for
every test by the autouse fixture :func:`isolated_cache`. Libraries are keyed by a hash of
everything they are built from, so sharing the session folder between tests is safe and
saves a C build per test; a test that needs an empty cache asks for :func:`fresh_cache`,
and one that must also build and load its libraries anew in this process (as a new process
would) for :func:`fresh_library_cache`.
"""

import os
import shutil
import tempfile
from pathlib import Path

import pytest

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

SESSION_CACHE = Path(tempfile.mkdtemp(prefix="cdyn-test-cache-"))
os.environ["CDYN_CACHE_DIR"] = str(SESSION_CACHE)


def pytest_sessionfinish(session, exitstatus):
    # Only the process that created it removes it (pytest-xdist workers import this too).
    if os.environ.get("CDYN_CACHE_DIR") == str(SESSION_CACHE):
        shutil.rmtree(SESSION_CACHE, ignore_errors=True)


@pytest.fixture(autouse=True)
def isolated_cache(monkeypatch) -> Path:
    """The session's cache folder, never the user's (see the module docstring)."""
    monkeypatch.setenv("CDYN_CACHE_DIR", str(SESSION_CACHE))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    return SESSION_CACHE


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch) -> Path:
    """An empty cache folder of this test's own (cold-start behaviour)."""
    folder = tmp_path / "cdyn-cache"
    folder.mkdir()
    monkeypatch.setenv("CDYN_CACHE_DIR", str(folder))
    return folder


@pytest.fixture
def fresh_library_cache(fresh_cache) -> Path:
    """:func:`fresh_cache`, and no compiled model library loaded in this process by an
    earlier test: every model library this test uses is built into, and loaded from, its
    own folder (the drivers library, the same for every model, stays loaded)."""
    from cdyn.engine.compiled import library  # after collection: BLAS defaults are set

    library._LOADED.clear()
    return fresh_cache
