"""What the spec's `events` cost on the compiled backend: integration time with and without
a `record` event.

The same run twice: Example 1 (specs/paper/ex01, t in [0, 2000], rtol 2.5e-13, DOP853,
compiled) as given, and with one record event appended, the zero crossings of x2 (both
directions: a few hundred events over the run). The events are located on each step's
dense output (csrc/uk_events.c): the step sequence is the same (checked: the step counts
must agree), so the difference is the event functions at the probes, DOP853's extra dense
stages on every step, and the root finding. The same pair on Radau too, on a shorter
horizon. The two variants run interleaved, ``repeats`` times each; the
medians of the runs' own ``integrate_s`` are compared (the setup differs by the event's
code generation, which is not what is measured here).

    python tests/benchmarks/bench_events.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench import ROOT, Bench  # noqa: E402

EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
#: The record event appended to the spec (x2 oscillates about 0 along the run).
EVENT = "events:\n  - {name: x2_zero, when: x2}\n"


def _pair(t_end: float | None = None) -> tuple[str, str]:
    """(Example 1 as given; the same with the record event)."""
    text = EX01.read_text()
    if t_end is not None:
        text = re.sub(r"t_end: \d+", f"t_end: {t_end:g}", text)
    return text, text.replace("name: ex01", "name: ex01_events") + EVENT


def rows(bench: Bench) -> None:
    """Integration time with the record event against without it (see the module)."""
    print("Events: integration time with a record event / without it (Example 1, "
          "compiled; median integrate_s, interleaved)")
    cases = [("Example 1, DOP853", _pair(), ()),
             ("Example 1 (t_end 200), Radau", _pair(200), ("--method", "Radau"))]
    bench.figures["events"] = {}
    for label, texts, extra in cases:
        specs = []
        for k, text in enumerate(texts):
            path = bench.work / f"events_{len(bench.figures['events'])}_{k}.yaml"
            path.write_text(text)
            specs.append(path)
        cache = bench.cache()
        for path in specs:  # build the libraries and warm the caches first
            bench.cdyn_run(path, cache, "--backend", "compiled", *extra)
        times: list[list[float]] = [[], []]
        steps = [0, 0]
        count = 0
        for _ in range(bench.repeats):
            for k, path in enumerate(specs):
                _, summary = bench.cdyn_run(path, cache, "--backend", "compiled", *extra)
                assert summary["status"] == "ok", summary["message"]
                assert summary["solver"]["backend"] == "compiled"
                times[k].append(summary["solver"]["integrate_s"])
                steps[k] = summary["solver"]["n_steps"]
                if k:
                    count = summary["events"]["count"]
        assert steps[0] == steps[1], "events changed the step sequence"
        without, with_ = map(statistics.median, times)
        bench.row(f"{label}: integrate without events", without, "s", "", None,
                  f"{steps[0]} steps")
        bench.row(f"{label}: integrate with a record event", with_, "s", "", None,
                  f"{count} events, same {steps[1]} steps; ratio {with_ / without:.3f}")
        bench.figures["events"][label] = {"without_s": without, "with_s": with_,
                                          "steps": steps[0], "events": count,
                                          "ratio": with_ / without}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cdyn-bench-events-") as work:
        rows(Bench(args.repeats, Path(work)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
