"""A sweep started from a plain script (``python sweep.py``) with and without the
``if __name__ == "__main__":`` guard.

The tutorial's sweep saved as sweep.py and run that way failed: every worker imports the
main script again and re-ran the sweep (two tracebacks, 3/3 tasks "not run"). cdyn now
refuses an unguarded call before any worker starts, naming the line, and the guarded
script runs.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from cdyn.engine.batch.main_guard import unguarded_parallel_call
from tests.cases import EX01

SCRIPT = """\
import cdyn

s = cdyn.sweep("s.yaml", grid={{"k1": [1.0, 2.0]}}, t_end=0.5, workers=2, output="sw")
{tail}
"""


def _script(tmp_path, text):
    (tmp_path / "s.yaml").write_text(EX01)
    path = tmp_path / "sweep.py"
    path.write_text(textwrap.dedent(text))
    return subprocess.run([sys.executable, str(path)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)


def test_unguarded_script_is_refused_before_any_worker_starts(tmp_path):
    done = _script(tmp_path, SCRIPT.format(tail="print(s.exit_code)"))
    assert done.returncode != 0
    assert "sweep.py:3: cdyn.sweep starts worker processes" in done.stderr, done.stderr
    assert 'if __name__ == "__main__":' in done.stderr
    assert not (tmp_path / "sw").exists()  # refused before the folder was made


def test_guarded_script_runs_its_sweep(tmp_path):
    guarded = ("import cdyn\n\nif __name__ == \"__main__\":\n"
               "    s = cdyn.sweep(\"s.yaml\", grid={\"k1\": [1.0, 2.0]}, t_end=0.5, "
               "workers=2, output=\"sw\")\n    print(\"exit\", s.exit_code)\n")
    done = _script(tmp_path, guarded)
    assert done.returncode == 0, done.stderr
    assert "exit 0" in done.stdout
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("source, line", [
    ("import cdyn\ncdyn.sweep('a')\n", 2),
    ("import cdyn as c\nx = 1\nr = c.sweep('a')\n", 3),
    ("from cdyn import sweep as s\nfor k in range(2):\n    s('a')\n", 3),
    ("import cdyn\nif __name__ == '__main__':\n    cdyn.sweep('a')\n", None),
    ("import cdyn\nif '__main__' == __name__:\n    cdyn.sweep('a')\nelse:\n"
     "    cdyn.sweep('b')\n", 5),
    ("import cdyn\ndef main():\n    cdyn.sweep('a')\n", None),
    ("def sweep(x):\n    pass\nsweep(1)\n", None),  # not cdyn's sweep
    ("import cdyn\ncdyn.run('a')\n", None),  # runs in this process only
])
def test_unguarded_calls_are_found_by_reading_the_script(source, line):
    assert unguarded_parallel_call(source) == line
