"""The bad-input campaign: every case of ``tests/data/bad/`` through every command.

"Under bad input cdyn keeps working, loses no earlier result, never reports a wrong success,
and never executes anything from a spec."

One file per case. Its first comment lines say what cdyn must answer::

    # case: what the case is
    # expect-field: forces[0]          the field named in the error line
    # expect-line: 11                  the YAML line (`none`: the line carries no number)
    # expect-message: attribute access a regex the message must match
    # commands: all                    or a comma list (check,run,...)
    # args: --set k=9**9**9            optional extra arguments (shell words)
    # expect-count: any                optional; default: exactly one error line
    # guards against: what failed before   optional: the case pins a bug fixed in the campaign

The header replaces its last bare ``#`` line rather than adding one, so that the YAML line
numbers of the expectations stay put. ``grep -l '^# guards against' tests/data/bad`` lists
the cases that guard fixes.

``@MARKER@`` (in the file and in args) becomes a path in the test's tmp folder that the
injection payloads try to create; ``@OUT@`` becomes the output path. Adding a case is adding
one file. ``.bin`` files are raw bytes (binary junk, other encodings) with the same header.

The full matrix runs in-process (typer's CliRunner, with the click command built once); a
subprocess subset of the worst cases checks wall time and memory under ``RLIMIT_AS`` (7 runs
by default, 50 with ``-m slow``); ``-m slow`` also runs every case through every command as a
subprocess.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from unittest import mock

import pytest
import typer.main
import typer.testing
from typer.testing import CliRunner

from cdyn.cli.main import app
from tests.helpers import CDYN, DATA, hang_limit

BAD_CASES = DATA / "bad"
#: Wall-time limit per invocation; the target is < 1 s, the slack is for a loaded machine.
WALL_LIMIT = 5.0
#: The same for a whole process (start-up ~0.5-1 s idle, 3-5 s measured on a loaded machine).
PROCESS_WALL_LIMIT = 10.0
#: Address-space limit of the subprocess runs.
MEMORY_LIMIT = 2 << 30
#: An error line: FILE[:LINE]: field: message (UsageErrors print `error: FIELD: message`).
ERROR_LINE = re.compile(r"^(?P<source>[^:]+?)(?::(?P<line>\d+))?: (?P<field>.+?): "
                        r"(?P<message>.+)$")
EARLIER_RESULT = b"\x89HDF\r\n\x1a\n an earlier result that must survive " + bytes(range(256))


def _commands() -> dict[str, list[str]]:
    """Every command that reads a spec, with the arguments that make it write an output."""
    commands = {
        "check": [],
        "equations": [],
        "run": ["-o", "@OUT@.h5", "--quiet"],
        "equilibria": ["-o", "@OUT@.json"],
        "workprecision": ["-o", "@OUT@.h5"],
    }
    names = {c.name or c.callback.__name__ for c in app.registered_commands}
    if "sweep" in names:  # sweep and batch write a result folder
        commands["sweep"] = ["--grid", "k=1,2", "-o", "@OUT@.d", "--quiet"]
    if "batch" in names:
        commands["batch"] = ["-o", "@OUT@.d", "--quiet"]
    return commands


COMMANDS = _commands()

#: The click command of ``app``, built once. typer's CliRunner.invoke rebuilds it from the
#: command signatures on every call (typer.main.get_command), which was ~70% of the time of
#: the in-process matrix; the command object itself keeps no state between invocations.
CLICK_APP = typer.main.get_command(app)


def invoke(argv: list[str]) -> typer.testing.Result:
    """``CliRunner().invoke(app, argv)`` without rebuilding the click command."""
    with mock.patch.object(typer.testing, "_get_command", lambda _app: CLICK_APP):
        return CliRunner().invoke(app, argv)


@dataclass(frozen=True)
class Case:
    name: str
    path: Path
    raw: bytes
    field: str
    line: int | None
    message: str
    commands: tuple[str, ...]
    args: tuple[str, ...]
    count: int | None  # None: any number of lines (at least one)
    guards: str | None  # "guards against:" from the header: the fixed failure, in words

    def materialize(self, folder: Path) -> tuple[Path, Path, Path]:
        """Write the case into ``folder``; returns (spec, marker, output base)."""
        marker = folder / "pwned"
        out = folder / "out"
        spec = folder / (self.name + self.path.suffix)
        spec.write_bytes(self.raw.replace(b"@MARKER@", str(marker).encode()))
        return spec, marker, out

    def argv(self, command: str, spec: Path, marker: Path, out: Path) -> list[str]:
        words = [command, str(spec), *COMMANDS[command], *self.args]
        return [w.replace("@MARKER@", str(marker)).replace("@OUT@", str(out)) for w in words]

    def expected_field(self, marker: Path) -> str:
        return self.field.replace("@MARKER@", str(marker))


def output_of(argv: list[str]) -> Path | None:
    """The path after the first -o."""
    return Path(argv[argv.index("-o") + 1]) if "-o" in argv else None


def plant_earlier_result(target: Path) -> None:
    """An earlier result at the output path: a file, or a folder holding one."""
    if target.suffix == ".d":
        target.mkdir()
        (target / "earlier.h5").write_bytes(EARLIER_RESULT)
    else:
        target.write_bytes(EARLIER_RESULT)


def earlier_result_intact(target: Path) -> bool:
    if target.suffix == ".d":
        return [p.name for p in target.iterdir()] == ["earlier.h5"] and \
            (target / "earlier.h5").read_bytes() == EARLIER_RESULT
    return target.read_bytes() == EARLIER_RESULT


def _header(raw: bytes) -> dict[str, str]:
    fields: dict[str, str] = {}
    for line in raw.split(b"\n"):
        if not line.startswith(b"#"):
            break
        key, sep, value = line[1:].decode("ascii").strip().partition(":")
        if sep:
            fields[key.strip()] = value.strip()
    return fields


def load_cases() -> list[Case]:
    cases = []
    for path in sorted(BAD_CASES.iterdir()):
        if path.suffix not in (".yaml", ".bin"):
            continue
        raw = path.read_bytes()
        h = _header(raw)
        commands = tuple(COMMANDS) if h["commands"] == "all" else tuple(
            c.strip() for c in h["commands"].split(","))
        count = h.get("expect-count", "1")
        cases.append(Case(
            name=path.stem, path=path, raw=raw, field=h["expect-field"],
            line=None if h["expect-line"] == "none" else int(h["expect-line"]),
            message=h["expect-message"], commands=commands,
            args=tuple(shlex.split(h.get("args", ""))),
            count=None if count == "any" else int(count), guards=h.get("guards against")))
    return cases


CASES = load_cases()
MATRIX = [pytest.param(case, command, id=f"{case.name}-{command}")
          for case in CASES for command in case.commands if command in COMMANDS]


def check_answer(case: Case, code: int, stdout: str, stderr: str, spec: Path,
                 marker: Path) -> None:
    """Exit 2, one well-formed line naming the field (and line), no traceback, no output."""
    try:
        _check_answer(case, code, stdout, stderr, spec, marker)
    except AssertionError as exc:
        if case.guards:  # say which fix of the campaign came undone
            raise AssertionError(f"a fixed bug is back ({case.guards}): {exc}") from None
        raise


def _check_answer(case: Case, code: int, stdout: str, stderr: str, spec: Path,
                  marker: Path) -> None:
    assert code == 2, f"exit {code}\nstdout: {stdout[:500]}\nstderr: {stderr[:1500]}"
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr[:1500]
    assert stdout == "", f"a failing command printed: {stdout[:500]}"
    lines = [ln for ln in stderr.splitlines() if ln and not ln.startswith("warning: ")]
    assert lines, "no error message"
    parsed = [ERROR_LINE.match(ln) for ln in lines]
    assert all(parsed), f"malformed error lines: {lines}"
    for m in parsed:
        assert m["source"] in (str(spec), "error"), m.group(0)
    if case.count is not None:
        assert len(lines) == case.count, f"expected {case.count} line(s), got {lines}"
    field = case.expected_field(marker)
    wanted = [m for m in parsed if m["field"] == field and re.search(case.message, m["message"])]
    assert wanted, f"no line names {field!r} matching {case.message!r}: {lines}"
    if case.line is not None:
        assert any(m["line"] == str(case.line) for m in wanted), \
            f"expected line {case.line}: {lines}"
    else:
        assert all(m["line"] is None for m in wanted), f"unexpected line number: {lines}"


def test_corpus_is_complete():
    """The corpus covers every family of bad input and every case names known commands."""
    assert len(CASES) >= 200
    for case in CASES:
        assert set(case.commands) <= set(COMMANDS) | {"sweep", "batch"}, case.name
    names = {c.name for c in CASES}
    for prefix in ("inj_", "name_", "bomb_", "yaml_", "mass_", "file_", "set_", "flag_",
                   "time_", "rtol_", "undeclared_", "inconsistent_"):
        assert any(n.startswith(prefix) for n in names), prefix
    pinned = [c for c in CASES if c.guards is not None]
    for case in pinned:
        # The failure it guards against, said in words (a reader has no issue tracker).
        assert len(case.guards.split()) >= 3, case.name
        assert not re.search(r"#\d|\bissue\b", case.guards, re.IGNORECASE), case.name
    # The fixes of the campaign stay pinned by their cases.
    for name in CASES_GUARDING_FIXES:
        assert name in {c.name for c in pinned}, f"{name} lost its '# guards against:' line"


#: Cases that pin the bugs fixed during the bad-input campaign; each carries a
#: ``# guards against: ...`` header line.
CASES_GUARDING_FIXES = (
    "number_exponent_huge", "number_5000_digits", "number_beyond_double",
    "number_exact_beyond_double", "number_beyond_double_initial", "number_beyond_double_mass",
    "bomb_expand_power", "bomb_expand_multinomial", "output_samples_huge", "output_every_tiny",
    "max_steps_huge", "equilibria_seed_negative", "equilibria_starts_huge",
    "equilibria_timeout_huge", "bounds_huge", "workprecision_tolerances_mapping",
    "flag_components_unknown", "flag_tolerances_count_huge", "flag_reference_digits_huge",
    "flag_reference_digits_negative", "flag_repeat_zero", "flag_t_end_inf",
    # .nan / .inf said "must be a number, got '.nan'"
    "atol_inf", "baumgarte_nan", "bounds_inf", "initial_tolerance_nan", "initial_value_inf",
    "initial_value_nan", "output_every_nan", "rtol_nan", "time_inf", "time_nan",
    # a bad parameter value: a false "undeclared name" line for each use (exactly one line now)
    "parameter_inf", "parameter_nan", "bomb_in_parameter", "inj_in_parameter",
)


@pytest.mark.parametrize(("case", "command"), MATRIX)
def test_bad_input_in_process(case: Case, command: str, tmp_path: Path):
    """Every case through every command, in-process.

    The cases with a ``# guards against: ...`` header line (CASES_GUARDING_FIXES) pin the bugs
    fixed during the bad-input campaign; a failure names the fix.
    """
    spec, marker, out = case.materialize(tmp_path)
    before = sorted(tmp_path.iterdir())
    start = time.perf_counter()
    result = invoke(case.argv(command, spec, marker, out))
    elapsed = time.perf_counter() - start
    check_answer(case, result.exit_code, result.stdout, result.stderr, spec, marker)
    assert elapsed < hang_limit(WALL_LIMIT), f"{elapsed:.2f} s"
    assert not marker.exists(), "a payload was executed"
    assert sorted(tmp_path.iterdir()) == before, "an output (or a temporary) was written"
    target = output_of(case.argv(command, spec, marker, out))
    if target is not None and command in ("run", "sweep"):
        # An earlier result at the output path is left byte-identical (the other commands
        # share the same load-then-write order; the subprocess tests cover them all).
        plant_earlier_result(target)
        again = invoke(case.argv(command, spec, marker, out))
        assert again.exit_code == 2, again.stderr
        assert earlier_result_intact(target)
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            [p.name for p in before] + [target.name])
        assert not marker.exists()


# --------------------------------------------------------------------------------------
# Subprocesses: wall time and memory under RLIMIT_AS.
# --------------------------------------------------------------------------------------


#: Starts cdyn under the address-space limit and reports its peak RSS. A child forked
#: straight from the test process starts with the test process's resident pages, and the
#: kernel's peak-RSS figure keeps them after exec: once pytest itself had grown past 280 MiB
#: (many test modules loaded), a cdyn that never read the 100 MB file was measured at
#: 283 MiB. This launcher is a fresh small interpreter, so the cdyn it forks is measured
#: alone. argv: limit, rusage file, cdyn, arguments...
_LAUNCHER = """
import os, resource, sys
limit, report, argv = int(sys.argv[1]), sys.argv[2], sys.argv[3:]
pid = os.fork()
if pid == 0:
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    os.execv(argv[0], argv)
_, status, usage = os.wait4(pid, 0)
with open(report, "w") as f:
    f.write(str(usage.ru_maxrss * 1024))
