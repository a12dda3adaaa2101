"""Two-sided normal tolerance factors: bands from a handful of healthy records.

A band ``mean ± k·s`` from n normal records covers at least a proportion
``coverage`` of the healthy population with confidence ``confidence`` when k
is the two-sided normal tolerance factor k(n, ν, p, γ). Plain min/max of four
records covers far less (the expected coverage of the range of four normal
draws is 60 %), which is why bands from few records give false alarms.

Two ways to the factor:

- :func:`tolerance_factor` (the default everywhere): the exact factor,
  solving Odeh's integral equation

  .. math::

     \\gamma = \\sqrt{\\frac{2n}{\\pi}} \\int_0^\\infty
       P\\!\\left(\\chi^2_\\nu > \\frac{\\nu\\, r(x)^2}{k^2}\\right)
       e^{-n x^2/2}\\,dx, \\qquad \\Phi(x + r) - \\Phi(x - r) = p,

  for k, with ``scipy.stats.chi2`` and Gauss–Legendre quadrature;
- :func:`howe_factor`: Howe's approximation as the NIST/SEMATECH
  e-Handbook (section 7.2.6.3) gives it,
  :math:`k_2 = \\sqrt{\\nu (1 + 1/n)\\, z^2_{(1-p)/2} / \\chi^2_{1-\\gamma,\\nu}}`.

n is the number of records behind the mean (an effective number for a value
read off a fitted line, see :func:`diagnostics.baseline.baseline_from_features`)
and ν the degrees of freedom of s (n − 1 for a plain mean, n − 2 after a
straight-line fit).

References
----------
R. E. Odeh, "Tables of two-sided tolerance factors for a normal
distribution", Commun. Statist. Simul. Comput. B7 (1978) 183–201.
W. G. Howe, "Two-sided tolerance limits for normal populations — some
improvements", J. Amer. Statist. Assoc. 64 (1969) 610–620.
NIST/SEMATECH e-Handbook of Statistical Methods, 7.2.6.3 "Tolerance
intervals for a normal distribution".
ISO 16269-6:2014, Statistical interpretation of data — Part 6:
Determination of statistical tolerance intervals, Table C.4.

Examples
--------
>>> round(tolerance_factor(10, coverage=0.90, confidence=0.95), 3)
2.856
>>> round(howe_factor(43, coverage=0.90, confidence=0.99), 4)
2.2173
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

import numpy as np

from diagnostics.errors import BaselineError
from plaindata import PlainData

__all__ = [
    "DEFAULT_CONFIDENCE",
    "DEFAULT_COVERAGE",
    "ToleranceSpec",
    "howe_factor",
    "tolerance_factor",
]

#: Default proportion of the healthy population a band covers (p).
DEFAULT_COVERAGE = 0.99
#: Default confidence that it does (γ).
DEFAULT_CONFIDENCE = 0.95

#: Gauss–Legendre nodes of the coverage integral (on [0, 10 / sqrt(n)]).
_NODES = 96


def _check(n: float, dof: float, coverage: float, confidence: float) -> None:
    if not math.isfinite(n) or n <= 0.0:
        raise BaselineError(f"the number of records must be positive, got {n!r}")
    if not math.isfinite(dof) or dof < 1.0:
        raise BaselineError(f"a tolerance factor needs at least 1 degree of freedom, got {dof!r}")
    for name, value in (("coverage", coverage), ("confidence", confidence)):
        if not (isinstance(value, int | float) and 0.0 < value < 1.0):
            raise BaselineError(f"tolerance {name} must lie strictly between 0 and 1, got {value!r}")


def howe_factor(n: float, *, coverage: float = DEFAULT_COVERAGE, confidence: float = DEFAULT_CONFIDENCE,
                dof: float | None = None) -> float:
    """Howe's approximate two-sided normal tolerance factor (NIST e-Handbook 7.2.6.3).

    Parameters
    ----------
    n : float
        Records behind the mean.
    coverage : float
        p, proportion of the population to cover.
    confidence : float
        γ, confidence of covering it.
    dof : float, optional
        ν, degrees of freedom of the standard deviation; default n − 1.

    Returns
    -------
    float
        k2 with ``mean ± k2·s`` the tolerance interval.
    """
    nu = float(n) - 1.0 if dof is None else float(dof)
    _check(float(n), nu, coverage, confidence)
    # scipy here, not at the top: the CLI's help pages import this module's defaults, never a factor
    from scipy import stats

    z = float(stats.norm.ppf(0.5 * (1.0 + coverage)))
    chi2 = float(stats.chi2.ppf(1.0 - confidence, nu))
    return math.sqrt(nu * (1.0 + 1.0 / float(n)) * z * z / chi2)


def _half_width(x: np.ndarray, coverage: float) -> np.ndarray:
    """r(x) with Φ(x + r) − Φ(x − r) = coverage, by Newton's method (vectorised)."""
    from scipy import special, stats

    r: np.ndarray = np.full_like(x, float(stats.norm.ppf(0.5 * (1.0 + coverage)))) + x
    inv_sqrt_2pi = 1.0 / math.sqrt(2.0 * math.pi)
    for _ in range(60):
        f = special.ndtr(x + r) - special.ndtr(x - r) - coverage
        df = inv_sqrt_2pi * (np.exp(-0.5 * (x + r) ** 2) + np.exp(-0.5 * (x - r) ** 2))
        step = f / np.maximum(df, 1e-300)
        r = np.asarray(np.maximum(r - step, 1e-12), dtype=np.float64)
        if np.all(np.abs(step) < 1e-13 * np.maximum(r, 1.0)):
            break
    return r


