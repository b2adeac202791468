"""Arguments of the wrong type are refused by name, as TypeError, before any work.

``cdyn.run(123)``, ``run(None)``, ``check(dict)``, ``equilibria(123)`` and
``overrides='k=2'`` raised AttributeError from deep inside the engine, naming nothing the
caller wrote.
"""

from __future__ import annotations

import pytest

import cdyn
from tests.cases import EX01
from tests.helpers import write_spec


@pytest.mark.parametrize("call, argument", [
    (lambda: cdyn.run(123), "spec"),
    (lambda: cdyn.run(None), "spec"),
    (lambda: cdyn.check(dict), "spec"),
    (lambda: cdyn.check({"coordinates": ["x"]}), "spec"),
    (lambda: cdyn.equilibria(123), "spec"),
    (lambda: cdyn.modes(1.5), "spec"),
    (lambda: cdyn.continuation(1.5, "p=0:1"), "spec"),
    (lambda: cdyn.load(123), "path"),
    (lambda: cdyn.sweep(123, grid={"k1": [1.0]}), "spec"),
])
def test_a_spec_argument_of_the_wrong_type_is_named(call, argument):
    with pytest.raises(TypeError, match=rf"^{argument}: expected a spec file's path"):
        call()


def test_overrides_that_are_not_a_mapping_are_named(tmp_path):
    spec = write_spec(tmp_path, EX01)
    for call in (lambda: cdyn.run(spec, overrides="k1=2"),
                 lambda: cdyn.load(spec, overrides=["k1=2"]),
                 lambda: cdyn.check(spec, overrides="k1=2")):
        with pytest.raises(TypeError, match=r"^overrides: expected a mapping"):
            call()


def test_an_output_of_the_wrong_type_is_named(tmp_path):
    spec = write_spec(tmp_path, EX01)
    with pytest.raises(TypeError, match=r"^output: expected a file path"):
        cdyn.run(spec, output=123)


def test_a_sweep_axis_is_counted_before_its_values_are_built(tmp_path):
    """``grid={"k": range(10**7)}`` built every value as text (6.1 GB, 25 s) before the
    200,000-task limit refused it; an endless generator never ended."""
    import itertools
    import resource
    import time

    from cdyn.engine.errors import UsageError

    spec = write_spec(tmp_path, EX01)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tick = time.perf_counter()
    with pytest.raises(UsageError, match="10000000 values exceed the limit of 200000"):
        cdyn.sweep(spec, grid={"k1": range(10**7)}, output=tmp_path / "a")
    with pytest.raises(UsageError, match="more than 200000 values"):
        cdyn.sweep(spec, grid={"k1": itertools.count()}, output=tmp_path / "b")
    assert time.perf_counter() - tick < 30  # ~1 s here, most of it loading the spec
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 300
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
