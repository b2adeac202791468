"""Bit-identity check of a refactor: every shipped spec, every method and backend.

``python tests/benchmarks/bit_identity.py record BEFORE.json`` before a change and
``python tests/benchmarks/bit_identity.py compare BEFORE.json`` after it: each shipped
spec (``specs/**/*.yaml``) runs in memory through the Python API with each method on
each backend it runs on, over the first ``T_END`` of its motion, and the SHA-256 of the
bytes of ``t``, ``q`` and ``q_dot`` plus the step and evaluation counts are recorded.
``compare`` lists every (spec, method, backend) whose digest or counts differ. A
refactor of the seams (records, headers, argument structs) must change no bit.

Not a test: the digests are of this machine's arithmetic (another CPU's BLAS rounds
differently), so the file is a before/after pair of one machine and one session.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
#: Simulated time of every run (the shipped horizons reach 2000 s; a refactor of the
#: seams shows in the first second's steps as well as in the thousandth's).
T_END = 1.0
#: Wall-time budget of one run (``simulate.max_wall_time``): an explicit method on the
#: stiff spring chain needs ~600,000 steps per second of motion, hours on the Python
#: backend. A run stopped by the budget is recorded as "budget" alone: where it stopped
#: depends on the machine's speed, so its digest and counts are not compared.
BUDGET_S = 60.0
#: (method, backend, formulation): every method on Python, the C ports on the compiled
#: backend, with the default formulation; every formulation with DOP853 and Radau on
#: both backends (the C code branches on the formulation).
CASES = ([(m, "python", "auto") for m in ("DOP853", "RK45", "Radau", "BDF", "LSODA")]
         + [(m, "compiled", "auto") for m in ("DOP853", "RK45", "Radau")]
         + [(m, b, f) for m in ("DOP853", "Radau") for b in ("python", "compiled")
            for f in ("standard", "constraint-velocity", "baumgarte")])


def digest(result) -> str:
    h = hashlib.sha256()
    for array in (result.t, result.q, result.q_dot):
        h.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return h.hexdigest()


def record_all() -> dict:
    import cdyn

    rows = {}
    for spec_path in sorted((ROOT / "specs").rglob("*.yaml")):
        rel = str(spec_path.relative_to(ROOT))
        try:
            spec = cdyn.load(spec_path, warn=lambda _: None)
            spec = dataclasses.replace(spec, simulate=dataclasses.replace(
                spec.simulate, max_wall_time=BUDGET_S))
        except Exception as exc:  # a spec that does not load is recorded as such
            rows[rel] = {"load": f"{type(exc).__name__}: {exc}"}
            continue
        t_end = min(T_END, spec.simulate.t_end - spec.simulate.t_start)
        for method, backend, formulation in CASES:
            key = f"{rel} {method} {backend} {formulation}"
            tick = time.perf_counter()
            try:
                result = cdyn.run(spec, t_end=spec.simulate.t_start + t_end, method=method,
                                  backend=backend, formulation=formulation)
                if result.status == "interrupted":
                    # cdyn.run takes SIGINT/SIGTERM as the end of that run: stop the loop
                    # too, or a signal would only skip to the next case
                    raise SystemExit(f"interrupted at {key}")
                if result.status != "ok" and "max_wall_time" in str(result.message):
                    rows[key] = {"status": "budget"}
                else:
                    rows[key] = {"status": result.status, "digest": digest(result),
                                 "n_steps": result.solver.get("n_steps"),
                                 "nfev": result.solver.get("nfev"),
                                 "backend": result.solver.get("backend")}
            except Exception as exc:
                rows[key] = {"error": f"{type(exc).__name__}: {str(exc)[:200]}"}
            rows[key]["seconds"] = round(time.perf_counter() - tick, 3)
            print(key, rows[key], flush=True)
    return rows


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "compare"):
        print(__doc__)
        return 2
    rows = record_all()
    if argv[0] == "record":
        Path(argv[1]).write_text(json.dumps(rows, indent=1, sort_keys=True))
        return 0
    before = json.loads(Path(argv[1]).read_text())
    differ = 0
    for key in sorted(set(before) | set(rows)):
        a = {k: v for k, v in before.get(key, {}).items() if k != "seconds"}
        b = {k: v for k, v in rows.get(key, {}).items() if k != "seconds"}
        if a != b:
            differ += 1
            print(f"DIFFERS {key}\n  before {a}\n  after  {b}")
    print(f"{len(rows)} runs, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
