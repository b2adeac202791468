"""Benchmark rows: the cold setup of the family chain, expanded against templated.

The setup of a run of specs/families/chain.yaml at N = 10, 100, 1000, 3000, 10000, each in
its own process with a fresh model cache (``CDYN_CACHE_DIR``), in three phases: reading the
spec (``load_spec``: past N = 20 without writing the family out, engine/spec/family_lazy.py;
the expanded path's model reads its expanded fields, which expand it), the
model (the template path: each template derived once, ``templated_family`` +
``FamilyModel``; the expanded path: ``ConstrainedSystem`` + ``LambdifiedModel``) and the
library (generated, compiled and loaded: ``build_family`` / ``build``, which derives A, b
and the Jacobians of the expanded model). Each row is wall time from
the start of the phases (imports included, not the interpreter's start); its note gives
the CPU time of the process and its compiler (the wall time grows with the machine's
load). The expanded path is timed up to N = 1000 (a
budget of ``EXPANDED_BUDGET_S`` per process; it takes minutes there). A last row checks
that one library file served two N of the same cache.

    python tests/benchmarks/bench_family_setup.py            # the rows alone
    python tests/benchmarks/bench_family_setup.py phases 1000 templated   # one process
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "specs" / "families" / "chain.yaml"
SIZES = (10, 100, 1000, 3000, 10000)
#: Largest N the expanded path is timed at, and its budget per process (seconds).
EXPANDED_MAX_N = 1000
EXPANDED_BUDGET_S = 900.0
#: The goal of the template path: the setup of any N under 2 s.
GOAL_S = 2.0


def phases(N: int, path: str) -> dict:
    """The setup phases of the chain at ``N`` on ``path`` (in this process), seconds."""
    started, cpu = time.perf_counter(), [_cpu()]
    from cdyn.engine.spec.document import load_spec

    spec = load_spec(CHAIN, overrides={"N": str(N)})
    loaded = time.perf_counter()
    cpu.append(_cpu())
    if path == "templated":
        from cdyn.engine.compiled.build import build_family
        from cdyn.engine.model.family_template import templated_family
        from cdyn.engine.numeric.family_model import FamilyModel

        template, why = templated_family(spec)
        if template is None:
            raise SystemExit(f"not templated: {why}")
        model = FamilyModel(spec, template)
        derived = time.perf_counter()
        cpu.append(_cpu())
        library = build_family(model)
    else:
        from cdyn.engine.compiled.build import build
        from cdyn.engine.model.system import ConstrainedSystem
        from cdyn.engine.numeric.lambdified import LambdifiedModel

        model = LambdifiedModel(ConstrainedSystem(spec))
        derived = time.perf_counter()
        cpu.append(_cpu())
        library = build(model)
    built = time.perf_counter()
    cpu.append(_cpu())
    return {"cpu_s": cpu[3], "load_spec_cpu_s": cpu[1] - cpu[0],
            "model_cpu_s": cpu[2] - cpu[1], "library_cpu_s": cpu[3] - cpu[2],
            "N": N, "path": path, "load_spec_s": loaded - started,
            "model_s": derived - loaded, "library_s": built - derived,
            "setup_s": built - started, "library": library.path.name}


def _cpu() -> float:
    """CPU seconds of this process and its finished children (gcc) so far."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def measure(N: int, path: str, cache: Path, python: str = sys.executable,
            budget: float | None = None) -> dict | None:
    """:func:`phases` in a fresh process with the model cache ``cache`` (None past the
    budget)."""
    env = {**os.environ, "CDYN_CACHE_DIR": str(cache)}
    started = time.perf_counter()
    try:
        out = subprocess.run([python, __file__, "phases", str(N), path], env=env,
                             capture_output=True, text=True, check=True, timeout=budget)
    except subprocess.TimeoutExpired:
        return None
    # the whole process: the interpreter's start and exit too
    return {**json.loads(out.stdout.strip().splitlines()[-1]),
            "process_s": time.perf_counter() - started}


def rows(bench) -> None:
    """The setup of each N on both paths (see the module docstring)."""
    print("Family chain: cold setup (fresh cache), spec + model + library, by phase")
    figures = {}
    for N in SIZES:
        for path in ("expanded", "templated"):
            if path == "expanded" and N > EXPANDED_MAX_N:
                continue
            fig = measure(N, path, bench.cache(),
                          budget=EXPANDED_BUDGET_S if path == "expanded" else None)
            if fig is None:
                bench.row(f"chain N={N} {path}: cold setup", EXPANDED_BUDGET_S, "s", "",
                          None, "budget exceeded")
                continue
            goal = path == "templated"
            bench.row(f"chain N={N} {path}: cold setup", fig["setup_s"], "s",
                      f"< {GOAL_S:g} s" if goal else "",
                      fig["setup_s"] < GOAL_S if goal else None,
                      f"process {fig['process_s']:.2f} s; spec {fig['load_spec_s']:.2f} s, "
                      f"model {fig['model_s']:.2f} s, "
                      f"library {fig['library_s']:.2f} s; CPU {fig['cpu_s']:.2f} s: spec "
                      f"{fig['load_spec_cpu_s']:.2f}, model {fig['model_cpu_s']:.2f}, "
                      f"library {fig['library_cpu_s']:.2f} (load average "
                      f"{os.getloadavg()[0]:.1f})")
            figures[f"{path}{N}"] = fig
    cache = bench.cache()
    first, second = (measure(N, "templated", cache) for N in (10, 1000))
    files = sorted(p.name for p in (cache / "models").glob("*.so"))
    one = first["library"] == second["library"] and len(files) == 1
    bench.row("chain N=10 then N=1000: libraries in the cache", len(files), "", "1", one,
              f"N=1000 setup {second['setup_s']:.2f} s on N=10's library")
    figures["one_library"] = {"files": files, "second": second}
    bench.figures["family_setup"] = figures


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "phases":
        print(json.dumps(phases(int(sys.argv[2]), sys.argv[3])))
    else:
        class _Rows:
            workdir = Path(tempfile.mkdtemp(prefix="cdyn-bench-family-"))
            figures: dict = {}

            def cache(self) -> Path:
                return Path(tempfile.mkdtemp(prefix="cache-", dir=self.workdir))

            def row(self, name, value, unit, target="", ok=None, note=""):
                print(f"  {name:<52} {value:>10.3f} {unit:<2} {target:<8} "
                      f"{'' if ok is None else ('ok' if ok else 'MISSED')} {note}")

        rows(_Rows())
