"""Is the shaft turning at all? Plausibility of a cleaned pulse train.

A trigger finds "pulses" in anything that crosses its level: mains hum on a
stopped pickup, the noise of a photoelectric sensor whose beam is half
covered, a stopped pickup's small hum with noise. Such a train is refused
with :class:`~diagnostics.errors.NotTurningError` (code ``not-turning``)
instead of being read as a speed. The rules (documented in
``docs/extraction.md``) are:

``scatter``
    The median relative change from one period to the next,
    ``median |T_{k+1} / T_k - 1|`` over pairs of found (not repaired)
    periods. A turning shaft changes speed smoothly: the largest value met on
    the rig (a 3D-printed encoder with 0.25 deg RMS hole errors) is about
    0.07, the speed fluctuation itself adds well under 0.01. Crossings of
    noise scatter like a random process (about 0.3). Refused above
    :data:`MAX_SCATTER`.
``invented``
    Pulses re-inserted for missing ones plus pulses rejected as glitches or
    extras, as a fraction of the pulses. A tooth train is regular; when more
    than :data:`MAX_INVENTED` of it had to be invented or thrown away, the
    trigger followed noise (about 0.35 on noise, 0.7 on an intermittent hum).
``mains``
    A pulse rate within :data:`MAINS_TOLERANCE` of a harmonic of 50 or 60 Hz
    up to :data:`MAINS_MAX_HZ`: the sensor follows mains hum (0.3 V of 50 Hz
    hum on a stopped pickup reads 0.58 Hz on an 86-tooth wheel). The rates
    excluded are at most 251 pulses/s: on the rig's sensors a crank speed
    below 270 rpm (60-hole encoder) or 175 rpm (86 teeth), well below the
    engine's idle (750 rpm).
"""

from __future__ import annotations

import math

import numpy as np

from diagnostics._order_stats import median
from diagnostics.errors import NotTurningError

__all__ = [
    "MAINS_HZ",
    "MAINS_MAX_HZ",
    "MAINS_TOLERANCE",
    "MAX_INVENTED",
    "MAX_SCATTER",
    "check_turning",
    "period_scatter",
]

#: Largest median relative period-to-period change of a turning shaft.
MAX_SCATTER = 0.15
#: Largest fraction of pulses that may be repaired, or rejected as glitches/extras.
MAX_INVENTED = 0.25
#: Mains frequencies, Hz.
MAINS_HZ: tuple[float, ...] = (50.0, 60.0)
#: Highest harmonic of the mains frequencies a pulse rate is compared with, Hz.
MAINS_MAX_HZ = 250.0
#: Relative tolerance of the mains match (grids hold their frequency within 0.5 %).
MAINS_TOLERANCE = 0.005


def period_scatter(times_s: np.ndarray, repaired: np.ndarray) -> float:
    """Median relative change between consecutive found periods.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s, increasing.
    repaired : ndarray of bool, shape (K + 1,)
        True for re-inserted edges (their periods are left out).

    Returns
    -------
    float
        ``median |T_{k+1} / T_k - 1|`` (``nan`` with fewer than 3 usable periods).
    """
    periods = np.diff(times_s)
    ok = ~(repaired[1:] | repaired[:-1]) & (periods > 0)
    pair = ok[1:] & ok[:-1]
    if np.count_nonzero(pair) < 2:
        return math.nan
    a, b = periods[:-1][pair], periods[1:][pair]
    return median(np.abs(b / a - 1.0))


def check_turning(
    times_s: np.ndarray,
    repaired: np.ndarray,
    *,
    pulses_found: int,
    pulses_rejected: int,
    pulses_per_rev: int,
    mains_hz: tuple[float, ...] = MAINS_HZ,
) -> None:
    """Refuse a pulse train that is not that of a turning shaft.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Clean edge instants, s (repaired edges included).
    repaired : ndarray of bool, shape (K + 1,)
        True for re-inserted edges.
    pulses_found : int
        Edges the trigger found before cleaning.
    pulses_rejected : int
        Edges removed as glitches or extra pulses.
    pulses_per_rev : int
        N, to state the speed the pulses would mean.
    mains_hz : tuple of float
        Mains frequencies to compare the pulse rate with (empty: no mains rule).

    Raises
    ------
    NotTurningError
        With a message saying the shaft does not appear to turn and which
        rule (scatter, invented pulses, mains) refused it; never a speed.

    Examples
    --------
    >>> t = np.arange(200) / 50.0          # a steady 50 Hz "pulse" train: mains hum
    >>> check_turning(t, np.zeros(200, bool), pulses_found=200, pulses_rejected=0,
    ...               pulses_per_rev=86)
    Traceback (most recent call last):
    ...
    diagnostics.errors.NotTurningError: the shaft does not appear to turn: the pulses come at 50 Hz, ...
    """
    k = times_s.size - 1
    if k < 2:
        return
    scatter = period_scatter(times_s, repaired)
    if scatter > MAX_SCATTER:
        raise NotTurningError(
            f"the shaft does not appear to turn: consecutive pulse periods differ by "
            f"{100 * scatter:.0f} % (median), far beyond any physical speed change "
            f"(<= {100 * MAX_SCATTER:.0f} %); the sensor sees noise, not teeth or holes"
        )
    n_rep = int(np.count_nonzero(repaired))
    invented = (n_rep + pulses_rejected) / max(1, pulses_found)
    if invented > MAX_INVENTED:
        raise NotTurningError(
            f"the shaft does not appear to turn: {100 * invented:.0f} % of the pulses had to "
            f"be invented (missing) or thrown away (glitches, extras) to make a regular train "
            f"(at most {100 * MAX_INVENTED:.0f} %); the sensor sees no reliable pulses"
        )
    span = float(times_s[-1] - times_s[0])
    if span <= 0:
        return
    rate = k / span
    for mains in mains_hz:
        h = round(rate / mains)
        if 1 <= h and h * mains <= MAINS_MAX_HZ and abs(rate / (h * mains) - 1.0) <= MAINS_TOLERANCE:
            raise NotTurningError(
                f"the shaft does not appear to turn: the pulses come at {rate:.4g} Hz, "
                f"the mains frequency ({mains:g} Hz x {h}); the sensor sees mains hum, not "
                f"teeth or holes"
            )
