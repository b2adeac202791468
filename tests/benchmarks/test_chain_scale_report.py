"""The chain bench's selection rules (tests/benchmarks/chain_scale_report.py) on made-up
figures: which ladder rung is "at equal error", the verdict's direction, the growth
exponent of an exact power law. No process is run and nothing is timed."""

import math

from tests.benchmarks import chain_scale_report as report


def test_rungs_are_half_decades_with_atol_a_hundredth():
    assert report.rung(8.0) == (1e-8, 1e-10)
    assert report.rung(8.5) == (3.16e-9, 3.16e-11)  # 10^-8.5 = 3.1623e-9, to 3 digits
    assert report.rung(12.0) == (1e-12, 1e-14)
    rtols = [report.rung(d)[0] for d in report.LADDER_DECADES]
    assert rtols[0] == 1e-8 and rtols[-1] == 1e-12
    assert rtols == sorted(set(rtols), reverse=True)  # loose to tight, no repeat
    absolute = report.absolute_rungs()
    assert absolute[0] == (1e-13, 1e-8) and absolute[-1] == (1e-13, 1e-12)
    assert [a for _, a in absolute] == rtols  # the same decades, as atol


def test_loosest_matching_is_the_first_rung_at_or_below_the_target():
    ladder = [{"rtol": 1e-8, "error": 3e-9}, {"rtol": 3.16e-9, "error": None},
              {"rtol": 1e-9, "error": math.nan}, {"rtol": 3.16e-10, "error": 5e-11},
              {"rtol": 1e-10, "error": 1e-11}]
    # rungs without a finite error never match, even when later ones do
    assert report.loosest_matching(ladder, 5e-11)["rtol"] == 3.16e-10
    assert report.loosest_matching(ladder, 3e-9)["rtol"] == 1e-8  # equal counts
    assert report.loosest_matching(ladder, 1e-12) is None


def test_loosest_within_stops_at_the_first_rung_over_the_target():
    ladder = [{"rtol": 1e-8, "error": 1e-10}, {"rtol": 3.16e-8, "error": 4e-10},
              {"rtol": 1e-7, "error": 2e-9}, {"rtol": 3.16e-7, "error": 1e-10}]
    # the last rung is back under the target but lies beyond a failing one
    assert report.loosest_within(ladder, 5e-10)["rtol"] == 3.16e-8
    assert report.loosest_within(ladder, 5e-11) is None


def test_verdict_is_peer_over_cdyn():
    assert report.verdict(2.0, 3.0) == {"ratio": 1.5, "verdict": "ahead"}
    assert report.verdict(4.0, 1.0) == {"ratio": 0.25, "verdict": "behind"}
    assert report.verdict(None, 1.0) is None


def test_growth_of_an_exact_power_law():
    p = 1.3
    figs = {N: {"per_step_s": 2e-6 * N**p} for N in (30, 100, 300, 1000, 3000)}
    figs[10] = {"per_step_s": 1.0}  # below N = 100: not in the fit
    got, a, b = report.growth(figs, "per_step_s")
    assert (a, b) == (100, 3000)
    assert abs(got - p) < 1e-12
    assert report.growth({"100": {"wall_s": 1.0}}, "wall_s") is None  # one N: no fit


def test_markdown_states_a_loss():
    row = {"cdyn": {"rtol": 1e-8, "atol": 1e-10, "cold_s": 1.0, "wall_s": 2.0,
                    "integrate_s": 0.5, "steps": 40, "us_per_rhs": 10.0, "rss_mb": 60.0,
                    "error": 3e-9},
           "matched": {"target": 5e-11, "rtol": 1e-10, "atol": 1e-12, "error": 4e-11,
                       "wall_s": 2.0, "integrate_s": 0.9, "steps": 80, "peer_wall_s": 1.0,
                       "peer_integrate_s": 0.6,
                       "whole": report.verdict(2.0, 1.0),
                       "integration": report.verdict(0.9, 0.6)},
           "reference": {"kind": "Pinocchio rtol 1e-12", "self_check": 1e-14,
                         "self_check_kind": "Pinocchio rtol 1e-13"}}
    text = report.markdown({"300": row})
    assert "| 300 | 5.0e-11 | relative: rtol 1e-10, atol 1e-12 |" in text
    assert "behind ×0.50 | behind ×0.67 |" in text
