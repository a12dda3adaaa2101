"""numpy stand-in for ``scipy.ndimage`` order-5 splines (``spline_filter1d``, ``map_coordinates``): no scipy start-up.

Cardinal quintic B-spline interpolation of a 1-D sequence, mirror boundary, in numpy.

The interpolant is ``s(x) = sum_j c_j beta5(x - j)`` with ``beta5`` the centred
quintic B-spline and coefficients ``c`` chosen so that ``s(i) = f_i`` at every
sample ``i = 0 .. n-1``. Both ``f`` and ``c`` are extended beyond the ends by
whole-sample mirror symmetry, ``d c b | a b c d | c b a`` (period ``2n - 2``),
so ``s`` is symmetric about ``0`` and ``n - 1``.

Prefilter (samples to coefficients): the exact inverse of the sampled spline
``(z^-2 + 26 z^-1 + 66 + 26 z + z^2) / 120`` as the product of a causal and an
anti-causal first-order recursion for each of its two poles ``z1, z2`` inside
the unit circle, with the exact mirror-boundary starting values (Unser 1999;
Thévenaz, Blu & Unser 2000). Each recursion ``y_k = x_k + z y_{k-1}`` runs as a
vectorised doubling scan (``y[s:] += z^s y[:-s]`` for ``s = 1, 2, 4, ...``),
stopped once ``z^s`` underflows to zero, where further steps would add exact
zeros. The causal starting sum runs over the whole period, truncated only
where ``z^k`` underflows.

Evaluation: the six basis weights of a point are quintic polynomials of its
fractional part ``t``; the spline on each unit interval is a polynomial in ``t``
whose coefficients are 6-tap correlations of ``c`` (computed for every interval,
then gathered and summed by Horner's rule).

Cost: O(n + M) for n samples and M points, all in vectorised passes (the
scans stop after 10 and 8 doublings); about that of scipy.ndimage.

Accuracy of the interpolant (away from the ends): polynomials of degree <= 5 are
reproduced exactly (to rounding) from ~40 samples from either end on (the mirror
boundary's effect decays as ``|z1|^d = 0.43^d`` at ``d`` samples); a tone at
``nu`` cycles per sample is followed within 5e-6 (``nu = 0.1``), 2.5e-4 (0.18),
2.8e-3 (0.25) of its amplitude.

These are the conventions of ``scipy.ndimage.spline_filter1d(f, order=5,
mode="mirror")`` and ``scipy.ndimage.map_coordinates(c, [x], order=5,
prefilter=False, mode="mirror")``; the results agree to rounding
(``tests/diagnostics/test_bspline.py``), without importing scipy.

References
----------
M. Unser, "Splines: a perfect fit for signal and image processing", IEEE
Signal Processing Magazine 16(6), 22-38, 1999.
P. Thévenaz, T. Blu, M. Unser, "Interpolation revisited", IEEE Transactions on
Medical Imaging 19(7), 739-758, 2000 (Appendix: quintic poles and weights).
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["POLES", "quintic_coefficients", "quintic_evaluate", "quintic_interpolate", "quintic_pieces"]


def _inner_root(w: float) -> float:
    """Root inside the unit circle of ``z + 1/z = w`` (w < -2), without cancellation."""
    return 2.0 / (w - math.sqrt(w * w - 4.0))


#: Poles of the quintic B-spline prefilter inside the unit circle: the roots of the sampled
#: spline ``z^4 + 26 z^3 + 66 z^2 + 26 z + 1``, i.e. of ``w^2 + 26 w + 64`` in ``w = z + 1/z``
#: (Thévenaz et al. 2000, Table I: -0.430575..., -0.0430963...), correct to an ulp.
POLES: tuple[float, float] = (_inner_root(-13.0 + math.sqrt(105.0)), _inner_root(-13.0 - math.sqrt(105.0)))
#: Overall gain of the pole factorisation, ``prod (1 - z)(1 - 1/z)``: unit gain at DC.
_GAIN = math.prod((1.0 - z) * (1.0 - 1.0 / z) for z in POLES)
#: ``120 * beta5(t + 2 - m)`` for ``t`` in [0, 1), m = 0..5 (rows), as coefficients of
#: ``t^0 .. t^5`` (columns): weight of sample ``floor(x) - 2 + m``.
_WEIGHTS = np.array(
    [
        [1.0, -5.0, 10.0, -10.0, 5.0, -1.0],
        [26.0, -50.0, 20.0, 20.0, -20.0, 5.0],
        [66.0, 0.0, -60.0, 0.0, 30.0, -10.0],
        [26.0, 50.0, 20.0, -20.0, -20.0, 10.0],
        [1.0, 5.0, 10.0, 10.0, 5.0, -5.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    ]
) / 120.0
#: Smallest positive double: ``z^k`` below it is exactly zero.
_TINY = math.ldexp(1.0, -1074)


def _scan_causal(y: np.ndarray, z: float, buf: np.ndarray) -> None:
    """In place ``y_k <- sum_{j <= k} z^(k-j) y_j``, i.e. ``y_k = x_k + z y_{k-1}`` with ``y_0 = x_0``."""
    n = y.size
    s, zs = 1, z
    while s < n and zs != 0.0:
        np.multiply(y[:-s], zs, out=buf[: n - s])
        y[s:] += buf[: n - s]
        s, zs = 2 * s, zs * zs


def _scan_anticausal(y: np.ndarray, z: float, buf: np.ndarray) -> None:
    """In place ``y_k <- sum_{j >= k} z^(j-k) y_j``, i.e. ``y_k = x_k + z y_{k+1}`` with ``y_{n-1} = x_{n-1}``."""
    n = y.size
    s, zs = 1, z
    while s < n and zs != 0.0:
        np.multiply(y[s:], zs, out=buf[: n - s])
        y[:-s] += buf[: n - s]
        s, zs = 2 * s, zs * zs


def _mirror_start(c: np.ndarray, z: float) -> float:
    """Causal starting value on the mirror extension: ``sum_{k<P} z^k c_ext[-k] / (1 - z^P)``, ``P = 2n - 2``."""
    n = c.size
    period = 2 * n - 2
    terms = min(period, math.ceil(math.log(_TINY) / math.log(abs(z))))  # z^k = 0 beyond
    # c_ext[-k] = c_ext[k]: the first samples themselves while k < n (a long sequence's every term)
    ext = c[:terms] if terms <= n else c[_mirror_index(np.arange(terms), n)]
    return float(np.dot(_powers(z, terms), ext)) / (1.0 - z**period)


@functools.lru_cache(maxsize=16)
def _powers(z: float, terms: int) -> np.ndarray:
    """``z^k`` for ``k = 0 .. terms - 1`` (read-only; the same two poles on every call)."""
    out = z ** np.arange(terms)
    out.setflags(write=False)
    return out


def quintic_coefficients(samples: np.ndarray) -> np.ndarray:
    """Quintic B-spline coefficients of a sequence, mirror boundary.

    Parameters
    ----------
    samples : array_like, shape (n,)
        Values on the integer grid ``0 .. n-1`` (any unit).

    Returns
    -------
    ndarray, shape (n,), float64
        Coefficients ``c`` (same unit) with ``sum_j c_j beta5(i - j) = f_i`` at every
        sample, ``c`` mirror-extended; equal to
        ``scipy.ndimage.spline_filter1d(samples, order=5, mode="mirror")``.
    """
    c = np.array(samples, dtype=np.float64)
    if c.ndim != 1:
        raise ValueError(f"expected a 1-D sequence, got shape {c.shape}")
    n = c.size
    if n < 2:
        return c
    c *= _GAIN
    buf = np.empty(n)
    for z in POLES:
        c[0] = _mirror_start(c, z)
        if _compiled("pole_pass", [c, z, buf]):
            continue
        _scan_causal(c, z, buf)
        # anti-causal: y_k = z (y_{k+1} - c_k), started with the mirror value at n - 1
        last = z / (z * z - 1.0) * (c[n - 1] + z * c[n - 2])
        c *= -z
        c[n - 1] = last
        _scan_anticausal(c, z, buf)
    return c


def _compiled(function: str, args: list[object]) -> bool:
    """Run ``function`` of the compiled spline kernel (:mod:`diagnostics._spline_kernel`, the numpy
    version's numbers) when there is a compiled copy and it takes ``args``; whether it ran."""
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    return _aot.compiled("spline") is not None and _aot.call("spline", function, args)[0]


def _mirror_index(k: np.ndarray, n: int) -> np.ndarray:
    """Sample of the mirror extension (period ``2n - 2``) that integer position ``k`` holds."""
    period = 2 * n - 2
    j = np.mod(np.abs(k), period)
    index: np.ndarray = np.where(j > n - 1, period - j, j)
    return index


def _fold(x: np.ndarray, n: int) -> np.ndarray:
    """Mirror coordinates into ``[0, n - 1]`` (period ``2n - 2``), where the mirror-extended spline is the same."""
    period = 2.0 * (n - 1)
    y = np.mod(np.abs(x), period)  # exact (no rounding) for |x| < period
    folded: np.ndarray = np.where(y > n - 1, period - y, y)  # exact: Sterbenz
    return folded


def quintic_pieces(coeffs: np.ndarray) -> np.ndarray:
    """Polynomial coefficients of the spline on every unit interval, for :func:`quintic_evaluate`.

    Parameters
    ----------
    coeffs : ndarray, shape (n,), n >= 2
        Coefficients from :func:`quintic_coefficients` (any unit).

    Returns
    -------
    ndarray, shape (6, n + 1)
        Row ``p`` holds the coefficient of ``t^(5 - p)`` on the interval of each window
        (6-tap correlations of the mirror-padded ``coeffs``); pass it to
        :func:`quintic_evaluate` to evaluate one spline at several point sets without
        forming them again.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    n = c.size
    # padded[q] = c at sample q - 3 (mirror), samples -3 .. n + 2
    if n >= 4:
        padded = np.concatenate((c[3:0:-1], c, c[-2:-5:-1]))
    else:
        padded = c[_mirror_index(np.arange(-3, n + 3), n)]
    # six-tap correlations as sums of shifted copies (np.correlate calls a dot product per point)
    out = np.empty((6, n + 1))
    if _compiled("pieces", [padded, _WEIGHTS, out]):
        return out
    for row, p in zip(out, range(5, -1, -1), strict=True):
        np.multiply(padded[: n + 1], _WEIGHTS[0, p], out=row)
        for m in range(1, 6):
            if _WEIGHTS[m, p] != 0.0:
                row += _WEIGHTS[m, p] * padded[m : m + n + 1]
    return out


def quintic_evaluate(coeffs: np.ndarray, x: np.ndarray, pieces: np.ndarray | None = None) -> np.ndarray:
    """Evaluate a quintic B-spline at arbitrary coordinates, mirror boundary.

    Parameters
    ----------
    coeffs : ndarray, shape (n,)
        Coefficients from :func:`quintic_coefficients` (any unit).
    x : array_like
        Coordinates in samples (index units; sample ``i`` is at ``x = i``). Any
        real value: outside ``[0, n - 1]`` the mirror-extended spline is evaluated.
    pieces : ndarray, optional
        :func:`quintic_pieces` of ``coeffs``, when already formed.

    Returns
    -------
    ndarray, shape of ``x``, float64
        ``s(x)`` (unit of ``coeffs``); equal to ``scipy.ndimage.map_coordinates(coeffs,
        [x], order=5, prefilter=False, mode="mirror")``.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    xs = np.asarray(x, dtype=np.float64)
    n = c.size
    if n == 0:
        raise ValueError("no coefficients")
    if n == 1:
        return np.full(xs.shape, c[0])
    flat = xs.ravel()
    if flat.size and (flat.min() < 0.0 or flat.max() > n - 1):
        flat = _fold(flat, n)
    start = np.floor(flat)
    t = flat - start  # fractional part, [0, 1)
    j = start.astype(np.intp)
    j += 1  # window of sample i (samples i - 2 .. i + 3) starts at padded[i + 1]
    # Horner in t over the coefficients of t^5 .. t^0 of every window (a 6-tap correlation
    # each of the mirror-padded coefficients, :func:`quintic_pieces`)
    rows = quintic_pieces(c) if pieces is None else pieces
    out: np.ndarray = rows[0].take(j, mode="clip")  # j is in range
    term = np.empty_like(out)
    for row in rows[1:]:
        out *= t
        row.take(j, out=term, mode="clip")
        out += term
    return out.reshape(xs.shape)


def quintic_interpolate(samples: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Quintic B-spline interpolation of ``samples`` (on ``0 .. n-1``) at coordinates ``x``, mirror boundary.

    Shorthand for ``quintic_evaluate(quintic_coefficients(samples), x)``; units as there.
    """
    return quintic_evaluate(quintic_coefficients(samples), x)
