"""Sensor presets: how a pulse train is turned into edge instants.

Two sensors are fitted on the reference rig (DESIGN.md, "The drivetrain"):

``driven-encoder``
    A 3D-printed 60-hole encoder with a photoelectric sensor on the driven
    shaft. Square pulses, high level about 5 V, fixed threshold 3.5 V.
    The crankshaft turns ``47/22`` times faster than the driven shaft.
``flywheel-pickup``
    A magnetic (variable-reluctance) pickup facing the 86-tooth flywheel on
    the crankshaft. Its amplitude grows with speed and it may carry a DC
    offset, so the threshold is adaptive (mid-level of the local envelope).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal, get_args

from diagnostics.errors import SensorConfigError
from plaindata import PlainData

__all__ = ["SENSOR_NAMES", "SENSOR_PRESETS", "SensorConfig", "SensorName", "sensor_config"]

#: The sensor presets of the reference rig, by name: the one vocabulary of sensors that the
#: service's requests, the command line and the simulated baselines name.
SensorName = Literal["driven-encoder", "flywheel-pickup"]
SENSOR_NAMES: tuple[SensorName, ...] = get_args(SensorName)


@dataclass(frozen=True)
class SensorConfig(PlainData):
    """How to find the pulses of one sensor and what they mean.

    Parameters
    ----------
    name : str
        Preset name or a user label.
    pulses_per_rev : int
        Holes or teeth per revolution of the shaft carrying the sensor, N.
    threshold_v : float or None
        Fixed trigger level in volts; ``None`` makes it adaptive (the mid-level
        of the local min/max envelope, which follows DC offset and amplitude).
    hysteresis_v : float or None
        Full width of the hysteresis band in volts around a fixed threshold
        (the state goes high above ``threshold + h/2`` and low below
        ``threshold - h/2``). ``None`` uses ``hysteresis_fraction`` of the
        local peak-to-peak amplitude, which is what the adaptive level uses.
    crank_ratio : float
        Crankshaft frequency over the sensor shaft's frequency:
        ``crank_hz = shaft_hz * crank_ratio`` (47/22 for the driven shaft,
        1.0 for the flywheel).
    hysteresis_fraction : float
        Hysteresis band as a fraction of the local peak-to-peak amplitude,
        used when ``hysteresis_v`` is ``None``; in (0, 1).
    adaptive_window_s : float
        Length of the blocks over which the adaptive envelope is measured, s.
        It must span at least two pulse periods at the lowest speed.
    min_amplitude_fraction : float
        Blocks whose peak-to-peak amplitude is below this fraction of the
        median block amplitude are treated as carrying no signal (adaptive
        level only); keeps noise from being read as pulses when the sensor
        is silent.
    glitch_fraction : float
        A pulse (or a gap between pulses) shorter than this fraction of the
        local median pulse width (gap) is a glitch and is rejected.
    missing_ratio : float
        A period longer than this multiple of the local median period means
        missing pulses; the number missing is the rounded ratio minus one.
    extra_ratio : float
        A period shorter than this fraction of the local median period means
        an extra pulse; it is merged with the neighbour that restores one
        nominal period.
    max_repair_pulses : int
        Gaps of up to this many consecutive missing pulses are repaired
        quietly; longer ones are still interpolated but flagged ``long-gap``.
    shaft : str
        Which shaft carries the sensor (``"driven"`` or ``"crank"``); informative.
    """

    PLAIN_WHAT = "sensor"
    PLAIN_ERROR = SensorConfigError

    name: str
    pulses_per_rev: int
    threshold_v: float | None
    hysteresis_v: float | None
    crank_ratio: float
    hysteresis_fraction: float = 0.2
    adaptive_window_s: float = 0.01
    min_amplitude_fraction: float = 0.1
    glitch_fraction: float = 0.3
    missing_ratio: float = 1.5
    extra_ratio: float = 0.6
    max_repair_pulses: int = 3
    shaft: str = "driven"

    def __post_init__(self) -> None:
        problems: list[str] = []
        n = self.pulses_per_rev
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            problems.append(f"pulses_per_rev must be an integer >= 2, got {n!r}")
        for field, value in (
            ("threshold_v", self.threshold_v),
            ("hysteresis_v", self.hysteresis_v),
        ):
            if value is not None and not _finite(value):
                problems.append(f"{field} must be a finite number or None, got {value!r}")
        if self.hysteresis_v is not None and _finite(self.hysteresis_v) and self.hysteresis_v < 0:
            problems.append(f"hysteresis_v must be >= 0, got {self.hysteresis_v!r}")
        if not _finite(self.crank_ratio) or self.crank_ratio <= 0:
            problems.append(f"crank_ratio must be > 0, got {self.crank_ratio!r}")
        if not _finite(self.hysteresis_fraction) or not 0 < self.hysteresis_fraction < 1:
            problems.append(
                f"hysteresis_fraction must lie in (0, 1), got {self.hysteresis_fraction!r}"
            )
        if not _finite(self.adaptive_window_s) or self.adaptive_window_s <= 0:
            problems.append(f"adaptive_window_s must be > 0, got {self.adaptive_window_s!r}")
        if not _finite(self.min_amplitude_fraction) or not 0 <= self.min_amplitude_fraction < 1:
            problems.append(
                f"min_amplitude_fraction must lie in [0, 1), got {self.min_amplitude_fraction!r}"
            )
        if not _finite(self.glitch_fraction) or not 0 <= self.glitch_fraction < 1:
            problems.append(f"glitch_fraction must lie in [0, 1), got {self.glitch_fraction!r}")
        if not _finite(self.missing_ratio) or self.missing_ratio <= 1:
            problems.append(f"missing_ratio must be > 1, got {self.missing_ratio!r}")
        if not _finite(self.extra_ratio) or not 0 < self.extra_ratio < 1:
            problems.append(f"extra_ratio must lie in (0, 1), got {self.extra_ratio!r}")
        if not isinstance(self.max_repair_pulses, int) or self.max_repair_pulses < 0:
            problems.append(
                f"max_repair_pulses must be an integer >= 0, got {self.max_repair_pulses!r}"
            )
        if problems:
            raise SensorConfigError(f"sensor {self.name!r}: " + "; ".join(problems))

    @property
    def adaptive(self) -> bool:
        """True when the trigger level follows the signal's envelope."""
        return self.threshold_v is None

    @property
    def harmonic_limit(self) -> float:
        """Highest usable harmonic of the sensor shaft, N/4 (DESIGN.md)."""
        return self.pulses_per_rev / 4.0


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


