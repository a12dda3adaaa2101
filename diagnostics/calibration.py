"""Per-hole (per-tooth) geometric-error calibration of an encoder.

A 3D-printed encoder's holes are not equally spaced. The spacing error
repeats every revolution, so in the elapsed-time IAS it appears exactly at
the integer harmonics of the encoder's shaft - on the driven shaft the very
n*f_driven components a crack raises. A calibration measures the angle from
each hole to the next on a reference recording and applies it to later
recordings of the same encoder.

Estimation: each interval's period is divided by the mean period of the
revolution centred on it (the sum of N consecutive periods is one
revolution whatever the geometry), and the ratios are averaged per hole
over all revolutions. What is synchronous with the encoder shaft survives
the average - geometry *and* any true vibration at exact multiples of the
shaft speed; what is not synchronous (crankshaft orders on the driven
shaft, noise) averages out. See ``docs/extraction.md`` for what this can and
cannot separate.

Application: the recording's own per-hole pattern is aligned with the
calibration by circular cross-correlation (no once-per-revolution mark is
needed), and the calibrated spacing replaces 2 pi / N in the elapsed-time
speed.

Blocked holes: a hole that never gives a pulse (dirt, a filled hole) has its
edge re-inserted by the pulse repair in every revolution. Such holes are found
(an edge repaired in at least :data:`BLOCKED_FRACTION` of the revolutions) or
declared (``blocked_holes``); the two intervals either side of a blocked edge
cannot be told apart, so each gets half of their sum, which is measured
exactly (the edges around it are real). Two adjacent blocked holes are refused,
naming them.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from diagnostics._local_fits import lagrange_cubic
from diagnostics.errors import CalibrationError
from diagnostics.pulses import PulseTrain, detect_pulses
from diagnostics.readers import Trace
from diagnostics.sensors import SensorConfig
from plaindata import PlainData

__all__ = [
    "HoleCalibration",
    "align_calibration",
    "blocked_hole_pattern",
    "calibration_from_pulses",
    "estimate_hole_calibration",
    "hole_pattern",
    "place_repaired_edges",
]

_FORMAT = "iasmon-hole-calibration/1"
#: A hole whose edge is repaired in at least this fraction of the revolutions is blocked.
BLOCKED_FRACTION = 0.9


@dataclass(frozen=True)
class HoleCalibration(PlainData):
    """Measured angular spacing of the holes (teeth) of one encoder.

    Parameters
    ----------
    pulses_per_rev : int
        N, holes per revolution.
    spacing_rad : tuple of float, length N
        Angle from hole ``j`` to hole ``j + 1`` in passing order, rad; sums to 2 pi.
        Hole 0 is the first hole of the (first) reference recording.
    std_error_rad : tuple of float, length N
        Standard error of each spacing from the scatter over revolutions, rad.
    revolutions : int
        Revolutions averaged.
    sensor : str or None
        The sensor it was measured with.
    note : str
        Free text (source recording, date, conditions).
    blocked_holes : tuple of int
        Holes that gave no pulse (found or declared); the spacings either side
        of each hold half of their measured sum.
    """

    PLAIN_WHAT = "hole calibration"
    PLAIN_ERROR = CalibrationError
    PLAIN_HEADER = MappingProxyType({"format": _FORMAT})
    PLAIN_HEADER_READ = "require"

    pulses_per_rev: int
    spacing_rad: tuple[float, ...]
    std_error_rad: tuple[float, ...]
    revolutions: int
    sensor: str | None = None
    note: str = ""
    blocked_holes: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        n = self.pulses_per_rev
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise CalibrationError(f"pulses_per_rev must be an integer >= 2, got {n!r}")
        sp = np.asarray(self.spacing_rad, dtype=np.float64)
        if sp.shape != (n,):
            raise CalibrationError(f"spacing_rad must hold {n} values, got {sp.size}")
        if not np.all(np.isfinite(sp)) or np.any(sp <= 0):
            raise CalibrationError("spacing_rad must be finite and positive")
        if abs(sp.sum() - 2 * math.pi) > 1e-6:
            raise CalibrationError(f"spacing_rad must sum to 2 pi, sums to {sp.sum():.9g}")
        if len(self.std_error_rad) != n:
            raise CalibrationError(f"std_error_rad must hold {n} values")
        object.__setattr__(self, "spacing_rad", tuple(float(v) for v in sp))
        object.__setattr__(self, "std_error_rad", tuple(float(v) for v in self.std_error_rad))
        blocked = tuple(sorted({int(h) for h in self.blocked_holes}))
        if any(not 0 <= h < n for h in blocked):
            raise CalibrationError(f"blocked_holes must lie in 0 ... {n - 1}, got {blocked}")
        object.__setattr__(self, "blocked_holes", blocked)

    @property
    def spacing_fraction(self) -> np.ndarray:
        """Spacing relative to the nominal 2 pi / N (1.0 = perfect)."""
        spacing: np.ndarray = np.asarray(self.spacing_rad) * (self.pulses_per_rev / (2 * math.pi))
        return spacing

    @classmethod
    def upgrade_plain(cls, data: Mapping[str, Any]) -> Mapping[str, Any]:
        """An older file's form brought up to date: it lacks ``std_error_rad`` (zeros, one per hole)
        and ``revolutions`` (0)."""
        n = data.get("pulses_per_rev")
        if ("std_error_rad" not in data and isinstance(n, int | float) and not isinstance(n, bool)
                and float(n).is_integer() and 0 < n <= 1_000_000):
            data = {**data, "std_error_rad": [0.0] * int(n)}
        return data if "revolutions" in data else {**data, "revolutions": 0}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> HoleCalibration:
        """Read a JSON file written by :meth:`save`."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise CalibrationError(f"no such calibration file: {path}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise CalibrationError(f"cannot read calibration {path}: {exc}") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{path}: not JSON ({exc})") from None
        return cls.from_dict(data)


