"""Small models are compiled at -O1 (half the compilation of -O2, most of a cold run's CPU);
the library computes the same motion as the -O2 one, and the two are cached apart."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import cdyn.engine.compiled.build as build_module
from cdyn.engine.run.request import RunRequest
from cdyn.engine.run.simulate import simulate
from cdyn.engine.spec.document import load_spec

EX01 = Path(__file__).resolve().parents[2] / "specs/paper/ex01_nonautonomous_parabola.yaml"


def test_small_model_flags_keep_ieee_semantics():
    flags = build_module.SMALL_MODEL_CFLAGS
    assert "-O1" in flags and "-O2" not in flags
    assert {"-ffp-contract=off", "-fno-fast-math"} <= set(flags)


def test_o1_and_o2_libraries_agree_and_are_cached_apart(monkeypatch, fresh_library_cache):
    request = RunRequest(backend="compiled", method="DOP853", t_end=40.0)
    small = simulate(load_spec(EX01, {}), request)
    monkeypatch.setattr(build_module, "SMALL_MODEL_MAX_N", 0)  # Example 1 (n = 2) at -O2
    large = simulate(load_spec(EX01, {}), request)
    assert small.solver_info["backend_note"] != large.solver_info["backend_note"]
    assert small.traj.n_steps == large.traj.n_steps
    scale = np.abs(np.asarray(large.data["q"])).max()
    assert np.abs(np.asarray(small.data["q"]) - np.asarray(large.data["q"])).max() \
        <= 1e-12 * scale
    assert len(list((fresh_library_cache / "models").glob("*.so"))) == 2
