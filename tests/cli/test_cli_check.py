"""`cdyn check` and `cdyn equations` through the CLI.

The expected numbers and equations are derived by hand in the comments (Udwadia-Kalaba,
M q_ddot = Q + A^T (A M^-1 A^T)^+ (b - A a), a = M^-1 Q, A q_ddot = b from phi_ddot = 0),
and compared with the printed text parsed by sympy in the test.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap

import pytest
import sympy as sp
from sympy.parsing.sympy_parser import parse_expr

from tests.helpers import CDYN, cli, write_spec

PROBLEM_LINE = re.compile(r"^(?P<file>.+?):(?P<line>\d+): (?P<field>[^:]+): (?P<message>.+)$")

# Example 1 of Udwadia & Bulatovic, written here from the paper (not read from specs/):
# phi = x1 - x2**2/2 - g*sin(t), Q = (-k1*x1, -k2*x2), M = I.
EX01 = """\
    cdyn: 1
    name: ex01
    description: moving parabola
    coordinates: [x1, x2]
    parameters:
      k1: 1
      k2: -1
      g: 1
      c2: 0.5
      c4: 0.5
    forces: ["-k1*x1", "-k2*x2"]
    constraints:
      holonomic:
        - "x1 - x2**2/2 - g*sin(t)"
    initial:
      q: {x2: c2}
      q_dot: {x2: c4}
"""

k1, k2, g, t = sp.symbols("k1 k2 g t", real=True)
x1, x2, x1_dot, x2_dot = sp.symbols("x1 x2 x1_dot x2_dot", real=True)
SYMBOLS = {str(s): s for s in (k1, k2, g, t, x1, x2, x1_dot, x2_dot)}

# By hand: A = [1, -x2], b = x2_dot**2 - g*sin(t) (from phi_ddot = 0), a = Q,
# A A^T = 1 + x2**2, b - A a = x2_dot**2 - g*sin(t) + k1*x1 - k2*x2**2.
LAMBDA = (x2_dot**2 - g * sp.sin(t) + k1 * x1 - k2 * x2**2) / (1 + x2**2)
X1_DDOT = -k1 * x1 + LAMBDA
X2_DDOT = -k2 * x2 - x2 * LAMBDA


def rhs(output: str, lhs: str) -> sp.Expr:
    """The right-hand side printed for ``lhs = ...``, parsed (our own output: trusted)."""
    for line in output.splitlines():
        if line.startswith(f"{lhs} = "):
            text = line[len(lhs) + 3:].split("    ")[0]
            return parse_expr(text, local_dict=dict(SYMBOLS))
    raise AssertionError(f"no line '{lhs} = ...' in:\n{output}")


def same(a: sp.Expr, b: sp.Expr) -> bool:
    return sp.simplify(a - b) == 0


# --------------------------------------------------------------------------------------
# startup
# --------------------------------------------------------------------------------------


def test_help_runs_as_a_process():
    # How fast it is, is a benchmark row (`make bench`: cdyn --help < 0.3 s), not a test.
    result = subprocess.run([str(CDYN), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "check" in result.stdout and "equations" in result.stdout


def test_an_invocation_builds_only_its_command_and_restores_the_rest():
    # `cdyn run ...` converts only `run` into a click command (typer converts every
    # registered command before parsing: 20-25 ms per process for ten unused ones). Help
    # before the command, no command or an unknown one keep them all, and main() puts
    # them back when it returns (a caller may run main() again in the same process).
    code = textwrap.dedent("""
        import sys
        import typer.main
        from cdyn.cli import main

        def names():
            return set(typer.main.get_command(main.app).commands)

        everything = names()
        assert {"run", "check", "equilibria", "cache", "sweep"} <= everything, everything
        kept = list(main.app.registered_commands), list(main.app.registered_groups)
        main._register_only_invoked(["--debug", "run", "x.yaml", "--set", "a=1"])
        assert names() == {"run"}, names()
        main.app.registered_commands[:], main.app.registered_groups[:] = kept
        main._register_only_invoked(["cache", "info"])
        assert names() == {"cache"}, names()
        main.app.registered_commands[:], main.app.registered_groups[:] = kept
        for argv in (["-h", "run"], ["nosuch"], [], ["--debug"]):
            main._register_only_invoked(argv)
            assert names() == everything, (argv, names())
        sys.argv = ["cdyn", "run", "--help"]
        try:
            main.main()
        except SystemExit as exc:
            assert exc.code in (0, None), exc.code
        assert names() == everything, names()
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=20)
    assert result.returncode == 0, result.stderr


