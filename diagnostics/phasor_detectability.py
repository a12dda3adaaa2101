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

The recording's own noise. The rule's threshold reads the recording's own noise at the sideband, and the
scatter n is that noise too; both are stated at the baseline's typical noise. A recording's noise is
``u`` times the typical, ``ln u ~ N(m, tau²)`` (from recording to recording: the day's added noise). The
noise of the move ``W - H`` is the recording's own and H's (the typical over the baseline's n records) in
quadrature, so it scales by ``g(u) = sqrt(f u² + 1 - f)`` with ``f`` the recording's part of its variance at
``u = 1`` (``n / (n + 1)``): the threshold is ``max(floor, thr_noise g(u))`` (the floor the box radius, which
does not move with the recording), the scatter ``s g(u)``, and

    P = E_u E_eps[ Q_1(C / (s g(u)), max(floor, thr_noise g(u)) / (s g(u))) ],

``u`` integrated by Gauss-Legendre quadrature of the normal density on each side of the threshold's bend
(where ``thr_noise g(u)`` meets the floor; the integrand has a kink there, which would cost Gauss-Hermite
1e-3). With ``tau = m = 0``, ``g = 1``: the formula above.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["crack_phasor_probability", "marcum_q1"]

#: Gauss-Hermite nodes of the log-normal model error (probabilists' weights, normalised).
_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(32)
_WEIGHTS = _WEIGHTS / _WEIGHTS.sum()
#: Gauss-Legendre nodes on [-1, 1] for the recording noise's standard normal, on each side of the threshold's
#: bend (where the noise's threshold meets the box radius), over +-_NOISE_Z: smooth on each piece.
_NOISE_NODES, _NOISE_WEIGHTS = np.polynomial.legendre.leggauss(16)
_NOISE_Z = 8.0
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


def _at_noise(move: float, threshold: float, scatter: float, log_sd: float) -> float:
    """P(|W - H| > threshold) at one recording noise (all > 0 but ``move``, ``log_sd`` >= 0)."""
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
    return float(_WEIGHTS @ _marcum_q1(sizes, b))


def _noise_nodes(threshold: float, floor: float, own_share: float, log_median: float,
                 log_sd: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes z and weights (summing to 1 over the standard normal) for E over ln u = log_median + log_sd z:
    Gauss-Legendre on each side of the bend, the z where ``threshold g(u)`` meets ``floor`` (else at 0)."""
    bend = 0.0
    if threshold > 0.0 and own_share > 0.0:
        u2 = ((floor / threshold) ** 2 - (1.0 - own_share)) / own_share
        if u2 > 0.0:
            bend = min(max((0.5 * math.log(u2) - log_median) / log_sd, -_NOISE_Z), _NOISE_Z)
    zs, ws = [], []
    for lo, hi in ((-_NOISE_Z, bend), (bend, _NOISE_Z)):
        if hi <= lo:
            continue
        z = 0.5 * (hi - lo) * _NOISE_NODES + 0.5 * (hi + lo)
        zs.append(z)
        ws.append(0.5 * (hi - lo) * _NOISE_WEIGHTS * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))
    w = np.concatenate(ws)
    return np.concatenate(zs), w / w.sum()


def crack_phasor_probability(move: float, threshold: float, scatter: float, log_sd: float, *,
                             noise_log_sd: float = 0.0, noise_log_median: float = 0.0, floor: float = 0.0,
                             own_share: float = 1.0) -> float:
    """Probability that a recording of a crack whose model move of W is ``move`` moves W farther than
    the rule's threshold from the healthy H (module docstring); all but the log figures and ``own_share``
    in W's units (dimensionless).

    ``threshold``: the rule's threshold at the baseline's typical noise (``k x`` the move's noise), which
    scales with the recording's noise; ``floor``: the part that does not (the box radius), the threshold
    being ``max(floor, threshold g(u))``. ``scatter``: the healthy record's standard deviation of each part of
    W about H at the typical noise; ``log_sd``: the natural-log standard deviation of the recorded crack
    vector's size against the model's. ``noise_log_sd``, ``noise_log_median``: the log-normal of the
    recording's own noise over the typical (``ln u``); ``own_share``: the recording's part of the move's
    noise variance at the typical noise (``n / (n + 1)``, the rest H's). With no noise spread (both zero) the
    threshold ``max(floor, threshold)`` at the typical noise; with no scatter either, the plain log-normal
    exceedance ``Phi(ln(move / threshold) / log_sd)``.

    >>> round(crack_phasor_probability(2.0, 1.0, 0.0, 0.5), 4)  # Phi(ln 2 / 0.5)
    0.9172
    """
    move, threshold, scatter, log_sd, noise_log_sd, floor = (
        max(float(v), 0.0) for v in (move, threshold, scatter, log_sd, noise_log_sd, floor))
    own_share = min(max(float(own_share), 0.0), 1.0)
    noise_log_median = float(noise_log_median)
    if noise_log_sd == 0.0:  # one noise level: the typical, or the median's
        u = np.full(1, math.exp(noise_log_median))
        weights = np.ones(1)
    else:
        z, weights = _noise_nodes(threshold, floor, own_share, noise_log_median, noise_log_sd)
        u = np.exp(noise_log_median + noise_log_sd * z)
    gains = np.ones(1) if noise_log_median == 0.0 and noise_log_sd == 0.0 else np.sqrt(
        own_share * u * u + 1.0 - own_share)
    total = 0.0
    for g, w in zip(gains, weights, strict=True):
        thr = max(floor, threshold * float(g))
        p = 1.0 if thr == 0.0 else _at_noise(move, thr, scatter * float(g), log_sd)
        total += float(w) * p
    return min(max(total, 0.0), 1.0)
