"""Analyse a trace against a baseline: the service's typed seam to :mod:`diagnostics`.

Routes and jobs call the functions here with a :class:`SensorSpec` (the
settings of a sensor as the service stores them) and a trace file; this module
calls the library with its own types — :func:`diagnostics.read_trace`,
:func:`diagnostics.extract.extract`,
:func:`diagnostics.features.features_from_extraction`,
:func:`diagnostics.rules.diagnose`,
:func:`diagnostics.baseline.baseline_from_features`,
:func:`diagnostics.spectrum.amplitude_spectrum` — and returns plain JSON-ready
data (finite floats, lists, dicts; see :func:`service.pipeline.plain.plain`).
The library's domain errors pass through unchanged (→ 4xx problems).

Gear ratios follow :data:`diagnostics.components.GEAR_RATIO`: driven-shaft over
crankshaft frequency, Np/Ng; a sensor's ``crank_ratio`` is the library's
:class:`~diagnostics.sensors.SensorConfig` one, crankshaft over sensor-shaft
frequency.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypedDict

import numpy as np

from diagnostics import (
    GEAR_RATIO,
    Band,
    Baseline,
    DiagnosticsError,
    Extraction,
    Features,
    HoleCalibration,
    RecordTooShortError,
    SensorConfig,
    Trace,
    amplitude_spectrum,
    baseline_from_features,
    detectability_fields,
    diagnose,
    extract,
    feature_unit,
    features_from_extraction,
    read_trace,
    rule_preset,
    sensor_config,
)
from service.errors import InvalidInput
from service.pipeline.plain import plain

__all__ = [
    "AnalysisResult",
    "GearboxTeeth",
    "ReadOptions",
    "SensorSettings",
    "SensorSpec",
    "TraceFile",
    "analyse_trace",
    "band_thresholds",
    "baseline_from_recordings",
    "decimate_minmax",
    "ias_series",
    "ias_spectrum",
    "read_and_extract",
    "sensor_spec",
    "trace_features",
    "unsteady_order_map",
]

log = logging.getLogger(__name__)

ProgressFn = Callable[[float], None]


class ReadOptions(TypedDict, total=False):
    """How to read a trace file: the keyword arguments of :func:`diagnostics.read_trace`."""

    filename: str | None
    sample_rate_hz: float | None
    channel: str | int | None
    format: str | None
    scale_v: float | None
    #: Not a reader option but kept with them, as uploaded: the time of a cylinder-1 TDC, s.
    cycle_reference_s: float | None


class TraceFile(ReadOptions, total=False):
    """A stored trace: its path (required) and its read options."""

    path: str
    recording_id: int


@dataclass(frozen=True)
class SensorSpec:
    """The sensor settings the extraction needs, from the service's sensor row.

    Attributes
    ----------
    preset : str
        Library preset name (``"driven-encoder"``, ``"flywheel-pickup"``).
    pulses_per_rev : int
        Pulses per revolution of the shaft the sensor sits on.
    threshold_v : float or None
        Fixed threshold in V; None keeps the preset's (adaptive for the pickup).
    hysteresis_v : float or None
        Hysteresis in V; None keeps the preset's.
    crank_ratio : float
        Crankshaft frequency over the sensor shaft's frequency, as
        :attr:`diagnostics.sensors.SensorConfig.crank_ratio` (47/22 for the
        driven-shaft encoder of the reference rig, 1 on the flywheel).
    driven_ratio : float
        Driven-shaft frequency over crankshaft frequency, pinion/gear teeth
        Np/Ng as :data:`diagnostics.components.GEAR_RATIO` (22/47 on the
        reference rig); places the n·f_driven components.
    """

    preset: str
    pulses_per_rev: int
    threshold_v: float | None
    hysteresis_v: float | None
    crank_ratio: float
    driven_ratio: float = GEAR_RATIO

    @classmethod
    def of_preset(cls, name: str, *, driven_ratio: float = GEAR_RATIO) -> SensorSpec:
        """The library preset ``name`` as it stands (the CLI's ``--sensor``)."""
        preset = sensor_config(name)
        return cls(preset=name, pulses_per_rev=preset.pulses_per_rev, threshold_v=preset.threshold_v,
                   hysteresis_v=preset.hysteresis_v, crank_ratio=preset.crank_ratio, driven_ratio=driven_ratio)

    def config(self) -> SensorConfig:
        """The library's sensor configuration: the preset with this sensor's values."""
        overrides: dict[str, Any] = {"pulses_per_rev": self.pulses_per_rev, "crank_ratio": self.crank_ratio}
        if self.threshold_v is not None:
            overrides["threshold_v"] = self.threshold_v
        if self.hysteresis_v is not None:
            overrides["hysteresis_v"] = self.hysteresis_v
        return sensor_config(self.preset, **overrides)


class SensorSettings(Protocol):
    """What :func:`sensor_spec` reads of a sensor (the store's sensor row has it)."""

    @property
    def preset(self) -> str: ...
    @property
    def pulses_per_rev(self) -> int: ...
    @property
    def threshold_v(self) -> float | None: ...
    @property
    def hysteresis_v(self) -> float | None: ...
    @property
    def crank_ratio(self) -> float: ...


class GearboxTeeth(Protocol):
    """What :func:`sensor_spec` reads of an asset (the store's asset row has it)."""

    @property
    def pinion_teeth(self) -> int: ...
    @property
    def gear_teeth(self) -> int: ...


def sensor_spec(sensor: SensorSettings, asset: GearboxTeeth) -> SensorSpec:
    """The analysis settings of a sensor of ``asset`` (driven ratio Np/Ng)."""
    return SensorSpec(
        preset=sensor.preset,
        pulses_per_rev=sensor.pulses_per_rev,
        threshold_v=sensor.threshold_v,
        hysteresis_v=sensor.hysteresis_v,
        crank_ratio=sensor.crank_ratio,
        driven_ratio=asset.pinion_teeth / asset.gear_teeth,
    )


@dataclass(frozen=True)
class AnalysisResult:
    """Extraction and diagnosis of one trace, as plain data."""

    format: str
    sample_rate_hz: float
    channel: str | None
    extraction: dict[str, Any]
    verdict: str
    crank_hz: float | None
    findings: list[dict[str, Any]]
    diagnosis: dict[str, Any]


def read_options_trace(path: Path, options: ReadOptions, max_decoded_bytes: int | None = None) -> Trace:
    """Read a trace file with its read options."""
    return read_trace(path, format=options.get("format"), sample_rate_hz=options.get("sample_rate_hz"),
                      channel=options.get("channel"), filename=options.get("filename"),
                      scale_v=options.get("scale_v"), max_bytes=max_decoded_bytes)


def read_and_extract(path: Path, spec: SensorSpec, options: ReadOptions,
                     max_decoded_bytes: int | None = None,
                     calibration: HoleCalibration | None = None) -> tuple[Trace, Extraction]:
    """Read and extract; a stray ValueError of numpy/scipy on odd input becomes a 422.

    The libraries turn bad input into their domain errors (which pass through); a plain
    ValueError escaping them is still the input's fault, so it is refused as such (and
    logged, as a gap to close in the library) rather than answered with a 500.
    """
    try:
        trace = read_options_trace(path, options, max_decoded_bytes)
        return trace, extract(trace, spec.config(), gear_ratio=spec.driven_ratio, calibration=calibration)
    except DiagnosticsError:
        raise
    except ValueError as exc:
        log.warning("library raised a plain ValueError on an upload: %s", exc)
        raise InvalidInput(f"the trace cannot be analysed: {exc}", field="file", code="unreadable-trace") from exc


def unsteady_order_map(extraction: Extraction) -> dict[str, Any] | None:
    """The order map of a record whose speed is not steady (run-up, run-down, varying), else None.

    A steady record's components are its order map's one honest row; an unsteady one's are
    means over a speed range, so the map travels with them (``extraction.order_map``).
    """
    if extraction.speed is None or extraction.speed.steady:
        return None
    try:
        return dict(plain(extraction.order_map().to_dict()))
    except RecordTooShortError:
        return None
#: Unit of the extraction's component amplitudes (and of a finding on a component).
COMPONENT_UNIT = "deg/s"


def _with_units(findings: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each finding with the ``unit`` of its value, band and threshold."""
    return [{**f, "unit": feature_unit(str(f.get("feature")))} for f in findings]


def _features(extraction: Extraction, spec: SensorSpec, cycle_reference_s: float | None = None) -> Features:
    # As ``iasmon diagnose`` does (the ripple band follows the extraction's harmonic limit
    # by default), plus the asset's own gear ratio.
    return features_from_extraction(extraction, gear_ratio=spec.driven_ratio, cycle_reference_s=cycle_reference_s)


def trace_features(path: Path, *, spec: SensorSpec, options: ReadOptions | None = None,
                   calibration: HoleCalibration | None = None) -> Features:
    """Read and extract one trace file and return its features.

    Parameters
    ----------
    path : pathlib.Path
        The trace file.
    spec : SensorSpec
        The sensor it was recorded with.
    options : ReadOptions, optional
        Reader options (format, sample rate in Hz, channel, file name hint, scale), and the
        instant (s from the trace's start) of a cylinder-1 TDC, ``cycle_reference_s``, which adds
        the referenced 0.5x phasor from which a misfiring cylinder is named (:mod:`diagnostics.cylinders`).
    calibration : HoleCalibration, optional
        The encoder's hole spacing (a commissioned baseline's ``encoder_calibration``).

    Returns
    -------
    diagnostics.features.Features
    """
    opts = options or {}
    ex = read_and_extract(path, spec, opts, calibration=calibration)[1]
    return _features(ex, spec, opts.get("cycle_reference_s"))


def analyse_trace(
    path: Path,
    *,
    spec: SensorSpec,
    baseline: dict[str, Any] | None,
    filename: str | None = None,
    sample_rate_hz: float | None = None,
    channel: str | int | None = None,
    format: str | None = None,
    scale_v: float | None = None,
    cycle_reference_s: float | None = None,
    rules: str = "sideband",
    max_decoded_bytes: int | None = None,
) -> AnalysisResult:
    """Read, extract and diagnose one trace file.

    Parameters
    ----------
    path : pathlib.Path
        The trace file.
    spec : SensorSpec
        The sensor it was recorded with.
    baseline : dict or None
        The active baseline (``Baseline.to_dict()``); None gives ``no-baseline``.
    filename : str, optional
        The client's file name, only as a format hint.
    sample_rate_hz : float, optional
        Sample rate in Hz when the file does not carry one.
    channel : str or int, optional
        Channel name or index for multi-channel files.
    format : str, optional
        Explicit format name.
    scale_v : float, optional
        Volts at full scale, for files of integer samples.
    cycle_reference_s : float, optional
        Time of a TDC of cylinder 1 from the record's start, s: the diagnosis then
        names a misfiring cylinder (:mod:`diagnostics.cylinders`).
    rules : str
        Rule set of :data:`diagnostics.rules.RULE_PRESETS` to diagnose with.
    max_decoded_bytes : int, optional
        Most bytes the file may decode to (the reader's ``max_bytes``; default its own).
    """
    options: ReadOptions = {"filename": filename, "sample_rate_hz": sample_rate_hz, "channel": channel,
                            "format": format, "scale_v": scale_v}
    judged = None if baseline is None else Baseline.from_dict(baseline)
    # a commissioned baseline's bands were read through its self-calibration: so is this record
    calibration = None if judged is None else judged.encoder_calibration
    trace, extraction = read_and_extract(path, spec, options, max_decoded_bytes, calibration)
    ext: dict[str, Any] = plain(extraction.to_dict())
    order_map = unsteady_order_map(extraction)
    if order_map is not None:
        ext["order_map"] = order_map
    ext["components_unit"] = COMPONENT_UNIT
    verdict: str
    crank_hz: float | None
    findings: list[dict[str, Any]]
    diag: dict[str, Any]
    if judged is None:
        verdict, crank_hz, findings = "no-baseline", ext.get("crank_hz"), []
        diag = {
            "verdict": verdict,
            "crank_hz": crank_hz,
            "findings": [],
            "reason": "the sensor has no active baseline",
        }
    else:
        diagnosis = diagnose(_features(extraction, spec, cycle_reference_s), judged,
                             rules=rule_preset(rules))
        diag = plain(diagnosis.to_dict())
        diag.update(detectability_fields(judged, rule_preset(rules), diagnosis.crank_hz))
        diag["findings"] = _with_units(diag["findings"])
        diag["components_unit"] = COMPONENT_UNIT
        verdict = diagnosis.verdict
        crank_hz = plain(float(diagnosis.crank_hz))
        findings = _with_units(plain([f.to_dict() for f in diagnosis.findings]))
    return AnalysisResult(
        format=trace.format,
        sample_rate_hz=float(trace.sample_rate_hz),
        channel=trace.channel,
        extraction=ext,
        verdict=verdict,
        crank_hz=crank_hz,
        findings=findings,
        diagnosis=diag,
    )


def decimate_minmax(x: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep at most ``max_points`` points, keeping each block's extremes of ``y``."""
    n = y.size
    if n <= max_points:
        return x, y
    blocks = max(1, max_points // 2)
    edges = np.linspace(0, n, blocks + 1).astype(np.int64)
    idx: list[int] = []
    for a, b in itertools.pairwise(edges.tolist()):
        if b <= a:
            continue
        seg = y[a:b]
        i, j = a + int(np.argmin(seg)), a + int(np.argmax(seg))
        idx.extend(sorted({i, j}))
    sel = np.asarray(idx, dtype=np.int64)
    return x[sel], y[sel]


def ias_series(
    path: Path,
    *,
    spec: SensorSpec,
    max_points: int,
    options: ReadOptions | None = None,
) -> dict[str, Any]:
    """The uniform IAS of a trace (°/s), decimated to at most ``max_points`` points (read with ``options``)."""
    ex = read_and_extract(path, spec, options or {})[1]
    t = np.asarray(ex.ias_time_s, dtype=float)
    w = np.asarray(ex.ias_deg_s, dtype=float)
    t_d, w_d = decimate_minmax(t, w, max_points)
    return {
        "ias_sample_rate_hz": float(ex.ias_sample_rate_hz),
        "points": int(w.size),
        "time_s": plain(t_d),
        "ias_deg_s": plain(w_d),
    }


def ias_spectrum(
    path: Path,
    *,
    spec: SensorSpec,
    max_hz: float,
    max_points: int,
    options: ReadOptions | None = None,
) -> dict[str, Any]:
    """Single-sided amplitude spectrum (°/s) of a trace's IAS up to ``max_hz`` (read with ``options``)."""
    ex = read_and_extract(path, spec, options or {})[1]
    freqs, amps = amplitude_spectrum(np.asarray(ex.ias_deg_s, dtype=float), float(ex.ias_sample_rate_hz))
    freqs = np.asarray(freqs, dtype=float)
    amps = np.asarray(amps, dtype=float)
    keep = freqs <= max_hz
    f_d, a_d = decimate_minmax(freqs[keep], amps[keep], max_points)
    return {
        "crank_hz": plain(float(ex.crank_hz)),
        "resolution_hz": plain(float(freqs[1] - freqs[0])) if freqs.size > 1 else None,
        "freqs_hz": plain(f_d),
        "amps_deg_s": plain(a_d),
    }


def baseline_from_recordings(
    traces: Sequence[TraceFile],
    *,
    spec: SensorSpec,
    asset: str,
    sensor: str,
    progress: ProgressFn,
) -> dict[str, Any]:
    """A baseline from measured normal recordings, as ``Baseline.to_dict()`` data.

    Parameters
    ----------
    traces : sequence of TraceFile
        The recordings' files and read options.
    spec : SensorSpec
        The sensor they were recorded with.
    asset, sensor : str
        Owner of the baseline.
    progress : callable
        Called with the fraction done (0-1).
    """
    feats = []
    for i, t in enumerate(traces):
        # as each was read at upload, with its cycle reference: the baseline then holds the TDC-referenced phasor
        options: ReadOptions = {"filename": t.get("filename"), "sample_rate_hz": t.get("sample_rate_hz"),
                                "channel": t.get("channel"), "format": t.get("format"), "scale_v": t.get("scale_v"),
                                "cycle_reference_s": t.get("cycle_reference_s")}
        feats.append(trace_features(Path(t["path"]), spec=spec, options=options))
        progress((i + 1) / (len(traces) + 1))
    baseline = baseline_from_features(feats, asset=asset, sensor=sensor)
    return dict(plain(baseline.to_dict()))


def trace_read_options(t: TraceFile) -> ReadOptions:
    """The read options of a stored trace (and its cycle reference)."""
    return {"filename": t.get("filename"), "sample_rate_hz": t.get("sample_rate_hz"), "channel": t.get("channel"),
            "format": t.get("format"), "scale_v": t.get("scale_v"), "cycle_reference_s": t.get("cycle_reference_s")}


def band_thresholds(grid: Sequence[dict[str, Any]], *, rules: str) -> dict[str, dict[str, Any]]:
    """The alarm threshold of every feature the rules judge, at each grid point of a baseline's plain data.

    Parameters
    ----------
    grid : sequence of dict
        The baseline's ``grid`` (``crank_hz`` and ``bands`` by feature, as :meth:`Baseline.to_dict` writes).
    rules : str
        Rule set of :data:`diagnostics.rules.RULE_PRESETS` (the service's ``IASMON_RULES``).

    Returns
    -------
    dict
        By feature: ``rule``, ``direction`` (``below`` / ``above``) and ``threshold``, one value per
        grid point in the feature's unit (None where the point has no band of it) — the same
        threshold a finding at that speed carries (:func:`diagnostics.findings.check_band`).
    """
    out: dict[str, dict[str, Any]] = {}
    for check in rule_preset(rules).band_checks():
        values: list[float | None] = []
        for g in grid:
            raw = (g.get("bands") or {}).get(check.feature)
            if raw is None:
                values.append(None)
                continue
            band = Band.from_dict(raw)
            edge = band.min if check.direction == "below" else band.max
            m = check.margin.of(band, edge)
            values.append(float(edge - m if check.direction == "below" else edge + m))
        out.setdefault(check.feature, {"rule": check.rule, "direction": check.direction, "threshold": values})
    return out
