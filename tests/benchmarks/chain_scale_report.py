"""The pure parts of bench_chain_scale.py: the tolerance ladders, the matched-error
selection, the growth exponents, the verdicts and the markdown tables. No process is run
here (tests/benchmarks/test_chain_scale_report.py checks these on made-up figures).
"""

from __future__ import annotations

import math

#: The spec's own setting (specs/families/chain.yaml) and Pinocchio's, for the equal-rtol rows.
RTOL, ATOL = 1e-8, 1e-10
#: atol = rtol * ATOL_RATIO on every ladder rung (the spec's 1e-10 / 1e-8; Pinocchio's too).
ATOL_RATIO = 1e-2
#: cdyn's ladder: rtol from 1e-8 down to 1e-12 in half decades.
LADDER_DECADES = (8.0, 8.5, 9.0, 9.5, 10.0, 10.5, 11.0, 11.5, 12.0)
#: The absolute ladder: rtol this small (rtol |y| <= 3e-10 up to |y| = 3000, the chain's
#: largest coordinate at N = 3000), atol from 1e-8 down to 1e-12 in half decades.
ABSOLUTE_RTOL = 1e-13
#: Pinocchio's reverse ladder: rtol from 1e-8 up to 1e-5 in half decades.
REVERSE_DECADES = (8.0, 7.5, 7.0, 6.5, 6.0, 5.5, 5.0)
#: The growth exponent goal of the integration time per step (from N = 100 on).
GROWTH_GOAL = 1.1
#: The smallest N at which the per-step growth is fitted, and at which "ahead" is a goal.
GROWTH_FROM_N, AHEAD_FROM_N = 100, 30


def rung(decade: float) -> tuple[float, float]:
    """(rtol, atol) of the ladder rung rtol = 10^-decade (rounded to 3 digits, so that the
    command line and the JSON say the same number)."""
    rtol = float(f"{10.0 ** -decade:.3g}")
    return rtol, float(f"{rtol * ATOL_RATIO:.3g}")


def relative_rungs() -> list[tuple[float, float]]:
    """The relative ladder's (rtol, atol), loose to tight."""
    return [rung(d) for d in LADDER_DECADES]


def absolute_rungs() -> list[tuple[float, float]]:
    """The absolute ladder's (rtol, atol), loose to tight: atol 10^-d for the ladder's
    decades from 8 to 12, rtol ABSOLUTE_RTOL."""
    return [(ABSOLUTE_RTOL, rung(d)[0]) for d in LADDER_DECADES]


def loosest_matching(ladder: list[dict], target: float) -> dict | None:
    """The first rung (the ladder runs loose to tight) whose ``error`` is <= target, or
    None when none is. A rung without an error (not run, failed) never matches."""
    for fig in ladder:
        err = fig.get("error")
        if err is not None and math.isfinite(err) and err <= target:
            return fig
    return None


def loosest_within(ladder: list[dict], target: float) -> dict | None:
    """The reverse ladder (tight to loose): the last rung before the first whose error
    passes target, or None when even the first does."""
    best = None
    for fig in ladder:
        err = fig.get("error")
        if err is None or not math.isfinite(err) or err > target:
            break
        best = fig
    return best


def verdict(cdyn_s: float | None, peer_s: float | None) -> dict | None:
    """``{"ratio": peer / cdyn, "verdict": "ahead" | "behind"}`` (ratio > 1: cdyn is
    faster), or None when a side is missing."""
    if not cdyn_s or not peer_s:
        return None
    ratio = peer_s / cdyn_s
    return {"ratio": ratio, "verdict": "ahead" if ratio > 1.0 else "behind"}


def growth(figs: dict, key: str, start: int = GROWTH_FROM_N) -> tuple[float, int, int] | None:
    """(p, N_a, N_b): the exponent of key ~ N^p between the smallest N >= start and the
    largest N of ``figs`` ({N: {key: value}}) that have the key."""
    sizes = sorted(int(N) for N, f in figs.items()
                   if int(N) >= start and f and f.get(key))
    if len(sizes) < 2:
        return None
    a, b = sizes[0], sizes[-1]
    fa, fb = _at(figs, a)[key], _at(figs, b)[key]
    return math.log(fb / fa) / math.log(b / a), a, b


def _at(figs: dict, N: int):
    return figs.get(N) or figs.get(str(N))


