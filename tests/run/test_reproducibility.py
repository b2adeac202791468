"""Reproducibility, provenance and checkpoint/resume of `cdyn run`.

Data are compared by :func:`cdyn.engine.io.hdf5.data_digest` (every dataset's bytes), never
by file bytes, which hold timings.
"""

from __future__ import annotations

import json
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from cdyn.engine.compiled import driver as compiled_driver
from cdyn.engine.compiled.toolchain import compiler
from cdyn.engine.io.hdf5 import data_digest, open_result
from cdyn.engine.run.simulate import RunRequest, checkpoint_path, simulate
from cdyn.engine.spec.document import load_spec_text
from tests.helpers import CDYN, cdyn_process, kill_after_checkpoint, write_spec

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")

SPEC = """
cdyn: 1
name: repro
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1}
forces: [-k1*x1, -k2*x2]
constraints:
  holonomic: [x1 - x2**2/2 - g*sin(t)]
invariants: {E: (x1_dot**2 + x2_dot**2)/2}
initial: {q: {x2: 0.5}, q_dot: {x2: 0.5}}
simulate: {t_end: T_END, rtol: 1e-11, atol: 1e-13}
output: {samples: 401}
"""


def spec_file(tmp_path: Path, t_end: float = 10) -> Path:
    return write_spec(tmp_path, SPEC.replace("T_END", str(t_end)), "repro.yaml")


def cdyn_run(*args, check: int = 0) -> subprocess.CompletedProcess:
    res = cdyn_process("run", *args, "-q")
    assert res.returncode == check, res.stderr
    return res


def attrs(path: Path) -> dict:
    with open_result(path, "cdyn.run") as f:
        out = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        out["digest"] = data_digest(f)
    return out


@needs_cc
@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_rerun_gives_bit_identical_data(tmp_path, backend):
    spec = spec_file(tmp_path)
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    cdyn_run(spec, "-o", a, "--backend", backend)
    cdyn_run(spec, "-o", b, "--backend", backend)
    ra, rb = attrs(a), attrs(b)
    assert ra["digest"] == rb["digest"] == ra["data_sha256"] == rb["data_sha256"]
    assert ra["input_sha256"] == rb["input_sha256"]
    assert a.read_bytes() != b.read_bytes()  # the files differ (timings): data do not
    with h5py.File(a, "r") as f:
        assert f["solver"].attrs["backend"] == backend


def test_provenance_records_input_hash_versions_platform_command(tmp_path):
    import h5py as h5
    import scipy
    import sympy

    from cdyn.engine import __version__

    spec = spec_file(tmp_path, t_end=1)
    out = tmp_path / "p.h5"
    args = [spec, "-o", out, "--set", "k1=2", "--rtol", "1e-9", "--backend", "python"]
    cdyn_run(*args)
    a = attrs(out)
    assert a["command_line"] == " ".join([CDYN, "run", *map(str, args), "-q"])
    assert json.loads(a["overrides"]) == {"k1": "2"}
    # platform.platform() without the processor field (cdyn leaves out its `uname -p`)
    expected = platform.platform()
    processor = platform.processor()
    if processor and processor != platform.machine():
        expected = expected.replace(f"-{processor}", "", 1)
    assert a["platform"] == expected and a["machine"] == platform.machine()
    assert (a["cdyn_version"], a["numpy_version"], a["scipy_version"], a["sympy_version"],
            a["h5py_version"], a["python_version"]) == (
        __version__, np.__version__, scipy.__version__, sympy.__version__, h5.__version__,
        platform.python_version())
    inputs = json.loads(a["input"])
    assert inputs["simulate"]["rtol"] == 1e-9 and inputs["parameters"]["k1"] == (2.0).hex()
    assert a["complete"]
    # The input hash follows every input: spec text, --set, options; nothing else.
    def digest_of(text, sets, request):
        sim = simulate(load_spec_text(text, overrides=sets), request)
        return sim.inputs["input_sha256"]

    text = spec.read_text()
    base = RunRequest(rtol=1e-9, backend="python")
    assert digest_of(text, {"k1": "2"}, base) == a["input_sha256"]
    variants = {digest_of(text, {"k1": "3"}, base),
                digest_of(text, {"k1": "2"}, RunRequest(rtol=1e-8, backend="python")),
                digest_of(text, {"k1": "2"}, RunRequest(rtol=1e-9, t_end=0.5,
                                                        backend="python")),
                digest_of(text + "\n# a comment changes the spec text\n", {"k1": "2"}, base)}
    assert len(variants | {a["input_sha256"]}) == 5
    # The cdyn version is an input (a checkpoint of another version is not resumed).
    assert json.loads(a["input"])["cdyn_version"]


