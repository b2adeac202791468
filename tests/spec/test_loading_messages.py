"""Loading messages say what is wrong with the input.

Before: a directory given as a result said "does not exist" (it exists), a result file one
may not read said "not an HDF5 file", and ``--set k=inf`` (or ``overrides={"k": inf}``)
said "undeclared name 'inf'".
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import pytest

import cdyn
from cdyn.engine.errors import SpecError, UsageError
from cdyn.engine.io.hdf5 import open_result
from cdyn.engine.spec.document import load_spec
from tests.spec.helpers import errors, only

SPEC = "parameters: {k: 1}\ncoordinates: [x]\nforces: [-k*x]\n"


def test_directory_as_result_says_it_is_a_directory(tmp_path: Path):
    with pytest.raises(UsageError, match=r"is a directory, not a result file"):
        with open_result(tmp_path):
            pass


def test_directory_as_spec_says_it_is_a_directory(tmp_path: Path):
    with pytest.raises(SpecError, match=r"file: is a directory, not a spec file"):
        load_spec(tmp_path)


#: An unprivileged user id (nobody, on every Linux machine): root reads any file whatever
#: its mode, so as root the open is tried in a child that gave up root.
NOBODY = 65534


def _message_of_open(result: Path) -> str:
    """The UsageError message of ``open_result(result)``, as a user without root."""
    if os.geteuid() != 0:
        with pytest.raises(UsageError) as info:
            with open_result(result):
                pass
        return str(info.value)
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: no root, no return into pytest
        os.close(read)
        try:
            os.setgid(NOBODY)
            os.setuid(NOBODY)
            with open_result(result):
                message = "opened"
        except UsageError as exc:
            message = str(exc)
        except BaseException as exc:  # noqa: BLE001 (reported to the parent, which fails)
            message = f"unexpected {type(exc).__name__}: {exc}"
        os.write(write, message.encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        message = pipe.read().decode()
    os.waitpid(pid, 0)
    return message


def test_unreadable_result_says_permission_denied(tmp_path: Path):
    folder = Path(tempfile.mkdtemp())
    try:
        folder.chmod(0o755)
        result = folder / "locked.h5"
        cdyn.run(cdyn.load(_write(folder, SPEC)), output=result, t_end=0.1)
        result.chmod(0o000)
        message = _message_of_open(result)
        assert "permission denied" in message, message
        assert "not an HDF5 file" not in message
    finally:
        for path in folder.iterdir():
            path.chmod(0o644)
            path.unlink()
        folder.rmdir()


def _write(folder: Path, text: str) -> Path:
    path = folder / "spec.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "Infinity", math.inf, -math.inf,
                                   math.nan])
def test_non_finite_override_must_be_finite(value, tmp_path: Path):
    with pytest.raises(SpecError) as info:
        cdyn.load(_write(tmp_path, SPEC), overrides={"k": value})
    only(info.value.lines(), None, "--set k", r"^must be finite, got '-?(inf|nan|Infinity)'$",
         source=str(tmp_path / "spec.yaml"))


def test_inf_inside_an_expression_says_values_are_finite():
    only(errors("""\
    coordinates: [x]
    forces: ["-2*inf*x"]
    """), 2, "forces[0]", r"undeclared name 'inf': values must be finite")
