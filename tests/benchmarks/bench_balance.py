"""What the energy balance's work state W costs: integration time with and without it.

The same motion is run twice: once as the spec gives it, with its conservative forces
under `forces` (no potential: no energy, no W state), and once with them written as a
`potential` (same M q_ddot = Q, so the same motion; the run then integrates W as one more
state and writes E, W and the balance). Cases: Example 1 (specs/paper/ex01, t in
[0, 2000], rtol 2.5e-13) and the planar 3-link chain (tests/benchmarks/chain.py, t in
[0, 100], rtol 1e-8), each on the compiled backend and Example 1 also on the Python one
(shorter: t in [0, 100]). The two variants of a case run interleaved, ``repeats`` times
each, and the medians of the runs' own ``integrate_s`` are compared (not the process
time: the setup differs by the derivation of E, which is not what is measured here).
W enters the error control, so the step counts may differ a little; the ratio per step
is given too.

    python tests/benchmarks/bench_balance.py [--repeats 5]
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
from chain import chain_spec  # noqa: E402

EX01 = ROOT / "specs" / "paper" / "ex01_nonautonomous_parabola.yaml"


def _ex01_pair(t_end: float | None = None) -> tuple[str, str]:
    """(Example 1 as given, with forces; the same with its springs as a potential)."""
    text = EX01.read_text()
    if t_end is not None:
        text = re.sub(r"t_end: \d+", f"t_end: {t_end:g}", text)
    with_w = text.replace('forces: ["-k1*x1", "-k2*x2"]',
                          'potential: "k1*x1**2/2 + k2*x2**2/2"')
    assert with_w != text
    return text, with_w.replace("name: ex01", "name: ex01_potential")


def _chain_pair() -> tuple[str, str]:
    """(the 3-link chain with gravity as forces; with gravity as a potential)."""
    text = chain_spec(3, t_end=100.0, samples=1001)
    lines = text.splitlines()
    with_w = [("potential: g*(y1 + y2 + y3)" if line.startswith("forces:") else line)
              for line in lines]
    assert with_w != lines
    return text, "\n".join(with_w).replace("name: chain3", "name: chain3_potential") + "\n"


def rows(bench: Bench) -> None:
    """Integration time with the W state against without it, per case (see the module)."""
    print("Energy balance: integration time with the work state W / without it "
          "(same motion; median integrate_s, interleaved)")
    cases = [("Example 1, compiled", _ex01_pair(), ()),
             ("Example 1 (t_end 100), python", _ex01_pair(100), ("--backend", "python")),
             ("3-link chain, compiled", _chain_pair(), ())]
    bench.figures["balance"] = {}
    for label, (plain, with_w), extra in cases:
        specs = []
        for k, text in enumerate((plain, with_w)):
            path = bench.work / f"balance_{len(bench.figures['balance'])}_{k}.yaml"
            path.write_text(text)
            specs.append(path)
        cache = bench.cache()
        for path in specs:  # build the libraries and warm the caches first
            bench.cdyn_run(path, cache, *extra)
        times: list[list[float]] = [[], []]
        steps = [0, 0]
        for _ in range(bench.repeats):
            for k, path in enumerate(specs):
                _, summary = bench.cdyn_run(path, cache, *extra)
                assert summary["status"] == "ok", summary["message"]
                times[k].append(summary["solver"]["integrate_s"])
                steps[k] = summary["solver"]["n_steps"]
                if k:
                    balance = summary["metrics"]["max_rel_energy_balance"]
        without, with_ = map(statistics.median, times)
        per_step = (with_ / steps[1]) / (without / steps[0])
        bench.row(f"{label}: integrate without W", without, "s", "", None,
                  f"{steps[0]} steps")
        bench.row(f"{label}: integrate with W", with_, "s", "", None,
                  f"{steps[1]} steps; ratio {with_ / without:.3f}, per step "
                  f"{per_step:.3f}; max_rel_energy_balance {balance:.2e}")
        bench.figures["balance"][label] = {"without_s": without, "with_s": with_,
                                           "steps_without": steps[0],
                                           "steps_with": steps[1], "ratio": with_ / without,
                                           "ratio_per_step": per_step,
                                           "max_rel_energy_balance": balance}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cdyn-bench-balance-") as work:
        rows(Bench(args.repeats, Path(work)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
