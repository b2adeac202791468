"""Warm runs: a repeated `cdyn run` of the same input, from the run manifest and
the cached library, with no YAML parsing and no sympy (engine/run/warm.py).

Each expectation is the cold run of the same input in the same test: a warm run must write
the same result file (every dataset and attribute but the timings), and whatever it cannot
take from the library it must derive, never approximate.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from cdyn.engine.compiled import library
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run import warm, warm_contract
from tests.benchmarks.chain import chain_spec
from tests.helpers import ROOT, cli_code_out

PAPER = sorted((ROOT / "specs" / "paper").glob("*.yaml"))
# Every test builds and loads its own libraries, in an empty cache of its own.
pytestmark = [pytest.mark.skipif(compiler() is None, reason="no C compiler"),
              pytest.mark.usefixtures("fresh_library_cache")]

#: Attributes that differ between two runs of one input by design (timings, whether the
#: library was built or found, and whether the run was warm: tested on their own).
TIMING_KEYS = {"setup_s", "integrate_s", "stepping_s", "integrate_overhead_s", "total_s",
               "backend_build_s", "backend_cache", "backend_note", "backend_drivers",
               "warm", "warm_misses"}


def manifests(cache: Path) -> list[Path]:
    return sorted((cache / "runs").glob("*.json")) if (cache / "runs").is_dir() else []


def assert_same_result(a: Path, b: Path) -> None:
    """Every dataset bit for bit and every attribute but the timings."""
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        def attrs(node):
            return {k: v for k, v in node.attrs.items() if k not in TIMING_KEYS}

        def compare(x, y, where):
            assert set(x.keys()) == set(y.keys()), where
            ax, ay = attrs(x), attrs(y)
            assert set(ax) == set(ay), where
            for k in ax:
                vx, vy = ax[k], ay[k]
                if isinstance(vx, np.ndarray) or isinstance(vx, float):
                    np.testing.assert_array_equal(vx, vy, err_msg=f"{where}@{k}")
                else:
                    assert vx == vy, f"{where}@{k}: {vx!r} != {vy!r}"
            for key in x:
                if isinstance(x[key], h5py.Dataset):
                    np.testing.assert_array_equal(x[key][()], y[key][()],
                                                  err_msg=f"{where}/{key}")
                    assert attrs(x[key]).keys() == attrs(y[key]).keys()
                else:
                    compare(x[key], y[key], f"{where}/{key}")

        compare(fa, fb, "")


def forbid_parsing(monkeypatch) -> None:
    """Make any full spec parse fail the test (a warm run must not need one)."""
    import cdyn.engine.spec.document as spec_module

    def refuse(*args, **kwargs):
        raise AssertionError("a warm run parsed the spec")

    monkeypatch.setattr(spec_module, "load_spec", refuse)
    monkeypatch.setattr(spec_module, "load_spec_text", refuse)


@pytest.mark.parametrize("spec", PAPER, ids=[p.stem for p in PAPER])
def test_warm_run_writes_the_cold_runs_result(spec, tmp_path, fresh_library_cache, monkeypatch):
    """Regression: every paper example, cold then warm (t_end 3: the point is
    the setup, not the integration)."""
    cold, hot = tmp_path / "cold.h5", tmp_path / "warm.h5"
    code_cold, out_cold = cli_code_out("run", str(spec), "-o", str(cold), "--t-end", "3", "--quiet")
    with h5py.File(cold, "r") as f:
        compiled_run = f["solver"].attrs["backend"] == "compiled"
    # A manifest exactly when the integration ran on the compiled backend.
    assert len(manifests(fresh_library_cache)) == (1 if compiled_run else 0), out_cold
    if compiled_run:
        key, found = warm.lookup(spec, {})
        assert found is not None and key == manifests(fresh_library_cache)[0].stem
        forbid_parsing(monkeypatch)  # nothing symbolic: the library evaluates it all
        # and nothing outside the warm run's contract (a miss raises)
        monkeypatch.setenv(warm_contract.STRICT_ENVIRONMENT, "1")
    code_warm, out_warm = cli_code_out("run", str(spec), "-o", str(hot), "--t-end", "3", "--quiet")
    assert code_warm == code_cold, out_warm
    assert out_warm == out_cold
    assert_same_result(cold, hot)
    with h5py.File(cold, "r") as fc, h5py.File(hot, "r") as fh:
        assert fc["solver"].attrs["warm"] == "cold"
        assert fh["solver"].attrs["warm"] == ("warm" if compiled_run else "cold")
        assert fh["solver"].attrs["warm_misses"] == 0


@pytest.mark.parametrize("case", ["chain5", "stiff_spring_radau"])
def test_warm_run_imports_neither_sympy_nor_yaml(case, tmp_path, fresh_library_cache):
    """Regression: a spec in a fresh process, twice; the second run is warm and
    must not import sympy (0.3 s), yaml or scipy: also not on Radau (its Jacobian is
    differenced in C; the analytic one, when called back, solves with numpy: scipy.linalg's
    import was 0.2-0.3 s, a third of a warm Radau run of the stiff spring)."""
    if case == "chain5":
        spec, extra, allowed = tmp_path / "chain5.yaml", [], []
        spec.write_text(chain_spec(5))
    else:
        spec = tmp_path / "stiff.yaml"
        spec.write_text((ROOT / "specs" / "stiff" / "stiff_spring.yaml").read_text())
        extra, allowed = ["--method", "Radau"], []
    probe = (
        "import json, sys\n"
        "from cdyn.cli.main import main\n"
        f"sys.argv = ['cdyn', 'run', {str(spec)!r}, '-o', {str(tmp_path / 'c.h5')!r}, "
        f"'--quiet', *{extra!r}]\n"
        "try:\n    main()\nexcept SystemExit as exc:\n    code = exc.code\n"
        "print(json.dumps({'code': code, 'modules': sorted(m for m in ('sympy', 'yaml', "
        "'scipy') if m in sys.modules)}))\n")

    def probe_run():
        proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                              timeout=300)
        return json.loads(proc.stdout.strip().splitlines()[-1])

    first = probe_run()
    assert first["code"] in (0, None) and "sympy" in first["modules"]
    second = probe_run()
    assert second == {"code": second["code"], "modules": allowed}
    assert second["code"] in (0, None)


@pytest.mark.parametrize("flags", [
    ("--backend", "python"),
    ("--method", "Radau"),  # n = 2: the analytic Jacobian's term derivatives are derived
    ("--formulation", "projection"),  # Python only
    ("--formulation", "constraint-velocity"),
    ("--formulation", "baumgarte"),
    ("--method", "auto", "--rtol", "1e-6"),
], ids=lambda f: "_".join(x.strip("-") for x in f))
def test_options_on_a_warm_input_give_the_cold_result(flags, tmp_path, fresh_library_cache):
    """A manifest written by a DOP853 run; other options on the same input either run
    from it or derive what they need, and write what a cold run writes."""
    spec = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
    args = ("--t-end", "5", "--quiet", *flags)
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "seed.h5"), "--t-end", "5")[0] == 0
    assert len(manifests(fresh_library_cache)) == 1
    code_warm, out_warm = cli_code_out("run", str(spec), "-o", str(tmp_path / "warm.h5"), *args)
    # the same options, cold: no manifest, same cache of libraries
    for path in manifests(fresh_library_cache):
        path.unlink()
    code_cold, out_cold = cli_code_out("run", str(spec), "-o", str(tmp_path / "cold.h5"), *args)
    assert code_warm == code_cold == 0, (out_warm, out_cold)
    assert_same_result(tmp_path / "cold.h5", tmp_path / "warm.h5")


NEWTON = """
cdyn: 1
name: newton
coordinates: [x, y]
parameters: {g: 9.81}
forces: ["0", "-g"]
constraints:
  holonomic: ["y**3/7 + y - exp(sin(x))*cosh(x/3) + atan(x*y)/5"]