@needs_cc
@pytest.mark.parametrize("backend, t_end, every", [("python", 40, 4), ("compiled", 4000, 400)])
def test_resume_after_kill9_is_bit_identical(tmp_path, backend, t_end, every):
    """Checkpointed run, killed by -9 after its 3rd checkpoint, resumed: the same data as
    the uninterrupted checkpointed run, bit for bit; and the plain run to tolerance."""
    spec = spec_file(tmp_path, t_end=t_end)
    ref, plain, out = tmp_path / "ref.h5", tmp_path / "plain.h5", tmp_path / "out.h5"
    common = ["--backend", backend, "--checkpoint-every", every]
    cdyn_run(spec, "-o", ref, *common)
    assert not checkpoint_path(ref).exists()  # removed once the result holds everything
    kill_after_checkpoint([spec, "-o", out, *common], checkpoint_path(out), 3)
    assert not out.exists()
    with open_result(checkpoint_path(out), "cdyn.checkpoint") as f:
        resumed_at = float(f.attrs["t"])
    assert resumed_at >= 3 * every
    res = cdyn_run(spec, "-o", out, *common, "--resume")
    r_ref, r_out = attrs(ref), attrs(out)
    assert r_out["digest"] == r_ref["digest"]
    assert r_out["resumed_from"] == resumed_at and np.isnan(r_ref["resumed_from"])
    with h5py.File(ref, "r") as a, h5py.File(out, "r") as b:
        for key in ("n_steps", "nfev"):
            assert a["solver"].attrs[key] == b["solver"].attrs[key]
    assert not checkpoint_path(out).exists()
    del res
    # Checkpointing restarts the integrator: equal to a plain run to tolerance, not bitwise.
    cdyn_run(spec, "-o", plain, "--backend", backend)
    with h5py.File(ref, "r") as a, h5py.File(plain, "r") as b:
        assert data_digest(a) != data_digest(b)
        early = a["t"][()] <= 20  # Example 1 (k2 < 0) separates nearby runs later on
        np.testing.assert_allclose(a["q"][()][early], b["q"][()][early], atol=1e-7)


def test_resume_refuses_a_checkpoint_of_another_input(tmp_path):
    spec = spec_file(tmp_path, t_end=40)
    out = tmp_path / "out.h5"
    common = ["--backend", "python", "--checkpoint-every", 4]
    kill_after_checkpoint([spec, "-o", out, *common], checkpoint_path(out), 1)
    res = cdyn_run(spec, "-o", out, *common, "--resume", "--set", "k1=2", check=2)
    assert "was written for another input" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    res = cdyn_run(spec, "-o", out, "--resume", check=2)
    assert "--resume needs --checkpoint-every" in res.stderr
    res = cdyn_run(spec, "-o", out, "--checkpoint-every", "-1", check=2)
    assert "--checkpoint-every: must be a positive number" in res.stderr
    assert checkpoint_path(out).exists() and not out.exists()