#: The two sensors of the reference rig.
SENSOR_PRESETS: dict[str, SensorConfig] = {
    "driven-encoder": SensorConfig(
        name="driven-encoder",
        pulses_per_rev=60,
        threshold_v=3.5,
        hysteresis_v=0.4,
        crank_ratio=47.0 / 22.0,
        shaft="driven",
    ),
    "flywheel-pickup": SensorConfig(
        name="flywheel-pickup",
        pulses_per_rev=86,
        threshold_v=None,
        hysteresis_v=None,
        crank_ratio=1.0,
        hysteresis_fraction=0.2,
        shaft="crank",
    ),
}


def sensor_config(name: str, **overrides: Any) -> SensorConfig:
    """Return the preset ``name`` with some of its values replaced.

    Parameters
    ----------
    name : str
        ``"driven-encoder"`` or ``"flywheel-pickup"``.
    **overrides
        Any :class:`SensorConfig` field, e.g. ``pulses_per_rev=30`` or
        ``threshold_v=None`` (adaptive). Overrides whose value is ``None``
        are applied too (``None`` is meaningful for ``threshold_v``).

    Returns
    -------
    SensorConfig

    Raises
    ------
    SensorConfigError
        For an unknown preset, an unknown field or an invalid value.

    Examples
    --------
    >>> sensor_config("driven-encoder", pulses_per_rev=30).pulses_per_rev
    30
    """
    try:
        base = SENSOR_PRESETS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(SENSOR_PRESETS))
        raise SensorConfigError(f"unknown sensor {name!r}; known sensors: {known}") from None
    fields = {f.name for f in dataclasses.fields(SensorConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise SensorConfigError(
            f"unknown sensor parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(fields))}"
        )
    return dataclasses.replace(base, **overrides)
