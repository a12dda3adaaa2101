"""Analyse a trace against a baseline: the service's typed seam to :mod:`diagnostics`.

Routes and jobs call the functions here with a :class:`SensorSpec` (the
settings of a sensor as the service stores them) and a trace file; this module
calls the library with its own types — :func:`diagnostics.read_trace`,
:func:`diagnostics.extract.extract`,
:func:`diagnostics.features.features_from_extraction`,
:func:`diagnostics.rules.diagnose`,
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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypedDict

import numpy as np

from diagnostics import (
    DEG_PER_S,
    GEAR_RATIO,
    SENSOR_PRESETS,
    Band,
    Baseline,
    Diagnosis,
    DiagnosticsError,
    Extraction,
    Features,
    HoleCalibration,
    RecordTooShortError,
    SensorConfig,
    SensorReading,
    Trace,
    amplitude_spectrum,
    detectability_fields,
    diagnose,
    extract,
    feature_unit,
    features_from_extraction,
    input_hints,
    read_trace,
    rule_preset,
    sensor_config,
)
from service.errors import InvalidInput
from service.pipeline.plain import plain

__all__ = [
    "PEAK_BYTES_PER_SAMPLE",
    "AnalysisResult",
    "GearboxTeeth",
    "ReadOptions",
    "SensorSettings",
    "SensorSpec",
    "TraceFile",
    "add_hints",
    "analyse_trace",
    "analysis_bytes",
    "band_thresholds",
    "claimed_samples",
    "decimate_minmax",
    "extraction_features",
    "ias_series",
    "ias_spectrum",
    "read_and_extract",
    "record_hints",
    "sensor_reading",
    "sensor_spec",
    "trace_features",
    "unsteady_order_map",
    "with_units",
]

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


#: Peak memory of reading, extracting and diagnosing a trace, bytes per sample of the decoded trace.
#: Measured on 2026-12-24 with ``benchmarks/bench_upload_memory.py`` (tracemalloc peak and growth of
#: the process's peak RSS around :func:`analyse_trace` of float64 NPY files of 1–8 M samples at
#: 102.4 kHz): a driven-encoder square wave 1.9 B, a flywheel-pickup sine 5.1 B, and the adversarial
#: case, Gaussian noise around the encoder's 3.5 V trigger (σ 0.05–3 V: an edge every few samples),
#: 44–62 B traced and 46–68 B of RSS (the worst, σ = 3 V, 2 M samples); flywheel-pickup noise 47.5 B
#: traced, 52 B RSS. The constant is the worst figure plus ~15 %, for the allocator's slack.
PEAK_BYTES_PER_SAMPLE = 80

_NPY_MAGIC = b"\x93NUMPY"


def claimed_samples(path: Path) -> int | None:
    """The number of values a trace file's header declares, without decoding it; None if unknown.

    Read for NPY files (their header is a few hundred bytes); other formats answer None
    (the caller bounds them by their size, and checks the decoded count before extraction).

    Parameters
    ----------
    path : pathlib.Path
        The trace file.
    """
    try:
        with open(path, "rb") as f:
            if f.read(len(_NPY_MAGIC)) != _NPY_MAGIC:
                return None
            f.seek(0)
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            shape, _, _ = read_header(f, max_header_size=1 << 16)
    except (OSError, ValueError):
        return None  # unreadable header: the reader says what is wrong with it
    return int(np.prod(shape, dtype=np.int64)) if shape else 1


def analysis_bytes(samples: int) -> int:
    """Peak memory of analysing a trace of ``samples`` values, bytes (:data:`PEAK_BYTES_PER_SAMPLE`)."""
    return int(samples) * PEAK_BYTES_PER_SAMPLE


def read_options_trace(path: Path, options: ReadOptions, max_decoded_bytes: int | None = None) -> Trace:
    """Read a trace file with its read options."""
    return read_trace(path, format=options.get("format"), sample_rate_hz=options.get("sample_rate_hz"),
                      channel=options.get("channel"), filename=options.get("filename"),
                      scale_v=options.get("scale_v"), max_bytes=max_decoded_bytes)


def read_and_extract(path: Path, spec: SensorSpec, options: ReadOptions,
                     max_decoded_bytes: int | None = None,
                     calibration: HoleCalibration | None = None,
                     admit: Callable[[int], None] | None = None) -> tuple[Trace, Extraction]:
    """Read and extract; a stray ValueError of numpy/scipy on odd input becomes a 422.

    The libraries turn bad input into their domain errors (which pass through); a plain
    ValueError escaping them is still the input's fault, so it is refused as such (and
    logged, as a gap to close in the library) rather than answered with a 500.
    ``admit`` is called with the decoded trace's sample count before the extraction (a
    memory admission may raise there).
    """
    try:
        trace = read_options_trace(path, options, max_decoded_bytes)
        if admit is not None:
            admit(int(trace.voltage.size))
        return trace, extract(trace, spec.config(), gear_ratio=spec.driven_ratio, calibration=calibration)
    except DiagnosticsError:
        raise
    except ValueError as exc:
        import logging  # here, not at the top: the command line imports this module and never logs

        logging.getLogger(__name__).warning("library raised a plain ValueError on an upload: %s", exc)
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
COMPONENT_UNIT = DEG_PER_S


def with_units(findings: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each finding with the ``unit`` of its value, band and threshold."""
    return [{**f, "unit": feature_unit(str(f.get("feature")))} for f in findings]


