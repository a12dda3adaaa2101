"""Baseline commands: the ``iasmon baseline`` group.

``iasmon baseline from-recordings FILE... --sensor ... --out baseline.json``
commissions a baseline from the machine's own healthy recordings (nearest grid
speed within a tolerance, tolerance-interval bands, the encoder's hole spacing
estimated from the same records; see "Commissioning" in ``docs/diagnosis.md``). Other builders (``simulate``) attach to
:data:`baseline_app`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
from tqdm import tqdm

from diagnostics import (
    DEFAULT_CONFIDENCE,
    DEFAULT_COVERAGE,
    DEFAULT_GRID_HZ,
    Baseline,
    CommissioningRecord,
    Provenance,
    SeverityModel,
    ToleranceSpec,
    Trace,
    commission_baseline,
    read_trace,
    sensor_config,
)
from service.cli._common import (
    backlash_option,
    echo_json,
    fail,
    mean_load_option,
    progress_disable,
    user_errors,
    writing,
)
from service.cli._params import PATH, Group
from service.cli.extract import _channel, channel_option, rate_option, scale_option, sensor_option

baseline_app = Group("baseline", help="Build normal-condition baselines.", no_args_is_help=True)


def _speeds(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        speeds = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        fail(f"--grid-hz must be comma-separated numbers, got {text!r}")
    if not speeds:
        fail("--grid-hz is empty")
    return speeds


def _summary(bl: Baseline, out: Path) -> str:
    lines = [f"wrote {out}: {bl.asset} / {bl.sensor}, {len(bl.grid)} grid speed(s), "
             f"covering {bl.speed_range_hz[0]:.3f}–{bl.speed_range_hz[1]:.3f} Hz"]
    for g in bl.grid:
        half = g.bands.get("0.5x")
        extra = f", 0.5x [{half.min:.4g}, {half.max:.4g}] deg/s" if half else ""
        count = max(b.count for b in g.bands.values())
        lines.append(f"  {g.crank_hz:8.3f} Hz  {count} recordings{extra}")
    detectable = [f"  detectable at {d['crank_hz']:.3f} Hz: " + _detectable_words(d)
                  for d in bl.metadata.get("minimum_detectable", [])]
    if "tolerance" in bl.metadata:
        return "\n".join(lines[:1] + _coverage(bl) + detectable)
    lines += detectable
    grouping = bl.metadata.get("grouping", {})
    if grouping.get("dropped_crank_hz"):
        lines.append(f"  left out (no grid speed within tolerance): "
                     f"{', '.join(f'{s:.3f}' for s in grouping['dropped_crank_hz'])} Hz")
    if grouping.get("skipped_grid_hz"):
        lines.append(f"  grid speeds with too few recordings: "
                     f"{', '.join(f'{s:.3f}' for s in grouping['skipped_grid_hz'])} Hz")
    return "\n".join(lines)


def _detectable_words(d: dict[str, Any]) -> str:
    from diagnostics import Detectability

    return Detectability(**d).sentence().split(" the smallest detectable faults are ", 1)[-1]


def _save_and_report(bl: Baseline, out: Path, json_out: bool, *, unit: str = "recordings") -> None:
    """Write the baseline (a clean failure if the file cannot be written) and report it."""
    with writing(out):
        bl.save(out)
    if json_out:
        echo_json(bl.to_dict())
    else:
        click.echo(_summary(bl, out).replace("recordings", unit))


def _coverage(bl: Baseline) -> list[str]:
    """The commissioning's coverage and notes, one sentence a line."""
    lines = []
    tol = bl.metadata.get("tolerance")
    if isinstance(tol, dict):
        lines.append(f"  bands: two-sided normal tolerance intervals covering {100 * tol['coverage']:g} % of all "
                     f"healthy records with {100 * tol['confidence']:g} % confidence")
        for s in tol.get("speeds", []):
            line = f"  {s['crank_hz']:8.3f} Hz  {s['records']} records"
            if s.get("k_factor") is not None:
                line += f", k = {s['k_factor']:.3g}"
            if s.get("speed_fit"):
                line += " (linear speed fit)"
            lines.append(line)
        for s in tol.get("skipped", []):
            lines.append(f"  {s['crank_hz']:8.3f} Hz  refused: only {s['records']} record(s)")
        pooled = tol.get("pooled")
        if isinstance(pooled, dict):
            lines.append(f"  spread pooled over the speeds (nu = {pooled.get('dof')}), each speed's own centre; "
                         "the bands' edges are the rules' thresholds")
            for name, level in (pooled.get("relative_to") or {}).items():
                cover = (pooled.get("coverage") or {}).get(name)
                lines.append(f"  {name}: spread relative to {level}'s level at each speed"
                             + (f", its band covering {100 * cover:g} % of healthy records" if cover else ""))
        covered = tol.get("covered_hz")
        if isinstance(covered, list) and len(covered) == 2:
            lines.append(f"  judges records at {covered[0]:.3f}–{covered[1]:.3f} Hz (the outermost speeds ± the "
                         "grouping tolerance, their bands held flat); beyond: no-baseline")
    com = bl.metadata.get("commissioning")
    if isinstance(com, dict):
        lines.append(f"  encoder: {com['self_calibration']}")
        lines.append(f"  crack gate: {com['crack_gate']}")
    return lines