def hole_pattern(pulses: PulseTrain, pulses_per_rev: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-hole relative spacing measured on one pulse train.

    Parameters
    ----------
    pulses : PulseTrain
        Clean edges; edge 0 is hole 0.
    pulses_per_rev : int
        N.

    Returns
    -------
    mean : ndarray, shape (N,)
        Mean spacing of each hole relative to nominal (mean 1).
    std_error : ndarray, shape (N,)
        Its standard error (relative units).
    revolutions : int
        Revolutions that contributed.

    Raises
    ------
    CalibrationError
        Fewer than two revolutions; two adjacent blocked holes.
    """
    mean, err, revs, _ = blocked_hole_pattern(pulses, pulses_per_rev)
    return mean, err, revs


# Over 80 lines with its docstring: one vectorised estimate (period ratios per revolution, their Hann-weighted
# per-hole means and errors, the blocked pairs) over shared index arrays, about 75 lines.
def blocked_hole_pattern(
    pulses: PulseTrain, pulses_per_rev: int, blocked_holes: Sequence[int] = ()
) -> tuple[np.ndarray, np.ndarray, int, tuple[int, ...]]:
    """As :func:`hole_pattern`, and the blocked holes (found, plus ``blocked_holes``).

    Returns
    -------
    mean, std_error, revolutions
        As :func:`hole_pattern`.
    blocked : tuple of int
        Holes whose edge never (or almost never) came; numbered from edge 0.
    """
    n = pulses_per_rev
    periods = pulses.periods_s
    k = periods.size
    if k < 2 * n:
        raise CalibrationError(
            f"{k} pulse intervals are fewer than two revolutions of {n}; a hole pattern needs more"
        )
    repaired = pulses.repaired
    any_repaired = bool(repaired.any())  # none: the masks below select everything
    edge_hole = np.resize(np.arange(n), repaired.size)  # arange(size) % n, without the division
    seen = np.bincount(edge_hole, minlength=n)
    fixed = (np.bincount(edge_hole, weights=repaired.astype(np.float64), minlength=n) if any_repaired
             else np.zeros(n))
    found = set(np.flatnonzero(fixed >= BLOCKED_FRACTION * seen).tolist())
    blocked = tuple(sorted(found | {int(h) % n for h in blocked_holes}))
    adjacent = [h for h in blocked if (h + 1) % n in blocked]
    if adjacent:
        pairs = ", ".join(f"{h} and {(h + 1) % n}" for h in adjacent)
        raise CalibrationError(
            f"adjacent holes {pairs} give no pulses; the spacing across two blocked holes "
            f"cannot be split"
        )
    half = n // 2
    if not blocked and not any_repaired:
        done = _pattern_compiled(periods, n, k)
        if done is not None:
            return done
    csum = np.concatenate([[0.0], np.cumsum(periods)])
    idx = np.arange(half + 1, k - (n - half))
    # any n consecutive periods make one revolution; a window ending on a repaired edge
    # would carry that edge's error, so it is moved on by one period
    lo = idx - half
    if any_repaired:
        lo = np.where(repaired[lo] | repaired[lo + n], lo - 1, lo)
        lo = np.where(repaired[lo] | repaired[lo + n], lo + 2, lo)
    rev_time = csum[lo + n] - csum[lo]
    ratio = periods[idx] * n / rev_time
    is_blocked = np.zeros(n, dtype=bool)
    is_blocked[list(blocked)] = True
    if blocked:
        # across a blocked edge (hole b starts interval b): intervals b-1 and b together
        after = is_blocked[(idx + 1) % n]  # interval ends at a blocked edge
        nxt = np.minimum(idx + 1, k - 1)
        ratio = np.where(after, 0.5 * (periods[idx] + periods[nxt]) * n / rev_time, ratio)
        at = is_blocked[idx % n]  # interval starts at a blocked edge: same pair, same value
        prv = np.maximum(idx - 1, 0)
        ratio = np.where(at, 0.5 * (periods[prv] + periods[idx]) * n / rev_time, ratio)
        end = np.minimum(idx + 2, repaired.size - 1)
        ok = np.where(after, ~(repaired[idx] | repaired[end]),
                      np.where(at, ~(repaired[prv] | repaired[idx + 1]),
                               ~(repaired[idx] | repaired[idx + 1])))
        ok &= (idx >= 1) & (idx + 2 < repaired.size)
        idx, ratio = idx[ok], ratio[ok]
    elif any_repaired:
        ok = ~(repaired[idx] | repaired[idx + 1])
        idx, ratio = idx[ok], ratio[ok]
    hole = idx % n
    weight = _hann_weights(idx, k)
    count = np.bincount(hole, minlength=n)
    if np.any(count < 1):
        never = ", ".join(str(h) for h in np.flatnonzero(count < 1))
        raise CalibrationError(
            f"holes {never} were never measured (their edges were repaired in every revolution "
            f"around them); declare the blocked hole(s) (blocked_holes) or use a longer record"
        )
    wsum = np.bincount(hole, weights=weight, minlength=n)
    mean = np.bincount(hole, weights=weight * ratio, minlength=n) / wsum
    resid = ratio - mean[hole]
    var = np.bincount(hole, weights=weight * resid**2, minlength=n) / wsum
    # effective number of revolutions of a weighted mean: (sum w)^2 / sum w^2
    n_eff = wsum**2 / np.bincount(hole, weights=weight**2, minlength=n)
    std_err = np.sqrt(var / np.maximum(n_eff - 1, 1))
    for b in blocked:  # both halves of the measured pair: one value
        pair = [(b - 1) % n, b]
        mean[pair] = mean[pair].mean()
        std_err[pair] = std_err[pair].max()
    scale = mean.mean()
    return mean / scale, std_err / scale, int(count.min()), blocked


def _hann_weights(idx: np.ndarray, k: int) -> np.ndarray:
    """The weight of each period ``idx`` of the ``k`` in the per-hole averages: a Hann window over the
    record. A speed fluctuation that is not synchronous with the shaft (e.g. a crankshaft order at
    1.068 orders of the driven shaft) leaks into the per-hole average as the window's side lobes
    (~1/R^3) instead of ~1/R."""
    weight: np.ndarray = np.sin(np.pi * (idx + 0.5) / k) ** 2
    return weight


def _pattern_compiled(periods: np.ndarray, n: int, k: int
                      ) -> tuple[np.ndarray, np.ndarray, int, tuple[int, ...]] | None:
    """:func:`blocked_hole_pattern` with no blocked hole and no repaired edge, by one compiled loop
    (:func:`diagnostics._pattern_kernel.hole_sums`, the same numbers; the Hann weights numpy's);
    None when there is no compiled copy or it does not take ``periods``."""
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    if _aot.compiled("pattern") is None:
        return None
    half = n // 2
    idx = np.arange(half + 1, k - (n - half))
    weight = _hann_weights(idx, k)
    mean, std_err, count = np.empty(n), np.empty(n), np.zeros(n, dtype=np.int64)
    done, status = _aot.call("pattern", "hole_sums", [np.ascontiguousarray(periods, dtype=np.float64), n, weight,
                                                       mean, std_err, count])
    if not done or status != 0:
        return None  # no compiled copy; or a hole never measured, a revolution of no time: numpy says
    scale = mean.mean()
    return mean / scale, std_err / scale, int(count.min()), ()


def place_repaired_edges(
    times_s: np.ndarray, repaired: np.ndarray, spacing_rad: np.ndarray
) -> np.ndarray:
    """Re-place repaired edges at their calibrated angle.

    The pulse repair interpolates a missing edge in pulse number, i.e. as if the
    holes were equally spaced; with a calibration the edge's angle is known
    (a blocked hole's is the midpoint of its two spacings), so its instant is
    re-interpolated in angle: cubic (Lagrange) through the two found edges on
    each side, clipped strictly between its neighbours.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s.
    repaired : ndarray of bool, shape (K + 1,)
        Re-inserted edges.
    spacing_rad : ndarray, shape (K,)
        Calibrated angle of each interval, rad.

    Returns
    -------
    ndarray, shape (K + 1,)
    """
    new = np.flatnonzero(repaired)
    found = np.flatnonzero(~repaired)
    if new.size == 0 or found.size < 4:
        return times_s
    angle = np.concatenate([[0.0], np.cumsum(spacing_rad)])
    seg = np.clip(np.searchsorted(found, new) - 1, 0, found.size - 1)
    start = np.clip(seg - 1, 0, found.size - 4)
    idx = found[start[:, None] + np.arange(4)[None, :]]
    xs, ys, q = angle[idx], times_s[idx], angle[new]
    est = lagrange_cubic(xs, ys, q)
    out = times_s.copy()
    out[new] = est
    if np.any(np.diff(out) <= 0):
        return times_s
    return out


def _circular_match(pattern: np.ndarray, reference: np.ndarray) -> tuple[int, float]:
    """Shift ``s`` maximising ``sum_j p_j r_{(j+s) mod N}`` and its correlation coefficient."""
    p = pattern - pattern.mean()
    r = reference - reference.mean()
    corr = np.fft.irfft(np.conj(np.fft.rfft(p)) * np.fft.rfft(r), n=p.size)
    s = int(np.argmax(corr))
    denom = float(np.linalg.norm(p) * np.linalg.norm(r))
    rho = float(corr[s] / denom) if denom > 0 else math.nan
    return s, rho


def align_calibration(
    calibration: HoleCalibration, pulses: PulseTrain
) -> tuple[np.ndarray, int, float]:
    """Spacing of every interval of a recording, from an aligned calibration.

    Parameters
    ----------
    calibration : HoleCalibration
    pulses : PulseTrain
        Clean edges of the recording.

    Returns
    -------
    spacing_rad : ndarray, shape (K,)
        Calibrated angle of each interval, rad.
    offset : int
        Calibration hole of the recording's first interval.
    match : float
        Correlation coefficient of the recording's hole pattern with the
        calibration (near 1 when the geometric error dominates the pattern).
    """
    n = calibration.pulses_per_rev
    pattern, _, _, _ = blocked_hole_pattern(pulses, n)
    offset, match = _circular_match(pattern, calibration.spacing_fraction)
    k = pulses.periods_s.size
    spacing = np.asarray(calibration.spacing_rad)[(np.arange(k) + offset) % n]
    return spacing, offset, match


def estimate_hole_calibration(
    traces: Trace | Sequence[Trace],
    sensor: SensorConfig,
    *,
    min_revolutions: int = 20,
    note: str = "",
    blocked_holes: Sequence[int] = (),
) -> HoleCalibration:
    """Estimate the per-hole spacing from reference recordings.

    Parameters
    ----------
    traces : Trace or sequence of Trace
        Reference recordings of the same encoder (ideally at steady speed
        with little synchronous vibration, e.g. motored or lightly loaded;
        several speeds help, see ``docs/extraction.md``).
    sensor : SensorConfig
        How to find the pulses (``pulses_per_rev`` is N).
    min_revolutions : int
        Fewest revolutions per hole accepted over all recordings.
    note : str
        Stored with the calibration.
    blocked_holes : sequence of int
        Holes known to give no pulse, numbered from the first interval of the
        first recording (hole 0); blocked holes are also found by themselves.

    Returns
    -------
    HoleCalibration
        Hole 0 is the first hole of the first recording; later recordings
        are aligned to it by correlation before averaging.

    Raises
    ------
    CalibrationError
        Too few revolutions.
    NoPulsesError, InvalidTraceError
        From the pulse detection.
    """
    items = [traces] if isinstance(traces, Trace) else list(traces)
    if not items:
        raise CalibrationError("no reference recording given")
    return calibration_from_pulses([detect_pulses(t, sensor) for t in items], sensor,
                                   min_revolutions=min_revolutions, note=note, blocked_holes=blocked_holes)


def calibration_from_pulses(
    trains: Sequence[PulseTrain],
    sensor: SensorConfig,
    *,
    min_revolutions: int = 20,
    note: str = "",
    blocked_holes: Sequence[int] = (),
) -> HoleCalibration:
    """As :func:`estimate_hole_calibration`, from the pulses already detected in each recording."""
    if not trains:
        raise CalibrationError("no reference recording given")
    n = sensor.pulses_per_rev
    acc = np.zeros(n)
    var = np.zeros(n)
    weight = 0
    reference: np.ndarray | None = None
    blocked: set[int] = set()
    for pulses in trains:
        declared = blocked_holes if reference is None else ()
        mean, err, revs, found = blocked_hole_pattern(pulses, n, declared)
        shift = 0
        if reference is not None:
            shift, _ = _circular_match(reference, mean)
            mean = np.roll(mean, -shift)
            err = np.roll(err, -shift)
        else:
            reference = mean
        blocked.update((h - shift) % n for h in found)
        acc += revs * mean
        var += (revs * err) ** 2
        weight += revs
    if weight < min_revolutions:
        raise CalibrationError(
            f"the reference recording(s) cover {weight} revolutions; need at least "
            f"{min_revolutions}"
        )
    frac = acc / weight
    frac /= frac.mean()
    nominal = 2 * math.pi / n
    spacing = frac * nominal
    spacing *= 2 * math.pi / spacing.sum()
    std = np.sqrt(var) / weight * nominal
    return HoleCalibration(
        pulses_per_rev=n,
        spacing_rad=tuple(spacing.tolist()),
        std_error_rad=tuple(std.tolist()),
        revolutions=int(weight),
        sensor=sensor.name,
        note=note,
        blocked_holes=tuple(sorted(blocked)),
    )