def extraction_features(extraction: Extraction, spec: SensorSpec, cycle_reference_s: float | None = None) -> Features:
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
    return extraction_features(ex, spec, opts.get("cycle_reference_s"))


# Over 80 lines by its numpydoc docstring; the body is about 60 lines.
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
    admit: Callable[[int], None] | None = None,
    others: Sequence[SensorReading] = (),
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
    admit : callable, optional
        Called with the decoded sample count before the extraction (see :func:`analysis_bytes`);
        it may raise to refuse the analysis.
    others : sequence of SensorReading
        The asset's other sensors, to tell a trace sent as the wrong one (the plausibility
        hints, :func:`diagnostics.input_hints`).
    """
    options: ReadOptions = {"filename": filename, "sample_rate_hz": sample_rate_hz, "channel": channel,
                            "format": format, "scale_v": scale_v}
    judged = None if baseline is None else Baseline.from_dict(baseline)
    # a commissioned baseline's bands were read through its self-calibration: so is this record
    calibration = None if judged is None else judged.encoder_calibration
    trace, extraction = read_and_extract(path, spec, options, max_decoded_bytes, calibration, admit)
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
        caveats = () if extraction.speed is None else extraction.speed.caveats
        unjudged = Diagnosis(verdict="no-baseline", crank_hz=extraction.crank_hz,
                             reason="the sensor has no active baseline", caveats=caveats)
        diag = {
            "verdict": verdict,
            "crank_hz": crank_hz,
            "findings": [],
            "reason": unjudged.reason,
            "caveats": list(unjudged.caveats),
            "explanation": list(unjudged.explanation),
            "warnings": [],
            "warning_codes": [],
        }
    else:
        diagnosis = diagnose(extraction_features(extraction, spec, cycle_reference_s), judged,
                             rules=rule_preset(rules))
        diag = plain(diagnosis.to_dict())
        diag.update(detectability_fields(judged, rule_preset(rules), diagnosis.crank_hz))
        diag["findings"] = with_units(diag["findings"])
        diag["components_unit"] = COMPONENT_UNIT
        verdict = diagnosis.verdict
        crank_hz = plain(float(diagnosis.crank_hz))
        findings = with_units(plain([f.to_dict() for f in diagnosis.findings]))
    add_hints(diag, record_hints(trace, extraction, spec, judged, others, rate_given=sample_rate_hz is not None))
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


def record_hints(trace: Trace, extraction: Extraction, spec: SensorSpec, baseline: Baseline | None,
                 others: Sequence[SensorReading] = (), *, rate_given: bool) -> tuple[tuple[str, str], ...]:
    """The plausibility hints of a record read as ``spec`` (:func:`diagnostics.input_hints`).

    ``others``: the asset's other sensors (default: the library's sensor presets on this gearbox),
    to tell a trace sent as the wrong sensor; ``rate_given``: the sample rate came with the upload
    (or ``--sample-rate-hz``), not from the file.
    """
    readings = list(others) or [sensor_reading(name, preset.pulses_per_rev, preset.crank_ratio, name)
                                for name, preset in SENSOR_PRESETS.items()]
    return input_hints(crank_hz=float(extraction.crank_hz), pulses_per_rev=spec.pulses_per_rev,
                       crank_ratio=spec.crank_ratio, sample_rate_hz=float(trace.sample_rate_hz),
                       speed_range_hz=None if baseline is None else baseline.speed_range_hz,
                       others=readings, rate_from_file=not rate_given,
                       signal_min_v=float(extraction.quality.signal_min_v))


def sensor_reading(name: str, pulses_per_rev: int, crank_ratio: float, preset: str) -> SensorReading:
    """A sensor as the plausibility hints read it: bipolar where its preset's level is adaptive (a pickup)."""
    config = SENSOR_PRESETS.get(preset)
    return SensorReading(name, pulses_per_rev, crank_ratio,
                         bipolar=None if config is None else config.threshold_v is None)


