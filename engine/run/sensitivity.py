"""Forward sensitivities in a run (`simulate.sensitivities`, ``--sensitivities``).

:func:`augment` turns a set-up run into one that integrates the sensitivities beside its
state (:class:`cdyn.engine.formulations.sensitivity.WithSensitivities`, with the
symbolic derivatives of :mod:`cdyn.engine.numeric.sensitivity`), after refusing what
they cannot follow yet (:func:`refuse_unsupported`); :func:`finish` puts the sampled
sensitivities into the run's data (dataset ``sensitivities``, samples x targets x 2n).

On the compiled backend the C drivers integrate S (csrc/uk_sens.c, with the
derivatives of :mod:`cdyn.engine.compiled.sens_codegen`: the same symbolic terms); the
Python formulation built here gives both backends S(0), P = dp/d(targets) and sigma. A
sensitivity run keeps its samples in memory (no streaming) and takes no checkpoints.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cdyn.engine.errors import Problem, SpecError, UsageError

#: Formulations whose state is [q, q_dot] (and W): the ones the sensitivities follow.
SUPPORTED_FORMULATIONS = ("standard", "baumgarte", "projection")


def option_field(request) -> str:
    """Where the names came from: ``--sensitivities`` or ``simulate.sensitivities``."""
    return "--sensitivities" if request is not None and request.sensitivities else \
        "simulate.sensitivities"


def refuse_unsupported(spec, model, field: str) -> None:
    """The one check of what forward sensitivities cannot cross yet: a jump of the state
    (an event, an impact of a unilateral constraint) needs its saltation matrix to carry
    S across, which cdyn does not compute.

    Raises
    ------
    SpecError
        The spec has ``events`` or the model unilateral constraint rows.
    """
    line = spec.lines.get(field, spec.lines.get("simulate"))
    why = None
    if spec.events:
        why = "the spec has events"
    elif spec.unilateral or getattr(model, "unilateral", None):
        why = "the model has unilateral constraints"
    if why:
        raise SpecError(spec.source, [Problem(field, f"forward sensitivities cannot be "
                                      f"integrated: {why}, and the jump (saltation) matrices "
                                      "that would carry them across an event or impact are "
                                      "not computed", line)])


def augment(spec, options, setup, checkpoint, request):
    """``setup`` (the run's ``_Setup``) with the sensitivities of ``options.sensitivities``
    integrated beside the state: its formulation wrapped, y0 extended by S(0).

    Raises
    ------
    SpecError
        An unknown name, events or unilateral rows, an unsupported formulation.
    UsageError
        With a checkpoint.
    """
    from cdyn.engine.formulations.sensitivity import WithSensitivities
    from cdyn.engine.numeric.sensitivity import SensitivityTerms, resolve_targets

    field = option_field(request)
    model = setup.backend.model
    refuse_unsupported(spec, model, field)
    if checkpoint is not None:
        raise UsageError("--checkpoint-every cannot be used with sensitivities (a restart "
                         "would need their state in the checkpoint)")
    if options.formulation not in SUPPORTED_FORMULATIONS:
        raise SpecError(spec.source, [Problem(
            "simulate.formulation", f"forward sensitivities follow the formulations "
            f"{', '.join(SUPPORTED_FORMULATIONS)}; {options.formulation} integrates only the "
            "independent velocities and re-chooses them during the run",
            spec.lines.get("simulate.formulation", spec.lines.get("simulate")))])
    targets = resolve_targets(tuple(options.sensitivities), spec, model, field)
    baumgarte = (options.baumgarte_alpha, options.baumgarte_beta) \
        if options.formulation == "baumgarte" else None
    # A fit runs one model at many parameter vectors: its derivatives are generated once
    # (they take p as an argument), kept on the symbolic model (a compiled run's
    # LibraryModel is new in every run; its base is the lambdified model)
    symbolic = getattr(model, "base", model)
    cache = symbolic.__dict__.setdefault("sensitivity_terms", {})
    key = (tuple(targets), baumgarte)
    if key not in cache:
        cache[key] = SensitivityTerms(symbolic, targets, baumgarte)
    terms = cache[key].at(setup.dynamics.p)
    S0 = terms.initial(setup.state, setup.dynamics.p)
    formulation = WithSensitivities(setup.formulation, terms, S0,
                                    options.sensitivity_error_control)
    y0 = np.concatenate([setup.y0, S0.T.ravel() / formulation.sigma])
    return dataclasses.replace(setup, formulation=formulation, y0=y0)


def nonsmooth_warning(formulation) -> str:
    """The warning of a run whose terms have nonsmooth functions ('' without)."""
    found = getattr(getattr(formulation, "terms", None), "nonsmooth", ())
    if not found:
        return ""
    return (f"the equations contain {', '.join(found)}: the sensitivities are one-sided "
            "derivatives where their arguments change sign (a kink or jump of the forces)")


def finish(formulation, traj, data: dict) -> None:
    """The sampled sensitivities into ``data['sensitivities']`` (N, k, 2n) and their
    target names onto ``traj.sensitivity_names`` (nothing for a run without them)."""
    terms = getattr(formulation, "terms", None)
    if terms is None:
        return
    k, n2 = terms.k, 2 * terms.n
    data["sensitivities"] = np.array(traj.sensitivities, dtype=float).reshape(-1, k, n2)
    traj.sensitivity_names = tuple(t.name for t in terms.targets)
