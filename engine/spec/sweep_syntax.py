"""The sweep syntax of specs and flags: grid axes, distributions, swept variables.

``NAME=START:STOP:NUM`` or a comma list (a grid axis), ``NAME=uniform(a,b)``,
``normal(mu,sigma)``, ``loguniform(a,b)`` (a random variable), ``q.X`` / ``q_dot.X`` for
initial values. Nothing is evaluated: each form is matched by a regular expression and its
numbers are read with :func:`float`. The spec's ``sweep:`` section (:mod:`.document`) and
the ``cdyn sweep`` flags (:mod:`cdyn.engine.batch`) both read it from here.

May import: :mod:`cdyn.engine.errors`, numpy.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from cdyn.engine.errors import UsageError

#: What a task of a sweep computes.
TASK_KINDS = ("run", "equilibria")
#: Upper bound of tasks in one sweep: a typo such as 0:1:1000000 should be refused, not run.
MAX_TASKS = 200_000
#: Distributions of ``--random`` / ``sweep.random`` and the meaning of their two numbers.
DISTRIBUTIONS = {"uniform": "low, high", "normal": "mean, standard deviation",
                 "loguniform": "low, high (both > 0)"}

_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_AXIS_RE = re.compile(rf"^\s*({_NUM})\s*:\s*({_NUM})\s*:\s*(\d+)\s*$")
_LIST_RE = re.compile(rf"^\s*{_NUM}\s*(?:,\s*{_NUM}\s*)*,?\s*$")
_DIST_RE = re.compile(rf"^\s*([a-z]+)\s*\(\s*({_NUM})\s*,\s*({_NUM})\s*\)\s*$")
_INITIAL_KEY_RE = re.compile(r"^(q|q_dot)\.([A-Za-z][A-Za-z0-9_]*)$")


def _clip(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


@dataclass(frozen=True)
class Distribution:
    """A random variable's law: ``kind(a, b)``.

    Attributes
    ----------
    kind : {'uniform', 'normal', 'loguniform'}
    a, b : float
        low/high for uniform and loguniform, mean/standard deviation for normal.
    """

    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """Draw ``size`` values, shape (size,)."""
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b, size)
        if self.kind == "normal":
            return rng.normal(self.a, self.b, size)
        return np.exp(rng.uniform(math.log(self.a), math.log(self.b), size))

    def __str__(self) -> str:
        return f"{self.kind}({self.a!r}, {self.b!r})"


def parse_axis(text: str) -> tuple[float, ...]:
    """Values of a grid axis: ``START:STOP:NUM`` (NUM evenly spaced values, both ends
    included) or a comma list ``v1,v2,...``.

    Raises
    ------
    ValueError
        With a one-line message saying what is expected.
    """
    text = str(text)
    if (m := _AXIS_RE.match(text)) is not None:
        start, stop, num = float(m.group(1)), float(m.group(2)), int(m.group(3))
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise ValueError(f"START and STOP must be finite, got '{text.strip()}'")
        if num < 1 or num > MAX_TASKS:
            raise ValueError(f"NUM must be between 1 and {MAX_TASKS}, got {num}")
        if num == 1 and start != stop:
            raise ValueError("NUM = 1 needs START = STOP (or give the single value)")
        return tuple(float(v) for v in np.linspace(start, stop, num))
    if _LIST_RE.match(text):
        values = tuple(float(v) for v in text.split(",") if v.strip())
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"values must be finite, got '{text.strip()}'")
        if len(set(values)) != len(values):
            raise ValueError(f"values repeat in '{text.strip()}'")
        return values
    raise ValueError(f"expected START:STOP:NUM (e.g. 0:1:5) or a comma list of numbers, got "
                     f"'{_clip(text)}'")


def parse_distribution(text: str) -> Distribution:
    """A :class:`Distribution` from ``uniform(a,b)``, ``normal(mu,sigma)`` or
    ``loguniform(a,b)`` (matched by a regular expression; nothing is evaluated).

    Raises
    ------
    ValueError
        With a one-line message saying what is expected.
    """
    text = str(text)
    m = _DIST_RE.match(text)
    if m is None:
        raise ValueError(f"expected uniform(a,b), normal(mu,sigma) or loguniform(a,b) with "
                         f"numbers a, b, got '{_clip(text)}'")
    kind, a, b = m.group(1), float(m.group(2)), float(m.group(3))
    if kind not in DISTRIBUTIONS:
        raise ValueError(f"unknown distribution '{kind}'; expected one of: "
                         f"{', '.join(DISTRIBUTIONS)}")
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"the numbers of {kind}() must be finite")
    if kind == "normal" and not b > 0:
        raise ValueError(f"normal(mu, sigma) needs sigma > 0, got {b:g}")
    if kind in ("uniform", "loguniform") and not b > a:
        raise ValueError(f"{kind}(a, b) needs a < b, got a = {a:g}, b = {b:g}")
    if kind == "loguniform" and not a > 0:
        raise ValueError(f"loguniform(a, b) needs a > 0, got {a:g}")
    return Distribution(kind, a, b)


@dataclass(frozen=True)
class Variable:
    """One swept quantity: a parameter or an initial value, on a grid or random.

    Attributes
    ----------
    name : str
        A parameter name, or ``q.X`` / ``q_dot.X`` for the initial value of coordinate X.
    values : tuple of float or None
        Grid values (None for a random variable).
    distribution : Distribution or None
    offset : bool
        For initial values: the drawn/grid value is added to the spec's own value
        (``q.x=+normal(0,1e-3)``) instead of replacing it.
    """

    name: str
    values: tuple[float, ...] | None = None
    distribution: Distribution | None = None
    offset: bool = False

    @property
    def is_initial(self) -> bool:
        return "." in self.name

    def describe(self) -> str:
        sign = "+" if self.offset else ""
        if self.distribution is not None:
            return f"{self.name}={sign}{self.distribution}"
        return f"{self.name}={sign}[{len(self.values)} values]"


def parse_variable(item: str, flag: str, *, random: bool | None) -> Variable:
    """Parse one ``NAME=SYNTAX`` flag value.

    Parameters
    ----------
    item : str
        ``NAME=START:STOP:NUM``, ``NAME=v1,v2``, ``NAME=dist(a,b)``; for ``--initial`` the
        name is ``q.X`` or ``q_dot.X`` and the syntax may start with ``+`` (offset).
    flag : str
        The flag, for messages (``--grid``, ``--random``, ``--initial``).
    random : bool or None
        True: a distribution is required; False: an axis is required; None: either.

    Raises
    ------
    UsageError
        One line naming the flag and what is expected.
    """
    name, sep, syntax = str(item).partition("=")
    name = name.strip()
    if not sep or not name or not syntax.strip():
        raise UsageError(f"{flag}: expected NAME=VALUES, got '{_clip(str(item))}'")
    try:
        return variable(name, syntax, random=random, initial=flag == "--initial")
    except ValueError as exc:
        raise UsageError(f"{flag} {name}: {exc}") from None


def variable(name: str, syntax: str, *, random: bool | None, initial: bool) -> Variable:
    """The :class:`Variable` ``name`` with values ``syntax`` (ValueError on bad syntax)."""
    syntax = str(syntax).strip()
    offset = False
    if initial:
        if _INITIAL_KEY_RE.match(name) is None:
            raise ValueError("initial values are named q.COORDINATE or q_dot.COORDINATE")
        if syntax.startswith("+"):
            offset, syntax = True, syntax[1:].strip()
    is_dist = _DIST_RE.match(syntax) is not None or bool(re.match(r"^\s*[a-z]+\s*\(", syntax))
    if random is None:
        random = is_dist
    if random:
        return Variable(name, distribution=parse_distribution(syntax), offset=offset)
    if is_dist:
        raise ValueError("a distribution is a random variable (use --random, or --initial "
                         "with --samples)")
    return Variable(name, values=parse_axis(syntax), offset=offset)


# --- the plan -----------------------------------------------------------------------------
