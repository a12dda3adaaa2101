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

**The index's own noise.** Under noise alone each reading's squared amplitude is
exponentially distributed about the noise's mean square sigma^2, so the excess
``sum_s A_s^2 - (N_s / N_c) sum_c A_c^2`` has mean 0 and standard deviation
``sigma^2 sqrt(N_s + N_s^2 / N_c)``. :data:`SIDEBAND_INDEX_NOISE_FEATURE` is the index that one
such standard deviation gives, ``sigma (N_s + N_s^2 / N_c)^(1/4) / A(1fd)``: the record's own
noise floor of the index, which the baseline's records need not share (a day whose broadband
response is many times theirs reads a large index from noise alone).

**The first sideband's phasor.** A crack that opens and closes with the driven shaft's
rotation (half of every turn) modulates its stiffness at f_driven, and the twist it carries
is dominated by the firing order 0.5x: its strongest line is the sideband 0.5x + 1fd. The
machine's own once-per-revolution modulations (the coupling's stiffness, up to 2 %) put a
healthy line there too, of the same frequency: the index, an amplitude, grows only as fast as
the crack's line outgrows the healthy one, and where that one is weak the noise decides its
day-to-day spread. The phase tells them apart. Referred to the phases of its carriers,

    W = (Z(0.5x + 1fd) / Z(0.5x)) * conj(Z(1fd)) / |Z(1fd)|,

