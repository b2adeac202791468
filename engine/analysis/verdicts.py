"""The stability verdicts and theorem results as data (no sympy: the batch layer and the
figures import this module without the symbolic stack).

A verdict is one of the paper's four strings (Sec. 4, Main Result and Remark 2), kept as
named constants so that every layer compares against the same spelling. A theorem other
than the Main Result (Lagrange-Dirichlet, Kelvin-Tait-Chetaev, Kelvin-Chetaev, Morse-Bott)
is reported as a :class:`TheoremResult`: which hypotheses hold, what it concludes, and the
detail shown to users. The reason text of the equilibria document is *made from* these
fields; programs read the fields (the ``lagrange_dirichlet`` and ``theorems`` objects and
the ``proof`` of each set), never the text. A set's verdict is the strongest that a test
proves: the linearisation where it decides, else a theorem whose hypotheses hold; the
``proof`` field names which (:data:`LINEARISATION` or a theorem's name).
"""

from __future__ import annotations

from dataclasses import dataclass

UNSTABLE = "conditionally unstable"
STABLE = "conditionally stable"
ASYMPTOTIC = "conditionally asymptotically stable"
INCONCLUSIVE = "inconclusive"
#: The four verdicts, in the order of the sweep summary's verdict columns.
VERDICTS = (UNSTABLE, STABLE, ASYMPTOTIC, INCONCLUSIVE)
#: The verdicts that call a set stable (asymptotically or not).
STABLE_VERDICTS = (STABLE, ASYMPTOTIC)
#: Severity order used to summarize a continuum whose verdict varies (worst = highest).
SEVERITY = {UNSTABLE: 3, INCONCLUSIVE: 2, STABLE: 1, ASYMPTOTIC: 0}

#: Name of the Lagrange-Dirichlet theorem, as it opens its sentence in the reason text.
LAGRANGE_DIRICHLET = "Lagrange-Dirichlet"
#: Kelvin-Tait-Chetaev: gyroscopic and dissipative forces added to a strict minimum.
KELVIN_TAIT_CHETAEV = "Kelvin-Tait-Chetaev"
#: Kelvin-Chetaev instability: no minimum of V - T0 and complete dissipation.
KELVIN_CHETAEV = "Kelvin-Chetaev instability"
#: The set form of Lagrange-Dirichlet: a Morse-Bott minimum manifold of V - T0.
MORSE_BOTT = "Morse-Bott set stability"
#: The exact test of a linear system (its own linearisation): Remark 1's criterion, no
#: root with positive real part and every root on the imaginary axis semisimple.
LINEAR_SYSTEM = "linear system"
#: The ``proof`` of a verdict the paper's Main Result (the linearisation) decides.
LINEARISATION = "linearisation (Main Result)"
#: The conclusion of a theorem that proves stability.
CONCLUDES_STABLE = "stable"
#: The conclusion of a theorem that proves asymptotic stability.
CONCLUDES_ASYMPTOTIC = "asymptotically stable"
#: The conclusion of a theorem that proves instability.
CONCLUDES_UNSTABLE = "unstable"
#: The paper's verdict a theorem's conclusion gives (all verdicts are conditional: they
#: concern motions that satisfy the constraints).
VERDICT_OF_CONCLUSION = {CONCLUDES_STABLE: STABLE, CONCLUDES_ASYMPTOTIC: ASYMPTOTIC,
                         CONCLUDES_UNSTABLE: UNSTABLE}


@dataclass(frozen=True)
class Hypothesis:
    """One hypothesis of a theorem, as checked at an equilibrium set.

    Attributes
    ----------
    name : str
        What is assumed, e.g. ``"Q_nc = 0"``.
    met : bool
    detail : str
        What the check found (shown to users and stored in the document).
    """

    name: str
    met: bool
    detail: str = ""

    def to_json(self) -> dict:
        return {"name": self.name, "met": self.met, "detail": self.detail}