sys.exit(os.waitstatus_to_exitcode(status) % 256)
"""


def run_cdyn(argv: list[str], cwd: Path, timeout: float = 60.0):
    """(exit code, stdout, stderr, wall s, peak RSS bytes) of one cdyn process."""
    out_path, err_path, rss_path = cwd / ".stdout", cwd / ".stderr", cwd / ".rss"
    with out_path.open("wb") as out, err_path.open("wb") as err:
        start = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-c", _LAUNCHER, str(MEMORY_LIMIT),
                                 str(rss_path), str(CDYN), *argv],
                                stdout=out, stderr=err, cwd=cwd, start_new_session=True)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the launcher and the cdyn it started
            proc.wait()
        wall = time.perf_counter() - start
    stdout, stderr = out_path.read_text(errors="replace"), err_path.read_text(errors="replace")
    rss = int(rss_path.read_text()) if rss_path.exists() else 0
    for path in (out_path, err_path, rss_path):
        path.unlink(missing_ok=True)
    return proc.returncode, stdout, stderr, wall, rss


#: The cases where time and memory matter most: bombs, YAML bombs, injections, big files.
SUBSET = ("bomb_pow_10_100", "bomb_9_9_9", "bomb_power_tower", "bomb_factorial",
          "bomb_unary_minus_20000", "bomb_sum_3000", "bomb_parentheses_300", "bomb_100kB",
          "bomb_expand_power", "bomb_expand_multinomial", "number_exponent_huge",
          "number_5000_digits", "yaml_billion_laughs", "yaml_self_alias", "yaml_deep_flow",
          "yaml_python_apply", "inj_import_system", "inj_class_bases_chain", "inj_eval",
          "set_bomb_value", "set_injection_value", "output_samples_huge",
          "equilibria_starts_huge", "file_binary_junk", "mass_indefinite")
SUBSET_COMMANDS = ("check", "run")
#: The part of SUBSET in the default run (the rest is ``-m slow``): the alias bomb, 9**9**9,
#: deep nesting, a python tag and 20,000 unary minuses through check, and the python tag
#: through run (the command that writes a result: the earlier one must survive). The 100 MB
#: file is the sixth, through check (test_100_mb_file_refused_fast_in_bounded_memory).
DEFAULT_SUBSET = (("yaml_billion_laughs", "check"), ("bomb_9_9_9", "check"),
                  ("yaml_deep_flow", "check"), ("yaml_python_apply", "check"),
                  ("bomb_unary_minus_20000", "check"), ("yaml_python_apply", "run"))
SUBSET_MATRIX = [pytest.param(name, command, id=f"{name}-{command}",
                              marks=() if (name, command) in DEFAULT_SUBSET else pytest.mark.slow)
                 for name in SUBSET for command in SUBSET_COMMANDS]
MEASURED: list[tuple[str, str, float, int]] = []
MEASURED_BIG_FILE: list[tuple[str, float, int]] = []


def _subprocess_check(case: Case, command: str, folder: Path) -> tuple[float, int]:
    spec, marker, out = case.materialize(folder)
    argv = case.argv(command, spec, marker, out)
    earlier = output_of(argv)
    if earlier is not None:
        plant_earlier_result(earlier)
    code, stdout, stderr, wall, rss = run_cdyn(argv, folder)
    check_answer(case, code, stdout, stderr, spec, marker)
    assert "MemoryError" not in stderr
    assert wall < hang_limit(PROCESS_WALL_LIMIT), f"{wall:.2f} s"
    assert rss < MEMORY_LIMIT * 0.75, f"peak RSS {rss / 2**20:.0f} MiB"
    assert not marker.exists(), "a payload was executed"
    if earlier is not None:
        assert earlier_result_intact(earlier)
        assert {p.name for p in folder.iterdir()} == {spec.name, earlier.name}
    else:
        assert {p.name for p in folder.iterdir()} == {spec.name}
    return wall, rss


@pytest.mark.parametrize(("name", "command"), SUBSET_MATRIX)
def test_bad_input_subprocess_time_and_memory(name: str, command: str, tmp_path: Path):
    """The worst cases as real processes, timed, under RLIMIT_AS (several of them
    pin fixes of the campaign: 1e999999999, the 5,000-digit integer, (x1+x2)**10000,
    output.samples 10**12, equilibria.starts 10**12)."""
    case = next(c for c in CASES if c.name == name)
    if command not in case.commands:
        pytest.skip(f"{name} is bad input only for {', '.join(case.commands)}")
    wall, rss = _subprocess_check(case, command, tmp_path)
    MEASURED.append((name, command, wall, rss))


def _big_file(path: Path, size: int) -> None:
    """A spec file of ``size`` bytes: a valid head, then comment lines."""
    head = b"coordinates: [x]\n"
    line = b"# " + b"x" * 77 + b"\n"
    with path.open("wb") as f:
        f.write(head)
        f.write(line * ((size - len(head)) // len(line)))
        f.write(b"#" * ((size - len(head)) % len(line)))


#: Peak RSS bound of the 100 MB file's process: the file is never read whole (the process
#: alone is ~85-130 MiB, depending on what the command imports; reading the file would add
#: at least its 100 MiB).
BIG_FILE_RSS_LIMIT = 200 * 2**20


@pytest.mark.parametrize("command", ["check", pytest.param("run", marks=pytest.mark.slow)])
def test_100_mb_file_refused_fast_in_bounded_memory(command: str, tmp_path: Path):
    """A 100 MB spec is refused from its size, fast and in bounded memory."""
    spec = tmp_path / "huge.yaml"
    _big_file(spec, 100 * 2**20)
    assert spec.stat().st_size == 100 * 2**20
    argv = [command, str(spec), *COMMANDS[command]]
    argv = [a.replace("@OUT@", str(tmp_path / "out")) for a in argv]
    code, stdout, stderr, wall, rss = run_cdyn(argv, tmp_path)
    assert code == 2, stderr
    assert stderr.strip() == f"{spec}: file: spec file is too large ({100 * 2**20} bytes; " \
                             f"at most {2**20})"
    assert stdout == ""
    assert wall < hang_limit(PROCESS_WALL_LIMIT)
    assert rss < BIG_FILE_RSS_LIMIT, f"peak RSS {rss / 2**20:.0f} MiB: the file was read"
    assert {p.name for p in tmp_path.iterdir()} == {"huge.yaml"}
    MEASURED_BIG_FILE.append((command, wall, rss))


def test_many_values_refused_fast(tmp_path: Path):
    """A 600 kB flow list of 300,000 numbers took 21 s in PyYAML's pure-Python
    scanner; the value cap is now checked while scanning (with libyaml)."""
    spec = tmp_path / "many.yaml"
    spec.write_text("coordinates: [x]\noutput:\n  times: [" + ",".join(["1"] * 300_000)
                    + "]\n", encoding="utf-8")
    start = time.perf_counter()
    result = invoke(["check", str(spec)])
    elapsed = time.perf_counter() - start
    assert result.exit_code == 2
    assert result.stderr.strip() == f"{spec}:3: yaml: spec has too many values (more than 20000)"
    # was 21 s; ~0.2 s on an idle machine
    assert elapsed < hang_limit(WALL_LIMIT), f"{elapsed:.2f} s"


def test_measurements_reported(capsys):
    """Print what the subprocess subset measured (runs after it in file order)."""
    if not MEASURED:
        pytest.skip("the subprocess subset did not run in this session")
    walls = sorted(m[2] for m in MEASURED)
    rss = sorted(m[3] for m in MEASURED)
    with capsys.disabled():
        mid = len(walls) // 2
        print(f"\nbad input, {len(MEASURED)} subprocess runs: wall median {walls[mid]:.2f}"
              f" s, max {walls[-1]:.2f} s; peak RSS median {rss[mid] / 2**20:.0f} MiB, "
              f"max {rss[-1] / 2**20:.0f} MiB (limit {MEMORY_LIMIT / 2**30:.0f} GiB)")
        for command, wall, big_rss in MEASURED_BIG_FILE:
            print(f"100 MB file, {command}: {wall:.2f} s, peak RSS {big_rss / 2**20:.0f} MiB "
                  f"(bound {BIG_FILE_RSS_LIMIT / 2**20:.0f} MiB)")
    assert walls[-1] < hang_limit(PROCESS_WALL_LIMIT)


@pytest.mark.slow
@pytest.mark.parametrize(("case", "command"), MATRIX)
def test_bad_input_subprocess_full_matrix(case: Case, command: str, tmp_path: Path):
    """Every case through every command as a process (the cases guarding fixes too)."""
    _subprocess_check(case, command, tmp_path)
