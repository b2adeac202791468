"""The compiled drivers built once, not per model (bench.py's `drivers` section).

Rows:

- gcc CPU (user + system) of a cold build's two compilations: the model library of
  Example 1 (its generated functions and descriptor, at the model flags) and the drivers
  library (csrc/cdyn_drivers.c at the drivers' flags, once per installation). Target: the
  model's compilation <= 1/10 of the drivers'.
- a cold `cdyn run` of Example 1 (empty cache) / `python -c "import numpy, sympy, h5py"`,
  with the drivers wherever this installation has them (installed by setup.py, else
  compiled into the cache by a first run: done here once beforehand, as every later cold
  model build of that installation finds them). Target <= 2.

Every figure is a median of processes measured in this run.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))
EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"


def gcc_cpu(cmd: list[str]) -> float:
    """User + system CPU seconds of one compiler process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, capture_output=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def rows(bench) -> None:
    from bench import PY, env_with, timed

    from cdyn.engine.compiled import sources
    from cdyn.engine.compiled.constants import CFLAGS
    from cdyn.engine.compiled.toolchain import compiler

    cc = compiler()
    print(f"Compiled drivers built once (load {os.getloadavg()[0]:.1f})")
    if cc is None:
        print("  skipped: no C compiler")
        return
    cmd = [str(Path(sys.executable).with_name("cdyn")), "run", str(EX01), "-o",
           str(bench.work / "ex01.h5"), "--json"]
    first = bench.cache()
    _, out = timed(cmd, env_with(first))  # the drivers found or compiled, once
    origin = json.loads(out)["solver"]["backend_drivers"]
    (model_source,) = (first / "models").glob("*.c")
    unit = sources.CSRC / sources.DRIVERS_UNIT
    model, drivers = [], []
    for _ in range(max(bench.repeats, 3)):
        model.append(gcc_cpu([cc, *CFLAGS, "-o", str(bench.work / "m.so"), str(model_source),
                              "-lm"]))
        drivers.append(gcc_cpu([cc, *sources.DRIVER_COMPILE_FLAGS, *sources.DRIVER_LINK_FLAGS,
                                "-o", str(bench.work / "d.so"), str(unit), "-lm"]))
    m, d = statistics.median(model), statistics.median(drivers)
    bench.row("gcc: ex01 model library", m, "s", "", None,
              f"{len(model_source.read_text().splitlines())} lines")
    bench.row("gcc: drivers library (once)", d, "s")
    bench.row("gcc: model / drivers", m / d, "", "<= 0.1", m / d <= 0.1)
    cold, floor = [], []
    for _ in range(max(bench.repeats, 3)):
        floor.append(timed([PY, "-c", "import numpy, sympy, h5py"])[0])
        cache = bench.cache()
        if origin != "installed":  # the drivers a first run compiled, as later runs find
            (cache / "drivers").mkdir()
            for path in (first / "drivers").glob("*.so"):
                (cache / "drivers" / path.name).write_bytes(path.read_bytes())
        cold.append(timed(cmd, env_with(cache))[0])
    f, c = statistics.median(floor), statistics.median(cold)
    bench.row("ex01 cold cdyn run (model build only)", c, "s", "", None,
              f"drivers {origin} (first run)")
    bench.row("ex01 cold / import numpy, sympy, h5py", c / f, "", "<= 2", c / f <= 2,
              f"floor {f:.2f} s")
    bench.figures["drivers"] = {"gcc_model_s": m, "gcc_drivers_s": d, "cold_s": c,
                                "floor_s": f, "drivers_origin": origin}


if __name__ == "__main__":  # this section alone: python tests/benchmarks/bench_drivers.py
    import tempfile

    sys.path.insert(0, str(HERE))
    from bench import Bench

    with tempfile.TemporaryDirectory(prefix="cdyn-bench-") as work:
        rows(Bench(5, Path(work)))
