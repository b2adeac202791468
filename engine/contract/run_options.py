"""The options of a run, one :class:`RunOption` record each: the only declaration of them.

Everything else that names a run option reads :data:`RUN_OPTIONS`: the typer options of
``cdyn run`` (``cli/run_command.py`` builds the command's signature from the records),
the keyword arguments of ``cdyn.run`` and their one validation
(:func:`cdyn.engine.run.request.check_run_options`), the fields of
:class:`~cdyn.engine.run.request.RunRequest` (the records with a spec key), and the
ranges and choices the spec's ``simulate:`` section accepts
(:func:`cdyn.engine.spec.run_sections.read_simulate`). Adding a run option is one record
here (docs/architecture.md, "How to add a run option").

A record checks one value on its own (:meth:`RunOption.problem`); what depends on the
spec (``t_end`` after ``t_start``, LSODA with the projection formulation) is checked by
:func:`cdyn.engine.run.request.resolve_options`.

Standard library only (the bottom layer): the error raised for a bad value is made one
layer up, in :mod:`cdyn.engine.run.request`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from cdyn.engine.contract import formulations, methods

#: Backends of `simulate.backend` (:mod:`cdyn.engine.compiled.constants` says when
#: `compiled` applies): ``auto`` picks compiled where it applies.
BACKEND_NAMES = ("auto", "python", "compiled")


@dataclass(frozen=True)
class RunOption:
    """One option of a run (``cdyn run --FLAG``, ``cdyn.run(KEYWORD=)``).

    Attributes
    ----------
    name : str
        The API's keyword and the RunRequest field (``t_end``).
    kind : type
        ``float``, ``str`` or ``bool``: the value's type on the command line and in the
        API (an int is accepted for a float, and made a float: 1 and 1.0 are one input).
    help : str
        The CLI's ``--help`` line.
    flag : str
        The CLI's flag (``--t-end``).
    default : object
        The value when the option is not given; None: the spec's value (``spec_key``),
        or nothing (no checkpoints).
    spec_key : str or None
        The spec field this option replaces (``simulate.t_end``); None for an option of
        the run itself (checkpoints), which is no RunRequest field.
    choices : tuple of str or None
        The accepted values of a text option.
    positive : bool
        A number that must be greater than 0 (the spec section requires it too).
    names : bool
        A text option that is a list of names: comma-separated on the command line
        (``c,k``), a list of str or one comma-separated str in the API; normalized to a
        tuple of str.
    """

    name: str
    kind: type
    help: str
    flag: str
    default: object = None
    spec_key: str | None = None
    choices: tuple[str, ...] | None = None
    positive: bool = False
    names: bool = False

    @property
    def spec_field(self) -> str | None:
        """The key inside the spec section (``t_end`` of ``simulate.t_end``)."""
        return self.spec_key.rpartition(".")[2] if self.spec_key else None

    def problem(self, value: object) -> str | None:
        """What is wrong with ``value`` on its own (None: nothing), in words that follow
        the option's name (``rtol: must be a positive number, got -1``)."""
        if value is None:
            return None
        if self.kind is bool:
            return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
        if self.names:
            return names_problem(value)
        if self.kind is str:
            if not isinstance(value, str):
                return f"must be a text, got {value!r}"
            if self.choices is not None and value not in self.choices:
                return (f"unknown {self.name} '{value}'; expected one of: "
                        f"{', '.join(self.choices)}")
            return None
        # a number: bool is refused (True is not a time), NaN and infinities too (`--t-end
        # inf` integrated for 15 s and failed as a numerical error)
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return f"must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"must be a finite number, got {float(value)}"
        if self.positive and not value > 0:
            return f"must be a positive number, got {float(value):g}"
        return None

    def normalized(self, value: object) -> object:
        """A valid ``value`` in its one form (a float option's int as a float)."""
        if value is not None and self.kind is float:
            return float(value)
        if value is not None and self.names:
            return split_names(value)
        return value


def split_names(value: str | list | tuple) -> tuple[str, ...]:
    """The names of a list option: ``"c, k"`` or ``["c", "k"]`` -> ``("c", "k")``."""
    items = value.split(",") if isinstance(value, str) else list(value)
    return tuple(str(item).strip() for item in items)


def names_problem(value: object) -> str | None:
    """What is wrong with the value of a list-of-names option (None: nothing)."""
    if isinstance(value, str):
        items = value.split(",")
    elif isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        items = list(value)
    else:
        return f"must be a comma-separated text or a list of names, got {value!r}"
    names = [item.strip() for item in items]
    if not names or any(not name for name in names):
        return f"must name at least one parameter or initial value, with no empty name, " \
               f"got {value!r}"
    if len(set(names)) != len(names):
        return f"names a value twice: {value!r}"
    return None


#: Every run option, by name, in the order ``cdyn run --help`` lists them.
RUN_OPTIONS: dict[str, RunOption] = {o.name: o for o in (
    RunOption("method", str, ", ".join(methods.METHODS) + f" or {methods.AUTO}.", "--method",
              spec_key="simulate.method", choices=methods.method_names()),
    RunOption("rtol", float, "Relative tolerance.", "--rtol", spec_key="simulate.rtol",
              positive=True),
    RunOption("atol", float, "Absolute tolerance.", "--atol", spec_key="simulate.atol",
              positive=True),
    RunOption("t_end", float, "Final time.", "--t-end", spec_key="simulate.t_end"),
    RunOption("formulation", str, formulations.help_text(), "--formulation",
              spec_key="simulate.formulation", choices=formulations.formulation_names()),
    RunOption("backend", str, "auto (compiled where it applies), python or compiled.",
              "--backend", spec_key="simulate.backend", choices=BACKEND_NAMES),
    RunOption("sensitivities", str, "Integrate the forward sensitivities d(q, q_dot)/dp "
              "of these parameters or initial values (c,k,q0.x,q_dot0.x).",
              "--sensitivities", spec_key="simulate.sensitivities", names=True),
    RunOption("checkpoint_every", float, "Write a checkpoint (OUT.checkpoint.h5) every DT "
              "of simulated time; the integrator restarts at each boundary.",
              "--checkpoint-every", positive=True),
    RunOption("resume", bool, "Continue from the checkpoint of a killed run (same spec, "
              "options and --checkpoint-every).", "--resume", default=False),
)}


def request_options() -> tuple[RunOption, ...]:
    """The options that replace a spec value: the fields of a RunRequest."""
    return tuple(o for o in RUN_OPTIONS.values() if o.spec_key is not None)

