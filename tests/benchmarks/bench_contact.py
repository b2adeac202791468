"""What unilateral rows cost: the Zeno ball and the chain drop (specs/contact), on the
Python and the compiled backend; and a spec without unilateral rows on the compiled
backend (its speed must not change with the contact code: compare with main's).

Each run's own ``integrate_s`` (median of ``repeats``), its steps and events, and the
error against the closed form where there is one (the ball's rest time
sqrt(2h/g)(1 + e)/(1 - e)); the chain drop's largest penetration and rise of E.

    python tests/benchmarks/bench_contact.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench import ROOT, Bench  # noqa: E402

CONTACT = ROOT / "specs" / "contact"
#: A spec without unilateral rows (Example 1 of the paper, to t = 200): the compiled
#: backend's speed without contacts.
PLAIN = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"
#: The ball's parameters in specs/contact/bouncing_ball.yaml.
G, H, E = 9.81, 1.0, 0.5


def rows(bench: Bench) -> None:
    """The Zeno ball and the chain drop (see the module)."""
    import h5py
    import numpy as np

    print("Contact: unilateral rows on both backends (median integrate_s)")
    bench.figures["contact"] = {}
    cache = bench.cache()
    for name in ("bouncing_ball", "chain_drop"):
        for backend in ("python", "compiled"):
            spec = CONTACT / f"{name}.yaml"
            times, summary = [], None
            for _ in range(bench.repeats):
                _, summary = bench.cdyn_run(spec, cache, "--backend", backend)
                assert summary["status"] == "ok", summary["message"]
                times.append(summary["solver"]["integrate_s"])
            events = summary["events"]
            note = f"{summary['solver']['n_steps']} steps, {events['count']} events"
            figures = {"integrate_s": statistics.median(times),
                       "n_steps": summary["solver"]["n_steps"], "events": events["by_kind"]}
            if name == "bouncing_ball":
                rest = math.sqrt(2 * H / G) * (1 + E) / (1 - E)
                error = abs(events["last"]["t"] - rest)
                note += f"; rest time error {error:.2e}"
                figures["rest_time_error"] = error
            else:
                with h5py.File(summary["output"], "r") as f:
                    penetration = float(-min(0.0, f["unilateral_gap"][()].min()))
                    rise = float(max(0.0, np.diff(f["energy"][()]).max()))
                note += f"; penetration {penetration:.1e}, largest rise of E {rise:.1e}"
                figures.update(penetration=penetration, energy_rise=rise)
            bench.row(f"{name} ({backend}): integrate", statistics.median(times), "s", "",
                      None, note)
            bench.figures["contact"][f"{name}_{backend}"] = figures
    times = []
    for _ in range(bench.repeats):
        _, summary = bench.cdyn_run(PLAIN, cache, "--backend", "compiled", "--t-end", "200")
        times.append(summary["solver"]["integrate_s"])
    bench.row("no unilateral rows (ex01, compiled): integrate", statistics.median(times), "s",
              "", None, f"{summary['solver']['n_steps']} steps")
    bench.figures["contact"]["no_unilateral_compiled"] = {
        "integrate_s": statistics.median(times), "n_steps": summary["solver"]["n_steps"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cdyn-bench-contact-") as work:
        rows(Bench(args.repeats, Path(work)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
