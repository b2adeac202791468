"""The compiled constraint solves over A's nonzeros (csrc/uk_project.c's envelope path,
uk_acceleration's sparse loops) and the driver calls bounded in wall time.

The envelope path factors A M^-1 A^T once per projection on its envelope instead of the
dense Gram matrix of every Newton iteration; it must give the dense path's results to
tolerance (both iterate to rounding on the same manifold) and leave the chain's links at
their length L (the closed-form constraint). The path is forced both ways on one model
through cdyn_set_envelope_min_m. The chunk timer must end a C call after ~chunk_s even
when one chunk of steps would take seconds (Radau on the chain at N = 100: ~16 ms a step,
100 steps in its first chunk), so that max_wall_time and SIGTERM are honoured at once.
"""

from __future__ import annotations

import contextlib
import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.api.running import run
from cdyn.engine.compiled.drivers import drivers
from cdyn.engine.compiled.toolchain import compiler
from tests.benchmarks.chain import chain_spec

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
CDYN = str(Path(sys.executable).with_name("cdyn"))
#: Never the envelope path / always it (cdyn_set_envelope_min_m's threshold).
DENSE_ONLY, ENVELOPE_ALWAYS = 10**9, 0


@contextlib.contextmanager
def envelope_threshold(m: int):
    lib = drivers().lib
    previous = lib.cdyn_set_envelope_min_m(m)
    try:
        yield
    finally:
        lib.cdyn_set_envelope_min_m(previous)


def link_lengths(q: np.ndarray) -> np.ndarray:
    """|p_k - p_{k-1}| of every link at every sample (p_0 = the pivot), q (samples, 2N)."""
    p = q.reshape(len(q), -1, 2)
    p = np.concatenate([np.zeros((len(q), 1, 2)), p], axis=1)
    return np.linalg.norm(np.diff(p, axis=1), axis=2)


@pytest.mark.parametrize("mass", ["unit", "diagonal"])
def test_envelope_projection_matches_the_dense_path(tmp_path, mass):
    spec = tmp_path / "chain.yaml"
    spec.write_text(chain_spec(12, t_end=1.0, rtol=1e-10, atol=1e-12, mass=mass))
    results = {}
    for name, threshold in (("dense", DENSE_ONLY), ("envelope", ENVELOPE_ALWAYS)):
        with envelope_threshold(threshold):
            results[name] = run(spec, backend="compiled", formulation="projection")
        assert results[name].status == "ok"
        assert np.max(np.abs(link_lengths(results[name].q) - 1.0)) < 1e-9
    dense, envelope = results["dense"], results["envelope"]
    # the projection's solves: dense Gram matrices on one side only (the right-hand side
    # solves on the envelope whatever the threshold, as before)
    assert "dense Cholesky" in dense.solver["constraint_solve"]
    assert envelope.solver["constraint_solve"].startswith("envelope Cholesky (")
    assert "dense" not in envelope.solver["constraint_solve"]
    assert envelope.solver["n_projections"] == dense.solver["n_projections"] > 0
    scale = 1.0 + np.max(np.abs(dense.q))
    assert np.max(np.abs(envelope.q - dense.q)) < 1e-8 * scale
    assert np.max(np.abs(envelope.q_dot - dense.q_dot)) < 1e-7 * scale


def test_chain_reports_the_envelope_path_by_default(tmp_path):
    result = run(CHAIN, overrides={"N": 10}, backend="compiled")
    assert result.status == "ok"
    assert result.solver["constraint_solve"].startswith("envelope Cholesky (")


def _load_budget(seconds: float) -> float:
    """seconds on an idle machine; a shared one runs each process at ncpu/load of a core."""
    return seconds * max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


@pytest.mark.slow
def test_wall_time_budget_honoured_within_the_first_chunk(tmp_path):
    # 100 Radau steps of ~16 ms: without the C chunk timer the first call ran ~1.6 s
    budget = 0.3
    spec = tmp_path / "chain.yaml"
    spec.write_text(CHAIN.read_text().replace(
        "simulate: {t_end: 1,", f"simulate: {{max_wall_time: {budget}, t_end: 1,"))
    run(spec, overrides={"N": 100}, backend="compiled", method="Radau", t_end=0.01)
    result = run(spec, overrides={"N": 100}, backend="compiled", method="Radau", t_end=1e3)
    assert result.status == "failed"
    assert result.solver["t_reached"] < 1e3
    assert result.solver["integrate_s"] < budget + _load_budget(0.5)


@pytest.mark.slow
def test_sigterm_stops_a_large_chain_within_a_second(tmp_path):
    out = tmp_path / "chain.h5"
    cmd = [CDYN, "run", str(CHAIN), "--set", "N=100", "--method", "Radau", "--t-end", "1e3",
           "--backend", "compiled", "-o", str(out)]
    subprocess.run([*cmd[:-2], "--t-end", "0.01", "-o", str(tmp_path / "warm.h5"), "-q"],
                   check=True)
    master, slave = pty.openpty()  # the progress line says the integration has started
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    try:
        seen, deadline = b"", time.monotonic() + 300
        while b" t = " not in seen:
            assert proc.poll() is None and time.monotonic() < deadline, seen
            if select.select([master], [], [], 0.05)[0]:
                seen += os.read(master, 4096)
        sent = time.perf_counter()
        proc.send_signal(signal.SIGTERM)
        while proc.poll() is None:
            if select.select([master], [], [], 0.01)[0]:
                with contextlib.suppress(OSError):
                    os.read(master, 4096)
        latency = time.perf_counter() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        os.close(master)
    print(f"stopped {latency:.3f} s after SIGTERM")
    assert proc.returncode == 143
    assert latency < _load_budget(1.0)
