"""Diagnosis command: ``iasmon diagnose FILE --sensor ... --baseline baseline.json``.

Reads a voltage trace, extracts the IAS and its components, computes the
feature vector (with the ripple index) and diagnoses it against a baseline.
``--json`` prints ``Diagnosis.to_dict()``:
``{"verdict", "crank_hz", "findings", "components", "ripple_index", "reason", "warnings",
"warning_codes", "conditions", "notes", "crack_assessable", "cylinder", "cylinder_reason", "fit",
"caveats", "explanation"}`` with the detectability, each finding's ``unit``, the plausibility hints
among the warnings (:func:`diagnostics.input_hints`) and a ``units`` map.

Exit status: 0 with a verdict; with ``--fail-on fault``, :data:`FAULT_EXIT` (1) when the
verdict is a fault (``misfire``, ``crack``, ``misfire+crack``; not ``baseline-mismatch``, which
makes no judgement); 2 for bad input.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from enum import StrEnum
from pathlib import Path
from typing import Any

import click

from diagnostics import (
    DEFAULT_RULE_PRESET,
    FAULT_VERDICTS,
    RULE_PRESETS,
    Baseline,
    Diagnosis,
    DiagnosticsWarning,
    Features,
    HoleCalibration,
    RuleConfig,
    detectability_fields,
    diagnose,
    feature_unit,
    rule_preset,
)
from service.cli._common import aligned, echo_json, fail, user_errors
from service.cli._params import PATH
from service.cli.extract import _channel, channel_option, rate_option, scale_option, sensor_option, trace_argument
from service.pipeline import analysis

__all__ = ["FAULT_EXIT", "FAULT_VERDICTS", "FailOn", "register", "trace_features"]

#: Exit status of ``--fail-on fault`` on a fault verdict (2 stays "bad input").
FAULT_EXIT = 1


class FailOn(StrEnum):
    """When ``iasmon diagnose`` exits non-zero on its verdict."""

    never = "never"
    fault = "fault"


def trace_features(file: Path, sensor: str, *, sample_rate_hz: float | None = None,
                   channel: str | None = None, scale_v: float | None = None,
                   cycle_reference_s: float | None = None,
                   calibration: HoleCalibration | None = None) -> Features:
    """Read ``file``, extract with the ``sensor`` preset (and ``calibration``) and return its features.

    As the service does; a commissioned baseline's ``encoder_calibration`` is the calibration.
    """
    return analysis.trace_features(file, spec=analysis.SensorSpec.of_preset(sensor),
                                   options={"sample_rate_hz": sample_rate_hz, "channel": _channel(channel),
                                            "scale_v": scale_v, "cycle_reference_s": cycle_reference_s},
                                   calibration=calibration)


def _load_rules(spec: str) -> RuleConfig:
    if spec in RULE_PRESETS:
        return rule_preset(spec)
    path = Path(spec)
    if not path.is_file():
        fail(f"--rules {spec!r} is neither a rule set ({', '.join(RULE_PRESETS)}) nor a file")
    try:
        data: Any = json.loads(path.read_text())
    except OSError as exc:
        fail(f"cannot read rules {path}: {exc.strerror or exc}")
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        fail(f"rules {path} are not valid JSON: {exc}")
    return RuleConfig.from_dict(data)


def _summary(d: Diagnosis, baseline: Baseline, hints: Sequence[tuple[str, str]] = ()) -> str:
    """The verdict line (with the cylinder and the caveats), every sentence, then the aligned findings table."""
    verdict = d.verdict + (f" (cylinder {d.cylinder})" if d.cylinder is not None else "")
    if d.caveats:
        verdict += f", order-domain verdict with {len(d.caveats)} caveat{'s' if len(d.caveats) > 1 else ''}"
    lines = [f"verdict      {verdict}",
             f"crankshaft   {d.crank_hz:.4f} Hz",
             f"baseline     {baseline.asset} / {baseline.sensor} "
             f"({baseline.provenance.source}, {baseline.speed_range_hz[0]:g}–"
             f"{baseline.speed_range_hz[1]:g} Hz)"]
    if baseline.encoder_calibration is not None:
        lines.append("encoder      extracted with the baseline's self-calibration "
                     f"({baseline.encoder_calibration.revolutions} revolutions)")
    lines += [f"caveat       {c}" for c in d.caveats]
    if d.reason:
        lines.append(f"reason       {d.reason}")
    lines += [f"warning      {w} [{c}]" for w, c in zip(d.warnings, d.warning_codes, strict=True)]
    lines += [f"warning      {w} [{c}]" for c, w in hints]
    lines += [f"condition    {c}" for c in d.conditions]
    lines += [f"note         {n}" for n in d.notes]
    lines += [f"{'why' if i == 0 else '':<12} {s}" for i, s in enumerate(d.explanation)]
    if d.findings:
        rows = [[f.rule, f.feature, f"{f.value:.4g}", f"{f.band.min:.4g}", f"{f.band.max:.4g}", f"{f.threshold:.4g}",
                 f.direction, "yes" if f.exceeded else "no", feature_unit(f.feature)] for f in d.findings]
        lines += aligned(["rule", "feature", "value", "band min", "band max", "threshold", "direction", "exceeded",
                          "unit"], rows, right=(2, 3, 4, 5))
    return "\n".join(lines)


@click.command("diagnose")
@trace_argument
@click.option("--baseline", type=PATH, required=True, help="Baseline JSON.")
@sensor_option
@rate_option
@channel_option
@scale_option
@click.option("--rules", default=DEFAULT_RULE_PRESET,
              help="Rule set (paper, sideband) or a rule configuration JSON file.")
@click.option("--json", "json_out", is_flag=True, help="Print JSON.")
@click.option("--fail-on", type=click.Choice([m.value for m in FailOn]), default=FailOn.never.value,
              help=f"'fault': exit {FAULT_EXIT} on a misfire or crack verdict "
                   "(after printing it); 'never': exit 0 whatever the verdict.")
@click.option("--cycle-reference-s", type=float,
              help="An instant (s from the trace's start) at which cylinder 1 is at TDC (a TDC or cam "
                   "mark; either of its two TDCs): the misfiring cylinder is then named.")
def diagnose_cmd(file: Path, baseline: Path, sensor: str, sample_rate_hz: float | None, channel: str | None,
                 scale_v: float | None, rules: str, json_out: bool, fail_on: str,
                 cycle_reference_s: float | None) -> None:
    """Diagnose a recording against the normal bands of its speed: misfire, crack or normal."""
    with user_errors():
        bl = Baseline.load(baseline)
        if bl.sensor != sensor:
            fail(f"the baseline is for sensor {bl.sensor!r}, the recording is from {sensor!r}")
        config = _load_rules(rules)
        spec = analysis.SensorSpec.of_preset(sensor)
        trace, extraction = analysis.read_and_extract(
            file, spec, {"sample_rate_hz": sample_rate_hz, "channel": _channel(channel), "scale_v": scale_v},
            calibration=bl.encoder_calibration)
        feats = analysis.extraction_features(extraction, spec, cycle_reference_s)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)  # reported from result.warnings
            result = diagnose(feats, bl, rules=config)
        detectability = detectability_fields(bl, config, result.crank_hz)
        hints = analysis.record_hints(trace, extraction, spec, bl, rate_given=sample_rate_hz is not None)
    if json_out:
        out = analysis.add_hints({**result.to_dict(), **detectability}, hints)
        out["findings"] = analysis.with_units(out["findings"])
        echo_json(out)
    else:
        click.echo(_summary(result, bl, hints))
        click.echo(f"detectable   {detectability['detectability']}")
    if FailOn(fail_on) is FailOn.fault and result.verdict in FAULT_VERDICTS:
        raise click.exceptions.Exit(FAULT_EXIT)


def register(app: click.Group) -> None:
    """Add ``diagnose`` to ``app``."""
    app.add_command(diagnose_cmd)