def _severity_from(spec: str, sensor: str) -> SeverityModel | None:
    """``reference``: the shipped reference baseline's; ``none``; or a baseline file's severity model."""
    if spec == "none":
        return None
    if spec == "reference":
        from service.pipeline.commissioning import reference_severity

        return reference_severity(sensor)
    source = Baseline.load(Path(spec))
    if source.sensor != sensor:
        fail(f"--severity-from {spec}: its baseline is for sensor {source.sensor!r}, not {sensor!r}")
    if source.severity is None:
        fail(f"--severity-from {spec}: that baseline has no severity tables (build it without --no-severity)")
    return source.severity


# Over 80 lines on purpose: its decorators are the command's option list; the body is about 35 lines.
@baseline_app.command("from-recordings")
@click.argument("files", nargs=-1, required=True, type=PATH, help="Healthy voltage traces of the machine.")
@click.option("--out", type=PATH, required=True, help="Baseline JSON to write.")
@sensor_option
@click.option("--asset", default="beta14-tmc40p", help="Engine + gearbox the baseline is for.")
@click.option("--grid-hz", help="Grid speeds, Hz, comma-separated (default: from the data); "
                                "each must have --min-count recordings.")
@click.option("--tolerance-hz", type=float, default=1.0, help="Largest distance to a grid speed, Hz.")
@click.option("--min-count", type=int, default=3, help="Fewest recordings per grid speed (at least 2).")
@click.option("--no-speed-correction", is_flag=True, help="Plain statistics inside each group.")
@click.option("--coverage", type=float, default=DEFAULT_COVERAGE,
              help="Proportion p of healthy records each band covers.")
@click.option("--confidence", type=float, default=DEFAULT_CONFIDENCE,
              help="Confidence γ with which the bands cover p.")
@click.option("--no-self-calibration", is_flag=True, help="Do not estimate the encoder's hole spacing.")
@click.option("--severity-from", default="none",
              help="Crack signatures gating the crack rule, re-based on this machine: 'none' "
                   "(ungated), 'reference' (the shipped reference baseline's), or a simulated "
                   "baseline JSON of this machine's sensor.")
@click.option("--model", help="Parameter file of the machine's calibrated model (iasmon model calibrate): "
                              "its misfire and crack signatures are simulated at the grid speeds and laid "
                              "onto the bands, and the minimum detectable faults stated.")
