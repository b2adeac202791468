"""The values of a family read without expansion (:mod:`.family_lazy`): made on first use.

A templated family spec at N has fields of N entries each: the values of its indexed
parameters (``theta[i]: 2*pi*i/N`` is ``theta1 .. thetaN``), its initial values, and the
fields only the expanded model reads. Here each template is parsed once, with the index
a symbol, and an entry is that template at its index value, made when it is read:

- :class:`IndexedTemplates`: the templates of the indexed parameters, each in the index
  and the plain parameters' values (an indexed parameter named in a later one, or in an
  initial value, ``rate[i]: w + a*sin(theta[i])``, is replaced by its template), and the
  value of one of them at one index;
- :class:`ParameterValues`: the ``parameter_values`` mapping (plain values as read,
  indexed ones made on first use);
- :class:`TemplatedValues`: one `initial` map;
- :class:`Deferred`: a field the template path does not read (``forces``, ``holonomic``,
  ``definitions``, ``invariants``, ...), the expanded spec's, read the ordinary way on
  first use.

An entry is the exact value of its template at its index (the index replaced by the
integer: the sympy expression the ordinary read's parse of the written-out text gives;
``tests/spec/test_family_lazy.py`` compares them). A function of the index inside a
template (``sin(pi*i/5000)``) costs sympy milliseconds to evaluate at one index, and
several templates share it (the ring's ``rate[i]``, ``y[i]`` and ``y_dot[i]`` all name
``sin(theta[i])``): it is made once per index value and reused (the same object the
rebuild would make, so the value is the same), ``sin`` and ``cos`` of a multiple of pi
without sympy's search for a closed form where it finds none (:mod:`.family_lazy_trig`).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Iterator, Mapping, Sequence

import sympy as sp

from cdyn.engine.spec.family_lazy_floats import TemplateFloats
from cdyn.engine.spec.family_lazy_trig import trig_at
from cdyn.engine.spec.reader import SpecReader
from cdyn.engine.spec.yaml_source import Node

#: The name an indexed parameter ``NAME[i]`` has while a template naming it is parsed
#: (spec names may not start with an underscore: none can clash).
_PLACEHOLDER = "_cdyn_indexed_{}"
#: Largest magnitude a template may reach over i = 1..N by the bound of
#: :func:`_bound_over_range` (below the largest double, 1.8e308, with room to spare):
#: the ordinary read refuses a value beyond the range of a double.
MAX_TEMPLATE_BOUND = 1e300


class UnfitTemplate(Exception):
    """A template the lazy read cannot make at N (the ordinary read reads the spec)."""


class IndexedTemplates:
    """The indexed parameters' templates and the values of templates at an index.

    Parameters
    ----------
    index : str
        The index's name (``i``).
    values : dict of str to sympy.Expr
        The plain parameters' exact values (N included).
    entries : list of (str, Node)
        The indexed parameters in spec order: (name, value node).
    N : int
        The index runs over 1..N.
    """

    def __init__(self, index: str, values: dict, entries: list, N: int):
        self.index = sp.Symbol(index, integer=True)
        self._N = N
        self._index_name = index
        self.names: dict[str, sp.Basic] = {**values, index: self.index}
        self.order: list[str] = []
        self.templates: dict[str, sp.Expr] = {}
        self._memo: dict[tuple[sp.Basic, int], sp.Basic] = {}
        self._atoms: dict[sp.Expr, tuple[sp.Basic, ...]] = {}
        for name, node in entries:
            self.templates[name] = self.parse(node, "parameters")
            self.names[_PLACEHOLDER.format(name)] = self.templates[name]
            self.order.append(name)

    def parse(self, node: Node, field_name: str) -> sp.Expr:
        """The template of ``node`` as the ordinary read parses its written-out text
        (``reader.expression``), the index a symbol and ``NAME[i]`` of an indexed
        parameter its template."""
        text = node.text
        if self.order:
            members = "|".join(re.escape(n) for n in self.order)
            text = re.sub(rf"\b({members})\s*\[\s*{re.escape(self._index_name)}\s*\]",
                          lambda m: _PLACEHOLDER.format(m.group(1)), text)
        if "[" in text:
            raise UnfitTemplate(text)
        value = SpecReader(node, "<template>").expression(
            dataclasses.replace(node, text=text), field_name, self.names)
        if value is None or value.free_symbols - {self.index}:
            raise UnfitTemplate(text)  # the probe read it: not reached for a spec it accepted
        # The ordinary read checks every written-out value (finite, real, within the
        # range of a double); the probe checked a few indices only. A template is made
        # here only where that holds at every index by its form: 1/(i - 30) at N = 60
        # is read the ordinary way, which reports its division by zero at i = 30.
        if value.free_symbols:
            try:
                bound = _bound_over_range(value, self.index, self._N)
            except (OverflowError, TypeError, ValueError):
                bound = math.inf
            if not bound <= MAX_TEMPLATE_BOUND:
                raise UnfitTemplate(text)
        return value

    def at(self, expr: sp.Expr, k: int) -> sp.Expr:
        """``expr`` with the index replaced by ``k`` (exactly ``expr.xreplace({i: k})``:
        the functions of the index in it made once per ``k`` and reused)."""
        if not expr.free_symbols:
            return expr
        atoms = self._atoms.get(expr)
        if atoms is None:
            atoms = self._atoms[expr] = tuple(
                a for a in expr.atoms(sp.Function) if self.index in a.free_symbols)
        k_ = sp.Integer(k)
        rule: dict[sp.Basic, sp.Basic] = {self.index: k_}
        for a in atoms:
            value = self._memo.get((a, k))
            if value is None:
                value = self._memo[(a, k)] = trig_at(
                    a, a.args[0].xreplace({self.index: k_})) if len(a.args) == 1 \
                    else a.xreplace({self.index: k_})
            rule[a] = value
        return expr.xreplace(rule)


def _bound_over_range(expr: sp.Expr, index: sp.Symbol, N: int) -> float:
    """An upper bound of |expr| over index = 1..N, or inf where the form of ``expr`` does
    not show it finite and real there (only sums, products, integer powers, any power
    of the index itself (at least 1), sin and cos of such are bounded)."""
    if index not in expr.free_symbols:
        value = complex(expr)
        return abs(value.real) if value.imag == 0 and math.isfinite(value.real) else math.inf
    if expr == index:
        return float(N)
    if isinstance(expr, (sp.sin, sp.cos)):
        return 1.0 if _bound_over_range(expr.args[0], index, N) < math.inf else math.inf
    if isinstance(expr, (sp.Add, sp.Mul)):
        bounds = [_bound_over_range(a, index, N) for a in expr.args]
        if math.inf in bounds:
            return math.inf
        return math.fsum(bounds) if isinstance(expr, sp.Add) else math.prod(bounds)
    if isinstance(expr, sp.Pow) and expr.exp.is_Rational:
        if expr.base == index:  # i >= 1: every power finite and real
            return float(N) ** max(float(expr.exp), 0.0)
        if expr.exp.is_Integer and expr.exp >= 0:
            base = _bound_over_range(expr.base, index, N)
            return base ** int(expr.exp) if base < math.inf else math.inf
    return math.inf


class _KeyedValues(Mapping):
    """A mapping whose keys, in order, are those of ``self._keys`` (a dict set by the
    subclass), and whose values the subclass makes on first read."""

    _keys: dict

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: object) -> bool:
        return key in self._keys


class ParameterValues(_KeyedValues):
    """``parameter_values`` at N: the plain values, then each indexed parameter's N
    values (``theta1 .. thetaN, rate1 .. rateN``, the ordinary read's order), an indexed
    value made when it is read."""

    def __init__(self, plain: dict, templates: IndexedTemplates, N: int):
        self._plain, self._templates, self._N = dict(plain), templates, N
        self._keys = dict.fromkeys(plain)
        self._indexed: dict[str, tuple[str, int]] = {}
        for name in templates.order:
            for k in range(1, N + 1):
                self._indexed[f"{name}{k}"] = (name, k)
        self._keys.update(dict.fromkeys(self._indexed))
        self._made: dict[str, sp.Expr] = {}
        self._floats: dict[str, float] = {}
        self.fallbacks = 0

    def __getitem__(self, key: str) -> sp.Expr:
        if key in self._plain:
            return self._plain[key]
        value = self._made.get(key)
        if value is None:
            name, k = self._indexed[key]
            value = self._made[key] = self._templates.at(self._templates.templates[name], k)
        return value

    def floats(self, keys: Sequence[str]) -> list[float]:
        """``float(self[key])`` of each key, bit for bit sympy's float of the exact
        value, most indexed ones without making it (:mod:`.family_lazy_floats`); made
        once (the setup, the input digest, the warm-run cache and the result file each
        read all of them). ``self.fallbacks``: how many were made the sympy way."""
        made = self._floats
        wanted: dict[str, list[tuple[str, int]]] = {}
        for key in keys:
            if key in made:
                continue
            if key in self._plain:
                made[key] = float(self._plain[key])
            else:
                name, k = self._indexed[key]
                wanted.setdefault(name, []).append((key, k))
        for name, places in wanted.items():
            fast = TemplateFloats(self._templates.templates[name], self._templates.index,
                                  lambda k, n=name: self[f"{n}{k}"])
            made.update(zip([key for key, _ in places], fast.floats([k for _, k in places]),
                            strict=True))
            self.fallbacks += fast.fallbacks
        return [made[key] for key in keys]

    def __repr__(self) -> str:
        return repr(dict(self.items()))


class TemplatedValues(_KeyedValues):
    """The initial values of one `initial` map at N, each template parsed once.

    Keys are in the ordinary read's order (``x1 .. xN, y1 .. yN``); an item is the exact
    value of its template at its index (the index replaced by the integer: the sympy
    expression the ordinary read's parse of the written-out text gives), made when it is
    read. (Rounding each value to a double directly, in mpmath over the whole range, is
    ten times faster but differs from sympy's float() of the exact value in the last
    bit for about one value in ten: the run's start would not be the same. :meth:`floats`
    rounds at 120 and 160 bits instead, with sympy's float of the values near a rounding
    boundary: bit for bit, :mod:`.family_lazy_floats`.)

    Parameters
    ----------
    templates : IndexedTemplates
        The parser (the index, the parameters' values and indexed templates).
    N : int
    entries : list of (family, velocity key, line, value node)
    suffix : str
        ``""`` for ``initial.q``, ``"_dot"`` for ``initial.q_dot``.
    """

    def __init__(self, templates: IndexedTemplates, N: int, entries: list, suffix: str):
        self._at, self._index, self.fallbacks = templates.at, templates.index, 0
        self._keys: dict[str, tuple[int, int]] = {}
        self._templates = []
        for t, (family, _, _, node) in enumerate(entries):
            self._templates.append(templates.parse(node, "initial"))
            for k in range(1, N + 1):
                self._keys[f"{family}{k}{suffix}"] = (t, k)

    def __getitem__(self, key: str) -> sp.Expr:
        t, k = self._keys[key]
        return self._at(self._templates[t], k)

    def floats(self, keys: Sequence[str]) -> list[float]:
        """``float(self[key])`` of each key, NaN for a key without a value: bit for bit
        sympy's float of the exact value, most without making it
        (:mod:`.family_lazy_floats`; the count made the sympy way is
        ``self.fallbacks``)."""
        out = [math.nan] * len(keys)
        wanted: dict[int, list[tuple[int, int]]] = {}
        for j, key in enumerate(keys):
            tk = self._keys.get(key)
            if tk is not None:
                wanted.setdefault(tk[0], []).append((j, tk[1]))
        self.fallbacks = 0
        for t, places in wanted.items():
            expr = self._templates[t]
            fast = TemplateFloats(expr, self._index, lambda k, e=expr: self._at(e, k))
            for (j, _), value in zip(places, fast.floats([k for _, k in places]),
                                     strict=True):
                out[j] = value
            self.fallbacks += fast.fallbacks
        return out


class Deferred(Sequence):
    """A field made on first use (for ``forces``, ``holonomic``, ``definitions`` and
    ``invariants``: the expanded spec's, read once the ordinary way).

    Its length is known without making it; anything else (items, iteration, arithmetic,
    attributes: a Matrix's ``shape``, a dict's ``items``) is answered by the field itself.
    """

    def __init__(self, make: Callable, length: int):
        self._make, self._length, self._value = make, length, None

    def expanded(self):
        """The field as the ordinary read gives it."""
        if self._value is None:
            self._value = self._make()
        return self._value

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, key):
        return self.expanded()[key]

    def __iter__(self) -> Iterator:
        return iter(self.expanded())

    def __contains__(self, key) -> bool:
        return key in self.expanded()

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.expanded(), name)

    def __eq__(self, other) -> bool:
        return self.expanded() == (other.expanded() if isinstance(other, Deferred)
                                   else other)

    __hash__ = None

    def __add__(self, other):
        return self.expanded() + other

    def __radd__(self, other):
        return other + self.expanded()

    def __repr__(self) -> str:
        return repr(self.expanded())
