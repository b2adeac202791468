"""Fault campaign: under faults cdyn keeps working, loses no earlier result and
never reports a wrong success.

Numerical faults (tests/data/faults/*.yaml, each with its expected fault time derived in
its header) run for every method on both backends: exit 3, status "failed", the message
names the time and the cause. I/O faults run real `cdyn run` processes: kill -9 inside the
write stage (the ``CDYN_FAULT_WRITE_DELAY`` hook of engine/io/hdf5.py holds the writer
there), SIGINT/SIGTERM (stop latency measured), two writers of one file, a reader holding
the file open, a full disk (a 64 KiB tmpfs when mounting is allowed, RLIMIT_FSIZE
always) and a read-only folder.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import pty
import re
import resource
import select
import shutil
import signal
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from cdyn.cli.main import app
from cdyn.engine.compiled.constants import METHODS as COMPILED_METHODS
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.contract.methods import implicit_methods, python_methods
from cdyn.engine.errors import UsageError
from cdyn.engine.io.hdf5 import TMP_PREFIX, WRITE_DELAY_ENV, data_digest, open_result
from cdyn.engine.run.backends import COMPILED, PYTHON
from tests.helpers import CDYN, DATA, hang_limit, write_spec

FAULTS = DATA / "faults"
runner = CliRunner()

SMALL = """
cdyn: 1
name: small
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1}
forces: [-k1*x1, -k2*x2]
constraints:
  holonomic: [x1 - x2**2/2 - g*sin(t)]
initial: {q: {x2: 0.5}, q_dot: {x2: 0.5}}
simulate: {t_end: T_END, rtol: 1e-10, atol: 1e-12}
output: {samples: SAMPLES}
"""


def small_spec(tmp_path: Path, t_end: float = 2, samples: int = 101,
               name: str = "small.yaml") -> Path:
    return write_spec(tmp_path, SMALL.replace("T_END", str(t_end)).replace("SAMPLES", str(samples)),
                      name)


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(TMP_PREFIX))


def digest(path: Path) -> str:
    with open_result(path, "cdyn.run") as f:
        return data_digest(f)


# --- numerical faults ----------------------------------------------------------------------
def _nan_log_contact_time() -> float:
    """t* with x(t*) = 0 for x'' = log(x), x(0) = 1, x'(0) = -2 (scipy, not cdyn)."""
    def hit(t, s):
        return s[0] - 1e-12
    hit.terminal = True
    sol = solve_ivp(lambda t, s: [s[1], np.log(max(s[0], 1e-300))], (0, 3), [1.0, -2.0],
                    method="DOP853", rtol=1e-12, atol=1e-14, events=hit)
    return float(sol.t_events[0][0])


#: spec -> (fault time, pattern the message's cause must match,
#:          {(backend, method): strict-xfail reason} for the combinations that miss it)
CASES = {
    "blowup_cubic": (1.0, r"step size is less than spacing|not finite|max_steps", {}),
    "nan_log": (_nan_log_contact_time(), r"not finite \(NaN/Inf\)", {}),
    "step_collapse": (1.0, r"step size is less than spacing|not finite", {}),
    "singular_mass_sphere": (1.0, r"mass matrix", {}),
    # Regression: Python Radau and both compiled methods stopped on max_steps
    # approaching the collapse with no word about A; the failure's last state is now
    # diagnosed ("near a rank loss", sigma ratio below 5e-2), on the compiled backend too.
    "rank_loss_shrinking_circle": (1.0, r"rank", {}),
}

COMBOS = [(PYTHON, m) for m in python_methods()] + [(COMPILED, m) for m in COMPILED_METHODS]


def _case_params():
    for case, (_, _, xfails) in sorted(CASES.items()):
        for backend, method in COMBOS:
            xfail = xfails.get((backend, method))
            marks = [pytest.mark.xfail(strict=True, reason=xfail)] if xfail else []
            if backend == PYTHON and method in implicit_methods():
                marks.append(pytest.mark.slow)  # 1-7 s each near the singularities
            yield pytest.param(case, backend, method, id=f"{case}-{backend}-{method}",
                               marks=marks)


@pytest.mark.skipif(compiler() is None, reason="no C compiler for the compiled "
                    "backend")
