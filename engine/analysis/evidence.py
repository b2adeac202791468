"""Evidence words from a simulated distance: stays near, approaches, leaves.

One run of ``cdyn equilibria --verify`` gives the distance d(t) of the motion from the
base point it was perturbed from; :func:`classify_growth` turns the ratio d(t)/d(0) into
a :class:`RunEvidence` (the largest and the last ratio, and whether the distance grows
exponentially, polynomially, stays bounded or decays). :func:`combine` makes the word of
several runs. Evidence is information beside a verdict, never a proof: a finite horizon
can miss a slow departure, and a bounded run does not exclude instability elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The three words of the evidence (what the user sees beside the verdict).
STAYS_NEAR = "stays near"
APPROACHES = "approaches"
LEAVES = "leaves"
#: A run whose integration could not start or ended before any sample (no word).
NO_EVIDENCE = "no evidence"

#: A run leaves when its distance grows beyond this multiple of the initial distance.
#: A stable center changes the distance by the square root of its stiffness ratio (a
#: few); an unstable root grows it by e^10 over the default horizon (see verify.py).
LEAVES_RATIO = 10.0
#: A run approaches when the distance at the horizon is below this fraction of the initial
#: one (an asymptotically stable point: e^-10 over the default horizon).
APPROACH_RATIO = 0.05
#: The growth fit starts where the distance first exceeds this multiple of the initial
#: one (the transient of the first oscillation is left out).
GROWTH_ONSET_RATIO = 2.0
#: Exponential growth is reported when its fit leaves less than this fraction of the
#: residual of the polynomial fit (and polynomial otherwise): the two fits of d ~ t^k and
#: d ~ e^(s t) differ by orders of magnitude in residual when one law holds.
EXPONENTIAL_PREFERENCE = 0.5
#: Fewer samples than this in the growth window give no fit ("grows", kind unknown).
MIN_FIT_SAMPLES = 5

#: Growth kinds.
EXPONENTIAL = "exponential"
POLYNOMIAL = "polynomial"
BOUNDED = "bounded"
DECAYING = "decaying"
GROWING = "growing"  # left, but too few samples to tell the law

#: How strongly each word speaks against stability (the set's word is the worst run's).
_ORDER = {APPROACHES: 0, STAYS_NEAR: 1, LEAVES: 2}


@dataclass(frozen=True)
class RunEvidence:
    """What one perturbed run shows.

    Attributes
    ----------
    word : str
        :data:`STAYS_NEAR`, :data:`APPROACHES`, :data:`LEAVES` or :data:`NO_EVIDENCE`.
    growth : str
        :data:`EXPONENTIAL`, :data:`POLYNOMIAL`, :data:`GROWING`, :data:`BOUNDED` or
        :data:`DECAYING` ("" without evidence).
    max_ratio, final_ratio : float
        max d(t)/d(0) and d(t_end)/d(0).
    rate : float or None
        The fitted exponent: s of d ~ e^(s t) (1/s) or k of d ~ t^k; None when not fitted.
    """

    word: str
    growth: str
    max_ratio: float
    final_ratio: float
    rate: float | None = None

    def to_json(self) -> dict:
        return {"word": self.word, "growth": self.growth, "max_ratio": self.max_ratio,
                "final_ratio": self.final_ratio, "rate": self.rate}


def classify_growth(t: np.ndarray, d: np.ndarray, d0: float | None = None) -> RunEvidence:
    """The evidence of one run from its distance to the base point.

    Parameters
    ----------
    t : ndarray, shape (k,)
        Sample times, increasing, t[0] the start.
    d : ndarray, shape (k,)
        Distance of the state from the base point at each time; d[0] > 0. Non-finite
        samples (a run that blew up) end the series.
    d0 : float, optional
        The distance the ratios are relative to (default d[0]; the distance to a set is
        measured relative to the initial distance from the base point, since a
        perturbation along the set starts on it).

    Returns
    -------
    RunEvidence
    """
    t = np.asarray(t, dtype=float)
    d = np.asarray(d, dtype=float)
    finite = np.isfinite(d)
    stop = len(d) if finite.all() else int(np.argmin(finite))
    t, d = t[:stop], d[:stop]
    d0 = float(d[0]) if d0 is None and len(d) else d0
    if len(d) < 2 or d0 is None or not d0 > 0:
        return RunEvidence(NO_EVIDENCE, "", float("nan"), float("nan"))
    ratio = d / d0
    max_ratio, final_ratio = float(ratio.max()), float(ratio[-1])
    if max_ratio <= LEAVES_RATIO:
        if final_ratio <= APPROACH_RATIO:
            return RunEvidence(APPROACHES, DECAYING, max_ratio, final_ratio)
        return RunEvidence(STAYS_NEAR, BOUNDED, max_ratio, final_ratio)
    growth, rate = _growth_law(t - t[0], ratio)
    return RunEvidence(LEAVES, growth, max_ratio, final_ratio, rate)


def _growth_law(s: np.ndarray, ratio: np.ndarray) -> tuple[str, float | None]:
    """Exponential or polynomial: least-squares lines of log(ratio) against s and against
    log(s) over the growing stretch (from the onset to the largest ratio)."""
    above = np.nonzero(ratio > GROWTH_ONSET_RATIO)[0]
    first = int(above[0])
    last = int(np.argmax(ratio))
    window = slice(first, last + 1)
    s_w, y_w = s[window], np.log(ratio[window])
    keep = s_w > 0
    s_w, y_w = s_w[keep], y_w[keep]
    if len(s_w) < MIN_FIT_SAMPLES:
        return GROWING, None
    exp_rate, exp_res = _line_fit(s_w, y_w)
    pow_rate, pow_res = _line_fit(np.log(s_w), y_w)
    if exp_res < EXPONENTIAL_PREFERENCE * pow_res:
        return EXPONENTIAL, exp_rate
    return POLYNOMIAL, pow_rate


def _line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Slope and root-mean-square residual of the least-squares line y ~ a + slope x."""
    X = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    return float(coef[1]), float(np.sqrt(np.mean(res**2)))


def combine(words: list[str]) -> str:
    """The word of several runs: the worst one (leaves over stays near over approaches);
    :data:`NO_EVIDENCE` when no run gave a word."""
    real = [w for w in words if w in _ORDER]
    if not real:
        return NO_EVIDENCE
    return max(real, key=_ORDER.__getitem__)
