"""The typed verdict of one certificate."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import pandas as pd

DEFAULT_TOL = 1e-7
"""Default numerical tolerance of every re-check when the recording records none.

A constraint ``g(x) >= 0`` holds when its recomputed slack is ``>= -tol``; an LMI holds
when its smallest eigenvalue is ``>= -tol``. A recording may set its own tolerance
(metadata key ``check_tol``; each offline certificate carries its ``tolerance``),
clamped to `MAX_TOL`.
"""

MAX_TOL = 1e-5
"""Largest tolerance the checker accepts from a recording.

A recorded tolerance above it is clamped (and the reason says so): a certificate that
only holds to 1e-4 is no certificate (SCS-grade solutions fail by 1e-4..3e-4).
"""


class Verdict(Enum):
    """Outcome of one certificate."""

    HOLDS = "holds"
    VIOLATED = "violated"
    INCONCLUSIVE = "inconclusive"  # does not apply, or the data cannot decide


@dataclass(frozen=True)
class Certificate:
    """One recomputed certificate.

    margin: worst slack over everything checked, in the constraint's own units
    (< 0 means violated beyond the tolerance when the verdict is VIOLATED; +inf when
    nothing was checked). where: time / robot / constraint of the worst case.
    reason: one line. evidence: per-sample (or per-step, per-set) slack table.
    values: named numbers the certificate reports (e.g. ``ultimate_bound_m``).
    tol: the tolerance the margin was judged with (None when not recorded on the
    certificate): a HOLDS with a slightly negative margin is within it.
    """

    name: str
    verdict: Verdict
    margin: float
    where: str | None
    reason: str
    evidence: pd.DataFrame | None = field(default=None, compare=False, repr=False)
    values: dict[str, float] = field(default_factory=dict, compare=False)
    tol: float | None = field(default=None, compare=False)

    @property
    def ok(self) -> bool:
        return self.verdict is Verdict.HOLDS

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form (non-finite numbers become None)."""
        return {
            "name": self.name,
            "verdict": self.verdict.value,
            "margin": _finite(self.margin),
            "where": self.where,
            "reason": self.reason,
            "values": {k: _finite(v) for k, v in self.values.items()},
            "tol": None if self.tol is None else _finite(self.tol),
        }


def _finite(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def inconclusive(name: str, reason: str, **values: float) -> Certificate:
    """A certificate that does not apply to this recording (never a silent HOLDS)."""
    return Certificate(name, Verdict.INCONCLUSIVE, math.nan, None, reason, None, dict(values))


__all__ = ["DEFAULT_TOL", "MAX_TOL", "Certificate", "Verdict", "inconclusive"]