initial: {q: {x: 0.7}, q_dot: {x: 0.3}}
simulate: {t_end: 1}
output: {samples: 11}
"""


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_initial_data_solved_by_newton_warm_and_cold(backend, tmp_path, fresh_library_cache):
    """y0 and y_dot0 are solved from a transcendental constraint. The manifest keeps the
    state the compiled functions gave; a Python-backend run must solve it again with the
    lambdified ones, as its cold run does (they may round differently)."""
    spec = tmp_path / "newton.yaml"
    spec.write_text(NEWTON)
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "seed.h5"), "--quiet")[0] == 0
    assert warm.lookup(spec, {})[1] is not None
    args = ("--quiet", "--backend", backend)
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "warm.h5"), *args)[0] == 0
    for path in manifests(fresh_library_cache):
        path.unlink()
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "cold.h5"), *args)[0] == 0
    assert_same_result(tmp_path / "cold.h5", tmp_path / "warm.h5")
    with h5py.File(tmp_path / "warm.h5", "r") as f:
        y0, yd0 = f["initial/q0"][1], f["initial/q_dot0"][1]
        x0, xd0 = 0.7, 0.3
    # independent check of the solved values: the constraint and its derivative vanish
    residual = y0**3 / 7 + y0 - np.exp(np.sin(x0)) * np.cosh(x0 / 3) + np.arctan(x0 * y0) / 5
    dphi_dx = (-np.exp(np.sin(x0)) * (np.cos(x0) * np.cosh(x0 / 3) + np.sinh(x0 / 3) / 3)
               + y0 / (5 * (1 + (x0 * y0) ** 2)))
    dphi_dy = 3 * y0**2 / 7 + 1 + x0 / (5 * (1 + (x0 * y0) ** 2))
    assert abs(residual) < 1e-12
    assert abs(dphi_dx * xd0 + dphi_dy * yd0) < 1e-12


def test_a_changed_input_is_a_miss(tmp_path, fresh_library_cache, monkeypatch):
    """The key covers the spec's bytes, --set and the engine's source: a change to any of
    them runs cold with the new input (never the old manifest's state)."""
    spec = tmp_path / "chain3.yaml"
    spec.write_text(chain_spec(3))
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "a.h5"), "--quiet")[0] == 0
    key0 = manifests(fresh_library_cache)[0].stem
    # --set: another key, and the parameter is used
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "b.h5"), "--quiet",
                "--set", "g=1.5")[0] == 0
    with h5py.File(tmp_path / "b.h5", "r") as f:
        assert json.loads(f.attrs["parameters"])["g"] == 1.5
    assert len(manifests(fresh_library_cache)) == 2
    # the spec's text: one more character (a comment) is another input
    spec.write_text(chain_spec(3) + "# edited\n")
    key, found = warm.lookup(spec, {})
    assert found is None and key not in {p.stem for p in manifests(fresh_library_cache)}
    assert key != key0
    # the engine's source
    spec.write_text(chain_spec(3))
    assert warm.lookup(spec, {})[1] is not None
    monkeypatch.setattr(warm, "engine_digest", lambda: "0" * 64)
    assert warm.lookup(spec, {})[1] is None


