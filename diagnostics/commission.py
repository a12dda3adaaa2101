"""Commissioning: a baseline of one machine from a few of its own healthy recordings.

Three steps, each from the records themselves:

1. **Encoder self-calibration.** The hole-spacing errors and the eccentricity
   of the encoder repeat exactly once per revolution of its shaft; the
   per-hole average of each interval over its revolution
   (:func:`diagnostics.calibration.estimate_hole_calibration`, Hann-weighted,
   over every record) keeps them and averages out what is not locked to that
   shaft. On the driven shaft the engine orders sit at m·Ng/Np orders of the
   shaft (0.5x at 1.068), not at integers, so they average out, and records at
   several speeds move them further apart; on a crankshaft pickup every
   integer engine order *is* a shaft harmonic, so the geometry cannot be told
   from the engine's own vibration and no self-calibration is made
   (:func:`locked_engine_order` says why).
2. **Tolerance-interval bands.** Every record is extracted with that
   calibration and its features go through
   :func:`diagnostics.baseline.baseline_from_features` with a
   :class:`~diagnostics.tolerance.ToleranceSpec`: bands ``mean ± k·s`` with
   the exact two-sided normal factor for the number of records, coverage p
   and confidence γ stated in the baseline.
3. **The crack gate.** A simulated severity model, when given, is re-based
   on this machine (:func:`commissioned_severity`): its crack signatures
   become this machine's healthy level plus the simulated rise of the crack,
   so the rule can say whether a crack would show above *this* machine's
   bands.

:func:`commission_baseline` does the three; the baseline carries the
calibration (``Baseline.encoder_calibration``) for the records judged
against it later.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from diagnostics.baseline import Baseline, Provenance, baseline_from_features
from diagnostics.calibration import HoleCalibration, calibration_from_pulses
from diagnostics.components import GEAR_RATIO
from diagnostics.errors import BaselineError, CalibrationError, InsufficientDataError
from diagnostics.extract import extract_from_pulses
from diagnostics.features import Features, features_from_extraction
from diagnostics.pulses import PulseTrain, detect_pulses
from diagnostics.readers import Trace
from diagnostics.sensors import SensorConfig
from diagnostics.severity import SeverityModel
from diagnostics.tolerance import ToleranceSpec

__all__ = [
    "MIN_BEAT_CYCLES",
    "CommissioningRecord",
    "commission_baseline",
    "commissioned_severity",
    "locked_engine_order",
    "self_calibrate",
]

#: An engine order closer to an integer order of the sensor shaft than this many beat cycles
#: over one record is taken as locked to the shaft: the per-hole average cannot remove it.
MIN_BEAT_CYCLES = 1.0
#: Engine orders of a four-stroke engine come in halves.
_ORDER_STEP = 0.5

ProgressFn = Callable[[float], None]


@dataclass(frozen=True)
class CommissioningRecord:
    """One healthy commissioning recording.

    Parameters
    ----------
    trace : Trace or callable returning a Trace
        The voltage trace, or a loader of it (called once, when its pulses are
        detected, so twenty records need not sit in memory together).
    cycle_reference_s : float, optional
        Instant of a cylinder-1 TDC from the record's start, s (adds the
        referenced 0.5x phasor to the features).
    label : str
        Free name (file, recording id) used in messages.
    """

    trace: Trace | Callable[[], Trace]
    cycle_reference_s: float | None = None
    label: str = ""

    def load(self) -> Trace:
        """The trace."""
        return self.trace if isinstance(self.trace, Trace) else self.trace()


def locked_engine_order(sensor: SensorConfig, revolutions: float) -> float | None:
    """The lowest engine order a per-hole average over ``revolutions`` cannot separate, or None.

    Engine order m (in halves, up to the sensor's harmonic limit) sits at m·crank_ratio
    orders of the sensor shaft; it is locked when it lies within ``MIN_BEAT_CYCLES /
    revolutions`` of an integer order.

    Parameters
    ----------
    sensor : SensorConfig
        The sensor (its ``crank_ratio`` and harmonic limit).
    revolutions : float
        Revolutions of the sensor shaft in one record.

    Examples
    --------
    >>> from diagnostics.sensors import sensor_config
    >>> locked_engine_order(sensor_config("flywheel-pickup"), 200.0)
    1.0
    >>> locked_engine_order(sensor_config("driven-encoder"), 90.0) is None
    True
    """
    if not revolutions > 0.0:
        return 0.5
    tol = MIN_BEAT_CYCLES / revolutions
    top = sensor.harmonic_limit / sensor.crank_ratio
    m = _ORDER_STEP
    while m <= top + 1e-9:
        shaft_order = m * sensor.crank_ratio
        if abs(shaft_order - round(shaft_order)) < tol:
            return m
        m += _ORDER_STEP
    return None


def self_calibrate(trains: Sequence[PulseTrain], sensor: SensorConfig, *,
                   min_revolutions: int = 20, note: str = "") -> tuple[HoleCalibration | None, str]:
    """The encoder's hole spacing from the commissioning records themselves.

    Parameters
    ----------
    trains : sequence of PulseTrain
        The pulses of healthy records of the encoder (several speeds help).
    sensor : SensorConfig
        The sensor.
    min_revolutions : int
        Fewest revolutions over all records.
    note : str
        Stored with the calibration.

    Returns
    -------
    calibration : HoleCalibration or None
        None where the geometry cannot be separated from the engine's orders.
    note : str
        What was done, as a sentence.
    """
    cal = calibration_from_pulses(trains, sensor, min_revolutions=min_revolutions, note=note)
    per_record = cal.revolutions / max(len(trains), 1)
    locked = locked_engine_order(sensor, per_record)
    if locked is not None:
        return None, (f"not self-calibrated: engine order {locked:g}x lies on a harmonic of the "
                      f"{sensor.name} shaft (over {per_record:.0f} revolutions a record), so its hole "
                      "geometry cannot be told from the engine's own vibration")
    dev = max(abs(f - 1.0) for f in cal.spacing_fraction)
    return cal, (f"self-calibrated from {len(trains)} records ({cal.revolutions} revolutions): hole spacing "
                 f"within ±{100 * dev:.2g} % of nominal")


def commissioned_severity(model: SeverityModel, baseline: Baseline) -> SeverityModel:
    """A simulated severity model re-based on a commissioned machine's own healthy level.

    Each raw crack signature of the model (``metadata["crack_signatures"]``: per speed the
    simulated values of a feature at each K_open/Kd0) becomes

        value(r) = sqrt(m² + max(v(r) - v(1), 0)²)

    with m this baseline's healthy mean of the feature at that speed and v(1) the simulated
    healthy value: the crack's own rise added in quadrature to the machine's own line (their
    phases are unrelated). Speeds outside the baseline's range are dropped. The relations
    (used to grade a finding's severity) are kept as simulated.

    Parameters
    ----------
    model : SeverityModel
        Simulated severity model of the same sensor (e.g. of the reference baseline).
    baseline : Baseline
        The commissioned baseline.

    Returns
    -------
    SeverityModel
    """
    meta = dict(model.metadata) if isinstance(model.metadata, Mapping) else {}
    raw = meta.get("crack_signatures")
    rebased: dict[str, list[dict[str, Any]]] = {}
    if isinstance(raw, Mapping):
        for feature, tables in raw.items():
            out = []
            for t in tables if isinstance(tables, Sequence) else ():
                try:
                    speed = float(t["crank_hz"])
                    ratios = [float(x) for x in t["stiffness_ratios"]]
                    values = [float(x) for x in t["values"]]
                except (KeyError, TypeError, ValueError):
                    continue
                bands = baseline.bands_at(speed)
                if bands is None or feature not in bands or not ratios or 1.0 not in ratios:
                    continue
                healthy_sim = values[ratios.index(1.0)]
                mean = bands[feature].mean
                out.append({"crank_hz": speed, "stiffness_ratios": ratios,
                            "values": [math.hypot(mean, max(v - healthy_sim, 0.0)) for v in values]})
            rebased[str(feature)] = out
    meta["crack_signatures"] = rebased
    meta["crack_signatures_basis"] = ("commissioned: this machine's healthy mean plus the simulated crack "
                                      "rise, in quadrature")
    return SeverityModel(relations=model.relations, crack_depth=model.crack_depth, metadata=meta)


def _features(pulses: PulseTrain, record: CommissioningRecord, sensor: SensorConfig,
              calibration: HoleCalibration | None, gear_ratio: float) -> Features:
    ex = extract_from_pulses(pulses, sensor, calibration=calibration, gear_ratio=gear_ratio)
    return features_from_extraction(ex, gear_ratio=gear_ratio, cycle_reference_s=record.cycle_reference_s)


# Over 80 lines by its numpydoc docstring; the body is about 40 lines of named steps.
def commission_baseline(
    records: Sequence[CommissioningRecord],
    sensor: SensorConfig,
    *,
    asset: str,
    sensor_name: str | None = None,
    gear_ratio: float = GEAR_RATIO,
    tolerance: ToleranceSpec | None = None,
    grid_hz: Sequence[float] | None = None,
    tolerance_hz: float = 1.0,
    min_count: int = 3,
    speed_correction: bool = True,
    self_calibration: bool = True,
    severity: SeverityModel | None = None,
    provenance: Provenance | None = None,
    metadata: Mapping[str, Any] | None = None,
    progress: ProgressFn | None = None,
) -> Baseline:
    """Commission a baseline of one machine's sensor from its own healthy recordings.

    Parameters
    ----------
    records : sequence of CommissioningRecord
        Healthy records of the machine, e.g. 3–5 at each of several steady speeds.
    sensor : SensorConfig
        The sensor they were recorded with.
    asset : str
        The machine.
    sensor_name : str, optional
        The baseline's sensor name; default ``sensor.name``.
    gear_ratio : float
        f_driven / f of the machine (Np/Ng).
    tolerance : ToleranceSpec, optional
        Coverage p and confidence γ of the bands; default p = 0.99, γ = 0.95.
    grid_hz : sequence of float, optional
        Grid speeds, Hz; every one must then have ``min_count`` records within
        ``tolerance_hz`` (else :class:`InsufficientDataError` naming them).
        Default: from the data, and groups with fewer records are left out (named in
        ``metadata["tolerance"]["skipped"]``).
    tolerance_hz : float
        Largest distance of a record from its grid speed, Hz.
    min_count : int
        Fewest records per grid speed (≥ 2).
    speed_correction : bool
        Read a group's band off a straight-line fit against speed when it has at least
        :data:`~diagnostics.baseline.SPEED_FIT_MIN_RECORDS` records.
    self_calibration : bool
        Estimate the encoder's hole spacing from the records and extract with it.
    severity : SeverityModel, optional
        A simulated severity model of the sensor; carried re-based on this machine
        (:func:`commissioned_severity`) so the crack rule can be gated.
    provenance : Provenance, optional
        Default: source ``"recordings"``.
    metadata : mapping, optional
        Extra plain-JSON metadata.
    progress : callable, optional
        Called with the fraction done (0–1).

    Returns
    -------
    Baseline
        ``metadata["commissioning"]`` holds the record count, the self-calibration's
        note and whether the crack gate has tables; ``metadata["tolerance"]`` the coverage.

    Raises
    ------
    InsufficientDataError
        No records, or too few at a grid speed (see ``grid_hz``).
    CalibrationError
        The records cover too few revolutions for a self-calibration.
    """
    items = list(records)
    if not items:
        raise InsufficientDataError("no healthy recordings to commission a baseline from")
    if min_count < 2:
        raise BaselineError(f"commissioning needs at least 2 records per speed, got min_count={min_count}")
    spec = tolerance or ToleranceSpec()
    report = progress or (lambda _f: None)
    trains = []
    for i, rec in enumerate(items):
        trains.append(detect_pulses(rec.load(), sensor))
        report(0.7 * (i + 1) / len(items))
    calibration: HoleCalibration | None = None
    cal_note = "self-calibration not requested"
    if self_calibration:
        try:
            calibration, cal_note = self_calibrate(trains, sensor, note=f"self-calibration of {asset}")
        except CalibrationError as exc:
            raise CalibrationError(f"self-calibration from the commissioning records: {exc}") from None
    feats = []
    for i, (rec, pulses) in enumerate(zip(items, trains, strict=True)):
        feats.append(_features(pulses, rec, sensor, calibration, gear_ratio))
        report(0.7 + 0.3 * (i + 1) / len(items))
    meta = dict(metadata or {})
    baseline = baseline_from_features(
        feats, asset=asset, sensor=sensor_name or sensor.name, provenance=provenance, grid_hz=grid_hz,
        tolerance_hz=tolerance_hz, min_count=min_count, metadata=meta, tolerance=spec,
        speed_correction=speed_correction,
        refuse_sparse=grid_hz is not None, encoder_calibration=calibration)
    model = None if severity is None else commissioned_severity(severity, baseline)
    gate = bool(model is not None and any(model.metadata.get("crack_signatures", {}).values()))
    meta = dict(baseline.metadata)
    meta["commissioning"] = {
        "records": len(items),
        "self_calibration": cal_note,
        "self_calibrated": calibration is not None,
        "crack_gate": ("the crack signatures of the given simulated model, re-based on this machine" if gate
                       else "no crack signatures of this machine: the crack rule runs ungated (whether a crack "
                            "would show at a speed is not known)"),
    }
    return Baseline(asset=baseline.asset, sensor=baseline.sensor, grid=baseline.grid,
                    provenance=baseline.provenance, metadata=meta, severity=model,
                    record_s=baseline.record_s, encoder_calibration=calibration)
