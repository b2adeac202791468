"""sympy against symengine for the derivation the compiled backend needs (large models).

For the benchmark chain (tests/benchmarks/chain.py) this times, in one process each:

- the steps engine/model.py does with sympy: phi_q = d phi/d q, phi_dot, and the
  constraint equation (A, b) with b = -(d phi_dot/d q q_dot + d phi_dot/d t), expanded;
- the same steps with symengine (convert, differentiate, expand, convert back to sympy,
  which the C code generation needs), checked entry by entry against sympy's result;
- cse + C printing of the compiled backend (engine/codegen.py's ``ModelSource.generate``)
  and the whole cold ``cdyn run`` setup, for scale.

    python tests/benchmarks/symengine_derivation.py [--sizes 50,200] [--repeats 3]

Without symengine installed only the sympy figures are printed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from chain import chain_spec  # noqa: E402


def _sympy_steps(system) -> dict:
    started = time.perf_counter()
    phi_q = system.phi_q
    t_jac = time.perf_counter() - started
    phi_dot = system.phi_dot
    A, b = system.constraint_equation
    return {"phi_q_s": t_jac, "derivation_s": time.perf_counter() - started,
            "A": A, "b": b, "phi_dot": phi_dot, "phi_q": phi_q}


def _symengine_steps(system) -> dict:
    import symengine as se
    import sympy as sp

    started = time.perf_counter()
    q = [se.sympify(v) for v in system.q]
    qd = [se.sympify(v) for v in system.q_dot]
    t = se.sympify(system.t)
    phi = [se.sympify(e) for e in system.phi]
    index = {v: j for j, v in enumerate(q)}

    def jac(exprs, variables_index):
        rows = []
        for e in exprs:
            row = [se.Integer(0)] * len(variables_index)
            for s in e.free_symbols:
                j = variables_index.get(s)
                if j is not None:
                    row[j] = e.diff(s)
            rows.append(row)
        return rows

    phi_q = jac(phi, index)
    t_jac = time.perf_counter() - started
    phi_t = [e.diff(t) for e in phi]
    phi_dot = [sum((row[j] * qd[j] for j in range(len(qd)) if row[j] != 0), se.Integer(0))
               + pt for row, pt in zip(phi_q, phi_t, strict=True)]
    dq = jac(phi_dot, index)
    b = [se.expand(-(sum((row[j] * qd[j] for j in range(len(qd)) if row[j] != 0),
                         se.Integer(0)) + pd.diff(t)))
         for row, pd in zip(dq, phi_dot, strict=True)]
    derived = time.perf_counter() - started
    # back to sympy: the C printer and cse of engine/compiled.py work on sympy objects; the
    # conversion drops the symbols' assumptions (real=True), so they are mapped back by name
    originals = [*system.q, *system.q_dot, system.t, *system.spec.parameters.values()]
    by_name = {sp.Symbol(s.name): s for s in originals}

    def back(e):
        return sp.sympify(e).xreplace(by_name)

    A_sp = sp.Matrix([[back(e) for e in row] for row in phi_q])
    b_sp = sp.Matrix([back(e) for e in b])
    return {"phi_q_s": t_jac, "derivation_s": derived,
            "with_conversion_s": time.perf_counter() - started, "A": A_sp, "b": b_sp}


def measure(N: int, repeats: int) -> dict:
    """One fresh process per repeat (sympy caches derivatives within a process)."""
    code = f"""
import json, sys, time
sys.path.insert(0, {str(HERE)!r})
from symengine_derivation import _one
print(json.dumps(_one({N})))
"""
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    keys = runs[0].keys()
    return {k: (statistics.median(r[k] for r in runs) if isinstance(runs[0][k], float)
                else runs[0][k]) for k in keys}


def _one(N: int) -> dict:
    import sympy as sp

    from cdyn.engine.compiled.codegen import ModelSource
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel
    from cdyn.engine.spec.document import load_spec_text

    text = chain_spec(N)
    spec = load_spec_text(text, f"chain{N}.yaml")
    result = {}
    try:
        import symengine  # noqa: F401

        se_res = _symengine_steps(ConstrainedSystem(spec))
        result.update({f"symengine_{k}": v for k, v in se_res.items() if k.endswith("_s")})
    except ImportError:
        se_res = None
    system = ConstrainedSystem(spec)
    sp_res = _sympy_steps(system)
    result.update({f"sympy_{k}": v for k, v in sp_res.items() if k.endswith("_s")})
    if se_res is not None:  # the accelerator must give the same expressions
        same = all(sp.expand(a - b) == 0 for a, b in zip(sp_res["A"], se_res["A"], strict=True))
        same &= all(sp.expand(a - b) == 0 for a, b in zip(sp_res["b"], se_res["b"],
                                                              strict=True))
        result["agree"] = bool(same)
    model = LambdifiedModel(system)
    source = ModelSource(model)
    started = time.perf_counter()
    source.generate()  # cse + C printing (derivation already cached on `system`)
    result["cse_and_printing_s"] = time.perf_counter() - started
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="50,200")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    figures = {}
    cdyn = str(Path(sys.executable).with_name("cdyn"))
    for N in map(int, args.sizes.split(",")):
        fig = measure(N, args.repeats)
        with tempfile.TemporaryDirectory() as work:
            spec = Path(work) / f"chain{N}.yaml"
            spec.write_text(chain_spec(N))
            walls = []
            for k in range(1 if N >= 200 else args.repeats):
                cache = Path(work) / f"cache{k}"
                started = time.perf_counter()
                out = subprocess.run([cdyn, "run", str(spec), "-o", str(Path(work) / "o.h5"),
                                      "--json"], capture_output=True, text=True, check=True,
                                     env={**__import__("os").environ,
                                          "CDYN_CACHE_DIR": str(cache)})
                wall = time.perf_counter() - started
                walls.append(wall - json.loads(out.stdout)["solver"]["integrate_s"])
            fig["cold_setup_s"] = statistics.median(walls)
        figures[N] = fig
        print(f"N={N}: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                     for k, v in fig.items()), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
