"""Sideband index: the modulation of the driven-shaft lines by a breathing crack.

A breathing crack opens and closes with the sign of the twist across it, and
that twist follows the engine's firing period (the 0.5x order dominates it).
The crack therefore modulates the driven shaft's stiffness at odd multiples
of f/2, and the propeller-load response at n f_driven acquires sidebands at

    |m f/2 +/- n f_driven|,   m = 1, 3, 5 (odd half orders), n = 1, 2.

A healthy drivetrain has almost none at odd m: its parametric excitations
(the cylinders' inertia at 2x, the mesh at 22x) sit at even multiples of f/2.
The index is the RMS of those sidebands, less what measurement noise alone
puts there, relative to the parent line 1fd::

    S = sqrt(max(sum_s A_s^2 - (N_s / N_c) sum_c A_c^2, 0)) / A(1fd)

where ``s`` runs over the N_s sidebands and ``c`` over N_c control
frequencies ``|m f/2 +/- (n + 1/2) fd|`` at which no mechanism of the
drivetrain puts a line: their mean square estimates the noise each sideband
reading carries. Without the subtraction a recording without propeller lines
(noise over noise) would read a large index.

Being a ratio of amplitudes of the same signal it does not change with the
overall vibration amplitude nor with the propeller load's strength, and
being defined on orders it does not depend on speed except through the
dynamics. It lies at non-integer orders of the driven shaft, so the hole
spacing errors of an encoder (which land exactly on n f_driven) do not enter
it. All amplitudes are read jointly with :func:`diagnostics.spectrum.tone_amplitudes`
together with the 20 diagnostic components, so that the strong lines do not
leak into the weak sidebands. Sidebands closer than 2 % of f to a component,
below f/4, or above ``max_hz`` are left out.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from diagnostics.components import GEAR_RATIO, component_frequencies
from diagnostics.errors import InvalidArgumentError
from diagnostics.spectrum import tone_amplitudes

__all__ = ["SIDEBAND_FEATURE", "sideband_frequencies", "sideband_index"]

#: Name of the sideband index among the features.
SIDEBAND_FEATURE = "sideband_index"
#: Odd multiples m of f/2 and harmonics n of f_driven whose sidebands are summed.
HALF_ORDERS = (1, 3, 5)
DRIVEN_ORDERS = (1,)
#: Offsets (in f_driven) of the noise-control frequencies about the same half orders.
CONTROL_OFFSETS = (0.5, 1.5)
#: The parent line must stand this many times above the control RMS for the index to be read.
PARENT_SNR = 3.0


def sideband_frequencies(crank_hz: float, *, gear_ratio: float = GEAR_RATIO,
                         max_hz: float | None = None,
                         offsets: tuple[float, ...] = DRIVEN_ORDERS) -> dict[str, float]:
    """Frequencies (Hz) of the crack sidebands, by label such as ``"1.5x-1fd"``.

    Parameters
    ----------
    crank_hz : float
        Crankshaft frequency f, Hz.
    gear_ratio : float
        f_driven / f.
    max_hz : float, optional
        Highest frequency kept, Hz (e.g. the sensor's harmonic limit).
    offsets : tuple of float
        Multiples n of f_driven about each half order (default the sidebands;
        :data:`CONTROL_OFFSETS` gives the noise-control frequencies).

    Examples
    --------
    >>> fr = sideband_frequencies(20.0)
    >>> round(fr["0.5x+1fd"], 4)
    19.3617
    """
    if not (math.isfinite(crank_hz) and crank_hz > 0):
        raise InvalidArgumentError(f"crank_hz must be positive, got {crank_hz!r}")
    fd = crank_hz * gear_ratio
    components = list(component_frequencies(crank_hz, gear_ratio=gear_ratio).values())
    out: dict[str, float] = {}
    for m in HALF_ORDERS:
        for n in offsets:
            for sign, name in ((1.0, "+"), (-1.0, "-")):
                fr = abs(0.5 * m * crank_hz + sign * n * fd)
                if fr < 0.25 * crank_hz or (max_hz is not None and fr >= max_hz):
                    continue
                if min(abs(fr - c) for c in components) < 0.02 * crank_hz:
                    continue
                if any(abs(fr - v) < 1e-9 * crank_hz for v in out.values()):
                    continue
                out[f"{0.5 * m:g}x{name}{n:g}fd"] = fr
    return out


def sideband_index(ias_deg_s: ArrayLike, sample_rate_hz: float, crank_hz: float, *,
                   gear_ratio: float = GEAR_RATIO, max_hz: float | None = None) -> float:
    """The crack sideband index S of a uniformly sampled IAS (dimensionless).

    Parameters
    ----------
    ias_deg_s : array_like
        Uniform IAS (absolute or fluctuation), deg/s.
    sample_rate_hz : float
        Its sample rate, Hz.
    crank_hz : float
        Crankshaft frequency f, Hz.
    gear_ratio : float
        f_driven / f.
    max_hz : float, optional
        Highest sideband used, Hz; default 0.45 of the sample rate.

    Returns
    -------
    float
        S >= 0; 0 when the parent line 1fd does not stand :data:`PARENT_SNR`
        times above the noise (nothing to be modulated).
    """
    x = np.asarray(ias_deg_s, dtype=float)
    fs = float(sample_rate_hz)
    limit = 0.45 * fs if max_hz is None else min(float(max_hz), 0.45 * fs)
    comps = {k: v for k, v in component_frequencies(crank_hz, gear_ratio=gear_ratio).items() if v < limit}
    sides = sideband_frequencies(crank_hz, gear_ratio=gear_ratio, max_hz=limit)
    controls = sideband_frequencies(crank_hz, gear_ratio=gear_ratio, max_hz=limit, offsets=CONTROL_OFFSETS)
    if not sides or not controls or "1fd" not in comps:
        return 0.0
    freqs = list(comps.values()) + list(sides.values()) + list(controls.values())
    amps = tone_amplitudes(x, fs, freqs)
    parent = float(amps[list(comps).index("1fd")])
    side = amps[len(comps):len(comps) + len(sides)]
    ctrl = amps[len(comps) + len(sides):]
    level = float(np.abs(x).mean()) if x.size else 0.0
    if parent <= 1e-9 * level or parent**2 <= PARENT_SNR**2 * float(np.mean(ctrl**2)):
        return 0.0  # no propeller line above the noise: the modulation cannot be measured
    excess = float(np.sum(side**2) - len(side) * np.mean(ctrl**2))
    return math.sqrt(max(excess, 0.0)) / parent
