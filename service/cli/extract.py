"""Extraction commands: ``iasmon extract`` and ``iasmon calibrate-encoder``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from diagnostics import (
    SENSOR_PRESETS,
    Extraction,
    HoleCalibration,
    SensorConfig,
    estimate_hole_calibration,
    extract,
    read_trace,
    sensor_config,
)
from service.cli._common import echo_json, fail, user_errors

#: The sensor of the commands that read one trace, unless ``--sensor`` names another.
DEFAULT_SENSOR = "driven-encoder"
SensorOpt = Annotated[
    str,
    typer.Option("--sensor", help=f"Sensor preset: {' | '.join(SENSOR_PRESETS)}."),
]
PulsesOpt = Annotated[
    int | None, typer.Option("--pulses-per-rev", help="Holes/teeth per revolution (N).")
]
ThresholdOpt = Annotated[
    float | None, typer.Option("--threshold-v", help="Fixed trigger level, V.")
]
AdaptiveOpt = Annotated[
    bool,
    typer.Option("--adaptive-threshold", help="Follow the signal's envelope (mid-level)."),
]
HysteresisOpt = Annotated[
    float | None, typer.Option("--hysteresis-v", help="Full width of the hysteresis band, V.")
]
CrankRatioOpt = Annotated[
    float | None,
    typer.Option("--crank-ratio", help="Crankshaft over sensor-shaft frequency (47/22, 1)."),
]
RateOpt = Annotated[
    float | None,
    typer.Option("--sample-rate-hz", help="Sample rate, Hz, for files that do not store it."),
]
ChannelOpt = Annotated[
    str | None, typer.Option("--channel", help="Channel name or 0-based index.")
]
ScaleOpt = Annotated[
    float | None,
    typer.Option("--scale-v", help="Volts at full scale, for files of integer samples (ADC counts, PCM WAV).",
                 min=0.0),
]


def _sensor(
    name: str,
    pulses_per_rev: int | None,
    threshold_v: float | None,
    adaptive: bool,
    hysteresis_v: float | None,
    crank_ratio: float | None,
) -> SensorConfig:
    overrides: dict[str, Any] = {}
    if pulses_per_rev is not None:
        overrides["pulses_per_rev"] = pulses_per_rev
    if threshold_v is not None and adaptive:
        fail("give either --threshold-v or --adaptive-threshold, not both")
    if threshold_v is not None:
        # a preset without a hysteresis in volts keeps its fraction of the signal's range
        overrides["threshold_v"] = threshold_v
    if adaptive:
        overrides["threshold_v"] = None
        overrides["hysteresis_v"] = None
    if hysteresis_v is not None:
        overrides["hysteresis_v"] = hysteresis_v
    if crank_ratio is not None:
        overrides["crank_ratio"] = crank_ratio
    return sensor_config(name, **overrides)


def _channel(channel: str | None) -> str | int | None:
    if channel is not None and channel.strip().isdigit():
        return int(channel)
    return channel


def _write_ias(path: Path, result: Extraction) -> None:
    table = np.column_stack([result.ias_time_s, result.ias_deg_s])
    try:
        np.savetxt(path, table, delimiter=",", header="time_s,ias_deg_s", comments="", fmt="%.9g")
    except OSError as exc:
        fail(f"cannot write {path}: {exc.strerror or exc}")


def _summary(result: Extraction) -> str:
    q = result.quality
    lines = [
        f"sensor       {q.sensor} ({q.pulses_per_rev} pulses/rev)",
        f"shaft        {result.shaft_hz:.6f} Hz",
        f"crankshaft   {result.crank_hz:.6f} Hz",
        f"pulses       {q.pulses_found} found, {q.pulses_rejected} rejected, "
        f"{q.pulses_repaired} repaired, {q.pulses_used} used ({q.revolutions:.1f} rev)",
        f"jitter       {q.period_jitter:.3g} (period, relative); timing noise "
        f"{q.timing_noise_s * 1e6:.3g} us",
        f"limit        N/4 = {q.harmonic_limit:g} harmonics = {q.harmonic_limit_hz:.4g} Hz",
    ]
    if result.speed is not None:
        s = result.speed
        lines.append(f"speed        crank {s.min_hz:.4f} to {s.max_hz:.4f} Hz, drift {s.drift:+.3%}, "
                     f"wander {s.wander_rms:.3%} RMS ({s.trend})")
        if not s.steady:
            lines.append("             not steady: components are order-tracked means over that range; "
                         "see --order-map")
    if q.calibration_applied:
        lines.append(f"calibration  offset {q.calibration_offset}, match {q.calibration_match:.3f}")
    if q.flags:
        lines.append(f"flags        {', '.join(q.flags)}")
    if result.components:
        lines.append("components   deg/s")
        for label, amp in result.components.items():
            mark = "  (above N/4)" if label in q.components_above_limit else ""
            lines.append(f"  {label:>5}    {amp:10.4f}{mark}")
    return "\n".join(lines)


# Over 80 lines on purpose: it registers the commands, each a nested function whose signature is its option
# list.
def register(app: typer.Typer) -> None:
    """Add ``extract`` and ``calibrate-encoder`` to ``app``."""

    @app.command("extract")
    def extract_cmd(
        file: Annotated[
            Path, typer.Argument(help="Voltage trace (CSV, NPY/NPZ, WAV, MAT, TDMS, HDF5).")
        ],
        sensor: SensorOpt = DEFAULT_SENSOR,
        pulses_per_rev: PulsesOpt = None,
        threshold_v: ThresholdOpt = None,
        adaptive_threshold: AdaptiveOpt = False,
        hysteresis_v: HysteresisOpt = None,
        crank_ratio: CrankRatioOpt = None,
        sample_rate_hz: RateOpt = None,
        channel: ChannelOpt = None,
        scale_v: ScaleOpt = None,
        calibration: Annotated[
            Path | None,
            typer.Option("--calibration", help="Per-hole calibration JSON (calibrate-encoder)."),
        ] = None,
        ias_out: Annotated[
            Path | None, typer.Option("--ias-out", help="Write the uniform IAS as CSV here.")
        ] = None,
        order_map_out: Annotated[
            Path | None,
            typer.Option("--order-map", help="Write the order map (amplitude vs speed) as .csv or .npz here."),
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Instantaneous angular speed and its components from a recorded voltage trace."""
        with user_errors():
            config = _sensor(
                sensor, pulses_per_rev, threshold_v, adaptive_threshold, hysteresis_v, crank_ratio
            )
            cal = HoleCalibration.load(calibration) if calibration is not None else None
            trace = read_trace(file, sample_rate_hz=sample_rate_hz, channel=_channel(channel), scale_v=scale_v)
            result = extract(trace, config, calibration=cal)
            if order_map_out is not None:
                try:
                    result.order_map().save(order_map_out)
                except OSError as exc:
                    fail(f"cannot write {order_map_out}: {exc.strerror or exc}")
        if ias_out is not None:
            _write_ias(ias_out, result)
        if json_out:
            echo_json(result.to_dict())
        else:
            typer.echo(_summary(result))

    @app.command("calibrate-encoder")
    def calibrate_cmd(
        files: Annotated[
            list[Path], typer.Argument(help="Reference recording(s) of the same encoder.")
        ],
        out: Annotated[Path, typer.Option("--out", help="Calibration JSON to write.")],
        sensor: SensorOpt = DEFAULT_SENSOR,
        pulses_per_rev: PulsesOpt = None,
        threshold_v: ThresholdOpt = None,
        adaptive_threshold: AdaptiveOpt = False,
        hysteresis_v: HysteresisOpt = None,
        sample_rate_hz: RateOpt = None,
        channel: ChannelOpt = None,
        scale_v: ScaleOpt = None,
        min_revolutions: Annotated[
            int, typer.Option("--min-revolutions", help="Fewest revolutions accepted.")
        ] = 20,
        json_out: Annotated[bool, typer.Option("--json", help="Print the calibration.")] = False,
    ) -> None:
        """Estimate an encoder's per-hole spacing from reference recordings."""
        with user_errors():
            config = _sensor(
                sensor, pulses_per_rev, threshold_v, adaptive_threshold, hysteresis_v, None
            )
            traces = [
                read_trace(f, sample_rate_hz=sample_rate_hz, channel=_channel(channel), scale_v=scale_v)
                for f in files
            ]
            cal = estimate_hole_calibration(
                traces,
                config,
                min_revolutions=min_revolutions,
                note="from " + ", ".join(f.name for f in files),
            )
            try:
                cal.save(out)
            except OSError as exc:
                fail(f"cannot write {out}: {exc.strerror or exc}")
        if json_out:
            echo_json(cal.to_dict())
        else:
            frac = cal.spacing_fraction - 1.0
            typer.echo(
                f"wrote {out}: {cal.pulses_per_rev} holes, {cal.revolutions} revolutions, "
                f"spacing error RMS {np.sqrt(np.mean(frac**2)) * 100:.3g} % "
                f"(max {np.max(np.abs(frac)) * 100:.3g} %), standard error "
                f"{np.mean(cal.std_error_rad) / (2 * np.pi / cal.pulses_per_rev) * 100:.2g} %"
            )
