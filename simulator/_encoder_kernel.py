"""The sensor voltage at the DAQ's sample instants, in one compiled pass (numba, GIL released).

:func:`simulator.encoder.synthesize_trace` builds the shaft angle's cubic spline
(:func:`simulator.encoder.not_a_knot_spline`, whose tridiagonal system
:func:`solve_tridiagonal` solves) and hands its piecewise coefficients here. :func:`sensor_volts` evaluates
the spline and its derivative at every sample instant ``t0 + i / fs`` (the
instants increase, so the spline's interval is found by walking, not searching),
finds the last hole (tooth) edge before the sample and the pitch after it, and
turns them into the photoelectric or magnetic sensor's voltage - the same
arithmetic, in the same order, as the array expressions it replaces (scipy's
``PPoly`` evaluation included), without their dozen 8 MB temporaries per
second of 102.4 kHz trace, and with the GIL released so that threads
synthesising several traces run on several cores.

Noise and DC offset are added by the caller (numpy's generator releases the GIL too).

Both functions are also compiled ahead of time (:mod:`simulator._aot`, kernel
``encoder``), which the caller uses in its main thread: a process that
synthesises a trace then never imports numba.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from simulator._encoder_layout import MAGNETIC, PHOTOELECTRIC

__all__ = ["MAGNETIC", "PHOTOELECTRIC", "sensor_volts", "solve_tridiagonal"]


@numba.njit(cache=True, inline="always")
def _spline_value(c, j, s):
    """scipy ``PPoly`` value at offset ``s`` into interval ``j``, in scipy's order of operations."""
    res = 0.0
    z = 1.0
    res = res + c[3, j] * z
    z *= s
    res = res + c[2, j] * z
    z *= s
    res = res + c[1, j] * z
    z *= s
    res = res + c[0, j] * z
    return res


@numba.njit(cache=True, inline="always")
def _spline_slope(c, j, s):
    """scipy ``PPoly`` first derivative at offset ``s`` into interval ``j``, in scipy's order of operations."""
    res = 0.0
    z = 1.0
    res = res + c[2, j] * z * 1.0
    z *= s
    res = res + c[1, j] * z * 2.0
    z *= s
    res = res + c[0, j] * z * 3.0
    return res


# Over 80 lines on purpose: a numba-compiled sample loop (GIL released); split, it would pay a call per sample.
@numba.njit(cache=True, nogil=True)
def sensor_volts(t0, fs, count, breaks, coefs, per_rad, n, errors, has_errors, kind, duty, rise_s, low_v, high_v,
                 amp_v_per_hz, max_amp_v, harmonic, dropped):
    """Noise-free sensor voltage at ``t0 + i / fs``, ``i < count``, V (float64).

    Parameters
    ----------
    t0, fs : float
        First sample instant, s, and sample rate, Hz.
    count : int
        Samples.
    breaks, coefs : ndarray
        The angle's cubic spline: breakpoints (s, shape (m + 1,)) and scipy ``PPoly``
        coefficients (rad, shape (4, m)).
    per_rad : float
        Pulse pitches per radian, N / (2 pi).
    n : int
        Holes (teeth) per revolution.
    errors : ndarray, shape (n,)
        Edge position error of each hole, pitches (read only when ``has_errors``).
    kind : int
        :data:`PHOTOELECTRIC` or :data:`MAGNETIC`.
    duty, rise_s, low_v, high_v, amp_v_per_hz, max_amp_v, harmonic : float
        The sensor (:class:`simulator.encoder.EncoderSpec`).
    dropped : ndarray of float, sorted
        Pulses (counted from the first edge after ``t0``) that do not appear; empty for none.
    """
    out = np.empty(count)
    m = coefs.shape[1]
    j = 0
    first_edge = 0.0
    two_pi = 2 * math.pi
    four_pi = 4 * math.pi
    for i in range(count):
        x = t0 + i / fs
        while j < m - 1 and x >= breaks[j + 1]:
            j += 1
        s = x - breaks[j]
        u = _spline_value(coefs, j, s) * per_rad
        rate = _spline_slope(coefs, j, s) * per_rad
        k = math.floor(u)
        if has_errors:
            r = int(k) % n  # hole k; its neighbours, cyclically
            e_prev = errors[r - 1 if r > 0 else n - 1]
            e_here = errors[r]
            e_next = errors[r + 1 if r + 1 < n else 0]
            phase = u - k - e_here
            nxt = u - (k + 1) - e_next
            prv = u - (k - 1) - e_prev
            if nxt >= 0:  # past the next hole's edge already
                k = k + 1
                phase = nxt
                pitch = 1.0 + errors[(r + 2) % n] - e_next
            elif phase < 0:  # not yet at this hole's edge
                k = k - 1
                phase = prv
                pitch = 1.0 + e_here - e_prev
            else:
                pitch = 1.0 + e_next - e_here
        else:
            phase = u - k
            pitch = 1.0
        if i == 0:
            first_edge = k + 1
        is_dropped = False
        if dropped.size:
            nearer_next = 1.0 if (phase >= duty and pitch - phase < phase - duty) else 0.0
            p = k + nearer_next - first_edge
            at = np.searchsorted(dropped, p)
            is_dropped = at < dropped.size and dropped[at] == p
        if kind == PHOTOELECTRIC:
            if phase >= duty:
                dist = -min(phase - duty, pitch - phase)
            else:
                dist = min(phase, duty - phase)
            dist_s = dist / max(rate, 1e-12)
            if rise_s > 0:
                level = min(max(0.5 + dist_s / rise_s, 0.0), 1.0)
            else:
                level = 1.0 if dist_s >= 0 else 0.0
            if is_dropped:
                level = 0.0
            out[i] = low_v + (high_v - low_v) * level
        else:
            shaft_hz = abs(rate) / n
            amp = min(amp_v_per_hz * shaft_hz, max_amp_v)
            cyc = phase / pitch
            wave = math.sin(two_pi * cyc) + harmonic * math.sin(four_pi * cyc)
            volts = amp * wave / (1.0 + 2.0 * harmonic)
            if is_dropped:
                volts = 0.05 * volts
            out[i] = volts
    return out


