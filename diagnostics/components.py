"""The diagnostic spectral components of the drivetrain's IAS.

Main components (MA): the crankshaft orders ``0.5x`` ... ``5x`` at
``k * 0.5 * f`` (a four-stroke two-cylinder engine fires at 1x; misfire of
one cylinder shows at 0.5x). Minor components (MI): the driven-shaft
harmonics ``1fd`` ... ``10fd`` at ``n * f_driven`` with
``f_driven = f * Np / Ng = f * 22 / 47`` (a breathing crack on the driven
shaft raises them).
"""

from __future__ import annotations

import math

import numpy as np

from diagnostics.errors import InvalidArgumentError
from diagnostics.spectrum import tone_amplitudes

__all__ = [
    "COMPONENT_LABELS",
    "CRANK_ORDERS",
    "DEG",
    "DEG_PER_S",
    "DRIVEN_HARMONICS",
    "GEAR_RATIO",
    "component_frequencies",
    "read_components",
]

#: Driven-shaft over crankshaft frequency of the reference gearbox, Np / Ng.
GEAR_RATIO: float = 22.0 / 47.0

#: The one spelling of an IAS amplitude's unit (degrees per second) in every JSON the project writes:
#: components, findings, trends, order maps, the command line's ``units`` maps.
DEG_PER_S = "deg/s"
#: The spelling of an angle's unit, degrees.
DEG = "deg"

#: Crankshaft orders 0.5x, 1x, ..., 5x (multiples of f).
CRANK_ORDERS: tuple[str, ...] = tuple(f"{k / 2:g}x" for k in range(1, 11))

#: Driven-shaft harmonics 1fd ... 10fd (multiples of f_driven).
DRIVEN_HARMONICS: tuple[str, ...] = tuple(f"{n}fd" for n in range(1, 11))

#: Every component label, crankshaft orders first.
COMPONENT_LABELS: tuple[str, ...] = CRANK_ORDERS + DRIVEN_HARMONICS


def component_frequencies(crank_hz: float, *, gear_ratio: float = GEAR_RATIO) -> dict[str, float]:
    """Frequencies of the diagnostic components.

    Parameters
    ----------
    crank_hz : float
        Crankshaft rotating frequency f, Hz.
    gear_ratio : float
        f_driven / f (22/47 for the reference gearbox).

    Returns
    -------
    dict of str to float
        Label -> frequency, Hz, in :data:`COMPONENT_LABELS` order.

    Examples
    --------
    >>> fr = component_frequencies(20.0)
    >>> fr["0.5x"], round(fr["1fd"], 4)
    (10.0, 9.3617)
    """
    f = _positive(crank_hz, "crank_hz")
    g = _positive(gear_ratio, "gear_ratio")
    out = {label: (k + 1) * 0.5 * f for k, label in enumerate(CRANK_ORDERS)}
    out.update({label: (n + 1) * f * g for n, label in enumerate(DRIVEN_HARMONICS)})
    return out


def read_components(
    ias_deg_s: np.ndarray,
    sample_rate_hz: float,
    crank_hz: float,
    *,
    gear_ratio: float = GEAR_RATIO,
) -> dict[str, float]:
    """Amplitudes of the diagnostic components of an IAS series.

    Parameters
    ----------
    ias_deg_s : array_like, shape (L,)
        Uniformly sampled IAS (absolute or fluctuation), deg/s.
    sample_rate_hz : float
        Its sample rate, Hz.
    crank_hz : float
        Crankshaft frequency f, Hz.
    gear_ratio : float
        f_driven / f.

    Returns
    -------
    dict of str to float
        Label -> amplitude, deg/s, read jointly with
        :func:`diagnostics.spectrum.tone_amplitudes` (exact on or off a bin).
        Components at or above the series' Nyquist frequency are ``nan``.
    """
    freqs = component_frequencies(crank_hz, gear_ratio=gear_ratio)
    fs = _positive(sample_rate_hz, "sample_rate_hz")
    labels = [lab for lab, fr in freqs.items() if fr < 0.5 * fs]
    out = dict.fromkeys(freqs, math.nan)
    if labels:
        amps = tone_amplitudes(ias_deg_s, fs, [freqs[lab] for lab in labels])
        out.update({lab: float(a) for lab, a in zip(labels, amps, strict=True)})
    return out


def _positive(value: float, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise InvalidArgumentError(f"{name} must be finite and > 0, got {value!r}")
    return v
