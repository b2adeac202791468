"""The group ``fit`` that `cdyn fit -o FIT.h5` adds to the run result of its estimates
(written to a staging file, which is then renamed onto FIT.h5: the file appears whole).

Layout (docs/results-format.md, "Fit results"): ``fit/t`` (M,) the data times,
``fit/columns`` the measured columns' names, ``fit/data`` (M, C) the measurements (NaN
where missing), ``fit/fitted`` (M, C) the model at the estimates, ``fit/residuals``
(M, C) data - fitted; ``fit/free``, ``fit/estimates`` and ``fit/standard_errors`` (k,)
(NaN: not identifiable); the group's attributes hold the report, the root attribute
``fit`` says the file is a fit.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def publish_fit(stage: Path, output: Path, fit: dict, report: dict) -> None:
    """Add the group ``fit`` to the run result ``stage`` and rename it onto ``output``.

    Parameters
    ----------
    fit : dict
        ``t``, ``columns``, ``data``, ``fitted``, ``free``, ``estimates``,
        ``standard_errors`` (see the module).
    report : dict
        The fit's report (JSON-serialisable), kept as the group's attribute ``report``.
    """
    import h5py

    with h5py.File(stage, "r+") as f:
        g = f.create_group("fit")
        g.create_dataset("t", data=np.asarray(fit["t"], dtype=float))
        string = h5py.string_dtype()
        g.create_dataset("columns", data=list(fit["columns"]), dtype=string)
        data = np.asarray(fit["data"], dtype=float)
        fitted = np.asarray(fit["fitted"], dtype=float)
        g.create_dataset("data", data=data)
        g.create_dataset("fitted", data=fitted)
        g.create_dataset("residuals", data=data - fitted)
        g.create_dataset("free", data=list(fit["free"]), dtype=string)
        g.create_dataset("estimates", data=np.asarray(fit["estimates"], dtype=float))
        g.create_dataset("standard_errors",
                         data=np.asarray(fit["standard_errors"], dtype=float))
        g.attrs["report"] = json.dumps(report, sort_keys=True, default=float)
        f.attrs["fit"] = "cdyn fit"
    os.replace(stage, output)
