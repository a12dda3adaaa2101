"""Small local fits shared by the pulse chain: a centred running mean and a 4-point Lagrange cubic."""

from __future__ import annotations

import numpy as np

__all__ = ["lagrange_cubic", "running_mean"]


def running_mean(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` values (shorter windows at the ends).

    Examples
    --------
    >>> running_mean(np.array([0.0, 3.0, 6.0, 9.0]), 3).tolist()
    [1.5, 3.0, 6.0, 7.5]
    """
    if values.size <= 2 or width <= 1:
        return values
    width = min(width, values.size if values.size % 2 else values.size - 1)
    total = np.convolve(values, np.ones(width), mode="same")
    # how many values each window holds: what convolving ones with the kernel gives, in
    # closed form (exact small integers either way); output i is full-convolution index k
    k = np.arange(values.size) + (width - 1) // 2
    count = np.minimum(k, values.size - 1) - np.maximum(k - width + 1, 0) + 1
    out: np.ndarray = total / count
    return out


def lagrange_cubic(xs: np.ndarray, ys: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The cubic through four points per row, evaluated at ``q``.

    Parameters
    ----------
    xs, ys : ndarray, shape (M, 4)
        Abscissae (distinct in each row) and values of each row's four points.
    q : ndarray, shape (M,)
        Where to evaluate each row's cubic.

    Examples
    --------
    >>> x = np.array([[0.0, 1.0, 2.0, 3.0]])
    >>> lagrange_cubic(x, x**3, np.array([1.5])).tolist()
    [3.375]
    """
    est = np.zeros(q.size)
    for a in range(4):
        basis = np.ones(q.size)
        for b in range(4):
            if b != a:
                basis *= (q - xs[:, b]) / (xs[:, a] - xs[:, b])
        est += basis * ys[:, a]
    return est