@pytest.mark.parametrize("damage", ["garbage", "foreign", "library_gone"])
def test_a_damaged_manifest_is_a_miss_and_is_rewritten(damage, tmp_path, fresh_library_cache):
    spec = tmp_path / "chain3.yaml"
    spec.write_text(chain_spec(3))
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "a.h5"), "--quiet")[0] == 0
    (path,) = manifests(fresh_library_cache)
    if damage == "garbage":
        path.write_text('{"manifest": 1, "key": ')
    elif damage == "foreign":
        doc = json.loads(path.read_text())
        doc["key"] = "0" * 32
        path.write_text(json.dumps(doc))
    else:
        library._LOADED.clear()
        for lib in (fresh_library_cache / "models").glob("*.so"):
            lib.unlink()
    assert warm.lookup(spec, {})[1] is None
    code, out = cli_code_out("run", str(spec), "-o", str(tmp_path / "b.h5"), "--quiet")
    assert code == 0, out
    assert_same_result(tmp_path / "a.h5", tmp_path / "b.h5")
    assert warm.lookup(spec, {})[1] is not None  # rewritten by the cold run


WARNED = """
cdyn: 1
name: warned
coordinates: [x, y]
parameters: {g: 9.81}
definitions: {energy: "x + y"}
potential: "g*y"
constraints:
  holonomic: ["x**2 + y**2 - 1"]
initial: {q: {x: 1, y: 0}, q_dot: {x: 0, y: 0.5}}
simulate: {t_end: 1}
output: {samples: 11}
"""


