"""Synthetic IAS waveforms with known content, defined in the crankshaft-angle domain.

The smooth waveform is a sum of tones at crank orders and driven-shaft
harmonics (f_driven = f * 22/47) like the driven-shaft IAS of the paper's
Fig. 9(b). A "cracked" waveform adds short high-frequency bursts centred on
the true extrema of the smooth waveform, found from the closed-form
derivative (independently of the code under test).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

GEAR = 22.0 / 47.0

#: (order in crank revolutions, amplitude °/s, phase rad)
SMOOTH = (
    (0.5, 110.0, 0.3),
    (1.0, 20.0, 1.1),
    (1.5, 18.0, 2.0),
    (2 * GEAR, 4.0, 0.2),
    (3 * GEAR, 2.0, 1.3),
    (5 * GEAR, 1.85, 2.2),
)
#: RMS of the smooth waveform, °/s (distinct frequencies: sqrt(sum a²/2)).
SMOOTH_RMS = float(np.sqrt(sum(a * a / 2 for _, a, _ in SMOOTH)))


def smooth(u: NDArray[np.floating]) -> NDArray[np.float64]:
    """Smooth IAS fluctuation at crank angle ``u`` (revolutions), °/s."""
    out = np.zeros(np.shape(u))
    for k, a, ph in SMOOTH:
        out += a * np.cos(2 * np.pi * k * u + ph)
    return out


def dsmooth(u: float) -> float:
    """d smooth / du, °/s per revolution."""
    return float(sum(-a * 2 * np.pi * k * np.sin(2 * np.pi * k * u + ph) for k, a, ph in SMOOTH))


@functools.lru_cache(maxsize=8)
def _extrema_upto(revs: int) -> NDArray[np.float64]:
    grid = np.linspace(0.0, revs, revs * 400 + 1)
    d = np.zeros_like(grid)
    for k, a, ph in SMOOTH:
        d -= a * 2 * np.pi * k * np.sin(2 * np.pi * k * grid + ph)
    idx = np.nonzero(np.sign(d[1:]) != np.sign(d[:-1]))[0]
    return np.array([brentq(dsmooth, grid[i], grid[i + 1]) for i in idx])


def extrema(revs: float) -> NDArray[np.float64]:
    """All extrema of :func:`smooth` in (0, revs), revolutions (roots of the derivative)."""
    e = _extrema_upto(int(np.ceil(revs)))
    return e[e < revs]


def ias(
    crank_hz: float,
    sample_rate_hz: float,
    duration_s: float,
    *,
    scale: float = 1.0,
    burst_deg_s: float = 0.0,
    burst_half_rev: float = 0.04,
    burst_order: float = 30.0,
    noise_deg_s: float = 0.0,
    tone: tuple[float, float] | None = None,
    seed: int = 0,
) -> NDArray[np.float64]:
    """Driven-shaft IAS, °/s: mean speed + ``scale`` × (smooth + bursts) + noise.

    Each burst is ``burst_deg_s * cos²(π v / (2 b)) * sin(2π order v)`` for
    ``|v| < b`` (v = angle from the extremum, b = ``burst_half_rev``). ``tone``
    adds a steady (order, amplitude) tone. Noise is white, σ = ``noise_deg_s``,
    not scaled.
    """
    n = round(duration_s * sample_rate_hz)
    u = crank_hz * np.arange(n) / sample_rate_hz
    x = smooth(u)
    if burst_deg_s:
        for e in extrema(u[-1]):
            lo, hi = np.searchsorted(u, [e - burst_half_rev, e + burst_half_rev])
            v = u[lo:hi] - e
            x[lo:hi] += (burst_deg_s * np.cos(np.pi * v / (2 * burst_half_rev)) ** 2
                         * np.sin(2 * np.pi * burst_order * v))
    if tone is not None:
        x += tone[1] * np.cos(2 * np.pi * tone[0] * u + 0.7)
    x = 360.0 * crank_hz * GEAR + scale * x
    if noise_deg_s:
        x += noise_deg_s * np.random.default_rng(seed).standard_normal(n)
    return x
