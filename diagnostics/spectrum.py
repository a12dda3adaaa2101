"""Single-sided amplitude spectra and exact tone amplitudes.

Two functions, one for looking and one for measuring:

- :func:`amplitude_spectrum` - the windowed FFT, scaled so that a pure tone
  on a bin reads its amplitude (in the signal's unit, e.g. deg/s).
- :func:`tone_amplitudes` - the amplitudes of tones at *given* frequencies,
  exact whether or not a frequency sits on an FFT bin.

Method of :func:`tone_amplitudes`
---------------------------------
A Hann-weighted least-squares fit of the model

    x[n] = c0 + c1 u[n] + sum_j (a_j cos(w_j n) + b_j sin(w_j n)),
    u[n] = (n - (L - 1)/2) / L,

over all requested frequencies jointly (the amplitude of tone ``j`` is
``hypot(a_j, b_j)``). For a single tone far from the others this is the Hann
windowed DFT evaluated exactly at ``w_j`` divided by the window's coherent
gain; solving the joint normal equations removes the leakage of the
requested tones into one another (e.g. 0.5x at 1.068 f_driven beside 1f_driven
on the driven shaft), and the DC and trend columns remove the mean speed and
a slow drift. The Hann weights keep tones that are *not* in the model from
leaking in (side lobes fall as 1/k^3 with k the distance in bins).

The windowed DFTs at the requested frequencies are evaluated as a blocked
matrix product (``L x K`` multiply-adds, no FFT grid), the tone-tone entries
of the normal matrix in closed form (the Hann window's DTFT is three
Dirichlet kernels).

Record length
-------------
A pure tone (or any sum of the requested tones) is exact for any record of a
few samples or more. What a short record costs is separating *close* tones:
the normal matrix becomes ill-conditioned as two requested frequencies come
closer than about one cycle per record, and noise on the signal is then
amplified. With a separation ``df`` in a record of ``T`` seconds the noise
gain of the amplitude estimate (against a lone tone) is 1.02 at
``T * df = 1``, 1.2 at 0.7, 1.5 at 0.5, 1.8 at 0.4, 2.4 at 0.3 and 3.5 at 0.2
(white noise, computed from the normal equations); an error
(:class:`~diagnostics.errors.RecordTooShortError`) is raised only when the
system is numerically singular. For the 20 components of the drivetrain the
closest pair is 0.5x and 1fd, ``df = f * (1/2 - 22/47) = 0.0319 f``, so a
record of ``T >= 1 / (0.0319 f)`` keeps the noise gain near 1: 3.1 s at
10 Hz, 1.6 s at 20 Hz, 0.8 s at 40 Hz, 0.5 s at 60 Hz. Tones that are *not*
requested must lie at least ~3 cycles per record away from requested ones
for their Hann side-lobe leakage (< 1.2 %) to be negligible.
"""

from __future__ import annotations

import math

import numpy as np

from diagnostics._order_stats import all_distinct
from diagnostics.errors import InvalidArgumentError, InvalidTraceError, RecordTooShortError

__all__ = ["amplitude_spectrum", "tone_amplitudes", "tone_phasors"]

#: Multiply-adds of the windowed DFT from which one threaded BLAS product pays (a 40 s IAS at
#: 51.2 kHz, 34 tones: 1.4e8, BLAS 85 ms against einsum 144 ms). Below it (the extraction's
#: 2e6) a threaded product is faster alone, but its threads then spin on the 2-core machine
#: and slowed the rest of the process - the bare numpy reference of bench_extract.py with it -
#: 2.5x; there the product goes to BLAS in calls small enough to stay on one thread.
_BLAS_PRODUCT = 2**25
#: Multiply-adds per BLAS call below which OpenBLAS keeps a matrix product on one thread
#: (it threads from 2^18, ``SMP_THRESHOLD_MIN * GEMM_MULTITHREAD_THRESHOLD``); half of it.
_ONE_THREAD_PRODUCT = 2**17
#: Condition number of the (scaled) normal matrix above which tones are unresolvable.
_MAX_CONDITION = 1e10


