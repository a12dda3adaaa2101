"""Report command: ``iasmon report TRACE --baseline BL.json --sensor S --out report.html``.

Diagnoses the trace against the baseline exactly as ``iasmon diagnose`` and the
service do, draws the figures of the service's report page (order spectrum with
the components, bands and thresholds, IAS waveform with the ripple index's
peaks and troughs, speed statistics) and writes them as one self-contained
HTML file: the uPlot build, the page script, the styles and the data are
inlined, so the file opens from disk with no network (for e-mail and archives).
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from diagnostics import DEFAULT_RULE_PRESET, RULE_PRESETS, Baseline
from service.cli._common import echo_json, fail, user_errors, writing
from service.cli._params import PATH
from service.cli.extract import _channel, channel_option, rate_option, scale_option, sensor_option
from service.pipeline import analysis

__all__ = ["register", "write_report"]


def write_report(trace: Path, baseline: Path, sensor: str, out: Path, *, sample_rate_hz: float | None = None,
                 channel: str | None = None, rules: str = DEFAULT_RULE_PRESET,
                 scale_v: float | None = None, calibration: Path | None = None) -> dict[str, object]:
    """Diagnose ``trace`` against ``baseline`` and write the report to ``out``; the verdict summary.

    ``calibration``: the JSON of ``iasmon model calibrate --json`` (the model calibrated to the machine);
    the report then shows it with the minimum detectable faults the baseline states per speed."""
    # the page's renderer (FastAPI's templates) and the figures only when a report is written, not for --help
    from service.pipeline.figures import calibration_view, report_figures
    from service.ui.render import report_context, standalone_report

    bl = Baseline.load(baseline)
    view = None
    if calibration is not None:
        try:
            summary = json.loads(calibration.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            fail(f"cannot read the calibration {calibration}: {exc}")
        meta = bl.metadata if isinstance(bl.metadata, dict) else {}
        view = calibration_view(summary, [{"sensor": bl.sensor, "baseline": baseline.name,
                                           "rows": meta.get("minimum_detectable") or []}])
        if view is None:
            fail(f"{calibration} is not a calibration (the JSON of iasmon model calibrate --json)")
    if bl.sensor != sensor:
        fail(f"the baseline is for sensor {bl.sensor!r}, the recording is from {sensor!r}")
    if rules not in RULE_PRESETS:
        fail(f"--rules must be one of {', '.join(RULE_PRESETS)}")
    spec = analysis.SensorSpec.of_preset(sensor)
    opts: analysis.ReadOptions = {"filename": trace.name, "sample_rate_hz": sample_rate_hz,
                                  "channel": _channel(channel), "scale_v": scale_v}
    result = analysis.analyse_trace(trace, spec=spec, baseline=bl.to_dict(), rules=rules, **opts)
    figures = report_figures(trace, spec=spec, options=opts, findings=result.findings)
    context = report_context(
        title=f"{trace.name} — {bl.asset} / {sensor}", verdict=result.verdict, crank_hz=result.crank_hz,
        findings=result.findings, detail=result.diagnosis, figures=figures,
        baseline={"id": baseline.name, "url": None, "source": bl.provenance.source, "asset": bl.asset,
                  "sensor": bl.sensor, "created_at": bl.provenance.created_at},
        calibration=view,
    )
    html = standalone_report(context)
    with writing(out):
        out.write_text(html, encoding="utf-8")
    d = result.diagnosis
    return {"verdict": result.verdict, "crank_hz": result.crank_hz, "out": str(out), "bytes": len(html.encode()),
            "reason": d.get("reason"), "notes": list(d.get("notes") or []), "cylinder": d.get("cylinder"),
            "caveats": list(d.get("caveats") or []), "conditions": list(d.get("conditions") or []),
            "warnings": list(d.get("warnings") or []), "warning_codes": list(d.get("warning_codes") or []),
            "explanation": list(d.get("explanation") or [])}


def _sentences(summary: dict[str, object]) -> list[str]:
    """The caveats, reason, warnings, conditions, notes and explanation printed under the verdict."""
    def listed(key: str) -> list[str]:
        value = summary.get(key)
        return [str(v) for v in value] if isinstance(value, list) else []

    codes = listed("warning_codes")
    warned = [f"warning: {w} [{codes[i]}]" if i < len(codes) else f"warning: {w}"
              for i, w in enumerate(listed("warnings"))]
    return ([f"caveat: {c}" for c in listed("caveats")]
            + ([str(summary["reason"])] if summary.get("reason") else []) + warned
            + [f"condition: {c}" for c in listed("conditions")] + listed("notes") + listed("explanation"))


@click.command("report")
@click.argument("trace", type=PATH, help="Voltage trace (CSV, NPY/NPZ, WAV, MAT, TDMS, HDF5).")
@click.option("--baseline", type=PATH, required=True, help="Baseline JSON.")
@click.option("--out", type=PATH, required=True, help="HTML file to write.")
@sensor_option
@rate_option
@channel_option
@scale_option
@click.option("--rules", default=DEFAULT_RULE_PRESET, help="Rule set (paper, sideband).")
@click.option("--json", "json_out", is_flag=True, help="Print JSON.")
@click.option("--calibration", type=PATH,
              help="The JSON of 'iasmon model calibrate --json': show the model calibrated to the "
                   "machine (parameters, residuals, a figure) and the baseline's minimum "
                   "detectable faults per speed.")
def report_cmd(trace: Path, baseline: Path, out: Path, sensor: str, sample_rate_hz: float | None,
               channel: str | None, scale_v: float | None, rules: str, json_out: bool,
               calibration: Path | None) -> None:
    """Write the diagnosis report of a trace as one self-contained HTML file."""
    with user_errors():
        summary = write_report(trace, baseline, sensor, out, sample_rate_hz=sample_rate_hz, channel=channel,
                               rules=rules, scale_v=scale_v, calibration=calibration)
    if json_out:
        echo_json(summary)
    else:
        cylinder = f" (cylinder {summary['cylinder']})" if summary.get("cylinder") else ""
        caveated = ", order-domain verdict with caveats" if summary.get("caveats") else ""
        click.echo(f"verdict {summary['verdict']}{cylinder}{caveated} · report written to {out} "
                   f"({summary['bytes']} bytes)")
        for line in _sentences(summary):
            click.echo(f"  {line}")


def register(app: click.Group) -> None:
    """Add ``report`` to ``app``."""
    app.add_command(report_cmd)
