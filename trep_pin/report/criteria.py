"""The verdicts of the report: the named thresholds (:class:`Criteria`), a claim's
:class:`Check` list, and the verdict they give (:func:`verdict_of`)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..exceptions import TrepPinError

__all__ = ["CRITERIA", "VERDICTS", "Check", "Claim", "Criteria", "headline", "verdict_of"]

#: The verdicts, from best to worst.
VERDICTS = ("agrees", "partly", "differs")


def _c(value: float, unit: str, meaning: str):
    return field(default=value, metadata={"unit": unit, "meaning": meaning})


@dataclass(frozen=True)
class Criteria:
    """The named thresholds the claims are scored by (see the module's table)."""

    t_start: float = _c(0.5, "s", '"initially": t < t_start')
    t_near: float = _c(
        0.5, "s", '"near the kinematic singularity": within t_near of the minimum of det JJᵀ'
    )
    t_late: float = _c(2.0, "s", "length of the late window, the same in every run compared")
    slight: float = _c(
        0.5, "-", '"initially only slight": the start\'s peak at most slight × the peak near '
        "the singularity (the same test reads \"significant near the singularity\")",
    )  # fmt: skip
    as_exp1: float = _c(
        0.5, "-", '"as in the first experiment": the peak near the singularity at least '
        "as_exp1 × Exp. 1's",
    )  # fmt: skip
    not_suppressed: float = _c(
        0.5, "-", '"not suppressed": late RMS at least not_suppressed × the RMS near the '
        "singularity",
    )  # fmt: skip
    decayed: float = _c(
        0.5, "-", '"thereafter suppressed": late RMS at most decayed × the RMS near the '
        "singularity",
    )  # fmt: skip
    suppressed: float = _c(
        0.1, "-", '"suppresses the vibration": late RMS at most suppressed × Exp. 1\'s over the '
        "same window",
    )  # fmt: skip
    crossing_time: float = _c(
        0.02, "s", '"det J_vs changes sign at 2 ms": the first sign change within crossing_time '
        "of 2 ms",
    )  # fmt: skip
    as_near: float = _c(1e-5, "kg m³", '"J_vs singular": |det J_vs| below as_near')
    blowup: float = _c(
        10.0, "-", '"destabilises": the joint speed the law asks for (before the joint-limit '
        "guard) above blowup × the servo's velocity limit",
    )  # fmt: skip
    tracking: float = _c(
        0.05, "-", '"ensures path tracking": tracking error below tracking × the circle\'s '
        "radius (above it: tracking lost)",
    )  # fmt: skip
    omega_tol: float = _c(0.005, "-", "natural frequency within omega_tol of the paper's")
    zeta_tol: float = _c(0.05, "-", "damping ratio within zeta_tol of the paper's")

    def table(self) -> str:
        """The criteria as a markdown table: name, value, meaning."""
        lines = ["| criterion | value | meaning |", "|---|---|---|"]
        for f in fields(self):
            unit = f.metadata["unit"]
            value = f"{getattr(self, f.name):g}" + ("" if unit == "-" else f" {unit}")
            lines.append(f"| `{f.name}` | {value} | {f.metadata['meaning']} |")
        return "\n".join(lines)


#: The criteria of the report.
CRITERIA = Criteria()


@dataclass(frozen=True)
class Check:
    """One criterion of a claim, evaluated.

    Attributes:
        criterion: The criterion in words, with its threshold.
        measured: The figures it was decided on.
        passed: Whether the measurement meets it (``False`` when the data lack the window).
        gate: A check whose failure alone makes the claim differ (the run stays bounded).
    """

    criterion: str
    measured: str
    passed: bool
    gate: bool = False

    def __str__(self) -> str:
        return f"{'✓' if self.passed else '✗'} {self.criterion}: {self.measured}"


def verdict_of(checks: tuple[Check, ...] | list[Check]) -> str:
    """``differs`` if a gate fails, else ``agrees`` / ``partly`` / ``differs`` as all / some /
    none of the other checks pass (``agrees`` when there are only gates, all passed)."""
    if not checks:
        raise TrepPinError("a claim needs at least one check")
    if any(c.gate and not c.passed for c in checks):
        return "differs"
    scored = [c.passed for c in checks if not c.gate]
    if all(scored):
        return "agrees"
    return "partly" if any(scored) else "differs"


@dataclass(frozen=True)
class Claim:
    """One statement of the paper, what the simulation measured, and its checks."""

    source: str
    claim: str
    measured: str
    checks: tuple[Check, ...]
    #: The roles (:data:`~trep_pin.report.claims.RECIPES`) of the runs it is measured on.
    runs: tuple[str, ...] = ()

    @property
    def verdict(self) -> str:
        return verdict_of(self.checks)


def headline(claims: list[Claim]) -> str:
    """``"4 agree, 3 partly, 2 differ"``: how many claims got each verdict."""
    n = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    words = {"agrees": ("agrees", "agree"), "partly": ("partly", "partly"),
             "differs": ("differs", "differ")}  # fmt: skip
    return ", ".join(f"{n[v]} {words[v][n[v] != 1]}" for v in VERDICTS)
