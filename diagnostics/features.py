"""The feature vector of one recording: crank speed, order components, ripple index.

Feature names used by baselines and rules are the component labels
(``"0.5x"`` … ``"5x"`` for crankshaft orders, ``"1fd"`` … ``"10fd"`` for
driven-shaft harmonics; amplitudes in °/s) and :data:`RIPPLE_FEATURE`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from diagnostics.components import COMPONENT_LABELS, DEG, DEG_PER_S, GEAR_RATIO
from diagnostics.cylinders import CYCLE_PHASOR_FEATURES, ORDER_PHASOR_FEATURES, cycle_phasor, order_phasor
from diagnostics.errors import CycleReferenceError, FeatureError
from diagnostics.ripple import ripple_index
from diagnostics.sidebands import SIDEBAND_FEATURE, sideband_features
from plaindata import PlainData

__all__ = [
    "COMPONENT_LABELS",
    "RIPPLE_FEATURE",
    "SIDEBAND_FEATURE",
    "Features",
    "feature_unit",
    "features_from_extraction",
    "features_from_ias",
    "ripple_index",
]

#: Name of the ripple index among the features.
RIPPLE_FEATURE = "ripple_index"


def feature_unit(name: str) -> str:
    """Unit of a feature's value: ``deg/s`` for an IAS component and the parts of a 0.5x
    phasor, ``deg`` for an angle (a name ending ``_deg``, such as the fit check's turn), ``1`` for
    an index (and for a rule's relative phasor change).

    >>> feature_unit("0.5x"), feature_unit("0.5x_1.5x_re"), feature_unit("sideband_index")
    ('deg/s', 'deg/s', '1')
    >>> feature_unit("0.5x_1.5x_turn_deg")
    'deg'
    """
    if name in COMPONENT_LABELS or name in CYCLE_PHASOR_FEATURES + ORDER_PHASOR_FEATURES:
        return DEG_PER_S
    return DEG if name.endswith("_deg") else "1"

_LABEL = re.compile(r"^\d+(\.\d+)?(x|fd)$")


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise FeatureError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FeatureError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise FeatureError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Features(PlainData):
    """Features of one recording.

    Parameters
    ----------
    crank_hz : float
        Mean crankshaft rotating frequency f, Hz (> 0).
    components : dict of str to float
        Amplitudes (°/s, ≥ 0) keyed by component label (``"0.5x"``, ``"5fd"``, …).
        A label absent from the dict was not measured.
    ripple_index : float
        Ripple index (dimensionless), see :func:`diagnostics.ripple.ripple_index`.
    indices : dict of str to float
        Further dimensionless features by name, such as
        :data:`~diagnostics.sidebands.SIDEBAND_FEATURE` (see
        :func:`diagnostics.sidebands.sideband_index`).
    duration_s : float, optional
        Length of the IAS record the features were read from, s (None when
        unknown). Amplitudes read from a shorter record carry more noise, so
        the diagnosis compares it with the records behind the baseline.
    caveats : tuple of str, optional
        Plain sentences on what limits a verdict on this record (a run-up, run-down or
        unsteady speed: :attr:`diagnostics.orders.SpeedStatistics.caveats`); the diagnosis
        carries them on its verdict line.

    Raises
    ------
    FeatureError
        A non-positive speed, a malformed label, a negative or non-finite amplitude.
    """

    PLAIN_WHAT = "features"
    PLAIN_ERROR = FeatureError
    PLAIN_REQUIRED = ("crank_hz", "components", "ripple_index")

    crank_hz: float
    components: dict[str, float] = field(default_factory=dict)
    ripple_index: float = 0.0
    indices: dict[str, float] = field(default_factory=dict)
    duration_s: float | None = None
    caveats: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        crank = _finite("crank_hz", self.crank_hz)
        if crank <= 0.0:
            raise FeatureError(f"crank_hz must be positive, got {self.crank_hz!r}")
        if not isinstance(self.components, Mapping):
            raise FeatureError("components must be a mapping of label to amplitude")
        comps: dict[str, float] = {}
        for label, amp in self.components.items():
            if not isinstance(label, str) or not _LABEL.match(label):
                raise FeatureError(
                    f"component label {label!r} is not of the form '0.5x', '3x' or '5fd'")
            a = _finite(f"component {label}", amp)
            if a < 0.0:
                raise FeatureError(f"component {label} is an amplitude and must be ≥ 0, got {a}")
            comps[label] = a
        object.__setattr__(self, "crank_hz", crank)
        object.__setattr__(self, "components", comps)
        object.__setattr__(self, "ripple_index", _finite("ripple_index", self.ripple_index))
        if not isinstance(self.indices, Mapping):
            raise FeatureError("indices must be a mapping of name to value")
        indices = {}
        for name, value in self.indices.items():
            if not isinstance(name, str) or not name or _LABEL.match(name) or name == RIPPLE_FEATURE:
                raise FeatureError(f"index name {name!r} is empty or clashes with a component or the ripple index")
            indices[name] = _finite(f"index {name}", value)
        object.__setattr__(self, "indices", indices)
        if self.duration_s is not None:
            duration = _finite("duration_s", self.duration_s)
            if duration <= 0.0:
                raise FeatureError(f"duration_s must be positive, got {self.duration_s!r}")
            object.__setattr__(self, "duration_s", duration)
        if isinstance(self.caveats, str) or not all(isinstance(c, str) for c in self.caveats):
            raise FeatureError("caveats must be a sequence of sentences (str)")
        object.__setattr__(self, "caveats", tuple(self.caveats))

    def values(self) -> dict[str, float]:
        """All features by name: the components, :data:`RIPPLE_FEATURE` and the indices."""
        return {**self.components, RIPPLE_FEATURE: self.ripple_index, **self.indices}

    def value(self, name: str) -> float:
        """The feature ``name``; :class:`FeatureError` if it was not measured."""
        values = self.values()
        try:
            return values[name]
        except KeyError:
            raise FeatureError(f"feature {name!r} is not in this recording's features "
                               f"(has {sorted(values)})") from None


def features_from_ias(
    crank_hz: float,
    components: Mapping[str, float],
    ias_deg_s: ArrayLike,
    sample_rate_hz: float,
    *,
    gear_ratio: float = GEAR_RATIO,
    ripple_max_hz: float | None = None,
    sideband_max_hz: float | None = None,
) -> Features:
    """Features from a crank speed, the extracted components and the uniform IAS.

    Parameters
    ----------
    crank_hz : float
        Crankshaft frequency f, Hz.
    components : mapping of str to float
        Component amplitudes, °/s, by label.
    ias_deg_s : array_like
        Uniformly sampled IAS, °/s (for the ripple index).
    sample_rate_hz : float
        Sample rate of ``ias_deg_s``, Hz.
    gear_ratio : float, optional
        f_driven / f, default 22/47.
    ripple_max_hz : float, optional
        Upper edge of the ripple index's residual band, Hz (default 0.9 of
        the IAS's Nyquist frequency).
    sideband_max_hz : float, optional
        Highest crack sideband used by the sideband index, Hz (e.g. the
        sensor's harmonic limit; default 0.45 of the sample rate).

    Returns
    -------
    Features
        With ``duration_s`` the span of ``ias_deg_s``; its indices the sideband index and, where
        it can be read, the first crack sideband's phasor and noise
        (:func:`diagnostics.sidebands.sideband_features`). The ripple index is 0
        when the IAS has no waveform to measure it at
        (:func:`diagnostics.ripple.ripple_index` raises there).
    """
    try:
        ripple = ripple_index(ias_deg_s, sample_rate_hz, crank_hz, gear_ratio=gear_ratio,
                              max_hz=ripple_max_hz)
    except FeatureError:
        # No fluctuation waveform to measure at (a steadily turning shaft, or extrema
        # everywhere): nothing rises above the floor near peaks and troughs.
        ripple = 0.0
    sidebands = sideband_features(ias_deg_s, sample_rate_hz, crank_hz, gear_ratio=gear_ratio,
                                  max_hz=sideband_max_hz)
    n = np.asarray(ias_deg_s).size
    return Features(crank_hz=crank_hz, components=dict(components), ripple_index=ripple,
                    indices=sidebands, duration_s=n / float(sample_rate_hz) if n else None)


class _ExtractionLike(Protocol):
    @property
    def crank_hz(self) -> float: ...
    @property
    def components(self) -> Mapping[str, float]: ...
    @property
    def ias_deg_s(self) -> ArrayLike: ...
    @property
    def ias_sample_rate_hz(self) -> float: ...


def features_from_extraction(
    extraction: _ExtractionLike,
    *,
    gear_ratio: float = GEAR_RATIO,
    ripple_max_hz: float | None = None,
    cycle_reference_s: float | None = None,
) -> Features:
    """Features from an extraction result.

    Parameters
    ----------
    extraction : object
        Anything with ``crank_hz`` (Hz), ``components`` (°/s by label),
        ``ias_deg_s`` and ``ias_sample_rate_hz`` (Hz), such as the result of
        ``diagnostics.extract.extract``.
    gear_ratio : float, optional
        f_driven / f, default 22/47.
    ripple_max_hz : float, optional
        Upper edge of the ripple band, Hz. Default: 0.9 of the IAS's Nyquist
        frequency. The extraction's anti-aliasing filter passes the IAS up
        to the sensor's harmonic limit N/4 and stops it from 0.36 cycles per
        pulse, so the band the index really sees ends there (for the 60-hole
        driven encoder: 7.0 crank orders at full gain, falling to zero at
        10.1); the falling gain is the same in a baseline and a recording.
    cycle_reference_s : float, optional
        An instant (s, on the trace's time axis) at which cylinder 1 is at top dead
        centre, e.g. from a TDC or cam sensor. Adds the 0.5x phasor referenced to it,
        :data:`~diagnostics.cylinders.CYCLE_PHASOR_FEATURES` (°/s), from which the
        diagnosis names a misfiring cylinder (:mod:`diagnostics.cylinders`). Needs the
        angle-domain IAS and an instant within the record (:class:`FeatureError`).

    Returns
    -------
    Features
        When the extraction carries its angle-domain IAS (``angle_domain``, see
        :mod:`diagnostics.orders`), the ripple and sideband indices are read
        from it, so that a drifting speed does not smear them (at steady speed
        the two grids coincide); otherwise from the uniform-time IAS. The
        angle-domain path also adds the 0.5x phasor referenced to the record's own
        1.5 order, :data:`~diagnostics.cylinders.ORDER_PHASOR_FEATURES` (°/s), from
        which a misfire is found and its cylinder named without any reference.
    """
    speed = getattr(extraction, "speed", None)
    caveats: tuple[str, ...] = tuple(getattr(speed, "caveats", ()))
    quality = getattr(extraction, "quality", None)
    limit = getattr(quality, "harmonic_limit_hz", None)
    track = getattr(extraction, "angle_domain", None)
    ratio = getattr(extraction, "crank_ratio", None)
    if track is not None and ratio:
        # read in the angle domain, as the components are: cutoffs and windows are in
        # orders and revolutions, so "Hz" there is cycles per revolution of the sensor shaft
        shaft_hz = extraction.crank_hz / ratio
        x = track.fluctuation_deg_s + float(np.mean(track.slow_deg_s))
        angle = features_from_ias(
            ratio, extraction.components, x, float(track.samples_per_rev), gear_ratio=gear_ratio,
            ripple_max_hz=None if ripple_max_hz is None else ripple_max_hz / shaft_hz,
            sideband_max_hz=None if limit is None else getattr(quality, "harmonic_limit", None))
        span = float(track.time_s[-1] - track.time_s[0]) + 1.0 / (track.samples_per_rev * shaft_hz)
        indices = dict(angle.indices)
        indices.update(_order_phasor_features(track, ratio, gear_ratio))
        if cycle_reference_s is not None:
            indices.update(_cycle_phasor_features(track, ratio, gear_ratio, cycle_reference_s))
        return Features(crank_hz=extraction.crank_hz, components=angle.components,
                        ripple_index=angle.ripple_index, indices=indices, duration_s=span, caveats=caveats)
    if cycle_reference_s is not None:
        raise FeatureError("a cycle reference needs the extraction's angle-domain IAS")
    plain_features = features_from_ias(
        extraction.crank_hz, extraction.components, extraction.ias_deg_s,
        extraction.ias_sample_rate_hz, gear_ratio=gear_ratio, ripple_max_hz=ripple_max_hz,
        sideband_max_hz=limit)
    return replace(plain_features, caveats=caveats) if caveats else plain_features


def _order_phasor_features(track: Any, crank_ratio: float, gear_ratio: float) -> dict[str, float]:
    """The 0.5x phasor referenced to the record's own 1.5 order, as two indices (none when the
    1.5 order lies above the sensor's Nyquist limit or either order is absent)."""
    n = int(track.samples_per_rev)
    if 3.0 * crank_ratio / 2.0 >= 0.5 * n:
        return {}
    w = order_phasor(track.fluctuation_deg_s, n, crank_ratio, gear_ratio=gear_ratio)
    if w == 0:
        return {}
    re_name, im_name = ORDER_PHASOR_FEATURES
    return {re_name: w.real, im_name: w.imag}


def _cycle_phasor_features(track: Any, crank_ratio: float, gear_ratio: float,
                           reference_s: float) -> dict[str, float]:
    """The 0.5x phasor referenced to a cylinder-1 TDC at ``reference_s``, as two indices."""
    t_ref = _finite("cycle_reference_s", reference_s)
    edges_t = np.asarray(track.pulse_time_s, dtype=np.float64)
    if not edges_t[0] <= t_ref <= edges_t[-1]:
        raise CycleReferenceError(f"the cycle reference {t_ref:.6g} s lies outside the record's pulses "
                           f"({edges_t[0]:.6g}–{edges_t[-1]:.6g} s)")
    n = int(track.samples_per_rev)
    ref_rev = float(np.interp(t_ref, edges_t, np.arange(edges_t.size, dtype=np.float64) / n))
    z = cycle_phasor(track.fluctuation_deg_s, n, crank_ratio, track.angle_rev, ref_rev, gear_ratio=gear_ratio)
    re_name, im_name = CYCLE_PHASOR_FEATURES
    return {re_name: z.real, im_name: z.imag}
