"""Extraction commands: ``iasmon extract`` and ``iasmon calibrate-encoder``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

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
from service.cli._common import echo_json, fail, user_errors, writing
from service.cli._params import PATH

#: The sensor of the commands that read one trace, unless ``--sensor`` names another.
DEFAULT_SENSOR = "driven-encoder"
# The options the commands that read a trace share (click decorators, each declaring one option).
sensor_option = click.option("--sensor", default=DEFAULT_SENSOR, help=f"Sensor preset: {' | '.join(SENSOR_PRESETS)}.")
pulses_option = click.option("--pulses-per-rev", type=int, help="Holes/teeth per revolution (N).")
threshold_option = click.option("--threshold-v", type=float, help="Fixed trigger level, V.")
adaptive_option = click.option("--adaptive-threshold", is_flag=True, help="Follow the signal's envelope (mid-level).")
hysteresis_option = click.option("--hysteresis-v", type=float, help="Full width of the hysteresis band, V.")
crank_ratio_option = click.option("--crank-ratio", type=float,
                                  help="Crankshaft over sensor-shaft frequency (47/22, 1).")
rate_option = click.option("--sample-rate-hz", type=float, help="Sample rate, Hz, for files that do not store it.")
channel_option = click.option("--channel", help="Channel name or 0-based index.")
scale_option = click.option("--scale-v", type=click.FloatRange(min=0.0),
                            help="Volts at full scale, for files of integer samples (ADC counts, PCM WAV).")
#: The argument of the commands that read one trace.
trace_argument = click.argument("file", type=PATH, help="Voltage trace (CSV, NPY/NPZ, WAV, MAT, TDMS, HDF5).")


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
    with writing(path):
        np.savetxt(path, table, delimiter=",", header="time_s,ias_deg_s", comments="", fmt="%.9g")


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


@click.command("extract")
@trace_argument
@sensor_option
@pulses_option
@threshold_option
@adaptive_option
@hysteresis_option
@crank_ratio_option
@rate_option
@channel_option
@scale_option
@click.option("--calibration", type=PATH, help="Per-hole calibration JSON (calibrate-encoder).")
@click.option("--ias-out", type=PATH, help="Write the uniform IAS as CSV here.")
@click.option("--order-map", "order_map_out", type=PATH,
              help="Write the order map (amplitude vs speed) as .csv or .npz here.")
@click.option("--json", "json_out", is_flag=True, help="Print JSON.")
def extract_cmd(file: Path, sensor: str, pulses_per_rev: int | None, threshold_v: float | None,
                adaptive_threshold: bool, hysteresis_v: float | None, crank_ratio: float | None,
                sample_rate_hz: float | None, channel: str | None, scale_v: float | None, calibration: Path | None,
                ias_out: Path | None, order_map_out: Path | None, json_out: bool) -> None:
    """Instantaneous angular speed and its components from a recorded voltage trace."""
    with user_errors():
        config = _sensor(
            sensor, pulses_per_rev, threshold_v, adaptive_threshold, hysteresis_v, crank_ratio
        )
        cal = HoleCalibration.load(calibration) if calibration is not None else None
        trace = read_trace(file, sample_rate_hz=sample_rate_hz, channel=_channel(channel), scale_v=scale_v)
        result = extract(trace, config, calibration=cal)
        if order_map_out is not None:
            with writing(order_map_out):
                result.order_map().save(order_map_out)
    if ias_out is not None:
        _write_ias(ias_out, result)
    if json_out:
        echo_json(result.to_dict())
    else:
        click.echo(_summary(result))


@click.command("calibrate-encoder")
@click.argument("files", nargs=-1, required=True, type=PATH, help="Reference recording(s) of the same encoder.")
@click.option("--out", type=PATH, required=True, help="Calibration JSON to write.")
@sensor_option
@pulses_option
@threshold_option
@adaptive_option
@hysteresis_option
@rate_option
@channel_option
@scale_option
@click.option("--min-revolutions", type=int, default=20, help="Fewest revolutions accepted.")
@click.option("--json", "json_out", is_flag=True, help="Print the calibration.")
def calibrate_cmd(files: tuple[Path, ...], out: Path, sensor: str, pulses_per_rev: int | None,
                  threshold_v: float | None, adaptive_threshold: bool, hysteresis_v: float | None,
                  sample_rate_hz: float | None, channel: str | None, scale_v: float | None, min_revolutions: int,
                  json_out: bool) -> None:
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
        with writing(out):
            cal.save(out)
    if json_out:
        echo_json(cal.to_dict())
    else:
        frac = cal.spacing_fraction - 1.0
        click.echo(
            f"wrote {out}: {cal.pulses_per_rev} holes, {cal.revolutions} revolutions, "
            f"spacing error RMS {np.sqrt(np.mean(frac**2)) * 100:.3g} % "
            f"(max {np.max(np.abs(frac)) * 100:.3g} %), standard error "
            f"{np.mean(cal.std_error_rad) / (2 * np.pi / cal.pulses_per_rev) * 100:.2g} %"
        )


def register(app: click.Group) -> None:
    """Add ``extract`` and ``calibrate-encoder`` to ``app``."""
    app.add_command(extract_cmd)
    app.add_command(calibrate_cmd)
