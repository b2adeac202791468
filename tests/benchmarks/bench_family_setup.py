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
that one library file served two N of the same cache. The ring (indexed parameters,
a definition, an invariant's sum) is timed on the template path at the same N.

A spec other than the chain (``--spec specs/families/ring.yaml``) is timed on the
template path alone (``--before PYTHON``: also with another checkout's interpreter, e.g.
main's ``.venv/bin/python``, the same phases in its code):

    python tests/benchmarks/bench_family_setup.py            # the rows alone
    python tests/benchmarks/bench_family_setup.py phases 1000 templated   # one process
    python tests/benchmarks/bench_family_setup.py --spec specs/families/ring.yaml \
        --before /work/main/.venv/bin/python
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
RING = ROOT / "specs" / "families" / "ring.yaml"
SIZES = (10, 100, 1000, 3000, 10000)
#: Largest N the expanded path is timed at, and its budget per process (seconds).
EXPANDED_MAX_N = 1000
EXPANDED_BUDGET_S = 900.0
#: The goal of the template path: the setup of any N under 2 s.
GOAL_S = 2.0


def phases(N: int, path: str, spec_path: Path = CHAIN) -> dict:
    """The setup phases of ``spec_path`` (the chain) at ``N`` on ``path`` (in this
    process), seconds."""
    started, cpu = time.perf_counter(), [_cpu()]
    from cdyn.engine.spec.document import load_spec

    spec = load_spec(spec_path, overrides={"N": str(N)})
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
            budget: float | None = None, spec_path: Path = CHAIN) -> dict | None:
    """:func:`phases` in a fresh process with the model cache ``cache`` (None past the
    budget; a dict with ``error``, the last line of its message, when the setup
    fails: a spec the reader refuses at that N)."""
    env = {**os.environ, "CDYN_CACHE_DIR": str(cache)}
    started = time.perf_counter()
    try:
        out = subprocess.run([python, __file__, "phases", str(N), path, str(spec_path)],
                             env=env, capture_output=True, text=True, timeout=budget)
    except subprocess.TimeoutExpired:
        return None
    if out.returncode:
        return {"error": (out.stderr.strip().splitlines() or ["?"])[-1][:160], "N": N}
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
    for N in SIZES:  # the ring: indexed parameters, a definition, an invariant's sum
        fig = measure(N, "templated", bench.cache(), spec_path=RING)
        if "error" in fig:
            bench.row(f"ring N={N} templated: cold setup", 0.0, "s", "", False, fig["error"])
            continue
        bench.row(f"ring N={N} templated: cold setup", fig["setup_s"], "s",
                  f"< {GOAL_S:g} s", fig["setup_s"] < GOAL_S,
                  f"CPU {fig['cpu_s']:.2f} s: spec {fig['load_spec_cpu_s']:.2f}, model "
                  f"{fig['model_cpu_s']:.2f} (the 2N exact parameter values), library "
                  f"{fig['library_cpu_s']:.2f}")
        figures[f"ring{N}"] = fig
    cache = bench.cache()
    first, second = (measure(N, "templated", cache) for N in (10, 1000))
    files = sorted(p.name for p in (cache / "models").glob("*.so"))
    one = first["library"] == second["library"] and len(files) == 1
    bench.row("chain N=10 then N=1000: libraries in the cache", len(files), "", "1", one,
              f"N=1000 setup {second['setup_s']:.2f} s on N=10's library")
    figures["one_library"] = {"files": files, "second": second}
    bench.figures["family_setup"] = figures


def spec_rows(spec_path: Path, before: str | None) -> None:
    """The cold setup of ``spec_path`` at each N on the template path, CPU seconds by
    phase (``before``: also with that interpreter, its checkout's code)."""
    work = Path(tempfile.mkdtemp(prefix="cdyn-bench-family-"))
    print(f"{spec_path.name}: cold setup (fresh cache), CPU seconds: spec, model, library, "
          "whole process at its end (imports included)")
    for N in SIZES:
        for label, python in (("before", before), ("after", sys.executable)):
            if python is None:
                continue
            fig = measure(N, "templated", Path(tempfile.mkdtemp(dir=work)), python,
                          spec_path=spec_path)
            if "error" in fig:
                print(f"  N={N:<6} {label:<6} refused: {fig['error']}")
                continue
            print(f"  N={N:<6} {label:<6} spec {fig['load_spec_cpu_s']:7.2f}  model "
                  f"{fig['model_cpu_s']:7.2f}  library {fig['library_cpu_s']:7.2f}  "
                  f"whole {fig['cpu_s']:7.2f}  (wall {fig['setup_s']:.2f} s)")


if __name__ == "__main__":
    if len(sys.argv) in (4, 5) and sys.argv[1] == "phases":
        print(json.dumps(phases(int(sys.argv[2]), sys.argv[3],
                                *(Path(a) for a in sys.argv[4:]))))
    elif "--spec" in sys.argv:
        args = sys.argv[1:]
        spec = Path(args[args.index("--spec") + 1]).resolve()
        spec_rows(spec, args[args.index("--before") + 1] if "--before" in args else None)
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