def test_help_does_not_import_sympy():
    code = textwrap.dedent("""
        import sys
        from cdyn.cli import main
        assert "sympy" not in sys.modules, "importing the CLI imports sympy"
        for argv in (["cdyn", "--help"], ["cdyn", "check", "--help"],
                     ["cdyn", "equations", "--help"]):
            sys.argv = argv
            try:
                main.main()
            except SystemExit as exc:
                assert exc.code in (0, None), exc.code
            heavy = [m for m in ("sympy", "scipy", "h5py") if m in sys.modules]
            assert not heavy, (argv, heavy)
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=20)
    assert result.returncode == 0, result.stderr


# --------------------------------------------------------------------------------------
# cdyn check
# --------------------------------------------------------------------------------------


def test_check_valid_spec_summary(tmp_path):
    path = write_spec(tmp_path, EX01)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert re.search(r"\bn = 2\b.*x1, x2", out)
    assert re.search(r"\bh = 1 holonomic, u = 0 nonholonomic, m = 1\b", out)
    assert re.search(r"autonomous\s+no\b.*holonomic", out)  # t appears in phi
    assert re.search(r"mass\s+identity", out)
    assert re.search(r"rank A\s+1\b", out)
    # initial data solved from phi = 0 and phi_dot = 0 at t = 0:
    # x1 = x2**2/2 = 0.125, x1_dot = x2*x2_dot + g*cos(0) = 1.25
    assert re.search(r"\bx1 = 0\.125\b", out)
    assert re.search(r"\bx1_dot = 1\.25\b", out)
    residual = re.search(r"residuals\s+max\s+(\S+)", out)
    assert residual and float(residual.group(1)) < 1e-10
    assert "valid" in out
    assert result.stderr == ""


def test_check_autonomous_and_nonholonomic_counts(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x, y, z]
        constraints:
          holonomic: ["z"]
          nonholonomic: ["y_dot - z*x_dot"]
        initial:
          q: {x: 0, y: 0}
          q_dot: {x: 1, z: 0}
    """)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    assert re.search(r"\bn = 3\b", result.stdout)
    assert re.search(r"\bh = 1 holonomic, u = 1 nonholonomic, m = 2\b", result.stdout)
    assert re.search(r"autonomous\s+yes", result.stdout)
    assert re.search(r"rank A\s+2\b", result.stdout)


def test_check_bad_spec_one_line_per_problem(tmp_path):
    path = write_spec(tmp_path, """\
        cdyn: 2
        coordinates: [x, x]
        forces: [1, 2, 3]
    """)
    result = cli("check", path)
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 3, lines
    parsed = [PROBLEM_LINE.match(line) for line in lines]
    assert all(parsed), lines
    assert [(m["file"], int(m["line"]), m["field"]) for m in parsed] == [
        (str(path), 1, "cdyn"), (str(path), 2, "coordinates[1]"), (str(path), 3, "forces")]
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


@pytest.mark.parametrize(
    ("q", "q_dot", "label", "value"),
    [
        # phi = x1 - x2**2/2 = 1 - 0.125
        ("{x1: 1, x2: 0.5}", "{x1: 0, x2: 0}", "holonomic[0]", 0.875),
        # phi = 0, but phi_dot = x1_dot - x2*x2_dot = 0 - 0.5*0.5
        ("{x1: 0.125, x2: 0.5}", "{x1: 0, x2: 0.5}", "holonomic[0]", 0.25),
    ],
)
def test_check_consistency_check_reports_residuals(tmp_path, q, q_dot, label, value):
    path = write_spec(tmp_path, f"""\
        coordinates: [x1, x2]
        constraints:
          holonomic: ["x1 - x2**2/2"]
        initial:
          q: {q}
          q_dot: {q_dot}
          consistency: check
    """)
    result = cli("check", path)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert lines and all(PROBLEM_LINE.match(line) for line in lines), lines
    hits = [line for line in lines if label in line and "residual" in line]
    assert len(hits) == 1, lines
    numbers = [float(n) for n in re.findall(r"\d+\.\d+(?:e[+-]\d+)?", hits[0])]
    assert any(abs(n - value) < 1e-6 for n in numbers), hits[0]
    assert "Traceback" not in result.output


