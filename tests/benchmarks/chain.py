"""The benchmark chain written out entry by entry: N point masses in the plane, Cartesian
coordinates.

The benchmarks run the chain as one spec for every N, specs/families/chain.yaml with
``--set N=...`` (indexed families); this script writes the same system with every name and
constraint spelled out (2N names, N constraints), as one would by hand. Tests compare the
two, and use the mass variants below, which the family spec does not have.

Mass k sits at (x_k, y_k); link k joins mass k-1 to mass k (mass 0 is the pinned origin),
so n = 2N coordinates and m = N holonomic length constraints
(x_k - x_{k-1})^2 + (y_k - y_{k-1})^2 - L^2 = 0, under gravity. The chain is released at
rest along a straight line 30 degrees below the horizontal (consistent initial data, so
no initial projection). tests/benchmarks/naive_baseline.py builds the same system by hand.

    python tests/benchmarks/chain.py N [-o FILE] [--t-end T] [--mass unit|diagonal|dense]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def chain_spec(N: int, t_end: float = 1.0, rtol: float = 1e-8, atol: float = 1e-10,
               samples: int = 101, mass: str = "unit", backend: str | None = None) -> str:
    """The YAML text of the chain with N masses.

    ``mass``: ``unit`` (M = I), ``diagonal`` (masses 1 + k/N, M diagonal) or ``dense``
    (M = I plus a constant symmetric coupling of neighbouring coordinates, to exercise the
    dense Cholesky path).
    """
    if N < 1:
        raise ValueError("N must be at least 1")
    coords = [f"{c}{k}" for k in range(1, N + 1) for c in ("x", "y")]
    lines = [
        "cdyn: 1",
        f"name: chain{N}",
        f'description: "planar chain of {N} point masses, {N} length constraints, '
        f'Cartesian coordinates (n = {2 * N}, m = {N}); benchmark (tests/benchmarks/chain.py)"',
        f"coordinates: [{', '.join(coords)}]",
        "parameters: {g: 9.81, L: 1}",
    ]
    n = 2 * N
    if mass == "diagonal":
        lines.append("mass: [" + ", ".join(f"{1 + (k // 2) / N:.6g}" for k in range(n)) + "]")
    elif mass == "dense":
        rows = []
        for i in range(n):
            row = ["1" if i == j else ("0.1" if abs(i - j) == 1 else "0") for j in range(n)]
            rows.append("[" + ", ".join(row) + "]")
        lines.append("mass: [" + ", ".join(rows) + "]")
    weights = ([1 + (k // 2) / N for k in range(n)] if mass == "diagonal" else [1.0] * n)
    forces = []
    for k in range(n):
        if k % 2 == 0:
            forces.append('"0"')
        else:
            forces.append(f'"-{weights[k]:.6g}*g"' if weights[k] != 1 else '"-g"')
    lines.append(f"forces: [{', '.join(forces)}]")
    lines.append("constraints:")
    lines.append("  holonomic:")
    for k in range(1, N + 1):
        if k == 1:
            lines.append('    - "x1**2 + y1**2 - L**2"')
        else:
            lines.append(f'    - "(x{k} - x{k - 1})**2 + (y{k} - y{k - 1})**2 - L**2"')
    c, s = math.cos(math.pi / 6), -math.sin(math.pi / 6)
    q0 = ", ".join(f"x{k}: {k * c!r}, y{k}: {k * s!r}" for k in range(1, N + 1))
    qd0 = ", ".join(f"{name}: 0" for name in coords)
    lines += ["initial:", f"  q: {{{q0}}}", f"  q_dot: {{{qd0}}}", "simulate:", "  t_start: 0",
              f"  t_end: {t_end!r}", "  method: DOP853", f"  rtol: {rtol!r}", f"  atol: {atol!r}"]
    if backend:
        lines.append(f"  backend: {backend}")
    lines += ["output:", f"  samples: {samples}", ""]
    return "\n".join(lines)


def write_chain(N: int, path: Path | str, **kwargs) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(chain_spec(N, **kwargs))
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("N", type=int)
    ap.add_argument("-o", "--output", default=None)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--mass", choices=["unit", "diagonal", "dense"], default="unit")
    args = ap.parse_args(argv)
    text = chain_spec(args.N, t_end=args.t_end, mass=args.mass)
    if args.output:
        write_chain(args.N, args.output, t_end=args.t_end, mass=args.mass)
    else:
        print(text, end="")


if __name__ == "__main__":
    main()
