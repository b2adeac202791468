"""A sweep over a family's size N pre-builds its compiled libraries in the driver.

N sizes the chain (n = 2N coordinates, N constraints): each value is another model. The
driver's warm-up keyed the models by the exponent parameters only, so it built the first
N's library and left every other N to the workers, which then compiled concurrently. A
family on the template path (the chain) has one library for every N, built for the first
N and found in the cache for the others; a family derived expanded (the chain with a
mass) has one library per N.
"""

from __future__ import annotations

import os

import h5py

from cdyn.engine.batch.plan import make_plan
from cdyn.engine.batch.prebuild import warm_compiled_cache
from cdyn.engine.batch.tasks import make_tasks
from cdyn.engine.compiled import library
from cdyn.engine.model.system import ConstrainedSystem
from cdyn.engine.spec.document import load_spec, load_spec_text
from tests.helpers import SPECS, cdyn_process, read_result

CHAIN = SPECS / "families" / "chain.yaml"


def libraries(cache) -> list:
    folder = cache / "models"
    return sorted(folder.glob("*.so")) if folder.is_dir() else []


def test_family_size_is_a_structural_parameter():
    """N is written into the expanded entries (x3, y3 exist only when N >= 3), so it is
    fixed in the derivation like an exponent; g and L stay runtime parameters."""
    spec = load_spec(CHAIN, {"N": "4"})
    assert spec.index_parameters == ("N",)
    assert ConstrainedSystem(spec).structural == ("N",)
    plain = load_spec_text("coordinates: [x]\nparameters: {k: 2}\nforces: [-k*x]\n")
    assert plain.index_parameters == () and ConstrainedSystem(plain).structural == ()
    # A parameter that only bounds a sum is written into the expression as well.
    summed = load_spec_text("coordinates: [x]\nparameters: {K: 3}\n"
                            "forces: ['-sum(j*x for j in 1..K)']\n")
    assert summed.index_parameters == ("K",)


def test_warm_up_builds_one_library_for_every_size_of_a_templated_family(
        fresh_library_cache):
    spec = load_spec(CHAIN)
    plan = make_plan(spec, grid=["N=3,4", "g=9,10"])  # g is a runtime argument
    tasks = make_tasks(spec, plan, request={"t_end": 0.01})
    report = warm_compiled_cache(tasks)
    assert [m.structure for m in report.models] == [{"N": "3"}, {"N": "4"}]
    assert [m.tasks for m in report.models] == [2, 2]
    first, second = report.models
    assert first.library is not None and first.library == second.library
    assert (first.cache_hit, second.cache_hit) == (False, True)
    assert [p.stem for p in libraries(fresh_library_cache)] == [first.library]


#: The chain with a diagonal mass (each entry names the index, so it is one entry per
#: member): a family the template path does not take, derived expanded per N.
CHAIN_WITH_MASS = CHAIN.read_text().replace(
    "forces:", 'mass: ["1 + 0*i", "1 + 0*i"]\nforces:')


def test_warm_up_builds_one_library_per_family_size(fresh_library_cache):
    spec = load_spec_text(CHAIN_WITH_MASS)
    plan = make_plan(spec, grid=["N=3,4", "g=9,10"])  # g is a runtime argument
    tasks = make_tasks(spec, plan, request={"t_end": 0.01})
    report = warm_compiled_cache(tasks)
    assert [m.structure for m in report.models] == [{"N": "3"}, {"N": "4"}]
    assert [m.tasks for m in report.models] == [2, 2]
    assert all(m.library is not None and not m.cache_hit for m in report.models)
    assert len(report) == 2
    assert sorted(p.stem for p in libraries(fresh_library_cache)) == sorted(
        m.library for m in report.models)
    # A second warm-up (in a process that has loaded neither) finds both in the cache.
    library._LOADED.clear()
    again = warm_compiled_cache(tasks)
    assert [m.cache_hit for m in again.models] == [True, True]


def test_sweep_over_family_size_workers_find_every_library(tmp_path, fresh_cache):
    """Every worker loads its library from the cache (the driver built both before
    dispatch): no task's solver says it compiled (`backend_cache` miss)."""
    out = tmp_path / "sweep"
    result = cdyn_process("sweep", CHAIN, "--grid", "N=3,4", "--t-end", "0.05",
                          "--workers", "2", "-o", out, "--quiet",
                          env={**os.environ, "CDYN_CACHE_DIR": str(fresh_cache)})
    assert result.returncode == 0, result.stdout + result.stderr
    assert len(libraries(fresh_cache)) == 1  # the template path: one for every N
    files = sorted(out.glob("task-*.h5"))
    assert len(files) == 2
    sizes = []
    for path in files:
        with h5py.File(path, "r") as f:
            assert f["solver"].attrs["backend"] == "compiled"
            assert f["solver"].attrs["backend_cache"] == "hit", path.name
        sizes.append(read_result(path)["q"].shape[1])
    assert sorted(sizes) == [6, 8]  # n = 2N


def test_warm_up_loads_a_spec_once_per_model_not_once_per_task(fresh_library_cache,
                                                                 monkeypatch):
    """A sweep of 10^5 tasks must not parse 10^5 specs in the driver before the first task
    starts: the warm-up loads a task only for a family size (or structural value) it has
    not met. Here 3 sizes x 20 runtime values of g: 3 loads, still 3 models of 20 tasks."""
    from cdyn.engine.batch.tasks import Task

    spec = load_spec(CHAIN, {"N": "2"})
    plan = make_plan(spec, grid=["N=2,3,4", "g=9:10:20"])
    tasks = make_tasks(spec, plan, request={"t_end": 0.01})
    loads = []
    real_load = Task.load
    monkeypatch.setattr(Task, "load", lambda self: loads.append(self.index) or real_load(self))
    report = warm_compiled_cache(tasks)
    assert len(tasks) == 60 and len(loads) == 3
    assert sorted(m.structure["N"] for m in report.models) == ["2", "3", "4"]
    assert [m.tasks for m in report.models] == [20, 20, 20]