@dataclass(frozen=True)
class TheoremResult:
    """The outcome of a sufficient stability theorem at one equilibrium set.

    Attributes
    ----------
    theorem : str
        The theorem's name, e.g. :data:`LAGRANGE_DIRICHLET`.
    hypotheses_met : bool
        Whether the theorem applies to the set at all (for Lagrange-Dirichlet: a potential,
        no other forces, no nonholonomic constraints, an isolated equilibrium).
    conclusion : str or None
        :data:`CONCLUDES_STABLE` when the theorem proves stability, None when it concludes
        nothing (hypotheses not met, or met but the test fails or is undecided).
    detail : str
        What the test found, as shown to users after ``"<theorem>: "``; empty when the
        hypotheses are not met (then the reason text gets no sentence).
    eigenvalues : tuple of float
        The numbers the test rests on (for Lagrange-Dirichlet: the eigenvalues of the
        Hessian of V - T0 restricted to the constraint manifold), shape (k,).
    hypotheses : tuple of Hypothesis
        Each hypothesis with whether it holds (all met when ``hypotheses_met``).
    regions : tuple of (float or None, float or None, bool)
        For a one-parameter set: the stretches (low, high) of the parameter where the
        theorem's conclusion holds (True) or not (False); empty otherwise.
    drift_only : bool
        For :data:`LINEAR_SYSTEM`'s "unstable": the only cause is a defective zero root
        with Jordan chains of length 2, i.e. motions that drift along the set of equilibria
        at constant velocity (each point is unstable, the set may still be stable: this
        does not contradict the Morse-Bott set form).
    """

    theorem: str
    hypotheses_met: bool
    conclusion: str | None
    detail: str = ""
    eigenvalues: tuple[float, ...] = ()
    hypotheses: tuple[Hypothesis, ...] = ()
    regions: tuple[tuple[float | None, float | None, bool], ...] = ()
    drift_only: bool = False

    @property
    def proves_stable(self) -> bool:
        """Whether the theorem proves stability (asymptotic or not)."""
        return self.hypotheses_met and self.conclusion in (CONCLUDES_STABLE,
                                                           CONCLUDES_ASYMPTOTIC)

    @property
    def verdict(self) -> str | None:
        """The paper's verdict the theorem proves, or None when it proves nothing."""
        if not self.hypotheses_met or self.conclusion is None:
            return None
        return VERDICT_OF_CONCLUSION.get(self.conclusion)

    def sentence(self) -> str | None:
        """The sentence appended to the reason text, or None when the theorem does not apply."""
        if not self.hypotheses_met:
            return None
        return f"{self.theorem}: {self.detail}"

    def to_json(self) -> dict:
        return {"theorem": self.theorem, "hypotheses_met": self.hypotheses_met,
                "conclusion": self.conclusion, "detail": self.detail,
                "eigenvalues": list(self.eigenvalues),
                "hypotheses": [h.to_json() for h in self.hypotheses],
                "regions": [{"from": a, "to": b, "holds": ok} for a, b, ok in self.regions],
                "drift_only": self.drift_only}

    @classmethod
    def from_json(cls, data) -> TheoremResult | None:
        """The result stored in an equilibria document, or None when absent or malformed
        (documents written before the field existed have none)."""
        if not isinstance(data, dict) or not isinstance(data.get("hypotheses_met"), bool):
            return None
        conclusion = data.get("conclusion")
        return cls(str(data.get("theorem", "")), data["hypotheses_met"],
                   conclusion if isinstance(conclusion, str) else None,
                   str(data.get("detail", "")),
                   tuple(float(e) for e in data.get("eigenvalues") or ()))


def not_applicable(theorem: str, hypotheses: tuple[Hypothesis, ...] = ()) -> TheoremResult:
    """The result of a theorem whose hypotheses do not hold (``hypotheses``: the checks
    made, the failed one last)."""
    return TheoremResult(theorem, False, None, hypotheses=tuple(hypotheses))
