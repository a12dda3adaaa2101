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
    # how many values each window holds: ``width`` inside, fewer within half a window of
    # either end (output i is full-convolution index i + (width - 1) // 2); only the ends
    # are counted, in closed form (exact small integers)
    n, lead = values.size, (width - 1) // 2
    out: np.ndarray = total / width
    head, tail = width - 1 - lead, n - lead  # outputs [head, tail) hold whole windows
    ends = np.concatenate((np.arange(min(head, n)), np.arange(max(tail, min(head, n)), n)))
    k = ends + lead
    out[ends] = total[ends] / (np.minimum(k, n - 1) - np.maximum(k - width + 1, 0) + 1)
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
