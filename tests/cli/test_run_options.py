"""The run options are declared once (engine/contract/run_options.py): `cdyn run`'s typer
options, `cdyn.run`'s keywords and RunRequest's fields are exactly the records, and a bad
value is refused with one message by the command line (naming the flag) and the API
(naming the keyword), before any spec is read.

The expected messages are written out here, not taken from the records.
"""

from __future__ import annotations

import dataclasses
import inspect

import pytest
import typer

import cdyn
from cdyn.cli.main import app
from cdyn.engine.contract.methods import METHODS
from cdyn.engine.contract.run_options import RUN_OPTIONS
from cdyn.engine.run.request import OptionError, RunRequest
from tests.cases import PENDULUM
from tests.helpers import cli, write_spec

#: Parameters of `cdyn run` that are no run option: the spec, where the result goes, the
#: parameter overrides and what is printed.
CLI_ONLY = {"spec_path", "output", "set_", "json_", "quiet"}
#: Keywords of `cdyn.run` that are no run option.
API_ONLY = {"output", "overrides", "progress", "warn"}

#: A bad value of every run option: (command-line text, API value, the message after the
#: name). The boolean `resume` is a bare flag on the command line (no value to get wrong).
BAD_VALUES = {
    "method": ("Euler", "Euler", "unknown method 'Euler'; expected one of: DOP853, RK45, "
               "Radau, BDF, LSODA, auto"),
    "rtol": ("-1", -1, "must be a positive number, got -1"),
    "atol": ("0", 0.0, "must be a positive number, got 0"),
    "t_end": ("inf", float("inf"), "must be a finite number, got inf"),
    "formulation": ("magic", "magic", "unknown formulation 'magic'; expected one of: auto, "
                    "standard, constraint-velocity, projection, baumgarte"),
    "backend": ("gpu", "gpu", "unknown backend 'gpu'; expected one of: auto, python, "
                "compiled"),
    "sensitivities": ("c,,k", "c,,k", "must name at least one parameter or initial value, "
                      "with no empty name, got 'c,,k'"),
    "checkpoint_every": ("nan", float("nan"), "must be a finite number, got nan"),
    "resume": (None, "yes", "must be true or false, got 'yes'"),
}


def _run_command():
    group = typer.main.get_command(app)
    return group.commands["run"]


def test_the_typer_options_of_run_are_the_records():
    params = {p.name: p for p in _run_command().params}
    assert set(params) - CLI_ONLY == set(RUN_OPTIONS)
    for name, record in RUN_OPTIONS.items():
        assert params[name].opts == [record.flag], name
        assert params[name].help == record.help, name
        assert params[name].default == record.default, name


def test_the_keywords_of_cdyn_run_are_the_records():
    parameters = inspect.signature(cdyn.run).parameters
    keywords = {name: p for name, p in parameters.items()
                if p.kind is inspect.Parameter.KEYWORD_ONLY}
    assert set(keywords) - API_ONLY == set(RUN_OPTIONS)
    for name, record in RUN_OPTIONS.items():
        assert keywords[name].default == record.default, name
    # and the docstring names every keyword with its flag
    for record in RUN_OPTIONS.values():
        assert f"{record.name} : " in cdyn.run.__doc__ and record.flag in cdyn.run.__doc__


def test_run_request_fields_are_the_records_with_a_spec_key():
    fields = [f.name for f in dataclasses.fields(RunRequest)]
    assert fields == [*(o.name for o in RUN_OPTIONS.values() if o.spec_key), "overrides"]
    # each replaces the spec field of its name
    for record in RUN_OPTIONS.values():
        if record.spec_key:
            assert record.spec_key == f"simulate.{record.name}"


def test_every_record_has_a_bad_value_here():
    assert set(BAD_VALUES) == set(RUN_OPTIONS)


@pytest.mark.parametrize("name", list(BAD_VALUES))
def test_a_bad_value_is_refused_with_one_message_by_the_cli_and_the_api(tmp_path, name):
    text, value, message = BAD_VALUES[name]
    # A spec that does not exist: the value is refused before any spec is read.
    missing = tmp_path / "missing.yaml"
    with pytest.raises(OptionError) as caught:
        cdyn.run(missing, output=tmp_path / "out.h5", **{name: value})
    assert str(caught.value) == f"{name}: {message}"
    assert isinstance(caught.value, cdyn.UsageError)
    if text is None:
        return
    flag = RUN_OPTIONS[name].flag
    res = cli("run", missing, "-o", tmp_path / "out.h5", flag, text)
    assert res.exit_code == 2
    assert res.stderr.strip() == f"error: {flag}: {message}"
    assert not (tmp_path / "out.h5").exists()


def test_several_bad_values_are_refused_together(tmp_path):
    res = cli("run", tmp_path / "missing.yaml", "--rtol", "-1", "--method", "Euler")
    assert res.exit_code == 2
    assert res.stderr.splitlines() == [
        "error: --method: unknown method 'Euler'; expected one of: DOP853, RK45, Radau, "
        "BDF, LSODA, auto", "error: --rtol: must be a positive number, got -1"]


def test_api_refuses_bool_as_a_number_and_an_unknown_keyword(tmp_path):
    with pytest.raises(OptionError, match=r"^t_end: must be a number, got True$"):
        cdyn.run(tmp_path / "missing.yaml", t_end=True)
    with pytest.raises(TypeError, match="unexpected keyword argument 'rtl'"):
        cdyn.run(tmp_path / "missing.yaml", rtl=1e-6)


def test_run_help_lists_each_record_help():
    res = cli("run", "--help")
    assert res.exit_code == 0
    flat = " ".join(res.output.split())
    for record in RUN_OPTIONS.values():
        assert record.flag in flat
        assert " ".join(record.help.split()) in flat, record.name


def test_the_method_help_and_choices_come_from_the_method_records():
    assert RUN_OPTIONS["method"].choices == (*METHODS, "auto")
    for name in METHODS:
        assert name in RUN_OPTIONS["method"].help


def test_an_int_option_value_is_one_input_with_its_float(tmp_path):
    """`t_end=1` and `t_end=1.0` are one run input (an int hashed as another input)."""
    spec = write_spec(tmp_path, PENDULUM)
    a = cdyn.run(spec, t_end=1, backend="python")
    b = cdyn.run(spec, t_end=1.0, backend="python")
    assert a.summary["input_sha256"] == b.summary["input_sha256"]
    assert RunRequest(t_end=1).t_end == 1.0 and isinstance(RunRequest(t_end=1).t_end, float)


def test_the_spec_refuses_what_the_records_refuse(tmp_path):
    """The spec's `simulate:` takes its choices and positivity from the same records."""
    text = PENDULUM.replace("simulate: {t_end: 6, rtol: 1e-11, atol: 1e-12}",
                            "simulate: {t_end: 6, rtol: -1, backend: gpu}")
    assert "backend: gpu" in text, "the pendulum case has this simulate: section"
    res = cli("check", write_spec(tmp_path, text))
    assert res.exit_code == 2
    assert "simulate.backend: unknown backend 'gpu'" in res.stderr
    assert "simulate.rtol" in res.stderr
