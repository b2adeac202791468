"""Benchmark rows: the phases of a warm whole `cdyn run` of the family chain.

``cdyn run specs/families/chain.yaml --set N=N --t-end 1 -o OUT`` with the family library
and the run's manifest in the cache (one warm-up process first), at N = 300, 1000, 3000
(300 with ``--quick``): the CPU time of each phase (``time.process_time`` around the
function that does it, in the same process: no profiler, which inflates the Python parts),
best of the bench's repeats (of 2 at N = 3000), and the whole process's user + sys time.
The last row is the growth exponent of the whole process from N = 1000 to 3000 (A has
4N - 2 nonzeros: O(nnz) is 1). docs/performance.md, section "The warm whole process of a
large family", has the table before and after.

    python tests/benchmarks/bench_warm_phases.py                 # the rows alone
    python tests/benchmarks/bench_warm_phases.py phases N OUT    # one process's phases (JSON)
    python tests/benchmarks/bench_warm_phases.py compare A.h5 B.h5   # two results, bit for bit
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
SIZES = (300, 1000, 3000)
#: Processes at N = 3000 (each takes seconds of CPU, and more of wall time under load).
LARGE_REPEATS = 2
#: The attributes that differ between two runs of one input (timings, the command line,
#: the digest over them) and HDF5's dimension-scale references.
VOLATILE = {"setup_s", "integrate_s", "stepping_s", "integrate_overhead_s", "total_s",
            "backend_build_s", "command_line", "data_sha256", "DIMENSION_LIST",
            "REFERENCE_LIST"}


def phases(N: int, output: str) -> dict:
    """CPU seconds of each phase of one warm run of the chain at ``N`` in this process."""
    started = time.process_time()
    from cdyn.engine.numeric import dynamics
    from cdyn.engine.run import simulate, warm

    cpu: dict[str, float] = {}

    def wrap(owner, name: str, label: str) -> None:
        fn = getattr(owner, name)

        def timed(*args, **kwargs):
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[label] = cpu.get(label, 0.0) + time.process_time() - t0

        setattr(owner, name, timed)

    wrap(warm, "run_file", "run_file")
    wrap(simulate, "simulate", "simulate")
    wrap(dynamics.ConstrainedDynamics, "calibrate_rank", "rank calibration")
    wrap(simulate, "_integrate", "integration")
    wrap(simulate, "post_process", "post_process")
    wrap(simulate, "_notes", "stiffness audit")
    wrap(simulate, "residual_check", "residual tolerances")
    wrap(simulate, "write_result", "HDF5 write")
    from cdyn.cli.main import main

    sys.argv = ["cdyn", "run", str(CHAIN), "--set", f"N={N}", "--t-end", "1", "-o", output,
                "-q"]
    try:
        main()
    except SystemExit as exc:
        if exc.code:
            raise
    whole = time.process_time() - started
    cpu["start-up"] = whole - cpu["run_file"]
    cpu["warm load"] = cpu.pop("run_file") - cpu["simulate"] - cpu["HDF5 write"]
    cpu.pop("simulate")
    return cpu


def compare(a: str, b: str) -> list[str]:
    """The datasets and attributes (but VOLATILE) of two run files that differ."""
    import h5py
    import numpy as np

    def items(path):
        out = {}
        with h5py.File(path, "r") as f:
            for key, value in f.attrs.items():
                if key not in VOLATILE:
                    out[f"/@{key}"] = np.asarray(value)

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    out[name] = np.asarray(obj[()])
                for key, value in obj.attrs.items():
                    if key not in VOLATILE:
                        out[f"{name}@{key}"] = np.asarray(value)

            f.visititems(visit)
        return out

    x, y = items(a), items(b)
    differ = sorted(set(x) ^ set(y))
    for key in sorted(set(x) & set(y)):
        u, v = x[key], y[key]
        same = u.shape == v.shape and (u.tobytes() == v.tobytes() if u.dtype.kind == "f"
                                       else np.array_equal(u, v))
        if not same:
            differ.append(key)
    return differ


def measure(N: int, repeats: int, workdir: Path, env: dict) -> tuple[float, dict]:
    """(best whole-process CPU, that process's phases) of ``repeats`` warm processes."""
    out = str(workdir / f"warm_phases_{N}.h5")
    subprocess.run([sys.executable, __file__, "phases", str(N), out], env=env, check=True,
                   capture_output=True)  # the warm-up: manifest and library
    best = None
    for _ in range(repeats):
        before = os.times()
        proc = subprocess.run([sys.executable, __file__, "phases", str(N), out], env=env,
                              check=True, capture_output=True, text=True)
        after = os.times()
        whole = (after.children_user - before.children_user
                 + after.children_system - before.children_system)
        if best is None or whole < best[0]:
            best = (whole, json.loads(proc.stdout.strip().splitlines()[-1]))
    return best


def rows(bench) -> None:
    """One row per N (see the module docstring) and the growth exponent."""
    print("Family chain: warm whole `cdyn run`, CPU by phase")
    env = dict(os.environ)
    env["CDYN_CACHE_DIR"] = str(bench.cache())
    whole = {}
    for N in (SIZES[:1] if getattr(bench, "quick", False) else SIZES):
        repeats = LARGE_REPEATS if N >= 3000 else bench.repeats
        cpu, parts = measure(N, repeats, bench.work, env)
        whole[N] = cpu
        bench.row(f"chain N={N}: warm whole process CPU", cpu, "s", "", None,
                  "; ".join(f"{k} {v:.3f}" for k, v in parts.items()))
    if 1000 in whole and 3000 in whole:
        exponent = math.log(whole[3000] / whole[1000]) / math.log(3)
        bench.row("chain warm whole process: exponent 1000->3000", exponent, "", "<= 1.2",
                  exponent <= 1.2, "A has 4N - 2 nonzeros")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "phases":
        print(json.dumps(phases(int(sys.argv[2]), sys.argv[3])))
    elif len(sys.argv) > 1 and sys.argv[1] == "compare":
        differing = compare(sys.argv[2], sys.argv[3])
        print("differing: " + (", ".join(differing) if differing else "none"))
        sys.exit(1 if differing else 0)
    else:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import tempfile

        from bench import Bench

        with tempfile.TemporaryDirectory(prefix="cdyn-bench-") as work:
            rows(Bench(3, Path(work)))
