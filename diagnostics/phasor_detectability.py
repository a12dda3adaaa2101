"""How often the crack phasor rule finds a crack: a Rice (non-central chi, 2 degrees of freedom) exceedance.

The crack phasor rule (:func:`diagnostics.phasor_rules.crack_phasor_check`) calls a crack when the
first crack sideband's phasor W moved from the baseline's healthy H by more than its threshold
``thr = max(box radius, k x noise)``. A recording of a crack reads

    W - H = C e^{i theta} + n,

C the crack's own vector (the model's move ``|W(r) - W(1)|`` times a log-normal model error of log-sd
``sigma``, :class:`~diagnostics.detectability.CrackRiseSpread`), theta its direction against the
healthy record's scatter (any), and n that scatter about H: a complex Gaussian of standard deviation
``s`` in each part (the band's own std of W's real and imaginary parts). For a given C, ``|W - H| / s``
is Rice distributed with parameter ``C / s``, so

    P(|W - H| > thr | C) = Q_1(C / s, thr / s),

Marcum's Q function of order 1, which is the survival function of the non-central chi-square with 2
degrees of freedom and non-centrality ``(C/s)²`` at ``(thr/s)²``. Written as Poisson sums (each term of
the non-central chi-square a Poisson weight times a central chi-square of even degrees of freedom,
whose survival function is a Poisson cumulative),

    Q_1(a, b) = P(I <= J),   J ~ Poisson(a²/2),  I ~ Poisson(b²/2) independent,

which needs no special function (numpy only: no scipy on the diagnosis's start-up). The log-normal C is
integrated by Gauss-Hermite quadrature.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["crack_phasor_probability", "marcum_q1"]

#: Gauss-Hermite nodes of the log-normal model error (probabilists' weights, normalised).
_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(32)
_WEIGHTS = _WEIGHTS / _WEIGHTS.sum()
#: Past this many Poisson terms the normal limit of the Rice law is used (a, b of several tens).
_MAX_TERMS = 20_000
#: Where a and b lie farther apart than this, Q_1 is 1 (a beyond b) or 0 (b beyond a) to better than 1e-12.
_APART = 8.0


def _poisson_log_pmf(lam: np.ndarray, n: int) -> np.ndarray:
    """log P(N = j), j = 0..n-1 (columns), of Poisson laws of means ``lam`` (rows, > 0)."""
    j = np.arange(n, dtype=float)
    log_fact = np.concatenate(([0.0], np.cumsum(np.log(j[1:]))))
    out: np.ndarray = j[None, :] * np.log(lam)[:, None] - lam[:, None] - log_fact[None, :]
    return out


def _marcum_q1(a: np.ndarray, b: float) -> np.ndarray:
    """Q_1(a, b) for an array of ``a`` (>= 0) and one ``b`` (> 0)."""
    q = np.where(a > b, 1.0, 0.0)
    near = np.abs(a - b) <= _APART
    x = 0.5 * b * b
    zero = near & (a == 0.0)
    q[zero] = math.exp(-x)
    near &= a > 0.0
    if not near.any():
        return q
    aa = a[near]
    lam = 0.5 * aa * aa
    top = max(float(lam.max()), x)
    n = math.ceil(top + 12.0 * math.sqrt(top) + 40.0)
    if n > _MAX_TERMS:
        # the Rice law's normal limit: |W - H| ~ N(sqrt(a² + 1), 1) for a >> 1
        z = (np.sqrt(aa * aa + 1.0) - b) / math.sqrt(2.0)
        q[near] = 0.5 * (1.0 + np.vectorize(math.erf)(z))
        return q
    p_j = np.exp(_poisson_log_pmf(lam, n))
    cdf_i = np.minimum(np.cumsum(np.exp(_poisson_log_pmf(np.array([x]), n)[0])), 1.0)
    q[near] = np.clip(p_j @ cdf_i, 0.0, 1.0)
    return q


def marcum_q1(a: float, b: float) -> float:
    """Marcum's Q_1(a, b): the probability that a complex Gaussian of unit variance per part about a
    point at distance ``a`` from the origin lies farther than ``b`` from it (a, b >= 0, dimensionless).

    >>> round(marcum_q1(0.0, 2.0), 6)  # noise alone: exp(-b²/2)
    0.135335
    """
    a, b = max(float(a), 0.0), max(float(b), 0.0)
    if b == 0.0:
        return 1.0
    return float(_marcum_q1(np.array([a]), b)[0])


def crack_phasor_probability(move: float, threshold: float, scatter: float, log_sd: float) -> float:
    """Probability that a recording of a crack whose model move of W is ``move`` moves W farther than
    ``threshold`` from the healthy H (module docstring); all but ``log_sd`` in W's units (dimensionless).

    ``scatter``: the healthy record's standard deviation of each part of W about H; ``log_sd``: the
    natural-log standard deviation of the recorded crack vector's size against the model's. With no
    scatter the plain log-normal exceedance ``Phi(ln(move / threshold) / log_sd)``.

    >>> round(crack_phasor_probability(2.0, 1.0, 0.0, 0.5), 4)  # Phi(ln 2 / 0.5)
    0.9172
    """
    move, threshold, scatter, log_sd = (max(float(v), 0.0) for v in (move, threshold, scatter, log_sd))
    if threshold == 0.0:
        return 1.0
    if scatter == 0.0:
        if move == 0.0:
            return 0.0
        x = math.log(move / threshold)
        if log_sd == 0.0:
            return 1.0 if x > 0.0 else 0.0
        return 0.5 * (1.0 + math.erf(x / (log_sd * math.sqrt(2.0))))
    b = threshold / scatter
    if move == 0.0 or log_sd == 0.0:
        return marcum_q1(move / scatter, b)
    sizes = move / scatter * np.exp(log_sd * _NODES)
    return float(min(max(float(_WEIGHTS @ _marcum_q1(sizes, b)), 0.0), 1.0))