def test_warm_runs_report_bad_options_and_warnings_as_cold_runs_do(tmp_path, fresh_library_cache):
    """A spec with a warning ('energy' declared, so the energy invariant is not added) and
    then a bad flag: the same lines and exit codes, warm or cold."""
    spec = tmp_path / "warned.yaml"
    spec.write_text(WARNED)
    runs = [cli_code_out("run", str(spec), "-o", str(tmp_path / f"r{i}.h5"), "--quiet")
            for i in range(2)]
    assert runs[0][0] == 0 and runs[0] == runs[1], runs
    assert "warning:" in runs[0][1] and "energy" in runs[0][1]
    assert len(manifests(fresh_library_cache)) == 1
    assert warm.lookup(spec, {})[1] is not None  # so the second run was warm
    assert_same_result(tmp_path / "r0.h5", tmp_path / "r1.h5")
    bad = [cli_code_out("run", str(spec), "--method", "Euler", "-o", str(tmp_path / "x.h5"))
           for _ in range(2)]
    assert bad[0] == bad[1] and bad[0][0] == 2 and "--method" in bad[0][1], bad
    assert not (tmp_path / "x.h5").exists()


def test_cache_clear_removes_manifests(tmp_path, fresh_library_cache):
    spec = tmp_path / "chain2.yaml"
    spec.write_text(chain_spec(2))
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "a.h5"), "--quiet")[0] == 0
    assert manifests(fresh_library_cache)
    assert cli_code_out("cache", "clear")[0] == 0
    assert not manifests(fresh_library_cache)
    assert warm.lookup(spec, {})[1] is None


NONSMOOTH = """
cdyn: 1
name: nonsmooth
coordinates: [x, y]
parameters: {g: 9.81, c: 0.3}
forces: ["-c*sign(x_dot) - Max(x, 0)", "-g"]
constraints:
  holonomic: ["x**2 + y**2 - 1"]
initial: {q: {x: 0.6}, q_dot: {x: 0.3}}
simulate: {t_end: 1}
output: {samples: 11}
"""


def test_forces_with_sign_and_max_run_compiled_warm_and_radau(tmp_path, fresh_library_cache):
    """Regression: dQ/dq_dot of sign(x_dot) is a DiracDelta, which has
    no value at a state and no C translation. The library must still build (without term
    derivatives), the run must not end in an internal error, and Radau must fall back to
    finite differences."""
    spec = tmp_path / "nonsmooth.yaml"
    spec.write_text(NONSMOOTH)
    runs = [cli_code_out("run", str(spec), "-o", str(tmp_path / f"r{i}.h5"), "--quiet")
            for i in range(2)]
    assert runs[0][0] == runs[1][0] == 0, runs
    assert_same_result(tmp_path / "r0.h5", tmp_path / "r1.h5")
    code, out = cli_code_out("run", str(spec), "-o", str(tmp_path / "radau.h5"), "--quiet",
                     "--method", "Radau")
    assert code == 0, out
    for name in ("r0", "radau"):
        with h5py.File(tmp_path / f"{name}.h5", "r") as f:
            assert f["solver"].attrs["backend"] == "compiled"
            assert f.attrs["status"] == "ok"
    with h5py.File(tmp_path / "radau.h5", "r") as f:
        assert f["solver"].attrs["jacobian"] == "finite differences"


