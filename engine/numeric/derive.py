"""The numeric model of a spec: the template path for a family that fits, else lambdified.

Imports nothing symbolic at module level (a warm run's modules may import it); the
derivation's modules are imported when a model is derived.
"""

from __future__ import annotations

from cdyn.engine.numeric.interface import NumericModel


def derived_model(spec, templated: bool = True) -> NumericModel:
    """The numeric model of ``spec`` (a :class:`~cdyn.engine.spec.document.Spec`).

    An indexed family that fits the template path
    (:mod:`cdyn.engine.model.family_template`) is derived once for every N and evaluated
    by its templates (:class:`~cdyn.engine.numeric.family_model.FamilyModel`, whose
    compiled library serves every N); any other spec is derived as expanded
    (:class:`~cdyn.engine.numeric.lambdified.LambdifiedModel`).

    ``templated=False`` derives a family as expanded too: a run with forward
    sensitivities differentiates the symbolic system, which a template model has not.
    """
    if templated and spec.index_parameters:
        from cdyn.engine.model.family_template import templated_family

        template, _ = templated_family(spec)
        if template is not None:
            from cdyn.engine.numeric.family_model import FamilyModel

            return FamilyModel(spec, template)
    from cdyn.engine.model.system import ConstrainedSystem
    from cdyn.engine.numeric.lambdified import LambdifiedModel

    return LambdifiedModel(ConstrainedSystem(spec))
