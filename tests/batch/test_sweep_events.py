"""A sweep of a spec with `events` counts each task's events in its summary row.

Expected counts from the closed form of the falling mass y = h - g t^2 / 2 thrown down
from h: it passes y = 1 once if h > 1 (never from below), and the stop at y = 0.5 ends
every run (one stop per task); the times come from each task's own result file.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from cdyn.engine.batch.summary import read_summary
from tests.helpers import cli_code_out, write_spec

G = 9.81
FALL = f"""
cdyn: 1
name: fall_sweep
coordinates: [y]
parameters: {{g: {G}, h: 2}}
forces: ["-g"]
initial: {{q: {{y: h}}, q_dot: {{y: 0}}}}
simulate: {{t_end: 2, rtol: 1e-10, atol: 1e-12}}
output: {{samples: 21}}
events:
  - {{name: one, when: "y - 1", direction: falling}}
  - {{name: half, when: "y - 0.5", direction: falling, action: stop}}
"""


@pytest.mark.parametrize("summary_only", [False, True])
def test_the_summary_counts_each_tasks_events(tmp_path, summary_only):
    out = tmp_path / "sweep"
    code, text = cli_code_out("sweep", write_spec(tmp_path, FALL), "--grid", "h=0.8,1.5,3",
                              "--workers", "1", "-o", out, "--quiet",
                              *(["--summary-only"] if summary_only else []))
    assert code == 0, text
    s = read_summary(out)
    h = s["inputs"]["h"]
    assert h.tolist() == [0.8, 1.5, 3.0]
    expected_one = (h > 1).astype(float)  # y = 1 is passed only from above
    assert np.array_equal(s["events"]["record"], expected_one)
    assert np.array_equal(s["events"]["stop"], [1.0, 1.0, 1.0])
    assert np.array_equal(s["events"]["count"], expected_one + 1)
    for i, hi in enumerate(h):
        t_stop = math.sqrt(2 * (hi - 0.5) / G)
        assert s["status"][i] == "ok"
        assert abs(float(s["message"][i].split("t=")[1]) - t_stop) < 1e-9
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["n events"]) for r in rows] == (expected_one + 1).tolist()
    assert [float(r["n stop events"]) for r in rows] == [1.0, 1.0, 1.0]
    assert [float(r["n record events"]) for r in rows] == expected_one.tolist()


def test_a_sweep_of_a_spec_without_events_has_no_event_columns(tmp_path):
    out = tmp_path / "sweep"
    code, text = cli_code_out("sweep", write_spec(tmp_path, FALL.split("events:")[0]),
                              "--grid", "h=0.8,1.5", "--workers", "1", "-o", out, "--quiet")
    assert code == 0, text
    assert read_summary(out)["events"] == {}
    assert "events" not in (out / "summary.csv").read_text().splitlines()[0]