def test_check_consistency_check_accepts_consistent_data(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x1, x2]
        constraints:
          holonomic: ["x1 - x2**2/2"]
        initial:
          q: {x1: 0.125, x2: 0.5}
          q_dot: {x1: 0.25, x2: 0.5}
          consistency: check
    """)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    assert re.search(r"residuals\s+max", result.stdout)
    # nothing given was changed
    assert re.search(r"\bx1 = 0\.125\b", result.stdout)
    assert re.search(r"\bx1_dot = 0\.25\b", result.stdout)


@pytest.mark.parametrize(("tolerance", "code"), [("1e-10", 0), ("1e-14", 2)])
def test_check_consistency_check_uses_the_tolerance(tmp_path, tolerance, code):
    # residual 1e-12: within 1e-10, beyond 1e-14
    path = write_spec(tmp_path, f"""\
        coordinates: [x1, x2]
        constraints:
          holonomic: ["x1 - x2"]
        initial:
          q: {{x1: 0.500000000001, x2: 0.5}}
          q_dot: {{x1: 0, x2: 0}}
          consistency: check
          tolerance: {tolerance}
    """)
    result = cli("check", path)
    assert result.exit_code == code, result.output


def test_check_project_repairs_inconsistent_data(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x1, x2]
        constraints:
          holonomic: ["x1 - x2"]
        initial:
          q: {x1: 1, x2: 0}
    """)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    residual = re.search(r"residuals\s+max\s+(\S+)", result.stdout)
    assert residual and float(residual.group(1)) < 1e-10


def test_check_redundant_constraint_rank_warning(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x1, x2]
        constraints:
          holonomic: ["x1 - x2", "x1 - x2"]
        initial:
          q: {x2: 0.5}
          q_dot: {x2: 0.5}
    """)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    line = next(line for line in result.stdout.splitlines() if "rank A" in line)
    assert re.search(r"rank A\s+1\b", line)
    assert "m = 2" in line and "redundant" in line


@pytest.mark.parametrize("name", ["missing.yaml", "nodir/missing.yaml"])
def test_check_nonexistent_file(tmp_path, name):
    result = cli("check", tmp_path / name)
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert str(tmp_path / name) in result.stderr


def test_check_directory_refused(tmp_path):
    result = cli("check", tmp_path)
    assert result.exit_code == 2
    assert "Traceback" not in result.output


def test_check_set_override(tmp_path):
    path = write_spec(tmp_path, EX01)
    result = cli("check", path, "--set", "k1=3", "--set", "g=2")
    assert result.exit_code == 0, result.output
    assert re.search(r"\bk1 = 3\b", result.stdout) and re.search(r"\bg = 2\b", result.stdout)
    # x1_dot = x2*x2_dot + g*cos(0) = 0.25 + 2
    assert re.search(r"\bx1_dot = 2\.25\b", result.stdout)


@pytest.mark.parametrize(("value", "pattern"), [("k1", "NAME=VALUE"), ("=2", "NAME=VALUE"),
                                                ("nope=1", "no parameter named 'nope'")])
def test_check_bad_set_refused(tmp_path, value, pattern):
    path = write_spec(tmp_path, EX01)
    result = cli("check", path, "--set", value)
    assert result.exit_code == 2
    assert re.search(pattern, result.stderr), result.stderr
    assert "Traceback" not in result.output


def test_check_prints_warnings(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x, y]
        constraints:
          nonholonomic: ["x - y"]
    """)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    assert re.search(r"warning: .*:3: constraints\.nonholonomic\[0\]: .*holonomic",
                     result.stderr), result.stderr
    assert re.search(r"\bh = 1 holonomic, u = 0 nonholonomic\b", result.stdout)


