"""No command may destroy a user's file: outputs that are inputs, and checkpoint names.

Two ways cdyn once lost a user's file with exit 0 and nothing said:
- ``cdyn run s.yaml -o s.yaml`` (and ``workprecision ... -o s.yaml``) overwrote the spec
  with HDF5;
- after ``run good.yaml -o x.checkpoint.h5``, ``run good.yaml -o x.h5 --checkpoint-every
  0.5`` overwrote that earlier result with a checkpoint and then deleted it.
Every command that writes now refuses (exit 2, the file named) before any work, and a
checkpointed run replaces or deletes only a file carrying the checkpoint marker.
"""

from __future__ import annotations

import os

import pytest

from cdyn.engine.io.output_guard import same_file
from tests.cases import EX01
from tests.helpers import cli_code_out, write_spec

#: Example 1, short: every command below finishes in well under a second.
SHORT = EX01.replace("t_end: 40", "t_end: 1").replace("samples: 401", "samples: 11")


@pytest.fixture()
def spec(tmp_path):
    return write_spec(tmp_path, SHORT, "s.yaml")


@pytest.fixture()
def result(tmp_path, spec):
    out = tmp_path / "r.h5"
    code, text = cli_code_out("run", spec, "-o", out, "-q")
    assert code == 0, text
    return out


def _refused(args, victim, flag="-o"):
    """Run ``args``; it must exit 2, name ``victim``, and leave it byte-identical."""
    before = victim.read_bytes()
    code, text = cli_code_out(*args)
    assert code == 2, text
    assert f"{flag}: " in text and victim.name in text and "is an input" in text, text
    assert "Traceback" not in text
    assert victim.read_bytes() == before


def test_run_refuses_its_spec_as_output(spec):
    _refused(["run", spec, "-o", spec], spec)


def test_run_refuses_its_spec_through_a_link_and_another_spelling(tmp_path, spec):
    link = tmp_path / "link.yaml"
    link.symlink_to(spec)
    _refused(["run", spec, "-o", link], spec)
    _refused(["run", spec, "-o", tmp_path / "." / "s.yaml"], spec)
    hard = tmp_path / "hard.yaml"
    os.link(spec, hard)
    _refused(["run", spec, "-o", hard], spec)


def test_python_api_refuses_its_spec_as_output(spec):
    import cdyn
    from cdyn.engine.errors import UsageError

    before = spec.read_bytes()
    with pytest.raises(UsageError, match="is an input"):
        cdyn.run(spec, output=spec)
    assert spec.read_bytes() == before


@pytest.mark.parametrize("command", [
    ["workprecision", "{spec}", "-o", "{spec}", "--tolerances", "1e-6", "--methods", "RK45"],
    ["equilibria", "{spec}", "-o", "{spec}"],
    ["sweep", "{spec}", "--grid", "k1=1,2", "-o", "{spec}", "-q"],
    ["batch", "{spec}", "-o", "{spec}", "-q"],
])
def test_every_writing_command_refuses_its_spec_as_output(spec, command):
    # equilibria of Example 1 would fail on its time dependence; the refusal comes first
    _refused([a.format(spec=spec) for a in command], spec)


def test_plot_and_animate_refuse_their_input_result_as_output(result):
    _refused(["plot", result, "-o", result], result)
    _refused(["animate", result, "-o", result], result)


def test_checkpointed_run_keeps_an_earlier_result_at_its_checkpoint_name(tmp_path, spec):
    earlier = tmp_path / "x.checkpoint.h5"
    code, text = cli_code_out("run", spec, "-o", earlier, "-q")
    assert code == 0, text
    before = earlier.read_bytes()
    code, text = cli_code_out("run", spec, "-o", tmp_path / "x.h5", "--checkpoint-every",
                              "0.5", "-q")
    assert code == 2, text
    assert "x.checkpoint.h5" in text and "not a cdyn checkpoint" in text, text
    assert earlier.read_bytes() == before
    assert not (tmp_path / "x.h5").exists()


def test_checkpointed_run_keeps_any_other_file_at_its_checkpoint_name(tmp_path, spec):
    other = tmp_path / "x.checkpoint.h5"
    other.write_text("my notes\n")
    code, text = cli_code_out("run", spec, "-o", tmp_path / "x.h5", "--checkpoint-every",
                              "0.5", "-q")
    assert code == 2, text
    assert other.read_text() == "my notes\n"


def test_checkpointed_run_replaces_and_removes_its_own_stale_checkpoint(tmp_path, spec):
    """A checkpoint left by an earlier run (of another input) is cdyn's own: a new run
    without --resume replaces it and removes it when it ends."""
    from cdyn.engine.run.checkpoint import is_checkpoint

    other = write_spec(tmp_path, SHORT.replace("k1: 1", "k1: 2"), "other.yaml")
    ckpt = tmp_path / "x.checkpoint.h5"
    code, text = cli_code_out("run", other, "-o", tmp_path / "x.h5", "--checkpoint-every",
                              "0.25", "--t-end", "0.5", "-q")
    assert code == 0, text
    # the finished run removed its checkpoint; make a stale one as a killed run leaves it
    from cdyn.engine.integrate.trajectory import Trajectory
    from cdyn.engine.run.checkpoint import write_checkpoint

    write_checkpoint(ckpt, "another-input", 1, 0.25, [0.0, 0.5], [0.0, 0.5], Trajectory(),
                     0.0)
    assert is_checkpoint(ckpt)
    code, text = cli_code_out("run", spec, "-o", tmp_path / "x.h5", "--checkpoint-every",
                              "0.5", "-q")
    assert code == 0, text
    assert not ckpt.exists()


def test_same_file_resolves_links_and_missing_files(tmp_path):
    a = tmp_path / "a"
    a.write_text("x")
    (tmp_path / "l").symlink_to(a)
    assert same_file(a, tmp_path / "l")
    assert same_file(tmp_path / "missing", tmp_path / "sub" / ".." / "missing")
    assert not same_file(a, tmp_path / "missing")


def test_output_through_a_symlink_replaces_the_target_and_keeps_the_link(tmp_path, spec,
                                                                          result):
    link = tmp_path / "link.h5"
    link.symlink_to(result.name)
    before = result.read_bytes()
    code, text = cli_code_out("run", spec, "-o", link, "--t-end", "0.5", "-q")
    assert code == 0, text
    assert link.is_symlink() and os.readlink(link) == result.name
    assert result.read_bytes() != before  # the target holds the new run


def test_a_folder_as_output_is_refused_before_the_run(tmp_path, spec):
    code, text = cli_code_out("run", spec, "-o", tmp_path, "-q")
    assert code == 2, text
    assert "is a folder" in text and "Device or resource busy" not in text
