"""`cdyn equilibria --verify` on Examples 11 and 12: the evidence runs must stay cheap.

For each spec, ``cdyn equilibria SPEC --verify`` and, as the baseline measured in the same
session, ``cdyn equilibria SPEC`` (the same search and verdicts, no runs) are timed as whole
processes, interleaved, each the median of ``bench.repeats``; the cache folder is warm (its
library built by a first, untimed run), as a user's is after the first run of a spec.

Target: ``--verify`` within 10 s per spec on the 2-core machine the figures were taken on
(the requirement: "--verify on every paper example stays within seconds"); the ratio to
the baseline says what the runs add.

    python tests/benchmarks/bench.py --skip cli,ex01,stiff,cv,chain,drift   # this only
"""

from __future__ import annotations

import statistics

from bench import CDYN, ROOT, env_with, timed

SPECS = [ROOT / "specs" / "paper" / "ex11_nonholonomic.yaml",
         ROOT / "specs" / "paper" / "ex12_nine_lines.yaml"]
#: Seconds `--verify` may take on one paper example.
TARGET_S = 10.0


def rows(bench) -> None:
    print("cdyn equilibria --verify (whole process, warm cache; baseline: without --verify)")
    for spec in SPECS:
        cache = bench.cache()
        timed([CDYN, "equilibria", str(spec), "--verify"], env_with(cache))  # build
        plain, verify = [], []
        for _ in range(bench.repeats):
            plain.append(timed([CDYN, "equilibria", str(spec)], env_with(cache))[0])
            verify.append(timed([CDYN, "equilibria", str(spec), "--verify"],
                                env_with(cache))[0])
        p, v = statistics.median(plain), statistics.median(verify)
        name = spec.stem
        bench.row(f"{name}: equilibria (baseline)", p, "s")
        bench.row(f"{name}: equilibria --verify", v, "s", f"<= {TARGET_S:g} s", v <= TARGET_S,
                  f"{v / p:.2f} x the baseline")
        bench.figures[f"verify_{name}"] = {"plain_s": plain, "verify_s": verify}