@lru_cache(maxsize=512)
def _exact(n: float, nu: float, coverage: float, confidence: float) -> float:
    from scipy import optimize, special

    upper = 10.0 / math.sqrt(n)
    t, w = np.polynomial.legendre.leggauss(_NODES)
    x = 0.5 * upper * (t + 1.0)
    weights = 0.5 * upper * w * math.sqrt(2.0 * n / math.pi) * np.exp(-0.5 * n * x * x)
    r2 = _half_width(x, coverage) ** 2

    def excess(k: float) -> float:
        # P(χ²_ν > q) as the regularised upper incomplete gamma function Q(ν/2, q/2)
        return float(np.sum(weights * special.gammaincc(0.5 * nu, 0.5 * nu * r2 / (k * k)))) - confidence

    guess = howe_factor(n, coverage=coverage, confidence=confidence, dof=nu)
    lo, hi = 0.5 * guess, 2.0 * guess
    while excess(lo) > 0.0:
        lo *= 0.5
    while excess(hi) < 0.0:
        hi *= 2.0
    return float(optimize.brentq(excess, lo, hi, xtol=1e-10, rtol=1e-12))


def tolerance_factor(n: float, *, coverage: float = DEFAULT_COVERAGE, confidence: float = DEFAULT_CONFIDENCE,
                     dof: float | None = None) -> float:
    """Exact two-sided normal tolerance factor k(n, ν, p, γ) (Odeh 1978).

    Parameters
    ----------
    n : float
        Records behind the mean (may be an effective, non-integer number).
    coverage : float
        p, proportion of the population to cover (default 0.99).
    confidence : float
        γ, confidence of covering it (default 0.95).
    dof : float, optional
        ν, degrees of freedom of the standard deviation; default n − 1.

    Returns
    -------
    float
        k with ``mean ± k·s`` covering at least ``coverage`` of a normal
        population with probability ``confidence``.

    Raises
    ------
    BaselineError
        n not positive, ν < 1, p or γ outside (0, 1).
    """
    nu = float(n) - 1.0 if dof is None else float(dof)
    _check(float(n), nu, coverage, confidence)
    return _exact(float(n), nu, float(coverage), float(confidence))


@dataclass(frozen=True)
class ToleranceSpec(PlainData):
    """Coverage p and confidence γ of a baseline's tolerance-interval bands.

    Parameters
    ----------
    coverage : float
        p, proportion of the healthy population each band covers.
    confidence : float
        γ, confidence with which it does.
    """

    PLAIN_WHAT = "tolerance"
    PLAIN_HEADER = MappingProxyType({"method": "normal-tolerance-interval"})

    coverage: float = DEFAULT_COVERAGE
    confidence: float = DEFAULT_CONFIDENCE

    def __post_init__(self) -> None:
        _check(2.0, 1.0, self.coverage, self.confidence)
        object.__setattr__(self, "coverage", float(self.coverage))
        object.__setattr__(self, "confidence", float(self.confidence))

    def factor(self, n: float, dof: float | None = None) -> float:
        """:func:`tolerance_factor` at this p and γ."""
        return tolerance_factor(n, coverage=self.coverage, confidence=self.confidence, dof=dof)