def test_check_sympy_lookalike_names_end_to_end(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [E, I]
        parameters: {S: 2, N: 3}
        forces: ["-S*E", "-N*I"]
        constraints:
          holonomic: ["E - I"]
        initial:
          q: {I: 0.5}
          q_dot: {I: 0}
    """)
    result = cli("check", path)
    assert result.exit_code == 0, result.output
    assert re.search(r"\bE = 0\.5\b", result.stdout)


# Regression: Min(1, 1/0) in a spec is bad input (exit 2 at its line), not an internal error.
def test_check_min_of_infinite_argument_is_bad_input(tmp_path):
    path = write_spec(tmp_path, 'coordinates: [x]\nforces: ["Min(1, 1/0)"]\n')
    result = cli("check", path)
    assert result.exit_code == 2, result.output
    assert f"{path}:2: forces[0]:" in result.stderr


# --------------------------------------------------------------------------------------
# cdyn equations
# --------------------------------------------------------------------------------------


def test_equations_prints_the_explicit_equations(tmp_path):
    path = write_spec(tmp_path, EX01)
    result = cli("equations", path)
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert same(rhs(out, "x1_ddot"), X1_DDOT)
    assert same(rhs(out, "x2_ddot"), X2_DDOT)
    assert "lam[" not in out
    # the constraint equation: A = [1, -x2], b = x2_dot**2 - g*sin(t)
    line = next(line for line in out.splitlines() if line.startswith("A[0] = "))
    row, b = re.match(r"A\[0\] = \[(.*)\]\s+b\[0\] = (.*)$", line).groups()
    entries = [parse_expr(e, local_dict=dict(SYMBOLS)) for e in row.split(",")]
    assert entries == [1, -x2]
    assert same(parse_expr(b, local_dict=dict(SYMBOLS)), x2_dot**2 - g * sp.sin(t))


def test_equations_simple_system(tmp_path):
    # a particle on the line x1 = x2 under gravity -g in x2: both accelerate at -g/2
    path = write_spec(tmp_path, """\
        coordinates: [x1, x2]
        parameters: {g: 9.81}
        forces: [0, -g]
        constraints:
          holonomic: ["x1 - x2"]
    """)
    result = cli("equations", path, "--multipliers")
    assert result.exit_code == 0, result.output
    assert same(rhs(result.stdout, "x1_ddot"), -g / 2)
    assert same(rhs(result.stdout, "x2_ddot"), -g / 2)
    # Q^c = A^T lam with A = [1, -1]: lam = (0 - (0 + g))/2
    assert same(rhs(result.stdout, "lam[0]"), -g / 2)


def test_equations_unconstrained(tmp_path):
    path = write_spec(tmp_path, "coordinates: [x1, x2]\nforces: ['-x1', '-x2_dot']\n")
    result = cli("equations", path)
    assert result.exit_code == 0, result.output
    assert same(rhs(result.stdout, "x1_ddot"), -x1)
    assert same(rhs(result.stdout, "x2_ddot"), -x2_dot)


def test_equations_latex(tmp_path):
    path = write_spec(tmp_path, EX01)
    result = cli("equations", path, "--latex")
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stdout.splitlines() if not line.startswith("#")]
    accel = [line for line in lines if line.startswith("\\ddot{")]
    assert len(accel) == 2, result.stdout
    assert "x_{1}" in accel[0] and "x_{2}" in accel[1]
    assert all("\\frac" in line and "\\sin" in line for line in accel)
    assert "x1_ddot" not in result.stdout


def test_equations_multipliers(tmp_path):
    path = write_spec(tmp_path, EX01)
    result = cli("equations", path, "--multipliers")
    assert result.exit_code == 0, result.output
    lam_lines = [line for line in result.stdout.splitlines() if line.startswith("lam[")]
    assert len(lam_lines) == 1
    # Q^c = A^T lam = (A A^T)^-1 (b - A a) A^T
    assert same(rhs(result.stdout, "lam[0]"), LAMBDA)


def test_equations_multipliers_redundant(tmp_path):
    path = write_spec(tmp_path, """\
        coordinates: [x1, x2]
        parameters: {g: 1}
        forces: [0, -g]
        constraints:
          holonomic: ["x1 - x2", "x1 - x2"]
    """)
    result = cli("equations", path, "--multipliers")
    assert result.exit_code == 0, result.output
    assert same(rhs(result.stdout, "x1_ddot"), -g / 2)
    # minimum-norm multipliers split the one constraint force evenly: -g/4 each
    assert same(rhs(result.stdout, "lam[0]"), -g / 4)
    assert same(rhs(result.stdout, "lam[1]"), -g / 4)


def test_equations_numeric(tmp_path):
    path = write_spec(tmp_path, EX01)
    result = cli("equations", path, "--numeric")
    assert result.exit_code == 0, result.output
    expected = X1_DDOT.subs({k1: 1, k2: -1, g: 1})
    assert same(rhs(result.stdout, "x1_ddot"), expected)
    assert not rhs(result.stdout, "x1_ddot").has(k1, k2, g)


def test_equations_bad_spec(tmp_path):
    path = write_spec(tmp_path, "coordinates: [x]\nforces: ['x^2']\n")
    result = cli("equations", path)
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{path}:2: forces[0]: "), lines
    assert "'^'" in lines[0] and "**" in lines[0]