def test_a_spec_read_from_a_pipe_runs_cold(tmp_path, fresh_library_cache):
    """Regression: the warm lookup must not consume a pipe that the cold
    parser then finds empty."""
    for i in range(2):
        proc = subprocess.run([sys.executable, "-m", "cdyn.cli.main", "run", "/dev/stdin",
                               "-o", str(tmp_path / f"p{i}.h5"), "--quiet"],
                              input=chain_spec(2), capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr
    assert not manifests(fresh_library_cache)


@pytest.mark.parametrize("content", ["[]", "null", "3", '{"manifest": 2}',
                                     "MANIFEST_WITH_LIST_FIELDS"])
def test_a_manifest_of_another_shape_is_a_miss(content, tmp_path, fresh_library_cache):
    """Regression: valid JSON of the wrong shape gave an internal error
    on every later run of that input."""
    spec = tmp_path / "chain2.yaml"
    spec.write_text(chain_spec(2))
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "a.h5"), "--quiet")[0] == 0
    (path,) = manifests(fresh_library_cache)
    if content == "MANIFEST_WITH_LIST_FIELDS":
        doc = json.loads(path.read_text())
        doc["spec"]["parameter_values"] = [1, 2]
        doc["spec"]["simulate"] = ["t_end"]
        content = json.dumps(doc)
    path.write_text(content)
    assert warm.lookup(spec, {})[1] is None
    code, out = cli_code_out("run", str(spec), "-o", str(tmp_path / "b.h5"), "--quiet")
    assert code == 0, out
    assert_same_result(tmp_path / "a.h5", tmp_path / "b.h5")
    assert warm.lookup(spec, {})[1] is not None


def test_the_key_covers_numpy_and_the_spec_path(tmp_path, fresh_library_cache, monkeypatch):
    """The manifest's initial state was solved with numpy's LAPACK; another numpy, or the
    same bytes at another path (warnings name the path), is another input."""
    spec = tmp_path / "chain2.yaml"
    spec.write_text(chain_spec(2))
    assert cli_code_out("run", str(spec), "-o", str(tmp_path / "a.h5"), "--quiet")[0] == 0
    assert warm.lookup(spec, {})[1] is not None
    other = tmp_path / "copy" / "chain2.yaml"
    other.parent.mkdir()
    other.write_text(chain_spec(2))
    assert warm.lookup(other, {})[1] is None
    monkeypatch.setattr(warm.np, "__version__", "0.0.0")
    assert warm.lookup(spec, {})[1] is None


def test_a_cache_folder_that_is_a_file_falls_back_to_python(tmp_path, monkeypatch):
    """Guards against a fixed bug: $CDYN_CACHE_DIR naming a file was an internal error."""
    bogus = tmp_path / "not-a-folder"
    bogus.write_text("")
    monkeypatch.setenv("CDYN_CACHE_DIR", str(bogus))
    spec = tmp_path / "chain2.yaml"
    spec.write_text(chain_spec(2))
    code, out = cli_code_out("run", str(spec), "-o", str(tmp_path / "a.h5"), "--quiet")
    assert code == 0, out
    with h5py.File(tmp_path / "a.h5", "r") as f:
        assert f["solver"].attrs["backend"] == "python"
        assert "cache folder" in f["solver"].attrs["backend_note"]
    code, out = cli_code_out("run", str(spec), "-o", str(tmp_path / "b.h5"), "--backend",
                     "compiled")
    assert code == 2 and "cache folder" in out and "Traceback" not in out
