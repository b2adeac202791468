"""A method added by one record: scipy's RK23 (Bogacki-Shampine 3(2)), registered at import.

As a pytest plugin, ``python -m pytest -p tests.plugins.rk23 ...``: imported before the
test modules (and so before cdyn's derived method tuples), so every test parametrized
over the method registry also runs RK23. A script that ``import tests.plugins.rk23``
first gets the same cdyn (tests/run/test_method_record.py runs both in subprocesses).
The record is the whole addition: no C entry (the compiled backend falls back to Python
for it), no solver class of its own (cdyn's subclass of scipy's RK23 is made from the
record's restart kind).
"""

from __future__ import annotations

from cdyn.engine.contract.methods import Method, Restart, register

#: Extent of RK23's stability region on the negative real axis: the root x ~ 2.5127 of
#: |R(-x)| = 1 for its propagated third-order solution, R(z) = 1 + z + z^2/2 + z^3/6 (every
#: three-stage third-order method has this R; Hairer-Wanner II, Fig. IV.2.1 shows the
#: region; tests/run/test_method_record.py recomputes the root).
RK23_STABILITY_RADIUS = 2.5127

RK23 = Method("RK23", implicit=False, order=3, error_order=2,
              dense_output="cubic Hermite interpolant (free)",
              scipy_class="RK23", restart=Restart.RESYNC,
              stability_radius=RK23_STABILITY_RADIUS,
              summary="explicit Runge-Kutta 3(2), Bogacki-Shampine, Python backend")

register(RK23)
