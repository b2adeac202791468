"""The API functions behind the commands that had none (`equations`, `workprecision`,
`plot`, `animate`, `batch`, `cache`): each command prints what its function returns, and
the refusals the commands made before any work are the functions' own.
"""

from __future__ import annotations

import pytest

import cdyn
from cdyn.engine.api.workprecision import default_methods
from tests.cases import PENDULUM
from tests.helpers import ROOT, cli, write_spec

EX04 = ROOT / "specs" / "workprecision" / "ex04a_closed_form.yaml"


def test_every_command_has_its_api_function():
    for name in ("check", "equations", "run", "equilibria", "continuation", "sweep", "batch",
                 "workprecision", "plot", "plots", "animate", "cache_info", "clear_cache"):
        assert callable(getattr(cdyn, name)) and name in cdyn.__all__


def test_equations_is_what_cdyn_equations_prints(tmp_path):
    spec = write_spec(tmp_path, PENDULUM)
    for flags, keywords in (([], {}), (["--latex", "--multipliers"],
                                       {"latex": True, "multipliers": True})):
        res = cli("equations", spec, *flags)
        assert res.exit_code == 0
        assert res.stdout == cdyn.equations(spec, **keywords) + "\n"
    # the pendulum's constraint x**2 + y**2 - 1 differentiated twice gives A = [2x, 2y]
    assert "2*x" in cdyn.equations(spec) and "2*y" in cdyn.equations(spec)


def test_workprecision_defaults_are_one_explicit_and_one_implicit_method():
    """DOP853 and Radau, the study's defaults, come from the method records."""
    assert default_methods() == ["DOP853", "Radau"]


def test_workprecision_default_study_and_its_table(tmp_path):
    """Without methods / formulations (and none in the spec): DOP853 and Radau on the
    standard formulation, one row per tolerance."""
    spec = write_spec(tmp_path, PENDULUM)
    found = cdyn.workprecision(spec, tolerances="1e-5,1e-7", t_end=0.5)
    assert [(r.method, r.formulation, r.rtol) for r in found.rows] == [
        ("DOP853", "standard", 1e-5), ("DOP853", "standard", 1e-7),
        ("Radau", "standard", 1e-5), ("Radau", "standard", 1e-7)]
    assert all(r.atol == r.rtol for r in found.rows)  # atol_ratio 1 by default
    assert [row["method"] for row in found.document["rows"]] == ["DOP853"] * 2 + ["Radau"] * 2
    assert "DOP853" in found.table() and "Radau" in found.table()


def test_workprecision_refuses_before_any_run(tmp_path):
    spec = write_spec(tmp_path, PENDULUM)
    with pytest.raises(cdyn.OptionError, match=r"^t_end: must be a finite number, got inf$"):
        cdyn.workprecision(spec, t_end=float("inf"))
    with pytest.raises(cdyn.UsageError, match="--components: must be q, q_dot or all"):
        cdyn.workprecision(spec, components="p")
    with pytest.raises(cdyn.UsageError, match="--reference-digits: must be between 16"):
        cdyn.workprecision(spec, reference_digits=8)
    with pytest.raises(cdyn.UsageError, match="is an input of this command"):
        cdyn.workprecision(spec, output=spec)
    res = cli("workprecision", spec, "--t-end", "inf")
    assert res.exit_code == 2 and res.stderr.strip() == \
        "error: --t-end: must be a finite number, got inf"


def test_plots_is_the_list_cdyn_plot_prints():
    res = cli("plot", "--list")
    assert res.exit_code == 0
    names = [line.split()[0] for line in res.stdout.splitlines()]
    assert names == list(cdyn.plots()) and names == sorted(names)
    assert all(cdyn.plots().values())  # each with its summary line


def test_plot_needs_an_output_and_key_value_options(tmp_path):
    with pytest.raises(cdyn.UsageError, match=r"^plot: -o OUTPUT.png is required$"):
        cdyn.plot("fig01a", [], None)
    with pytest.raises(cdyn.UsageError, match=r"^--option: expected KEY=VALUE, got 'view'$"):
        cdyn.plot("fig01a", [], tmp_path / "f.png", ["view"])


def test_batch_refuses_a_bad_task_and_an_output_that_is_a_spec(tmp_path):
    spec = write_spec(tmp_path, PENDULUM)
    with pytest.raises(cdyn.UsageError, match=r"^--task: expected one of run, equilibria, "
                                              r"got 'walk'$"):
        cdyn.batch([spec], tmp_path / "out", task="walk")
    with pytest.raises(cdyn.UsageError, match="is an input of this command"):
        cdyn.batch([spec], spec)


def test_batch_runs_each_spec(tmp_path):
    spec = write_spec(tmp_path, PENDULUM.replace("t_end: 6", "t_end: 0.2"))
    done = cdyn.batch([spec], tmp_path / "out", workers=1)
    assert done.exit_code == 0 and done.counts.get("ok") == 1
    assert len(done.rows) == 1


def test_cache_info_is_what_cdyn_cache_info_prints():
    info = cdyn.cache_info()
    res = cli("cache", "info")
    assert res.exit_code == 0
    assert f"folder    {info['folder']}" in res.stdout
    assert f"installed: {info['installed']}" in res.stdout