@rate_option
@channel_option
@scale_option
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "json_out", is_flag=True, help="Print the baseline as JSON.")
def from_recordings_cmd(files: tuple[Path, ...], out: Path, sensor: str, asset: str, grid_hz: str | None,
                        tolerance_hz: float, min_count: int, no_speed_correction: bool, coverage: float,
                        confidence: float, no_self_calibration: bool, severity_from: str, model: str | None,
                        sample_rate_hz: float | None, channel: str | None, scale_v: float | None, quiet: bool,
                        json_out: bool) -> None:
    """Commission a baseline of one machine from its own healthy recordings at several speeds.

    Bands are tolerance intervals for the number of records (--coverage, --confidence); the
    encoder's hole spacing is estimated from the same records and applied to every record
    diagnosed against the baseline.
    """
    from service.store.traces import file_sha256

    with user_errors():
        grid = _speeds(grid_hz)
        spec = ToleranceSpec(coverage=coverage, confidence=confidence)
        severity = _severity_from(severity_from, sensor)
        config = sensor_config(sensor)
        chan = _channel(channel)

        def loader(f: Path) -> Callable[[], Trace]:
            return lambda: read_trace(f, sample_rate_hz=sample_rate_hz, channel=chan, scale_v=scale_v)

        records = [CommissioningRecord(trace=loader(f), label=f.name) for f in files]
        provenance = Provenance(source="recordings", parameters={
            "files": [{"name": f.name, "sha256": file_sha256(f)} for f in files],
            "sample_rate_hz": sample_rate_hz, "channel": channel, "scale_v": scale_v})
        if model is not None and severity_from != "none":
            fail("give --model (signatures of the machine's calibrated model) or --severity-from, not both")
        with tqdm(total=100, desc="commissioning", unit="%", disable=progress_disable(quiet),
                  bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:
            bl = commission_baseline(records, config, asset=asset, sensor_name=sensor, tolerance=spec,
                                     grid_hz=grid, tolerance_hz=tolerance_hz, min_count=min_count,
                                     self_calibration=not no_self_calibration, severity=severity,
                                     provenance=provenance, speed_correction=not no_speed_correction,
                                     progress=lambda f: bar.update(round(100 * f) - bar.n))
        if model is not None:
            from service.pipeline.machine_signatures import with_machine_signatures
            from simulator import load_parameter_set

            params = load_parameter_set(model)
            with tqdm(total=100, desc="signatures", unit="%", disable=progress_disable(quiet)) as sig_bar:
                bl = with_machine_signatures(bl, params, progress=lambda f: sig_bar.update(round(100 * f) - sig_bar.n))
    _save_and_report(bl, out, json_out)


@baseline_app.command("simulate")
@click.option("--out", type=PATH, required=True, help="Baseline JSON to write.")
@click.option("--speeds-hz", default=",".join(f"{v:g}" for v in DEFAULT_GRID_HZ),
              help="Grid crank speeds, Hz, comma-separated.")
@click.option("--variants", type=int, default=20, help="Healthy variants per grid speed.")
@sensor_option
@click.option("--seed", type=int, default=0, help="Seed of every draw.")
@click.option("--parameters", help="paper (default), physical, identified or a file.")
@click.option("--asset", default="beta14-tmc40p", help="Engine + gearbox the baseline is for.")
@click.option("--duration-s", type=float, default=10.0, help="Record length of each variant, s.")
@click.option("--no-severity", is_flag=True, help="Skip the severity tables.")
@mean_load_option
@backlash_option
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "json_out", is_flag=True, help="Print the baseline as JSON.")
def simulate_cmd(out: Path, speeds_hz: str, variants: int, sensor: str, seed: int, parameters: str | None,
                 asset: str, duration_s: float, no_severity: bool, mean_load: str, backlash_um: float, quiet: bool,
                 json_out: bool) -> None:
    """Build a baseline from simulated normal-condition variants through the sensor chain.

    With ``--mean-load propeller --backlash-um 103`` every variant runs loaded, with the teeth
    free to separate: the machine as it runs, not the paper's unloaded linear mesh.
    """
    from service.pipeline.simulated import simulate_baseline
    from simulator import OperatingPoint, check_mean_load

    with user_errors():
        operating = OperatingPoint(mean_load=check_mean_load(mean_load), backlash_um=backlash_um)
        speeds = _speeds(speeds_hz) or []
        with tqdm(total=100, desc="baseline", unit="%", disable=progress_disable(quiet),
                  bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:
            bl = simulate_baseline({"asset": asset, "parameters": parameters}, sensor, speeds, variants, seed,
                                   lambda f: bar.update(round(100 * f) - bar.n), duration_s=duration_s,
                                   with_severity=not no_severity, operating=operating)
    _save_and_report(bl, out, json_out, unit="variants")


def register(app: click.Group) -> None:
    """Add the ``baseline`` group to ``app``."""
    app.add_command(baseline_app)
