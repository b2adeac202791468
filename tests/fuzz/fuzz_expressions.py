"""Atheris harness for the expression parser and the spec loader.

Run as a script: ``.venv/bin/python tests/fuzz/fuzz_expressions.py -atheris_runs=20000``.
Properties: only cdyn's own errors (ExpressionError, SpecError) come out; nothing is
executed (a marker file that payload-like inputs name must never appear).
"""

from __future__ import annotations

import os
import sys
import tempfile

import atheris
import sympy as sp  # not instrumented: only cdyn's own modules are
import yaml  # noqa: F401

with atheris.instrument_imports(include=["cdyn"]):
    from cdyn.engine.errors import ExpressionError, SpecError
    from cdyn.engine.spec.document import load_spec_text
    from cdyn.engine.spec.expressions import parse_expression

MARKER = os.path.join(tempfile.gettempdir(), f"cdyn-fuzz-marker-{os.getpid()}")
NAMES = {name: sp.Symbol(name, real=True) for name in ("x", "y", "x_dot", "t", "k")}
SNIPPETS = [f"open('{MARKER}', 'w')", f"__import__('os').system('touch {MARKER}')",
            "x", "y", "k", "t", "sin(", "exp(", "**", "*", "+", "-", "/", "(", ")", "9",
            "1e308", ".", ",", "Max(", "lambda", "[", "]", "__class__", "'", "\n"]


def test_one(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    mode = fdp.ConsumeIntInRange(0, 2)
    if mode == 0:
        text = fdp.ConsumeUnicodeNoSurrogates(200)
    else:
        text = "".join(SNIPPETS[fdp.ConsumeIntInRange(0, len(SNIPPETS) - 1)]
                       for _ in range(fdp.ConsumeIntInRange(0, 30)))
    try:
        if mode == 2:
            load_spec_text(f"coordinates: [x, y]\nparameters: {{k: 1}}\nforces: [{text!r}, 0]\n")
        else:
            value = parse_expression(text, NAMES)
            assert isinstance(value, sp.Expr)
    except (ExpressionError, SpecError):
        pass
    if os.path.exists(MARKER):
        raise AssertionError(f"executed: {text!r}")


def main() -> None:
    atheris.Setup(sys.argv, test_one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
