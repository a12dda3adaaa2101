"""Flags with a reason: a record too short for its stated accuracy, uneven holes left uncalibrated.

``short-record``
    The closest pair of components, 0.5x and 1fd, is ``1/2 - 22/47 = 0.0319``
    crank orders apart. Measured on the order-tracked extraction chain
    (tests/diagnostics/signals.py traces, encoder and pickup, 10-40 Hz, 0.01 V
    noise): absent components read up to 15.8 deg/s at 0.16 cycles of that
    spacing per record, 0.8-1.2 deg/s at 0.32 cycles, up to 0.21 at 0.64 and
    below 0.16 from 1 cycle on (strong ones within 1 %, weak within 5 %). The
    flag keeps a factor 2 for noisier records: :data:`MIN_CRANK_REVOLUTIONS`
    = 2 / 0.0319 = 63 crank revolutions (3.1 s at 20 Hz).
``hole-spacing-errors``
    Uneven holes (teeth) put an error on every pulse interval that is
    synchronous with the sensor's shaft; part of it lands above 0.4 cycles
    per pulse, where no real speed fluctuation below the harmonic limit
    reaches, and so in ``timing_noise_s``. When removing the record's own
    per-hole pattern (:func:`~diagnostics.calibration.hole_pattern`) lowers the
    timing noise by more than :data:`NOISE_RATIO`, the holes are uneven and the
    uncalibrated n·f_driven components carry their error: calibrate the
    encoder (``iasmon calibrate-encoder``) and pass the calibration.
"""

from __future__ import annotations

import math

import numpy as np

from diagnostics.calibration import blocked_hole_pattern
from diagnostics.components import GEAR_RATIO
from diagnostics.errors import CalibrationError
from diagnostics.ias import elapsed_time_ias, timing_noise_s
from diagnostics.pulses import PulseTrain

__all__ = ["MIN_CRANK_REVOLUTIONS", "NOISE_RATIO", "hole_spacing_note", "short_record_note"]

#: Crank revolutions a record needs to read 0.5x and 1fd (0.0319 orders apart) to target.
MIN_CRANK_REVOLUTIONS = 2.0 / (0.5 - GEAR_RATIO)
#: Timing noise over self-calibrated timing noise above which uneven holes are flagged.
NOISE_RATIO = 2.0
#: Revolutions the check looks at (from the start of the record).
_CHECK_REVOLUTIONS = 200


def short_record_note(
    record_s: float, crank_hz: float, gear_ratio: float = GEAR_RATIO
) -> str | None:
    """The ``short-record`` reason, or ``None`` when the record is long enough.

    Parameters
    ----------
    record_s : float
        Span of the pulse train, s.
    crank_hz : float
        Mean crankshaft speed, Hz.
    gear_ratio : float
        f_driven / f.

    Returns
    -------
    str or None

    Examples
    --------
    >>> print(short_record_note(2.0, 20.0)[:59])
    short-record: the record covers 40 crank revolutions (2 s);
    >>> short_record_note(4.0, 20.0) is None
    True
    """
    spacing = abs(0.5 - gear_ratio)
    if spacing <= 0 or not (crank_hz > 0):
        return None
    need = 2.0 / spacing
    revs = record_s * crank_hz
    if revs >= need:
        return None
    return (
        f"short-record: the record covers {revs:.3g} crank revolutions ({record_s:.3g} s); "
        f"0.5x and 1fd ({spacing:.3g} orders apart) need {need:.0f} ({need / crank_hz:.3g} s "
        f"at {crank_hz:.3g} Hz) to be read within target with margin: below a third of that, "
        f"components are off by ~1 deg/s and more"
    )


def hole_spacing_note(
    pulses: PulseTrain, times_s: np.ndarray, noise_s: float, pulses_per_rev: int
) -> str | None:
    """The ``hole-spacing-errors`` reason for an uncalibrated record, or ``None``.

    Parameters
    ----------
    pulses : PulseTrain
        The clean edges (their ``repaired`` mask is used).
    times_s : ndarray, shape (K + 1,)
        Edge instants used for the IAS, s.
    noise_s : float
        ``timing_noise_s`` of the uncalibrated IAS, s.
    pulses_per_rev : int
        N.

    Returns
    -------
    str or None
    """
    n = pulses_per_rev
    if not (noise_s > 0) or times_s.size < 4 * n:
        return None
    # a few hundred revolutions tell uneven holes from noise; more only cost time
    k = min(times_s.size - 1, _CHECK_REVOLUTIONS * n)
    part = PulseTrain(
        times_s=times_s[: k + 1], repaired=pulses.repaired[: k + 1], pulses_found=k + 1,
        glitches_rejected=0, extra_removed=0, pulses_repaired=0, max_gap_pulses=0,
        threshold_v=None, signal_range_v=pulses.signal_range_v,
    )
    try:
        pattern, _, _, _ = blocked_hole_pattern(part, n)
    except CalibrationError:
        return None
    t = times_s[: k + 1]
    nominal = timing_noise_s(t, elapsed_time_ias(t, 2 * math.pi / n))
    spacing = np.resize(pattern, k) * (2 * math.pi / n)  # pattern[arange(k) % n]
    own = timing_noise_s(t, elapsed_time_ias(t, spacing))
    noise_s = nominal
    if not (noise_s > NOISE_RATIO * own):
        return None
    rms_deg = float(np.std(pattern)) * 360.0 / n
    return (
        f"hole-spacing-errors: timing noise {1e6 * noise_s:.3g} us falls to {1e6 * own:.3g} us "
        f"once the record's own hole pattern is removed: the hole-to-hole spacing varies by "
        f"about {rms_deg:.2g} deg RMS, which lands on the n*f_driven components; calibrate the "
        f"encoder (iasmon calibrate-encoder) and pass the calibration"
    )