def test_resume_without_checkpoint_starts_afresh_and_interrupt_keeps_it(tmp_path):
    """--resume with no checkpoint runs from t_start (what a scheduler's retry needs); a
    SIGTERM'd checkpointed run leaves its partial result and the checkpoint to resume."""
    spec = spec_file(tmp_path, t_end=40)
    out = tmp_path / "out.h5"
    common = ["--backend", "python", "--checkpoint-every", 4]
    cdyn_run(spec, "-o", out, *common, "--resume")
    first = attrs(out)
    assert first["status"] == "ok" and np.isnan(first["resumed_from"])
    out.unlink()
    proc = subprocess.Popen([CDYN, "run", str(spec), "-o", str(out), "-q", *map(str, common)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = checkpoint_path(out)
    deadline = time.monotonic() + 120
    while not ckpt.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    assert attrs(out)["status"] == "interrupted" and ckpt.exists()
    cdyn_run(spec, "-o", out, *common, "--resume")
    assert attrs(out)["digest"] == first["digest"]



@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_sigterm_between_two_segments_keeps_the_partial_result(tmp_path, monkeypatch, backend):
    """A SIGTERM that arrives just after a checkpoint was written, while the next segment's
    integrator is being set up (outside its step loop), still ends the run "interrupted"
    with the segments done so far written and the checkpoint kept, and --resume then gives
    the uninterrupted run's data. (A scheduler's SIGTERM sent as soon as the checkpoint
    appeared used to land there and leave no result at all: "interrupted during setup or
    post-processing; no result written".)"""
    import os

    from cdyn.engine.run import simulate as simulate_module
    from cdyn.engine.run.simulate import run

    if backend == "compiled" and compiler() is None:
        pytest.skip("no C compiler")
    spec = load_spec_text(SPEC.replace("T_END", "12"))
    request = RunRequest(backend=backend)
    whole = tmp_path / "whole.h5"
    assert run(spec, whole, request, progress=False, checkpoint_every=4).status == "ok"
    real = simulate_module.integrate_segments

    def signalled_at_second_segment(integrate, *args):
        calls = []

        def integrate_once(*a):
            calls.append(a[0])
            if len(calls) == 2:  # the first checkpoint is on disk by now
                os.kill(os.getpid(), signal.SIGTERM)
            return integrate(*a)
        return real(integrate_once, *args)

    monkeypatch.setattr(simulate_module, "integrate_segments", signalled_at_second_segment)
    out = tmp_path / "out.h5"
    res = run(spec, out, request, progress=False, checkpoint_every=4)
    assert (res.status, res.exit_code) == ("interrupted", 143)
    partial = attrs(out)
    assert partial["status"] == "interrupted" and "at t=4" in partial["message"]
    with h5py.File(out) as f:
        assert f["t"][-1] < 4  # the first segment's samples, nothing of the second
    assert checkpoint_path(out).exists()
    monkeypatch.setattr(simulate_module, "integrate_segments", real)
    assert run(spec, out, request, progress=False, checkpoint_every=4,
               resume=True).status == "ok"
    assert attrs(out)["digest"] == attrs(whole)["digest"]


# --- load ---------------------------------------------------------------------------------
STREAM_SPEC = SPEC.replace("output: {samples: 401}",
                           "output: {samples: 3001, include: [q_ddot, multipliers]}")


@needs_cc
@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_streamed_write_equals_in_memory_write(tmp_path, monkeypatch, backend):
    """The streamed path (samples and datasets through disk, block by block) writes the
    same data and metrics as the in-memory one; forced here with small blocks."""
    from cdyn.engine.run import stream
    from cdyn.engine.run.simulate import run

    spec = load_spec_text(STREAM_SPEC.replace("T_END", "6"))
    request = RunRequest(backend=backend)
    plain = tmp_path / "plain.h5"
    run(spec, plain, request, progress=False)
    monkeypatch.setattr(stream, "STREAM_MIN_SAMPLES", 100)
    monkeypatch.setattr(stream, "STREAM_BLOCK_ROWS", 257)  # not a divisor of 3001
    # The compiled driver's sample window too: many windows, C pausing at half.
    monkeypatch.setattr(compiled_driver, "STREAM_WINDOW_ROWS", 64)
    streamed = tmp_path / "streamed.h5"
    result = run(spec, streamed, request, progress=False)
    assert result.status == "ok" and result.summary["n_samples"] == 3001
    a, b = attrs(plain), attrs(streamed)
    assert a["digest"] == b["digest"] == b["data_sha256"]
    with h5py.File(plain, "r") as f, h5py.File(streamed, "r") as g:
        assert dict(f["metrics"].attrs) == dict(g["metrics"].attrs)
        assert f["solver"].attrs["n_steps"] == g["solver"].attrs["n_steps"]
        assert g["q"].shape == (3001, 2) and g["t"].shape == (3001,)
        assert g["invariants/E"].shape == (3001,) and g["multipliers"].shape == (3001, 1)


RSS_CHILD = """
import resource, sys
from cdyn.engine.run.simulate import RunRequest, run
from cdyn.engine.spec.document import load_spec_text
from tests.helpers import CDYN, cdyn_process, write_spec
text = sys.stdin.read()
run(load_spec_text(text), sys.argv[1], RunRequest(backend=sys.argv[2]), progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


@pytest.mark.slow
@needs_cc
# Regression: the compiled driver filled one samples array for the whole run
# (peak RSS 131 -> 227 MB for 10^4 -> 10^6 samples; 516 MB with a view per sample). It now
# fills a window that Python empties into the spool (C pauses once it is half full).
@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_peak_rss_flat_in_the_number_of_samples(tmp_path, backend):
    """Peak RSS of a run with 10^6 samples stays within 60 MB of one with 10^4 (measured
    python: 143 -> 158 MB; before streaming 143 -> 558 MB)."""
    peaks = {}
    for samples in (10_000, 1_000_000):
        text = SPEC.replace("T_END", "200").replace("samples: 401", f"samples: {samples}")
        res = subprocess.run([sys.executable, "-c", RSS_CHILD, str(tmp_path / "o.h5"),
                              backend], input=text, capture_output=True, text=True,
                             timeout=1200)
        assert res.returncode == 0, res.stderr
        peaks[samples] = int(res.stdout.split()[-1]) / 1024
    print(f"{backend}: peak RSS {peaks} MB")
    assert peaks[1_000_000] - peaks[10_000] < 60
