"""The run options as keyword arguments of the API: its functions take them as
``**options`` and show them, from the records of :mod:`cdyn.engine.contract.run_options`,
in their signature (``inspect.signature``, ``help()``) and their docstring.

The one check of their values is :func:`cdyn.engine.run.request.check_run_options`
(through :class:`~cdyn.engine.run.request.RunRequest` for the options a spec holds).
"""

from __future__ import annotations

import inspect
import textwrap
from collections.abc import Callable, Iterable

from cdyn.engine.contract.run_options import RUN_OPTIONS, RunOption


def with_run_options(func: Callable, records: Iterable[RunOption] | None = None
                     ) -> inspect.Signature:
    """``func``'s signature with its ``**options`` replaced by one keyword-only parameter
    per record (all of :data:`RUN_OPTIONS` by default), each with its default."""
    records = list(RUN_OPTIONS.values() if records is None else records)
    signature = inspect.signature(func)
    fixed = [p for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
    keywords = [inspect.Parameter(o.name, inspect.Parameter.KEYWORD_ONLY, default=o.default,
                                  annotation=o.kind if o.default is not None
                                  else o.kind | None) for o in records]
    return signature.replace(parameters=[*fixed, *keywords])


def options_doc(indent: int, records: Iterable[RunOption] | None = None) -> str:
    """The numpydoc lines of the run options (name : type, the help text below it)."""
    lines = []
    for o in RUN_OPTIONS.values() if records is None else records:
        where = f" (``{o.flag}``; replaces ``{o.spec_key}``)" if o.spec_key else \
            f" (``{o.flag}``)"
        lines.append(f"{o.name} : {o.kind.__name__}, optional")
        text = textwrap.wrap(o.help + where, 80, break_on_hyphens=False)
        lines.extend("    " + line for line in text)
    return textwrap.indent("\n".join(lines), " " * indent)