@pytest.mark.parametrize("case, backend, method", list(_case_params()))
def test_numerical_fault_is_reported_with_time_and_cause(tmp_path, case, backend, method):
    t_fault, cause, _ = CASES[case]
    out = tmp_path / "f.h5"
    # The spec's max_wall_time is a guard against a run that never reaches its fault; a
    # loaded machine (load 11 on 2 cores) made Python Radau reach that limit before the
    # fault, so the guard scales with the load like every hang guard of the suite.
    text = (FAULTS / f"{case}.yaml").read_text()
    limit = re.search(r"max_wall_time: (\d+)", text)
    text = text.replace(limit.group(0),
                        f"max_wall_time: {hang_limit(float(limit.group(1)) / 4):.0f}")
    spec = write_spec(tmp_path, text, f"{case}.yaml")
    res = runner.invoke(app, ["run", str(spec), "-o", str(out), "--json",
                              "--method", method, "--backend", backend])
    assert res.exit_code == 3, res.output
    summary = json.loads(res.output)
    assert summary["solver"]["backend"] == backend and summary["solver"]["method"] == method
    message = summary["message"]
    assert summary["status"] == "failed", message
    found = re.search(r"t=([-+0-9.eE]+)", message)
    assert found, message
    assert t_fault - 0.05 <= float(found.group(1)) <= t_fault + 1e-6, message
    with open_result(out, "cdyn.run") as f:
        assert f.attrs["status"] == "failed" and f.attrs["message"] == message
        assert np.all(np.isfinite(f["q"][()])) and np.all(np.isfinite(f["q_dot"][()]))
        assert f["t"][-1] <= t_fault + 1e-6
    assert re.search(cause, message), message
    assert temporaries(tmp_path) == []


