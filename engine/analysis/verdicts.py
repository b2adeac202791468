"""The stability verdicts and theorem results as data (no sympy: the batch layer and the
figures import this module without the symbolic stack).

A verdict is one of the paper's four strings (Sec. 4, Main Result and Remark 2), kept as
named constants so that every layer compares against the same spelling. A sufficient
stability theorem other than the Main Result (today the Lagrange-Dirichlet theorem) is
reported as a :class:`TheoremResult`: whether its hypotheses hold, what it concludes, and
the detail shown to users. The reason text of the equilibria document is *made from* these
fields; programs read the fields (the ``lagrange_dirichlet`` object of each set), never
the text.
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
#: The conclusion of a theorem that proves stability.
CONCLUDES_STABLE = "stable"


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
        Hessian of the potential restricted to the constraint manifold), shape (k,).
    """

    theorem: str
    hypotheses_met: bool
    conclusion: str | None
    detail: str = ""
    eigenvalues: tuple[float, ...] = ()

    @property
    def proves_stable(self) -> bool:
        return self.hypotheses_met and self.conclusion == CONCLUDES_STABLE

    def sentence(self) -> str | None:
        """The sentence appended to the reason text, or None when the theorem does not apply."""
        if not self.hypotheses_met:
            return None
        return f"{self.theorem}: {self.detail}"

    def to_json(self) -> dict:
        return {"theorem": self.theorem, "hypotheses_met": self.hypotheses_met,
                "conclusion": self.conclusion, "detail": self.detail,
                "eigenvalues": list(self.eigenvalues)}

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


def not_applicable(theorem: str) -> TheoremResult:
    """The result of a theorem whose hypotheses do not hold."""
    return TheoremResult(theorem, False, None)
