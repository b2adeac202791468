"""Parameter estimation (`cdyn fit`): a spec's parameters fitted to measurements by
weighted least squares, with the exact Jacobian from the forward sensitivities of a run
(cdyn.engine.run.sensitivity), and honest uncertainties.

Owns: reading and checking the data (``data``: a CSV file or a run result), the model's
values and derivatives at the data (``observables``: coordinates, velocities, invariants,
definitions), the estimation and its statistics (``estimate``: scipy's least_squares,
standard errors, correlations, identifiability), the fitted spec written back
(``spec_writer``).

May import: errors, interrupts, io, spec, model, numeric, formulations, integrate,
compiled, run.
"""