# --- kill -9 inside the write ----------------------------------------------------------------
def _wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def test_kill9_during_write_keeps_earlier_result_and_temp_is_cleaned(tmp_path):
    spec = small_spec(tmp_path)
    out = tmp_path / "r.h5"
    assert subprocess.run([CDYN, "run", str(spec), "-o", str(out), "-q"]).returncode == 0
    before = digest(out)
    # The second run writes other data (k1 = 3) and is held inside its write stage.
    env = {**os.environ, WRITE_DELAY_ENV: "60"}
    proc = subprocess.Popen([CDYN, "run", str(spec), "-o", str(out), "-q", "--set", "k1=3"],
                            env=env, stderr=subprocess.DEVNULL)
    try:
        stray = _wait_for(lambda: temporaries(tmp_path), 60, "the writer's temporary file")
        time.sleep(0.3)  # the datasets are in; the writer sleeps before 'complete'
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert digest(out) == before  # the earlier result, bit for bit in its data
    # The half-written temporary is never accepted as a result by a cdyn reader.
    with pytest.raises(UsageError, match="incomplete|not an HDF5 file"):
        with open_result(tmp_path / stray[0], "cdyn.run"):
            pass
    res = subprocess.run([CDYN, "plot", "fig02_drift", str(tmp_path / stray[0]), "-o",
                          str(tmp_path / "p.png")], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    # The next write removes it (its writer's pid is gone).
    assert subprocess.run([CDYN, "run", str(spec), "-o", str(out), "-q"]).returncode == 0
    assert temporaries(tmp_path) == []
    assert digest(out) == before


def test_result_without_complete_flag_is_refused(tmp_path):
    path = tmp_path / "fake.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "cdyn.run"
        f["t"] = np.zeros(3)
    with pytest.raises(UsageError, match="incomplete"):
        with open_result(path, "cdyn.run"):
            pass
    (tmp_path / "cut.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    with pytest.raises(UsageError, match="not an HDF5 file"):
        with open_result(tmp_path / "cut.h5", "cdyn.run"):
            pass


# --- signals ------------------------------------------------------------------------------
LONG = SMALL.replace("T_END", "1e9").replace("SAMPLES", "401")


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
@pytest.mark.parametrize("backend", [PYTHON, COMPILED])
@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_signal_stop_latency_under_a_second(tmp_path, backend, signame, code):
    """test_run.py checks the partial result; this measures signal -> process exit."""
    spec = tmp_path / "long.yaml"
    spec.write_text(LONG)
    out = tmp_path / "i.h5"
    # stderr on a pseudo-terminal: the progress line ("t = ...") says the integration
    # has started, however long the derivation took on a loaded machine.
    master, slave = pty.openpty()
    proc = subprocess.Popen([CDYN, "run", str(spec), "-o", str(out), "--backend", backend],
                            stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    try:
        seen, deadline = b"", time.monotonic() + 120
        while b" t = " not in seen:
            assert proc.poll() is None and time.monotonic() < deadline, seen
            if select.select([master], [], [], 0.2)[0]:
                seen += os.read(master, 4096)
        time.sleep(0.5)
        sent = time.perf_counter()
        proc.send_signal(getattr(signal, signame))
        while proc.poll() is None:  # keep draining the terminal while it stops
            if select.select([master], [], [], 0.01)[0]:
                with contextlib.suppress(OSError):
                    os.read(master, 4096)
        latency = time.perf_counter() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        os.close(master)
    # 1 s on an idle machine; on a shared one every process runs at ncpu/load of a core
    budget = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    print(f"{backend} {signame}: stopped {latency:.3f} s after the signal (budget "
          f"{budget:.2f} s at load {os.getloadavg()[0]:.1f})")
    assert proc.returncode == code
    assert latency < budget
    with open_result(out, "cdyn.run") as f:
        assert f.attrs["status"] == "interrupted"
    assert temporaries(tmp_path) == []


@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_signal_during_write_keeps_earlier_result(tmp_path, signame, code):
    spec = small_spec(tmp_path)
    out = tmp_path / "r.h5"
    assert subprocess.run([CDYN, "run", str(spec), "-o", str(out), "-q"]).returncode == 0
    before = digest(out)
    env = {**os.environ, WRITE_DELAY_ENV: "60"}
    proc = subprocess.Popen([CDYN, "run", str(spec), "-o", str(out), "-q", "--set", "k1=3"],
                            env=env, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: temporaries(tmp_path), 60, "the writer's temporary file")
    sent = time.perf_counter()
    proc.send_signal(getattr(signal, signame))
    try:
        _, stderr = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        # Regression: a signal whose handler fired inside a weakref callback was
        # swallowed and the write ran on; it is now kept and raised before the rename.
        proc.kill()
        proc.communicate()
        raise
    assert time.perf_counter() - sent < hang_limit(1.0)
    assert proc.returncode == code, stderr
    assert f"interrupted by {signame} during the write" in stderr
    assert len(stderr.strip().splitlines()) == 1
    assert digest(out) == before
    assert temporaries(tmp_path) == []


# --- concurrent writers, open readers ---------------------------------------------------------
def test_two_writers_of_one_file_last_rename_wins(tmp_path):
    spec = small_spec(tmp_path, t_end=5, samples=2001)
    out = tmp_path / "r.h5"
    procs = [subprocess.Popen([CDYN, "run", str(spec), "-o", str(out), "-q", "--set",
                               f"k1={k}", "--backend", "python"]) for k in (1, 2)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    with open_result(out, "cdyn.run") as f:
        k1 = json.loads(f.attrs["parameters"])["k1"]
        assert k1 in (1.0, 2.0)
        assert f.attrs["data_sha256"] == data_digest(f)  # one writer's data, whole
    assert temporaries(tmp_path) == []


def test_reader_holding_the_file_keeps_its_old_data(tmp_path):
    spec = small_spec(tmp_path)
    out = tmp_path / "r.h5"
    assert subprocess.run([CDYN, "run", str(spec), "-o", str(out), "-q"]).returncode == 0
    reader = h5py.File(out, "r")
    try:
        old_q = reader["q"][()]
        old = data_digest(reader)
        res = subprocess.run([CDYN, "run", str(spec), "-o", str(out), "-q", "--set", "k1=3"],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr  # no lock conflict: it wrote another inode
        np.testing.assert_array_equal(reader["q"][()], old_q)
        assert data_digest(reader) == old
    finally:
        reader.close()
    with open_result(out, "cdyn.run") as f:
        assert json.loads(f.attrs["parameters"])["k1"] == 3.0
        assert data_digest(f) != old
    assert os.path.getsize(out) > 0


# --- full disk, read-only folder ---------------------------------------------------------------
def _can_mount() -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    probe = Path("/tmp") / f"cdyn-mount-probe-{os.getpid()}"
    probe.mkdir(exist_ok=True)
    try:
        ok = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(probe)],
                            capture_output=True).returncode == 0
        if ok:
            subprocess.run(["umount", str(probe)], check=True)
        return ok
    finally:
        probe.rmdir()


CAN_MOUNT = _can_mount()


@pytest.fixture
def tiny_tmpfs(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], check=True)
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=True)


def _assert_write_refused(res, out: Path, before: str, reason: str):
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: cannot write {out}: {reason}"), \
        res.stderr
    assert digest(out) == before
    assert temporaries(out.parent) == []


@pytest.mark.skipif(not CAN_MOUNT, reason="mounting a tmpfs needs root with CAP_SYS_ADMIN")
def test_disk_full_tmpfs(tmp_path, tiny_tmpfs):
    out = tiny_tmpfs / "r.h5"
    assert subprocess.run([CDYN, "run", str(small_spec(tmp_path, samples=11)), "-o", str(out),
                           "-q", "--backend", "python"]).returncode == 0
    before = digest(out)
    res = subprocess.run([CDYN, "run", str(small_spec(tmp_path, samples=20001, name="b.yaml")),
                          "-o", str(out), "-q", "--backend", "python"],
                         capture_output=True, text=True)
    _assert_write_refused(res, out, before, "No space left on device")


def test_file_size_limit_efbig(tmp_path):
    """RLIMIT_FSIZE makes write() fail with EFBIG (Python ignores SIGXFSZ), for any user."""
    out = tmp_path / "r.h5"
    assert subprocess.run([CDYN, "run", str(small_spec(tmp_path, samples=11)), "-o", str(out),
                           "-q", "--backend", "python"]).returncode == 0
    before = digest(out)

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))

    res = subprocess.run([CDYN, "run", str(small_spec(tmp_path, samples=20001, name="b.yaml")),
                          "-o", str(out), "-q", "--backend", "python"], preexec_fn=limit,
                         capture_output=True, text=True)
    _assert_write_refused(res, out, before, "File too large")