def _as_signal(signal: object, *, min_len: int = 4) -> np.ndarray:
    x = np.asarray(signal)
    if x.ndim != 1:
        raise InvalidTraceError(f"signal must be 1-D, got shape {x.shape}")
    if x.dtype.kind not in "fiu":
        raise InvalidTraceError(f"signal must be numeric, got dtype {x.dtype}")
    if x.size < min_len:
        raise InvalidTraceError(f"signal has {x.size} samples, need at least {min_len}")
    if not np.all(np.isfinite(x)):
        raise InvalidTraceError("signal holds NaN or infinite samples")
    if x.dtype.kind != "f":
        x = x.astype(np.float64)
    return x


def _check_rate(sample_rate_hz: float) -> float:
    try:
        fs = float(sample_rate_hz)
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"sample_rate_hz must be a number, got {sample_rate_hz!r}"
        ) from None
    if not math.isfinite(fs) or fs <= 0:
        raise InvalidArgumentError(f"sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}")
    return fs


def amplitude_spectrum(
    signal: np.ndarray, sample_rate_hz: float, *, window: str | None = "hann"
) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum.

    Parameters
    ----------
    signal : array_like, shape (L,)
        Uniformly sampled signal (any unit, e.g. deg/s).
    sample_rate_hz : float
        Sample rate, Hz.
    window : str or None
        Any window name :func:`scipy.signal.get_window` knows (``"hann"``,
        ``"flattop"``, ...); ``None`` or ``"boxcar"`` for none.

    Returns
    -------
    freqs_hz : ndarray, shape (L//2 + 1,)
        Bin frequencies, Hz.
    amplitude : ndarray, shape (L//2 + 1,)
        Amplitude in the signal's unit: a tone ``A cos(2 pi f t)`` on a bin
        reads ``A`` (the DC bin reads the mean). Off a bin the reading is
        lowered by the window's scalloping loss (up to 15 % for Hann, <= 0.12 %
        for ``"flattop"``); use :func:`tone_amplitudes` to measure.

    Examples
    --------
    >>> t = np.arange(1000) / 1000.0
    >>> f, a = amplitude_spectrum(3.0 * np.cos(2 * np.pi * 50 * t), 1000.0)
    >>> round(float(a[50]), 6)
    3.0
    """
    # scipy.signal costs most of a second to import: only here, off the diagnose path
    from scipy.signal import get_window

    x = _as_signal(signal, min_len=2)
    fs = _check_rate(sample_rate_hz)
    n = x.size
    if window is None:
        window = "boxcar"
    try:
        w = get_window(window, n, fftbins=True)
    except (ValueError, TypeError) as exc:
        raise InvalidArgumentError(f"unknown window {window!r}: {exc}") from None
    spec = np.fft.rfft(x * w)
    amp = np.abs(spec) * (2.0 / float(np.sum(w)))
    amp[0] *= 0.5
    if n % 2 == 0:
        amp[-1] *= 0.5
    return np.fft.rfftfreq(n, 1.0 / fs), amp


def _dirichlet_sum(theta: np.ndarray, n: int) -> np.ndarray:
    """``sum_{k=0}^{n-1} exp(1j * theta * k)`` for an array of angles (rad/sample)."""
    th = theta - 2.0 * np.pi * np.round(theta / (2.0 * np.pi))
    small = np.abs(th) < 1e-12
    safe = np.where(small, 1.0, th)
    out = np.exp(0.5j * safe * (n - 1)) * (np.sin(0.5 * n * safe) / np.sin(0.5 * safe))
    return np.where(small, complex(n), out)


def _hann_dtft(theta: np.ndarray, n: int) -> np.ndarray:
    """``sum_k w[k] exp(1j theta k)`` for the periodic Hann window of length ``n``."""
    step = 2.0 * np.pi / n
    # the three Dirichlet kernels in one call (elementwise: the same values as three calls;
    # the calls' fixed cost is most of it at the few hundred angles of a tone fit)
    d = _dirichlet_sum(np.stack((theta, theta + step, theta - step)), n)
    out: np.ndarray = 0.5 * d[0] - 0.25 * d[1] - 0.25 * d[2]
    return out


def _dft_block(n: int) -> tuple[int, int]:
    """Block length and number of blocks :func:`_dft_at` cuts ``n`` samples into."""
    block = int(min(n, max(64, 2 ** round(math.log2(math.sqrt(n))))))
    return block, -(-n // block)


def _dft_at(rows: np.ndarray, omega: np.ndarray, n: int | None = None) -> np.ndarray:
    """``sum_n rows[:, n] exp(-1j omega_k n)`` for each row and angle, as block matrix products.

    ``n`` is the number of samples of each row when ``rows`` is already zero-padded to
    the blocks of :func:`_dft_block` (no copy then); default ``rows.shape[1]``.
    """
    n_rows, width = rows.shape
    n = width if n is None else n
    block, n_blocks = _dft_block(n)
    if width == n_blocks * block and rows.flags.c_contiguous:
        padded = rows.reshape(n_rows * n_blocks, block)
    else:
        padded = np.zeros((n_rows, n_blocks * block))
        padded[:, :n] = rows[:, :n]
        padded = padded.reshape(n_rows * n_blocks, block)
    phase = np.outer(np.arange(block, dtype=np.float64), omega)
    if padded.size * omega.size >= _BLAS_PRODUCT:
        # a long record (e.g. a 51.2 kHz IAS): BLAS, cos and sin in one pass over the data
        both = padded @ np.concatenate((np.cos(phase), np.sin(phase)), axis=1)
        re, im = both[:, : omega.size], both[:, omega.size :]
    else:
        # BLAS a few rows at a time, each product below the size from which OpenBLAS
        # threads a matrix product (m n k < 2^18): a threaded BLAS waking up on a loaded
        # machine costs more than this whole product, one thread 3x less than einsum's loops
        trig = np.concatenate((np.cos(phase), np.sin(phase)), axis=1)  # (block, 2 K)
        both = np.empty((padded.shape[0], trig.shape[1]))
        step = max(1, _ONE_THREAD_PRODUCT // trig.size)
        for r in range(0, padded.shape[0], step):
            np.matmul(padded[r : r + step], trig, out=both[r : r + step])
        re, im = both[:, : omega.size], both[:, omega.size :]
    partial = (re - 1j * im).reshape(n_rows, n_blocks, omega.size)
    outer = np.exp(-1j * np.outer(np.arange(n_blocks, dtype=np.float64) * block, omega))
    result: np.ndarray = np.einsum("rbk,bk->rk", partial, outer)
    return result


def _condition(gs: np.ndarray) -> float:
    """The 2-norm condition number of the scaled normal matrix, or a bound far below
    :data:`_MAX_CONDITION` when Gershgorin's circles give one.

    ``gs`` is symmetric (its diagonal 1 to rounding): each eigenvalue lies within ``r_i`` of a
    diagonal entry ``d_i``, ``r_i`` the sum of row ``i``'s off-diagonal magnitudes, so the condition
    number is at most ``max(d_i + r_i) / min(d_i - r_i)``; where that bound is at most 3 no singular
    value decomposition is needed to tell that the tones are resolved (well-separated tones on a
    record of many cycles, the extraction's case: 1.0002 for its 20 components over 40 s).
    """
    diag = np.diag(gs)
    radius = np.abs(gs).sum(axis=1) - np.abs(diag)
    low, high = float(np.min(diag - radius)), float(np.max(diag + radius))
    if low > 0.0 and high <= 3.0 * low:
        return high / low
    return float(np.linalg.cond(gs))


def _fit_tones(x: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Complex amplitudes ``a - 1j b`` of the jointly fitted tones at ``omega`` (rad/sample)."""
    n = x.size
    k = omega.size
    idx = np.arange(n, dtype=np.float64)
    # the periodic Hann window is even about n / 2 (w[k] = w[n - k]): half the cosines
    half = n // 2 + 1
    w = np.empty(n)
    np.cos((2.0 * np.pi / n) * idx[:half], out=w[:half])
    w[:half] *= -0.5
    w[:half] += 0.5
    w[half:] = w[n - half : 0 : -1]
    u = (idx - 0.5 * (n - 1)) / n
    # w x and w u written straight into the zero-padded rows of the block DFT (no stacking copy)
    block, n_blocks = _dft_block(n)
    rows = np.zeros((2, n_blocks * block))
    wx = np.multiply(w, x, out=rows[0, :n])
    wu = np.multiply(w, u, out=rows[1, :n])
    dft = _dft_at(rows, omega, n)  # sum y e^{-i w n}: Re -> cos, -Im -> sin
    x_hat, u_hat = dft[0], dft[1]
    # sum w e^{+i w n} (Re -> cos, Im -> sin) at the tones, their differences and their sums, in
    # one call
    kernels = _hann_dtft(np.concatenate((omega, (omega[:, None] - omega[None, :]).ravel(),
                                         (omega[:, None] + omega[None, :]).ravel())), n)
    c_dc = kernels[:k]
    diff = kernels[k : k + k * k].reshape(k, k)
    summ = kernels[k + k * k :].reshape(k, k)

    p = 2 * k + 2
    g = np.empty((p, p))
    rhs = np.empty(p)
    g[0, 0] = float(np.sum(w))
    g[0, 1] = g[1, 0] = float(np.sum(wu))
    g[1, 1] = float(np.sum(wu * u))
    cos_s, sin_s = slice(2, 2 + k), slice(2 + k, p)
    g[0, cos_s] = g[cos_s, 0] = c_dc.real
    g[0, sin_s] = g[sin_s, 0] = c_dc.imag
    g[1, cos_s] = g[cos_s, 1] = u_hat.real
    g[1, sin_s] = g[sin_s, 1] = -u_hat.imag
    g[cos_s, cos_s] = 0.5 * (diff.real + summ.real)
    g[sin_s, sin_s] = 0.5 * (diff.real - summ.real)
    # sum w cos(a n) sin(b n) = 1/2 sum w [sin((a+b) n) - sin((a-b) n)]
    cs = 0.5 * (summ.imag - diff.imag)
    g[cos_s, sin_s] = cs
    g[sin_s, cos_s] = cs.T
    rhs[0] = float(np.sum(wx))
    rhs[1] = float(np.sum(wx * u))
    rhs[cos_s] = x_hat.real
    rhs[sin_s] = -x_hat.imag

    scale = 1.0 / np.sqrt(np.abs(np.diag(g)))
    gs = g * scale[:, None] * scale[None, :]
    cond = _condition(gs)
    if not np.isfinite(cond) or cond > _MAX_CONDITION:
        raise RecordTooShortError(
            f"a record of {n} samples cannot separate the requested tones (normal-matrix "
            f"condition {cond:.3g}); lengthen the record or drop tones closer than "
            f"about one cycle per record"
        )
    coef = np.linalg.solve(gs, rhs * scale) * scale
    result: np.ndarray = coef[cos_s] - 1j * coef[sin_s]
    return result


def tone_amplitudes(
    signal: np.ndarray, sample_rate_hz: float, frequencies_hz: np.ndarray | list[float]
) -> np.ndarray:
    """Amplitudes of pure tones at given frequencies, exact on or off an FFT bin.

    Parameters
    ----------
    signal : array_like, shape (L,)
        Uniformly sampled signal (any unit, e.g. deg/s). Its mean and a linear
        drift are fitted and ignored.
    sample_rate_hz : float
        Sample rate, Hz.
    frequencies_hz : array_like, shape (K,)
        Tone frequencies, Hz, each in ``(0, sample_rate_hz / 2)``. Repeated
        frequencies are fitted once.

    Returns
    -------
    ndarray, shape (K,)
        Amplitude of each tone in the signal's unit (``A`` for
        ``A cos(2 pi f t + p)``).

    Raises
    ------
    InvalidTraceError
        Signal not 1-D, too short (< 4 samples) or not finite.
    InvalidArgumentError
        A frequency outside ``(0, fs/2)``, or a bad sample rate.
    RecordTooShortError
        The requested tones are too close to be separated in this record.

    Notes
    -----
    Hann-weighted joint least squares over all requested frequencies plus
    a DC and a linear-trend term; see the module docstring for the method
    and the minimum record length versus component spacing. A pure tone (or
    any sum of the requested tones) is recovered to rounding error; the
    reading is bin-independent.

    Examples
    --------
    >>> fs = 1000.0
    >>> t = np.arange(2000) / fs
    >>> x = 5.0 + 2.0 * np.cos(2 * np.pi * 12.34 * t + 0.3) + 0.5 * np.sin(2 * np.pi * 80.1 * t)
    >>> np.round(tone_amplitudes(x, fs, [12.34, 80.1]), 9).tolist()
    [2.0, 0.5]
    """
    x = _as_signal(signal)
    fs = _check_rate(sample_rate_hz)
    try:
        freqs = np.asarray(frequencies_hz, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"frequencies_hz must be numbers, got {frequencies_hz!r}"
        ) from None
    if freqs.ndim == 0:
        freqs = freqs[None]
    if freqs.ndim != 1:
        raise InvalidArgumentError(f"frequencies_hz must be 1-D, got shape {freqs.shape}")
    if freqs.size == 0:
        return np.zeros(0)
    bad = ~np.isfinite(freqs) | (freqs <= 0) | (freqs >= 0.5 * fs)
    if np.any(bad):
        raise InvalidArgumentError(
            f"tone frequencies must lie in (0, {0.5 * fs:g}) Hz (the Nyquist limit of "
            f"{fs:g} Hz sampling), got {freqs[bad].tolist()}"
        )
    unique, inverse = np.unique(freqs, return_inverse=True)
    phasors = _fit_tones(x.astype(np.float64, copy=False), 2.0 * np.pi * unique / fs)
    amplitudes: np.ndarray = np.abs(phasors)[inverse]
    return amplitudes


def tone_phasors(
    signal: np.ndarray, sample_rate_hz: float, frequencies_hz: np.ndarray | list[float]
) -> np.ndarray:
    """Complex amplitudes of pure tones at given frequencies, read as :func:`tone_amplitudes` reads them.

    Parameters
    ----------
    signal : array_like, shape (L,)
        Uniformly sampled signal (any unit); its mean and a linear drift are fitted and ignored.
    sample_rate_hz : float
        Sample rate, Hz.
    frequencies_hz : array_like, shape (K,)
        Distinct tone frequencies, Hz, each in ``(0, sample_rate_hz / 2)``.

    Returns
    -------
    ndarray of complex, shape (K,)
        ``z_k`` with the signal's tone ``k`` equal to ``Re(z_k exp(2j pi f_k t))``, ``t`` in s from
        the first sample: ``|z_k|`` is the amplitude, ``arg z_k`` the cosine phase at ``t = 0``.

    Examples
    --------
    >>> fs = 1000.0
    >>> t = np.arange(2000) / fs
    >>> z = tone_phasors(2.0 * np.cos(2 * np.pi * 12.34 * t + 0.3), fs, [12.34])
    >>> round(float(abs(z[0])), 9), round(float(np.angle(z[0])), 9)
    (2.0, 0.3)
    """
    x = _as_signal(signal)
    fs = _check_rate(sample_rate_hz)
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=np.float64))
    if freqs.ndim != 1 or freqs.size == 0 or not all_distinct(freqs):
        raise InvalidArgumentError(f"frequencies_hz must be distinct numbers, got {frequencies_hz!r}")
    bad = ~np.isfinite(freqs) | (freqs <= 0) | (freqs >= 0.5 * fs)
    if np.any(bad):
        raise InvalidArgumentError(
            f"tone frequencies must lie in (0, {0.5 * fs:g}) Hz (the Nyquist limit of "
            f"{fs:g} Hz sampling), got {freqs[bad].tolist()}"
        )
    result: np.ndarray = _fit_tones(x.astype(np.float64, copy=False), 2.0 * np.pi * freqs / fs)
    return result