@numba.njit(cache=True, nogil=True)
def solve_tridiagonal(dl, d, du, b):
    """Solve the tridiagonal system ``A x = b`` in place: LAPACK ``dgtsv``, as ``scipy.linalg.solve_banded`` calls it.

    Gaussian elimination with partial pivoting, the reference ``dgtsv``'s arithmetic in its order
    (one right-hand side), so that the solution is ``solve_banded((1, 1), ...)``'s to the bit
    (``tests/simulator/test_encoder.py``); written here so that the spline of a trace needs
    neither ``scipy.linalg`` (~0.1-0.2 s of a process's start-up) nor its BLAS.

    Parameters
    ----------
    dl, d, du : ndarray, shapes (n - 1,), (n,), (n - 1,)
        Sub-diagonal, diagonal and super-diagonal of A; overwritten (the factors).
    b : ndarray, shape (n,)
        Right-hand side; overwritten with the solution x.

    Returns
    -------
    int
        0, or LAPACK's ``info`` ``i`` > 0 when the pivot of row ``i`` (1-based) is exactly
        zero (A singular; ``b`` is then not the solution).

    References
    ----------
    E. Anderson et al., *LAPACK Users' Guide*, 3rd ed., SIAM, 1999: ``DGTSV``.
    """
    n = d.shape[0]
    for i in range(n - 1):
        if abs(d[i]) >= abs(dl[i]):  # no row interchange
            if d[i] == 0.0:
                return i + 1
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            b[i + 1] = b[i + 1] - fact * b[i]
            dl[i] = 0.0
        else:  # interchange rows i and i + 1; dl[i] becomes the second super-diagonal
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            if i < n - 2:
                dl[i] = du[i + 1]
                du[i + 1] = -fact * dl[i]
            du[i] = temp
            temp = b[i]
            b[i] = b[i + 1]
            b[i + 1] = temp - fact * b[i + 1]
    if d[n - 1] == 0.0:
        return n
    b[n - 1] = b[n - 1] / d[n - 1]
    if n > 1:
        b[n - 2] = (b[n - 2] - du[n - 2] * b[n - 1]) / d[n - 2]
    for i in range(n - 3, -1, -1):
        b[i] = (b[i] - du[i] * b[i + 1] - dl[i] * b[i + 2]) / d[i]
    return 0
