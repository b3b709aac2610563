"""Exact rationals for the exact re-check: python-flint's ``fmpq`` or `fractions.Fraction`.

Both backends run the same code (`_ldl.ldl_psd`, the projection) through the field
operations ``+ - * /`` and comparisons with 0; python-flint (extra ``exact``) is fast,
`fractions` is the slow fallback used when flint is not installed.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, TypeAlias

Rat: TypeAlias = Any
"""A rational of the active backend (``flint.fmpq`` or `fractions.Fraction`)."""

BACKENDS = ("flint", "fractions")


@dataclass(frozen=True)
class Backend:
    """name: ``"flint"`` or ``"fractions"``; ``ratio(p, q)`` builds the rational p/q."""

    name: str
    ratio: Callable[[int, int], Rat]

    def exact(self, x: float | int | Fraction) -> Rat:
        """The rational equal to ``x`` (a float is a dyadic rational: no rounding)."""
        if isinstance(x, Fraction):
            return self.ratio(x.numerator, x.denominator)
        p, q = x.as_integer_ratio()  # raises on nan / inf
        return self.ratio(p, q)


def to_fraction(q: Rat) -> Fraction:
    """A backend rational as a `fractions.Fraction` (exact)."""
    if isinstance(q, Fraction):
        return q
    if isinstance(q, int):
        return Fraction(q)
    return Fraction(int(q.p), int(q.q))


def backend(name: str | None = None) -> Backend:
    """The rational backend ``name``; ``None``: flint when importable, else fractions.

    Raises ImportError when ``"flint"`` is asked for and python-flint is missing.
    """
    if name not in (None, *BACKENDS):
        raise ValueError(f"unknown rational backend {name!r}: one of {', '.join(BACKENDS)}")
    if name in (None, "flint"):
        try:
            flint = importlib.import_module("flint")
        except ImportError:
            if name == "flint":
                raise ImportError("the flint backend needs python-flint "
                                  "(pip install 'oatrace[exact]')") from None
        else:
            fmpq = flint.fmpq
            return Backend("flint", lambda p, q: fmpq(p, q))
    return Backend("fractions", Fraction)
