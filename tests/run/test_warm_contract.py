"""The warm run's contract (engine/run/warm_contract.py): a warm run reads only the spec
and model attributes the manifest keeps, and a read of any other one is a miss that is
named in the result, answered by the full objects, and in strict mode an error.

The shipped spec kinds (a plain spec, a family at one N, a Lagrangian spec, a
checkpointed run, Radau's Jacobian) must run warm with no miss in strict mode: a change
that makes the compiled path read a new attribute fails here until the manifest keeps it.
"""

from __future__ import annotations

import h5py
import pytest

from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.run import warm
from cdyn.engine.run.warm_contract import (
    MODEL_CONTRACT,
    SPEC_CONTRACT,
    STRICT_ENVIRONMENT,
    WarmContractError,
    WarmModel,
    WarmSpec,
    warm_info,
)
from cdyn.engine.spec.document import load_spec
from tests.helpers import SPECS, cli_code_out
from tests.run.test_warm import assert_same_result

pytestmark = [pytest.mark.skipif(compiler() is None, reason="no C compiler"),
              pytest.mark.usefixtures("fresh_library_cache")]

PLAIN = SPECS / "paper" / "ex01_nonautonomous_parabola.yaml"
#: (spec, --set overrides, other options): one of each kind of shipped input a warm run
#: starts from.
KINDS = {
    "plain": (PLAIN, {}, ()),
    "family": (SPECS / "families" / "chain.yaml", {"N": "4"}, ()),
    "lagrangian": (SPECS / "lagrangian" / "heavy_top_euler.yaml", {}, ()),
    "checkpointed": (PLAIN, {}, ("--checkpoint-every", "0.5")),
    # the analytic Jacobian's term derivatives, from the library
    "radau_jacobian": (SPECS / "stiff" / "stiff_spring.yaml", {}, ("--method", "Radau")),
    "nonholonomic": (SPECS / "tutorial" / "rolling_disk.yaml", {}, ()),
    # rigid bodies: the per-body datasets come from the manifest's body layouts
    "bodies": (SPECS / "bodies" / "torque_free.yaml", {"w2": "0.1"}, ()),
}


def solver_attrs(path) -> dict:
    with h5py.File(path, "r") as f:
        return dict(f["solver"].attrs)


def run_args(overrides: dict, options: tuple) -> list[str]:
    sets = [a for k, v in overrides.items() for a in ("--set", f"{k}={v}")]
    return ["--t-end", "1", "--quiet", *sets, *options]


def seeded(spec, tmp_path, overrides=None, options=()) -> tuple[int, str]:
    """A cold run of ``spec`` that leaves its manifest; (exit code, output)."""
    overrides = overrides or {}
    result = cli_code_out("run", str(spec), "-o", str(tmp_path / "cold.h5"),
                          *run_args(overrides, options))
    assert warm.lookup(spec, overrides)[1] is not None, result
    return result


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_shipped_kind_runs_warm_inside_its_contract(kind, tmp_path, monkeypatch):
    spec, overrides, options = KINDS[kind]
    cold = seeded(spec, tmp_path, overrides, options)
    monkeypatch.setenv(STRICT_ENVIRONMENT, "1")  # a miss raises: the run fails
    hot = cli_code_out("run", str(spec), "-o", str(tmp_path / "warm.h5"),
                       *run_args(overrides, options))
    assert hot == cold
    assert solver_attrs(tmp_path / "cold.h5")["warm"] == "cold"
    attrs = solver_attrs(tmp_path / "warm.h5")
    assert (attrs["warm"], attrs["warm_misses"]) == ("warm", 0)
    assert_same_result(tmp_path / "cold.h5", tmp_path / "warm.h5")


def test_the_warm_objects_hold_exactly_their_contract(tmp_path):
    """The contract is the list of what a WarmSpec and a WarmModel hold (their public
    instance attributes and their own methods): one is not changed without the other."""
    seeded(PLAIN, tmp_path)
    _, found = warm.lookup(PLAIN, {})

    def held(obj, cls):
        own = {k for k in vars(obj) if not k.startswith("_")}
        methods = {k for k, v in vars(cls).items() if callable(v) and not k.startswith("_")}
        return own | methods

    assert held(found.spec, WarmSpec) == SPEC_CONTRACT
    assert held(found.model, WarmModel) == MODEL_CONTRACT
    # and a manifest-filled object answers every name of its contract without a miss
    for name in SPEC_CONTRACT:
        getattr(found.spec, name)
    for name in MODEL_CONTRACT:
        getattr(found.model, name)
    assert warm_info(found.model) == {"warm": "warm", "warm_misses": 0}
    assert not found.spec.derived and not found.model.derived


def test_a_read_outside_the_contract_is_a_named_miss_answered_by_the_full_spec(
        tmp_path, monkeypatch):
    seeded(PLAIN, tmp_path)
    _, found = warm.lookup(PLAIN, {})
    full = load_spec(PLAIN, {})
    # `workprecision` (a study's section, which `cdyn run` never reads) is not kept in
    # a manifest
    assert "workprecision" not in SPEC_CONTRACT
    assert found.spec.workprecision == full.workprecision
    assert found.spec.derived
    # read twice, named once; a model miss joins the same list
    assert found.spec.workprecision == full.workprecision
    assert found.model.system is not None
    assert warm_info(found.model) == {"warm": "miss: spec.workprecision, model.system",
                                      "warm_misses": 2}
    monkeypatch.setenv(STRICT_ENVIRONMENT, "1")
    _, strict = warm.lookup(PLAIN, {})
    with pytest.raises(WarmContractError, match=r"spec\.workprecision.*SPEC_CONTRACT"):
        strict.spec.workprecision  # noqa: B018 (the read is the test)
    # hasattr must not swallow it: a probe of an unknown name is a read as well
    with pytest.raises(WarmContractError, match=r"model\.no_such_attribute"):
        hasattr(strict.model, "no_such_attribute")
    assert not strict.spec.derived


def test_a_python_backend_run_of_a_warm_input_names_its_misses(tmp_path, monkeypatch,
                                                                fresh_library_cache):
    """The Python backend evaluates the lambdified model: that warm run misses (by
    design), says which attributes it derived, and writes the cold run's result."""
    seeded(PLAIN, tmp_path)
    args = ("--t-end", "1", "--quiet", "--backend", "python")
    assert cli_code_out("run", str(PLAIN), "-o", str(tmp_path / "warm.h5"), *args)[0] == 0
    attrs = solver_attrs(tmp_path / "warm.h5")
    assert attrs["warm"].startswith("miss: ")
    names = attrs["warm"].removeprefix("miss: ").split(", ")
    assert attrs["warm_misses"] == len(names) == len(set(names)) > 0
    assert all(n.split(".", 1)[0] in ("spec", "model") for n in names)
    assert all(n.split(".", 1)[1] not in SPEC_CONTRACT | MODEL_CONTRACT for n in names)
    for path in (fresh_library_cache / "runs").glob("*.json"):
        path.unlink()
    assert cli_code_out("run", str(PLAIN), "-o", str(tmp_path / "cold.h5"), *args)[0] == 0
    assert_same_result(tmp_path / "cold.h5", tmp_path / "warm.h5")
    # strict: the same run fails, naming its first miss
    monkeypatch.setenv(STRICT_ENVIRONMENT, "1")
    seeded(PLAIN, tmp_path)
    code, out = cli_code_out("run", str(PLAIN), "-o", str(tmp_path / "strict.h5"), *args)
    assert code != 0 and names[0] in out and "outside its contract" in out, out

