"""The drivers library (csrc/cdyn_drivers.c) is compiled once and shared by every model:
a model's library holds only its generated functions and their descriptor. The drivers are
found installed (setup.py's optional extension), else in the cache, else compiled into it;
a library whose digest is not that of the sources on disk is never used. Every test here
holds whichever way this environment was installed (with or without the extension)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

import pytest

from cdyn.engine.compiled import drivers as drivers_module
from cdyn.engine.compiled import sources
from cdyn.engine.compiled.constants import CFLAGS
from cdyn.engine.compiled.toolchain import compiler
from tests.helpers import CDYN, PAPER_SPECS, SPECS, cli_ok

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

EX01 = PAPER_SPECS / "ex01_nonautonomous_parabola.yaml"
CHAIN = SPECS / "families" / "chain.yaml"
IEEE = {"-ffp-contract=off", "-fno-fast-math"}


def test_models_and_drivers_are_compiled_at_o2_with_ieee_semantics():
    assert "-O2" in CFLAGS and IEEE <= set(CFLAGS)
    assert "-O2" in sources.DRIVER_COMPILE_FLAGS and IEEE <= set(sources.DRIVER_COMPILE_FLAGS)


def drivers_files(cache: Path) -> list[Path]:
    folder = cache / "drivers"
    return sorted(folder.glob("*.so")) if folder.is_dir() else []


def cold_run(spec: Path, out: Path, cache: Path, *args: str) -> dict:
    """One `cdyn run --json` in its own process (no library loaded before it)."""
    proc = subprocess.run([str(CDYN), "run", str(spec), "-o", str(out), "--json", *args],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "CDYN_CACHE_DIR": str(cache)})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)["solver"]


def test_two_models_share_one_drivers_library(tmp_path):
    """Two different models built cold, each in its own process: the second finds the
    drivers the first found or compiled, and compiles only its own model."""
    cache = tmp_path / "cache"
    first = cold_run(EX01, tmp_path / "a.h5", cache, "--t-end", "1")
    after_first = drivers_files(cache)
    second = cold_run(CHAIN, tmp_path / "b.h5", cache, "--set", "N=3", "--t-end", "0.1")
    assert first["backend"] == second["backend"] == "compiled"
    assert first["backend_cache"] == second["backend_cache"] == "miss"  # two model builds
    assert len(list((cache / "models").glob("*.so"))) == 2
    # at most one drivers build, by the first process; none by the second
    assert first["backend_drivers"] in ("installed", "built")
    assert len(after_first) == (first["backend_drivers"] == "built")
    assert second["backend_drivers"] == ("installed" if after_first == [] else "cached")
    assert drivers_files(cache) == after_first


def test_a_model_library_is_only_the_model(tmp_path):
    cache = tmp_path / "cache"
    cold_run(EX01, tmp_path / "a.h5", cache, "--t-end", "1")
    (source,) = (cache / "models").glob("*.c")
    text = source.read_text()
    assert "cdyn_dop853" not in text and "radau" not in text
    assert len(text.splitlines()) < 200  # Example 1: the header, 6 functions, the descriptor
    assert f'return "{drivers_module.source_digest()}";' in text  # the drivers it runs on


@pytest.fixture
def no_loaded_drivers(monkeypatch, fresh_cache):
    """An empty cache and no drivers library loaded in this process (as a new process)."""
    monkeypatch.setattr(drivers_module, "_LOADED", {})
    return fresh_cache


def stale_library(folder: Path) -> Path:
    """A real library named as the installed drivers that reports another digest (what an
    editable install holds after its C sources changed)."""
    folder.mkdir()
    source = folder / "stale.c"
    source.write_text('const char *cdyn_drivers_digest(void) { return "stale"; }\n')
    path = folder / f"{drivers_module.INSTALLED_NAME}{EXTENSION_SUFFIXES[0]}"
    subprocess.run([compiler(), "-shared", "-fPIC", "-o", str(path), str(source)], check=True)
    return path


def test_a_stale_installed_library_falls_back_to_the_cache(tmp_path, no_loaded_drivers):
    stale = stale_library(tmp_path / "site")
    digest = drivers_module.source_digest()
    built = drivers_module.drivers(installed=stale.parent)
    assert built.origin == "built" and built.digest == digest
    assert drivers_files(no_loaded_drivers) == [built.path]
    assert drivers_module.library_digest(built.lib) == digest
    assert stale.is_file()  # an installed file is never removed, only passed over
    # a new process finds the cached build, and compiles nothing
    drivers_module._LOADED.clear()
    again = drivers_module.drivers(installed=stale.parent)
    assert again.origin == "cached" and again.path == built.path
    # a current library where the installed one is expected is used as installed (a new
    # folder: the process keeps the stale file loaded under its name)
    drivers_module._LOADED.clear()
    current = tmp_path / "site-current"
    current.mkdir()
    shutil.copy(built.path, current / stale.name)
    assert drivers_module.drivers(installed=current).origin == "installed"


def test_a_damaged_cached_library_is_removed_and_rebuilt(tmp_path, no_loaded_drivers):
    empty = tmp_path / "nothing-installed"
    empty.mkdir()
    path = drivers_module.cached_path(drivers_module.source_digest(), compiler())
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a library")
    rebuilt = drivers_module.drivers(installed=empty)
    assert rebuilt.origin == "built" and rebuilt.path == path
    assert drivers_module.library_digest(rebuilt.lib) == drivers_module.source_digest()
    # `cdyn cache info` counts the cached drivers build, `cdyn cache clear` removes it
    info = cli_ok("cache", "info")
    assert "drivers   1 cached" in info and "installed:" in info
    assert "removed" in cli_ok("cache", "clear")
    assert drivers_files(no_loaded_drivers) == []


def test_a_warm_run_hashes_no_c_source(tmp_path):
    """A warm run loads the drivers its model library names (by digest): the sources'
    digest is never computed in that process."""
    import sys

    cache = tmp_path / "cache"
    cold_run(EX01, tmp_path / "a.h5", cache, "--t-end", "1")
    probe = (
        "import sys\n"
        "from cdyn.cli.main import main\n"
        f"sys.argv = ['cdyn', 'run', {str(EX01)!r}, '-o', {str(tmp_path / 'b.h5')!r}, "
        "'--quiet', '--t-end', '1']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "from cdyn.engine.compiled import drivers\n"
        "print(drivers.source_digest.cache_info().currsize, len(drivers._LOADED),"
        " 'sympy' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "CDYN_CACHE_DIR": str(cache)})
    assert proc.stdout.split() == ["0", "1", "False"], proc.stderr[-2000:]