is fixed by the machine (the sideband's phase is the sum of the 0.5x twist's and the driven
shaft's angle, the 1fd line's phase is the shaft's angle plus a fixed lag), independent of
where the record starts, and its size is the modulation depth relative to the 0.5x carrier,
which does not move with the combustion strength. A crack adds its own vector to the healthy
W, whatever the two phases; noise adds a random one whose size the control frequencies give
(:data:`SIDEBAND_NOISE_FEATURE`, their RMS relative to the carrier). The features are
:data:`SIDEBAND_PHASOR_FEATURES` (real, imaginary) and the noise; they are left out when the
1fd line does not stand :data:`PARENT_SNR` times above the noise (its phase would be noise)
or the sideband lies above ``max_hz``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from diagnostics.components import GEAR_RATIO, component_frequencies
from diagnostics.errors import InvalidArgumentError
from diagnostics.spectrum import tone_phasors

__all__ = [
    "CRACK_SIDEBAND",
    "SIDEBAND_FEATURE",
    "SIDEBAND_INDEX_NOISE_FEATURE",
    "SIDEBAND_NOISE_FEATURE",
    "SIDEBAND_PHASOR_FEATURES",
    "sideband_features",
    "sideband_frequencies",
    "sideband_index",
]

#: Name of the sideband index among the features.
SIDEBAND_FEATURE = "sideband_index"
#: Name of the index's own noise floor among the features: the index one standard deviation of the
#: noise-only excess gives (dimensionless, relative to the parent line 1fd).
SIDEBAND_INDEX_NOISE_FEATURE = "sideband_index_noise"
#: Odd multiples m of f/2 and harmonics n of f_driven whose sidebands are summed.
HALF_ORDERS = (1, 3, 5)
DRIVEN_ORDERS = (1,)
#: Offsets (in f_driven) of the noise-control frequencies about the same half orders.
CONTROL_OFFSETS = (0.5, 1.5)
#: The parent line must stand this many times above the control RMS for the index to be read.
PARENT_SNR = 3.0
#: The rotation-governed crack's strongest sideband (the 0.5x twist modulated once per driven turn).
CRACK_SIDEBAND = "0.5x+1fd"
#: Names of the first sideband's phasor W among the features: real and imaginary part (dimensionless,
#: relative to the 0.5x carrier, phase referred to 0.5x and 1fd).
SIDEBAND_PHASOR_FEATURES = (f"{CRACK_SIDEBAND}_re", f"{CRACK_SIDEBAND}_im")
#: Name of the noise beside W: the control frequencies' RMS relative to the 0.5x carrier (dimensionless),
#: the RMS size of the random vector noise adds to W.
SIDEBAND_NOISE_FEATURE = f"{CRACK_SIDEBAND}_noise"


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
    return sideband_features(ias_deg_s, sample_rate_hz, crank_hz, gear_ratio=gear_ratio,
                             max_hz=max_hz)[SIDEBAND_FEATURE]


def sideband_features(ias_deg_s: ArrayLike, sample_rate_hz: float, crank_hz: float, *,
                      gear_ratio: float = GEAR_RATIO, max_hz: float | None = None) -> dict[str, float]:
    """The sideband index and the first sideband's phasor W with its noise, from one joint reading.

    Parameters are those of :func:`sideband_index`.

    Returns
    -------
    dict of str to float
        :data:`SIDEBAND_FEATURE` always (0 when there is nothing to be modulated); beside a
        measured index its noise floor :data:`SIDEBAND_INDEX_NOISE_FEATURE`; the parts of W
        (:data:`SIDEBAND_PHASOR_FEATURES`) and :data:`SIDEBAND_NOISE_FEATURE` (all dimensionless)
        only where the 1fd line stands :data:`PARENT_SNR` times above the noise, the 0.5x carrier
        is read and the sideband lies below the limit.

    Examples
    --------
    A 0.5x carrier of 100 deg/s, a 1fd line of 10 deg/s and a sideband of 0.1 deg/s at
    0.5x + 1fd lagging the sum of their phases by 90 degrees: W = 0.001 at -90 degrees.

    >>> fs, f, g = 2000.0, 20.0, 22 / 47
    >>> t = np.arange(int(10 * fs)) / fs
    >>> x = (100 * np.cos(2 * np.pi * 0.5 * f * t + 0.3) + 10 * np.cos(2 * np.pi * g * f * t + 1.1)
    ...      + 0.1 * np.cos(2 * np.pi * (0.5 + g) * f * t + 1.4 - np.pi / 2))
    >>> out = sideband_features(x, fs, f, gear_ratio=g)
    >>> [round(out[k], 6) for k in SIDEBAND_PHASOR_FEATURES]
    [0.0, -0.001]
    """
    x = np.asarray(ias_deg_s, dtype=float)
    fs = float(sample_rate_hz)
    limit = 0.45 * fs if max_hz is None else min(float(max_hz), 0.45 * fs)
    comps = {k: v for k, v in component_frequencies(crank_hz, gear_ratio=gear_ratio).items() if v < limit}
    sides = sideband_frequencies(crank_hz, gear_ratio=gear_ratio, max_hz=limit)
    controls = sideband_frequencies(crank_hz, gear_ratio=gear_ratio, max_hz=limit, offsets=CONTROL_OFFSETS)
    if not sides or not controls or "1fd" not in comps:
        return {SIDEBAND_FEATURE: 0.0}
    freqs = np.array(list(comps.values()) + list(sides.values()) + list(controls.values()))
    unique, inverse = np.unique(freqs, return_inverse=True)
    phasors = tone_phasors(x, fs, unique)[inverse]
    amps = np.abs(phasors)
    names = list(comps)
    parent_z = complex(phasors[names.index("1fd")])
    parent = abs(parent_z)
    side = amps[len(comps):len(comps) + len(sides)]
    ctrl = amps[len(comps) + len(sides):]
    noise_ms = float(np.mean(ctrl**2))
    level = float(np.abs(x).mean()) if x.size else 0.0
    if parent <= 1e-9 * level or parent**2 <= PARENT_SNR**2 * noise_ms:
        return {SIDEBAND_FEATURE: 0.0}  # no propeller line above the noise: the modulation cannot be measured
    excess = float(np.sum(side**2) - len(side) * noise_ms)
    excess_sd = noise_ms * math.sqrt(len(side) + len(side) ** 2 / len(ctrl))
    out = {SIDEBAND_FEATURE: math.sqrt(max(excess, 0.0)) / parent,
           SIDEBAND_INDEX_NOISE_FEATURE: math.sqrt(excess_sd) / parent}
    carrier = complex(phasors[names.index("0.5x")]) if "0.5x" in comps else 0j
    if CRACK_SIDEBAND in sides and abs(carrier) > 1e-9 * level:
        z = complex(phasors[len(comps) + list(sides).index(CRACK_SIDEBAND)])
        w = z / carrier * parent_z.conjugate() / parent
        re_name, im_name = SIDEBAND_PHASOR_FEATURES
        out.update({re_name: w.real, im_name: w.imag, SIDEBAND_NOISE_FEATURE: math.sqrt(noise_ms) / abs(carrier)})
    return out