def add_hints(diagnosis: dict[str, Any], hints: Sequence[tuple[str, str]]) -> dict[str, Any]:
    """``diagnosis`` (plain JSON) with the hints added to its ``warnings`` and ``warning_codes``."""
    diagnosis["warnings"] = [*(diagnosis.get("warnings") or []), *(h[1] for h in hints)]
    diagnosis["warning_codes"] = [*(diagnosis.get("warning_codes") or []), *(h[0] for h in hints)]
    return diagnosis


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
    admit: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """The uniform IAS of a trace (°/s), decimated to at most ``max_points`` points (read with ``options``;
    ``admit`` as in :func:`read_and_extract`)."""
    ex = read_and_extract(path, spec, options or {}, admit=admit)[1]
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
    admit: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Single-sided amplitude spectrum (°/s) of a trace's IAS up to ``max_hz`` (read with ``options``;
    ``admit`` as in :func:`read_and_extract`)."""
    ex = read_and_extract(path, spec, options or {}, admit=admit)[1]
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


def trace_read_options(t: TraceFile) -> ReadOptions:
    """The read options of a stored trace (and its cycle reference)."""
    return {"filename": t.get("filename"), "sample_rate_hz": t.get("sample_rate_hz"), "channel": t.get("channel"),
            "format": t.get("format"), "scale_v": t.get("scale_v"), "cycle_reference_s": t.get("cycle_reference_s")}


def band_thresholds(grid: Sequence[dict[str, Any]], *, rules: str,
                    tolerance_intervals: bool = False) -> dict[str, dict[str, Any]]:
    """The alarm threshold of every feature the rules judge, at each grid point of a baseline's plain data.

    Parameters
    ----------
    grid : sequence of dict
        The baseline's ``grid`` (``crank_hz`` and ``bands`` by feature, as :meth:`Baseline.to_dict` writes).
    rules : str
        Rule set of :data:`diagnostics.rules.RULE_PRESETS` (the service's ``IASMON_RULES``).
    tolerance_intervals : bool
        Whether the bands are tolerance intervals (a commissioned baseline,
        :attr:`diagnostics.Baseline.tolerance_intervals`): their edges are then the thresholds,
        as the rules judge them (:meth:`diagnostics.RuleConfig.for_tolerance_bands`).

    Returns
    -------
    dict
        By feature: ``rule``, ``direction`` (``below`` / ``above``) and ``threshold``, one value per
        grid point in the feature's unit (None where the point has no band of it) — the same
        threshold a finding at that speed carries (:func:`diagnostics.findings.check_band`).
    """
    out: dict[str, dict[str, Any]] = {}
    config = rule_preset(rules)
    if tolerance_intervals:
        config = config.for_tolerance_bands()
    for check in config.band_checks():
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