def _g(value: float) -> str:
    """1e-08 as 1e-8."""
    return f"{value:g}".replace("e-0", "e-").replace("e+0", "e+")


def _s(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}g} s"


def _e(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.1e}"


def markdown(rows: dict) -> str:
    """The measured rows ({N: row}, as bench_chain_scale.py writes them) as the three
    tables of docs/performance.md: every code at its own setting, the equal-error
    comparison, and the references."""
    sizes = sorted(int(N) for N in rows)
    out = ["| N | code | setting | cold whole run | warm whole run | integration | steps "
           "| µs per RHS | RSS | error at t_end |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for N in sizes:
        row = _at(rows, N)
        for key, label in (("cdyn", "cdyn"), ("before", "cdyn before"),
                           ("pinocchio", "Pinocchio ABA + DOP853"),
                           ("mujoco", "MuJoCo RK4")):
            fig = row.get(key)
            if not fig:
                continue
            if fig.get("not_run"):
                out.append(f"| {N} | {label} | — | — | — | — | — | — | — | "
                           f"not run: {fig['not_run']} |")
                continue
            setting = (f"dt {_g(fig['dt'])}" if key == "mujoco"
                       else f"rtol {_g(fig['rtol'])}, atol {_g(fig['atol'])}")
            integ = _s(fig.get("integrate_s"))
            if fig.get("partial"):
                integ = (f"{_s(fig['projected_integrate_s'])} projected "
                         f"({fig['steps']} steps measured)")
            out.append(
                f"| {N} | {label} | {setting} | {_s(fig.get('cold_s'))} | "
                f"{_s(fig.get('wall_s'))} | {integ} | "
                f"{fig.get('steps_to_t_end', fig.get('steps'))} | "
                f"{fig.get('us_per_rhs', math.nan):.1f} | {fig.get('rss_mb', math.nan):.0f} MB"
                f" | {_e(fig.get('error'))} |")
    out += ["", "| N | Pinocchio error (rtol 1e-8) | cdyn's loosest rung at that error | "
            "cdyn error there | cdyn warm whole run | cdyn integration | Pinocchio whole "
            "run | Pinocchio integration | whole run | integration |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    matched = [(N, label, _at(rows, N).get(key)) for N in sizes
               for key, label in (("matched", "relative"), ("matched_absolute", "absolute"))]
    for N, label, m in matched:
        if not m:
            continue
        if m.get("not_matched"):
            out.append(f"| {N} | {_e(m.get('target'))} | {label}: {m['not_matched']} | — | — | — | "
                       f"— | — | — | — |")
            continue
        vw, vi = m.get("whole") or {}, m.get("integration") or {}
        out.append(
            f"| {N} | {_e(m['target'])} | {label}: rtol {_g(m['rtol'])}, atol {_g(m['atol'])} | "
            f"{_e(m['error'])} | {_s(m['wall_s'])} | {_s(m['integrate_s'])} | "
            f"{_s(m['peer_wall_s'])} | {_s(m['peer_integrate_s'])} | "
            f"{vw.get('verdict', '—')} ×{vw.get('ratio', math.nan):.2f} | "
            f"{vi.get('verdict', '—')} ×{vi.get('ratio', math.nan):.2f} |")
    reverse = [(N, _at(rows, N)["reverse"]) for N in sizes if _at(rows, N).get("reverse")]
    if reverse:
        out += ["", "| N | cdyn error (rtol 1e-8) | Pinocchio's loosest rtol within it | "
                "its error | its whole run | its integration |", "|---|---|---|---|---|---|"]
        for N, r in reverse:
            if r.get("not_matched"):
                out.append(f"| {N} | {_e(r['target'])} | {r['not_matched']} | — | — | — |")
            else:
                out.append(f"| {N} | {_e(r['target'])} | {_g(r['rtol'])} | {_e(r['error'])} | "
                           f"{_s(r['wall_s'])} | {_s(r['integrate_s'])} |")
    out += ["", "| N | reference | its own accuracy (two tight runs' difference) | "
            "cross-check against the other code |", "|---|---|---|---|"]
    for N in sizes:
        ref = _at(rows, N).get("reference") or {}
        out.append(f"| {N} | {ref.get('kind', '—')} | {_e(ref.get('self_check'))} "
                   f"({ref.get('self_check_kind', '—')}) | {_e(ref.get('cross_check'))} "
                   f"({ref.get('cross_check_kind', '—')}) |")
    return "\n".join(out)