@pytest.mark.skipif(os.geteuid() == 0 and not CAN_MOUNT,
                    reason="root ignores chmod and cannot mount a read-only tmpfs here")
def test_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    out = folder / "r.h5"
    mounted = os.geteuid() == 0
    if mounted:  # root writes through chmod 0o555: use a read-only mount instead
        subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(folder)],
                       check=True)
    try:
        assert subprocess.run([CDYN, "run", str(small_spec(tmp_path)), "-o", str(out),
                               "-q"]).returncode == 0
        before = digest(out)
        if mounted:
            subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)
        else:
            folder.chmod(0o555)
        res = subprocess.run([CDYN, "run", str(small_spec(tmp_path)), "-o", str(out), "-q",
                              "--set", "k1=3"], capture_output=True, text=True)
        reason = "Read-only file system" if mounted else "Permission denied"
        _assert_write_refused(res, out, before, reason)
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], check=True)
        else:
            folder.chmod(0o755)


# --- load: many runs --------------------------------------------------------------------------
def _open_fds() -> set[str]:
    return set(os.listdir("/proc/self/fd"))


def _rss_kb() -> int:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))


@pytest.mark.slow
def test_200_in_process_runs_leak_no_fds_and_little_memory(tmp_path):
    """200 run() calls in one process (what a batch tool does): no file descriptor left
    open (the spools and HDF5 files are closed), RSS grows by less than 50 MB."""
    from cdyn.engine.run.simulate import RunRequest, run
    from cdyn.engine.spec.document import load_spec

    spec = load_spec(small_spec(tmp_path, t_end=1, samples=51))
    run(spec, tmp_path / "warm.h5", RunRequest(backend="python"), progress=False)
    fds, rss = _open_fds(), _rss_kb()
    for i in range(200):
        result = run(spec, tmp_path / f"r{i % 10}.h5", RunRequest(backend="python"),
                     progress=False)
        assert result.status == "ok"
    grown = (_rss_kb() - rss) / 1024
    print(f"200 in-process runs: fds {len(fds)} -> {len(_open_fds())}, RSS +{grown:.1f} MB")
    assert _open_fds() == fds
    assert grown < 50
    assert temporaries(tmp_path) == []


@pytest.mark.skipif(importlib.util.find_spec("cdyn.engine.batch.driver") is None,
                    reason="no `cdyn sweep` (engine/batch/driver.py)")
def test_sweep_of_200_runs_no_failures_no_leaked_processes(tmp_path):
    # ~25 s at load 6 on 2 cores: under the 60 s that would make it a slow test
    """`cdyn sweep` with 200 tasks on the local process pool: every task ok, every result
    complete, no worker or forkserver process outlives the command."""
    # psutil lists the process tree; it is no dependency of cdyn (the dev extra's
    # dask[distributed] brings it): skipped without it
    psutil = pytest.importorskip("psutil")

    spec = small_spec(tmp_path, t_end=1, samples=51)
    folder = tmp_path / "sweep"
    proc = subprocess.Popen([CDYN, "sweep", str(spec), "--grid", "k1=0.5:2:200", "-o",
                             str(folder), "--workers", "2", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen: set[int] = set()
    started = time.monotonic()
    with contextlib.suppress(psutil.NoSuchProcess):
        parent = psutil.Process(proc.pid)
        while proc.poll() is None:
            seen.update(c.pid for c in parent.children(recursive=True))
            time.sleep(0.2)
    _, stderr = proc.communicate(timeout=600)
    elapsed = time.monotonic() - started
    assert proc.returncode == 0, stderr
    results = sorted(folder.glob("task-*.h5"))
    assert len(results) == 200
    for path in results:
        with open_result(path) as f:
            assert f.attrs["status"] == "ok"
    time.sleep(1.0)  # let the pool's processes finish exiting
    alive = [p for p in seen if psutil.pid_exists(p)
             and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    print(f"sweep of 200: {elapsed:.1f} s, {len(seen)} helper processes seen, alive after: "
          f"{alive}")
    assert seen and alive == []
    assert temporaries(folder) == []
