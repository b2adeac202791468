"""A store sweep keeps what a run file has beyond the per-sample datasets: the events
(`events` group: flat along the store's `event` dimension, `event_task` naming each
event's task, `n_events(task)`) and the rigid bodies' datasets (`bodies/<name>/*` as
`body_<name>_<dataset>`).

Expectations come from outside the store code: the bouncing ball's impact times from
its closed form (fall time sqrt(2h/g), each bounce e times the speed, so the k-th
interval between impacts is 2 e^k sqrt(2h/g)); the torque-free body's angular velocity at
the start from the spec's w1, w2, w3 (the body frame starts as the world frame, so both
are the same there) and its quaternion from q; the event counts from the summary rows,
and every event and body dataset from a direct run's file of the same parameters.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

import cdyn
from cdyn.engine.batch.store import STORE_NAME
from tests.helpers import ROOT

BALL = ROOT / "specs" / "contact" / "bouncing_ball.yaml"
BODY = ROOT / "specs" / "bodies" / "torque_free.yaml"
#: The ball's restitutions swept, and its spec's other values (g, h).
RESTITUTIONS = [0.3, 0.6]
G, H = 9.81, 1.0
#: Impact times agree with the closed form to the event location's accuracy (the spec's
#: rtol/atol are 1e-12; the root is refined to about that).
T_TOL = 1e-7


def _text(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


@pytest.fixture(scope="module")
def ball_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ball") / "sweep"
    result = cdyn.sweep(BALL, grid={"e": RESTITUTIONS}, output=folder, workers=1,
                        store=True)
    assert result.exit_code == 0
    return folder, result


def test_store_events_are_the_impacts_of_the_closed_form(ball_store):
    folder, _ = ball_store
    with h5py.File(folder / STORE_NAME, "r") as f:
        task = f["event_task"][()]
        t, kind = f["event_t"][()], _text(f["event_kind"][()])
        assert list(f["n_events"][()]) == [int(np.sum(task == i)) for i in f["task"][()]]
        e_of = dict(zip(f["task"][()], f["e"][()], strict=True))
    fall = math.sqrt(2 * H / G)
    for index, e in e_of.items():
        mine = task == index
        impacts = t[mine][[k == "impact" for k, m in zip(kind, mine, strict=True) if m]]
        expected = fall + np.concatenate([[0.0], np.cumsum(
            [2 * e ** k * fall for k in range(1, 6)])])
        assert np.allclose(impacts[:6], expected, rtol=0, atol=T_TOL)
        assert np.all(np.diff(t[mine]) >= 0)  # each task's events in time order


def test_store_events_are_a_direct_runs_events_and_the_summary_counts(ball_store,
                                                                      tmp_path):
    folder, result = ball_store
    with h5py.File(folder / STORE_NAME, "r") as f:
        stored = {key: f[f"event_{key}"][()] for key in ("t", "name", "kind", "q",
                                                         "q_dot")}
        task = f["event_task"][()]
        counts = dict(zip(f["task"][()], f["n_events"][()], strict=True))
    for row in result.rows:
        assert row["events"]["count"] == counts[row["index"]]
        e = RESTITUTIONS[row["index"]]
        run = cdyn.run(BALL, output=tmp_path / f"ball-{row['index']}.h5",
                       overrides={"e": e})
        mine = task == row["index"]
        with h5py.File(run.output, "r") as f:
            for key in ("t", "q", "q_dot"):
                np.testing.assert_allclose(stored[key][mine], f[f"events/{key}"][()],
                                           rtol=1e-12, atol=1e-14)
            for key in ("name", "kind"):
                assert _text(stored[key][mine]) == _text(f[f"events/{key}"][()])


def test_store_opens_with_events_and_bodies_in_one_dataset(ball_store, tmp_path):
    pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    folder, _ = ball_store
    with cdyn.open_sweep(folder) as ds:
        assert ds.event_t.dims == ("event",) and "event_task" in ds.coords
        assert ds.event_q.dims == ("event", "coordinate")
        first = ds.where(ds.event_task == 1, drop=True)
        assert int(first.sizes["event"]) == int(ds.n_events.sel(task=1))


@pytest.fixture(scope="module")
def body_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("body") / "sweep"
    result = cdyn.sweep(BODY, grid={"w2": [0.5, 2.0]}, t_end=1.0, output=folder,
                        workers=1, store=True)
    assert result.exit_code == 0
    return folder


def test_store_bodies_hold_the_quaternion_and_the_given_spin(body_store, tmp_path):
    with h5py.File(body_store / STORE_NAME, "r") as f:
        names = _text(f["coordinate"][()])
        columns = [names.index(f"body_p{k}") for k in range(4)]
        q = f["q"][()]
        quaternion = f["body_body_quaternion"][()]
        assert np.array_equal(quaternion, q[:, :, columns])
        assert np.allclose(np.linalg.norm(quaternion, axis=2), 1.0, atol=1e-9)
        for j, w2 in enumerate(f["w2"][()]):
            given = [1.0, w2, 0.8]  # the spec's w1 and w3, the swept w2
            assert np.allclose(f["body_body_omega_body"][j, 0], given, atol=1e-12)
            assert np.allclose(f["body_body_omega_world"][j, 0], given, atol=1e-12)
        assert _text(f["euler_angle"][()]) == ["phi", "theta", "psi"]
        stored = {key: f[f"body_body_{key}"][()] for key in (
            "quaternion", "omega_body", "omega_world", "euler_angles")}
        swept = f["w2"][()]
    for j, w2 in enumerate(swept):
        run = cdyn.run(BODY, output=tmp_path / f"body-{j}.h5", t_end=1.0,
                       overrides={"w2": float(w2)})
        with h5py.File(run.output, "r") as f:
            for key, values in stored.items():
                np.testing.assert_allclose(values[j], f[f"bodies/body/{key}"][()],
                                           rtol=1e-12, atol=1e-14)


def test_combine_in_small_groups_and_flat_events_of_parts(tmp_path, monkeypatch):
    """Events written here (ragged: 2, 0 and 1 per task, over two parts) come out flat in
    task order; assembling one variable at a time (a tiny memory bound) gives the same
    store as all at once."""
    from cdyn.engine.io import sweep_store
    from cdyn.engine.io.sweep_store import combine, write_part

    layout = {"variables": {"t": {"dims": ["t"]},
                            "q": {"dims": ["t", "coordinate"]}, "energy": {"dims": ["t"]}},
              "labels": {"coordinate": ["x", "y"]},
              "events": {"t": {"long_name": "time of the event"}}}
    t = np.linspace(0, 1, 6)

    def entry(digest, k, events):
        return {"input_hash": digest, "row": {"status": "ok"},
                "arrays": {"t": t, "q": np.column_stack([t * k, -t * k]), "energy": t + k},
                "events": {"t": np.array([e[0] for e in events]),
                           "name": [e[1] for e in events], "kind": ["record"] * len(events),
                           "q": np.array([[e[0], k] for e in events]).reshape(-1, 2),
                           "q_dot": np.zeros((len(events), 2))}}

    parts = tmp_path / "parts"
    parts.mkdir()
    write_part(parts / "part-1.h5", [entry("a", 1, [(0.2, "hit"), (0.7, "top")]),
                                     entry("b", 2, [])], layout)
    write_part(parts / "part-2.h5", [entry("c", 3, [(0.4, "hit")])], layout)
    sources = [parts / "part-1.h5", parts / "part-2.h5"]
    stores = {}
    for bound in (1 << 30, 1):  # all variables at once; one at a time
        monkeypatch.setattr(sweep_store, "COMBINE_MEMORY_BYTES", bound)
        path = tmp_path / f"store-{bound}.h5"
        assert combine(path, sources, ["c", "a", "b"], {"task": [5, 6, 7]}, {}) == 3
        with h5py.File(path, "r") as f:
            stores[bound] = {name: f[name][()] for name in f if name not in (
                "event_name", "event_kind", "input_hash", "status", "coordinate")}
            assert _text(f["event_name"][()]) == ["hit", "hit", "top"]
    for name, value in stores[1].items():
        np.testing.assert_array_equal(value, stores[1 << 30][name])
    s = stores[1]
    assert s["n_events"].tolist() == [1, 2, 0]  # tasks c, a, b
    assert s["event_task"].tolist() == [5, 6, 6]
    np.testing.assert_array_equal(s["event_t"], [0.4, 0.2, 0.7])
    np.testing.assert_array_equal(s["event_q"][:, 1], [3, 1, 1])
    np.testing.assert_array_equal(s["q"][1, :, 0], t)  # task a (k = 1) second
    np.testing.assert_array_equal(s["energy"][2], t + 2)
