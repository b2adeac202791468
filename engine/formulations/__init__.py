"""Registry of formulations: `simulate.formulation` name -> class."""

from .base import Formulation
from .baumgarte import Baumgarte
from .constraint_velocity import ConstraintVelocity
from .projection import Projection
from .standard import Standard

FORMULATIONS: dict[str, type[Formulation]] = {
    cls.name: cls for cls in (Standard, ConstraintVelocity, Projection, Baumgarte)
}

__all__ = ["FORMULATIONS", "Formulation"]
