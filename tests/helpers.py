"""Plain helpers shared by the test folders (not a test module: it collects nothing).

Where the repository's files are, how a test writes a spec, calls the CLI in-process or as
a process, and reads a result file back with h5py (independently of the engine's readers).
Fixtures live in ``tests/conftest.py``; the spec layer's problem-line helpers in
``tests/spec/helpers.py``; spec texts run by several folders in ``tests/cases.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
from typer.testing import CliRunner, Result

from cdyn.cli.main import app

#: The repository root (tests/ sits directly below it).
ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
PAPER_SPECS = SPECS / "paper"
STIFF_SPECS = SPECS / "stiff"
FIGURE_SPECS = SPECS / "figures"
WORKPRECISION_SPECS = SPECS / "workprecision"
#: The tests/ folder, and tests/data (the bad-input and fault cases).
TESTS = Path(__file__).resolve().parent
DATA = TESTS / "data"

#: The installed `cdyn` entry point next to this interpreter (a str: it is also compared
#: with the command line a result file records).
CDYN = str(Path(sys.executable).with_name("cdyn"))


#: How much slower than idle a shared CI machine may be before a hang guard trips: the guards
#: below catch a hang or a resource bomb (seconds to minutes), not a slow machine.
HANG_GUARD_SLACK = 4.0


def hang_limit(idle_seconds: float) -> float:
    """A wall-time limit for a check that must not hang, scaled to the machine's load.

    ``idle_seconds`` is the generous idle-machine bound; the limit grows with the load per
    core (a 2-core CI machine running the suite beside other jobs is often at load 4-10),
    so it trips on a hang or a resource bomb but not on a busy machine. Speed goals are
    benchmarks (``make bench``), never these limits.
    """
    per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    return idle_seconds * HANG_GUARD_SLACK * max(1.0, per_core)


def write_spec(folder: Path, text: str, name: str = "spec.yaml") -> Path:
    """Write the dedented ``text`` (UTF-8) to ``folder/name``; returns the path."""
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def cli(*args) -> Result:
    """`cdyn ARGS...` in this process (typer's runner); every argument passed as str."""
    return CliRunner().invoke(app, [str(a) for a in args])


def cli_code_out(*args) -> tuple[int, str]:
    """(exit code, output) of :func:`cli`."""
    result = cli(*args)
    return result.exit_code, result.output


def cli_ok(*args) -> str:
    """The output of :func:`cli`, which must exit 0."""
    result = cli(*args)
    assert result.exit_code == 0, f"cdyn {' '.join(map(str, args))}: {result.output}"
    return result.output


def cdyn_process(*args, env: dict | None = None,
                 timeout: float | None = None) -> subprocess.CompletedProcess:
    """`cdyn ARGS...` as a separate process, text output captured."""
    return subprocess.run([CDYN, *map(str, args)], capture_output=True, text=True, env=env,
                          timeout=timeout)


def read_result(path: Path) -> dict:
    """A `cdyn run` result file read with h5py (not with the engine's reader).

    Keys: ``attrs`` (root attributes), ``status``, ``t`` (N,), ``q`` and ``q_dot`` (N, n);
    when present: ``params`` (the parameter values, from JSON), ``metrics`` and ``solver``
    (attribute dicts), ``invariants`` and ``residuals`` (name -> array), ``phi`` (N, m:
    the holonomic residuals) and ``q_recovered`` (N, n).
    """
    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        out = {"attrs": attrs, "status": attrs.get("status"),
               "t": f["t"][()], "q": f["q"][()], "q_dot": f["q_dot"][()]}
        if "parameters" in attrs:
            out["params"] = json.loads(attrs["parameters"])
        for group in ("metrics", "solver"):
            if group in f:
                out[group] = dict(f[group].attrs)
        for group in ("invariants", "residuals"):
            if group in f:
                out[group] = {k: f[group][k][()] for k in f[group]}
        if "residuals/holonomic" in f:
            out["phi"] = f["residuals/holonomic"][()]
        if "q_recovered" in f:
            out["q_recovered"] = f["q_recovered"][()]
    return out


def kill_after_checkpoint(args: list, ckpt: Path, segment: int) -> None:
    """Start `cdyn run ARGS`, wait until its checkpoint ``ckpt`` has reached ``segment``,
    then kill -9 it (as a crashed or preempted job would end)."""
    from cdyn.engine.io.hdf5 import open_result

    proc = subprocess.Popen([CDYN, "run", *map(str, args), "-q"], stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if ckpt.exists():
                try:
                    with open_result(ckpt, "cdyn.checkpoint") as f:
                        if int(f.attrs["segment"]) >= segment:
                            break
                except Exception:  # noqa: BLE001 (renamed under us: try again)
                    pass
            time.sleep(0.01)
        assert proc.poll() is None, "the run finished before it could be killed"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL


def compiled_residual_inputs(monkeypatch, spec, **run_kwargs):
    """(the LibraryModel, p, t, q, q_dot) that a compiled ``cdyn.run`` of ``spec`` hands to
    its residual check (``run_kwargs`` go to the run), caught by a spy on
    ``simulate.residual_check``."""
    import numpy as np

    import cdyn
    from cdyn.engine.run import postprocess, simulate

    seen = {}

    def spy(model, p, data, rtol, atol, formulation):
        seen.update(model=model, p=p, t=np.asarray(data["t"][:], dtype=float),
                    q=np.asarray(data["q"][:], dtype=float),
                    q_dot=np.asarray(data["q_dot"][:], dtype=float))
        return postprocess.residual_check(model, p, data, rtol, atol, formulation)

    monkeypatch.setattr(simulate, "residual_check", spy)
    result = cdyn.run(spec, backend="compiled", **run_kwargs)
    assert result.status == "ok" and "model" in seen
    assert hasattr(seen["model"], "constraint_jacobian_max")  # the compiled library's
    return seen["model"], seen["p"], seen["t"], seen["q"], seen["q_dot"]

