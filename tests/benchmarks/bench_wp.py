"""Work-precision's work axis on Example 4A (specs/workprecision/ex04a_closed_form.yaml).

DOP853 on the compiled backend, formulation standard, at rtol 1e-4 (5 steps) and 1e-12
(27 steps), run in this process with the study's own `simulate` calls, the two tolerances
interleaved, REPEATS runs each after a warm-up. Rows:

- the fraction of the whole integration time (`integrate_s`) that is stepping
  (`stepping_s`) at each tolerance: the rest is the fixed per-run cost (driver, samples'
  storage, the Python audits of a compiled run);
- how far apart the two tolerances lie on the work axis, before (the whole time, the only
  axis there was) and after (the stepping time): the ratio of the 27-step run's work to the
  5-step run's (the step ratio is 5.4);
- the stepping time with 2 output samples instead of 1001: how much of the stepping is the
  dense output at the sample times.

Figures are medians (and minima, in the note) over the repeats; the load average is in
every note. Run alone: `python tests/benchmarks/bench_wp.py`.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EX04 = ROOT / "specs" / "workprecision" / "ex04a_closed_form.yaml"
REPEATS = 31
TOLERANCES = (1e-4, 1e-12)


def _load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def measure(repeats: int = REPEATS) -> dict:
    """{(samples, rtol): {"stepping": [...], "integrate": [...], "steps": n}}."""
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.run.simulate import RunRequest, simulate
    from cdyn.engine.spec.document import load_spec

    spec = load_spec(EX04)
    specs = {1001: spec, 2: dataclasses.replace(spec, output=dataclasses.replace(
        spec.output, samples=2))}
    model = LambdifiedModel(ConstrainedSystem(spec))
    out: dict = {}
    requests = {rtol: RunRequest(method="DOP853", rtol=rtol, atol=rtol, backend="compiled",
                                 formulation="standard") for rtol in TOLERANCES}
    for samples, s in specs.items():
        for rtol, request in requests.items():
            simulate(s, request, model=model)  # warm-up
            out[samples, rtol] = {"stepping": [], "integrate": [], "steps": 0}
    for _ in range(repeats):
        for samples, s in specs.items():
            for rtol, request in requests.items():  # interleaved
                info = simulate(s, request, model=model).solver_info
                if info["backend"] != "compiled":
                    raise RuntimeError(f"ran on {info['backend']}: {info['backend_note']}")
                entry = out[samples, rtol]
                entry["stepping"].append(info["stepping_s"])
                entry["integrate"].append(info["integrate_s"])
                entry["steps"] = info["n_steps"]
    return out


def rows(bench) -> None:
    print(f"Example 4A work-precision, DOP853 compiled, standard: stepping vs whole time "
          f"({REPEATS} interleaved runs each)")
    previous = os.environ.get("CDYN_CACHE_DIR")
    os.environ["CDYN_CACHE_DIR"] = str(bench.cache())  # the library builds in bench's folder
    try:
        out = measure()
    finally:
        if previous is None:
            os.environ.pop("CDYN_CACHE_DIR", None)
        else:
            os.environ["CDYN_CACHE_DIR"] = previous
    med = statistics.median
    figures = {}
    for rtol in TOLERANCES:
        e = out[1001, rtol]
        fraction = med(s / w for s, w in zip(e["stepping"], e["integrate"], strict=True))
        bench.row(f"ex04a DOP853 rtol {rtol:g}: stepping / integrate", fraction, "",
                  note=f"{e['steps']} steps; stepping {1e3 * med(e['stepping']):.3f} ms "
                  f"(min {1e3 * min(e['stepping']):.3f}), integrate "
                  f"{1e3 * med(e['integrate']):.3f} ms (min {1e3 * min(e['integrate']):.3f});"
                  f" {_load()}")
        figures[f"fraction_{rtol:g}"] = fraction
    loose, tight = out[1001, TOLERANCES[0]], out[1001, TOLERANCES[1]]
    steps = tight["steps"] / loose["steps"]
    for label, key in (("before: integrate_s axis", "integrate"),
                       ("after: stepping_s axis", "stepping")):
        ratio = med(tight[key]) / med(loose[key])
        bench.row(f"ex04a work 27/5 steps, {label}", ratio, "",
                  note=f"min ratio {min(tight[key]) / min(loose[key]):.3f}; step ratio "
                  f"{steps:.2f}; {_load()}")
        figures[f"ratio_{key}"] = ratio
    for rtol in TOLERANCES:
        few, many = out[2, rtol], out[1001, rtol]
        share = 1 - med(few["stepping"]) / med(many["stepping"])
        bench.row(f"ex04a rtol {rtol:g}: stepping share of 1001 samples", share, "",
                  note=f"stepping {1e3 * med(few['stepping']):.3f} ms with 2 samples, "
                  f"{1e3 * med(many['stepping']):.3f} ms with 1001; {_load()}")
        figures[f"sample_share_{rtol:g}"] = share
    bench.figures["workprecision_ex04a"] = figures


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench import Bench

    with tempfile.TemporaryDirectory(prefix="cdyn-bench-wp-") as work:
        rows(Bench(1, Path(work)))
