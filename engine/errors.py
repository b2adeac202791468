"""Domain errors of cdyn.

Only the CLI turns these into exit codes (see ``cdyn.cli.main``); the engine never
prints or exits. Every error carries user-facing text: one line per problem.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Exit codes of every cdyn command (the CLI maps errors to them in one place).
EXIT_OK = 0
#: An internal error (a bug): the CLI says so in one line.
EXIT_INTERNAL = 1
#: Bad input: a spec, a flag, an input file.
EXIT_BAD_INPUT = 2
#: A numerical failure (singular mass matrix, a diverging run, a task of a sweep failed).
EXIT_NUMERICAL = 3
#: Interrupted by SIGINT / SIGTERM (the shell's 128 + signal number).
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


@dataclass(frozen=True)
class Problem:
    """One problem found in a spec: where it is and what is wrong.

    Attributes
    ----------
    field : str
        Dotted path of the spec field, e.g. ``constraints.holonomic[0]``.
    message : str
        One sentence saying what is wrong (and, where possible, the fix).
    line : int or None
        1-based YAML line of the field, when known.
    """

    field: str
    message: str
    line: int | None = None

    def format(self, source: str) -> str:
        where = f"{source}:{self.line}" if self.line is not None else source
        return f"{where}: {self.field}: {self.message}"


class CdynError(Exception):
    """Base class of every error cdyn reports to a user."""

    exit_code = EXIT_INTERNAL

    def lines(self) -> list[str]:
        """The lines to print on stderr, one per problem."""
        return [f"error: {line}" for line in str(self).splitlines() or [""]]


class SpecError(CdynError):
    """Bad input: a spec (or a flag that overrides it) is invalid. Exit code 2.

    Carries all the problems found, so that a user fixes them in one pass.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, source: str, problems: list[Problem]):
        self.source = source
        self.problems = list(problems)
        super().__init__("\n".join(self.lines()))

    def lines(self) -> list[str]:
        return [p.format(self.source) for p in self.problems]


class UsageError(CdynError):
    """Bad command-line usage or input file outside a spec. Exit code 2."""

    exit_code = EXIT_BAD_INPUT


class NumericalError(CdynError):
    """A numerical failure (singular mass matrix, diverging run...). Exit code 3."""

    exit_code = EXIT_NUMERICAL


class ExpressionError(ValueError):
    """Raised by the expression parser; the spec layer attaches field and line."""
