"""Jinja2 rendering of the UI pages and of the self-contained report file.

Templates live in ``service/ui/templates``, static assets (the page script, the
style sheet and the vendored uPlot build) in ``service/ui/static``, both package
data. :func:`report_context` turns a diagnosis and its figures into what the
report template shows (the findings table with units); :func:`standalone_report`
renders the report as one HTML file with every script, style and datum inlined.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from jinja2 import Environment, FileSystemLoader, select_autoescape
from markupsafe import Markup

from diagnostics import FAULT_VERDICTS, VERDICTS, explain_plain, severity_words
from service.store.trends import feature_unit

__all__ = ["STATIC_DIR", "TEMPLATE_DIR", "env", "json_script", "report_context", "standalone_report"]

UI_DIR = Path(__file__).resolve().parent
TEMPLATE_DIR = UI_DIR / "templates"
STATIC_DIR = UI_DIR / "static"
#: Files the pages load, in order (the report file inlines the same).
SCRIPTS = ("vendor/uplot/uPlot.iife.min.js", "iasmon.js")
STYLES = ("vendor/uplot/uPlot.min.css", "iasmon.css")


def json_script(data: Any) -> Markup:
    """JSON safe to put inside ``<script type="application/json">`` (no ``</script>`` breakout).

    Examples
    --------
    >>> str(json_script({"a": "</script>"}))
    '{"a":"\\\\u003c/script\\\\u003e"}'
    """
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return Markup(text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026"))


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


@cache
def env() -> Environment:
    """The template environment (autoescaped HTML)."""
    e = Environment(loader=FileSystemLoader(str(TEMPLATE_DIR)), autoescape=select_autoescape(["html"]),
                    trim_blocks=True, lstrip_blocks=True)
    e.filters["fmt"] = _fmt
    e.filters["json_script"] = json_script
    # the page script's verdict list, served from the one definition (diagnostics.verdicts)
    e.globals["verdicts"] = list(VERDICTS)
    e.globals["fault_verdicts"] = sorted(FAULT_VERDICTS)
    return e




def report_context(*, title: str, verdict: str, crank_hz: float | None, findings: list[dict[str, Any]],
                   detail: dict[str, Any], figures: dict[str, Any] | None, figures_error: str | None = None,
                   baseline: dict[str, Any] | None = None, recording: dict[str, Any] | None = None,
                   download_url: str | None = None, alarm_note: str | None = None,
                   calibration: dict[str, Any] | None = None) -> dict[str, Any]:
    """What the report template shows.

    Parameters
    ----------
    title : str
        Heading of the report.
    verdict : str
        The diagnosis verdict.
    crank_hz : float or None
        Measured crank speed, Hz.
    findings : list of dict
        ``Finding.to_dict()`` of every check.
    detail : dict
        The rest of the diagnosis (``warnings``, ``reason``, ``notes``, ``conditions``, ``caveats``,
        ``cylinder``, ``explanation``, ``components``, ``ripple_index``); a diagnosis stored without its
        ``explanation`` gets one built from its findings (:func:`diagnostics.explain_plain`).
    figures : dict or None
        :func:`service.pipeline.figures.report_figures` of the trace (None: not available).
    figures_error : str, optional
        Why the figures are missing.
    baseline : dict, optional
        ``{"id", "url", "source", "asset", "sensor", "created_at"}`` of the baseline judged against.
    recording : dict, optional
        ``{"id", "asset", "sensor", "recorded_at", "filename", "sha256", "size_bytes"}``.
    download_url : str, optional
        Where the raw trace is downloaded.
    alarm_note : str, optional
        What a caveated fault verdict did to the alarms (the service's setting), shown with the caveats.
    calibration : dict, optional
        :func:`service.pipeline.figures.calibration_view` of the model calibrated to the machine.
    """
    rows = []
    for f in findings:
        band = f.get("band") or {}
        feature = str(f.get("feature", ""))
        rows.append({
            "rule": f.get("rule"), "feature": feature, "unit": feature_unit(feature), "value": f.get("value"),
            "band_min": band.get("min"), "band_max": band.get("max"), "threshold": f.get("threshold"),
            "margin": f.get("margin"), "direction": f.get("direction"), "exceeded": bool(f.get("exceeded")),
            "severity": (severity_words(f.get("severity"), feature) or "–").removeprefix("severity: "),
        })
    return {
        "title": title, "verdict": verdict, "crank_hz": crank_hz, "rows": rows,
        "warnings": list(detail.get("warnings") or []), "reason": detail.get("reason"),
        "warning_codes": list(detail.get("warning_codes") or []),
        "notes": [str(n) for n in detail.get("notes") or []],
        "conditions": [str(c) for c in detail.get("conditions") or []],
        "caveats": [str(c) for c in detail.get("caveats") or []],
        "cylinder": detail.get("cylinder"), "cylinder_reason": detail.get("cylinder_reason"),
        "explanation": list(explain_plain({**detail, "verdict": verdict, "crank_hz": crank_hz}, findings)),
        "detectability": detail.get("detectability"),
        "ripple_index": detail.get("ripple_index"), "figures": figures, "figures_error": figures_error,
        "baseline": baseline, "recording": recording, "download_url": download_url, "alarm_note": alarm_note,
        "calibration": calibration,
    }


def standalone_report(context: dict[str, Any]) -> str:
    """The report as one self-contained HTML document (inline scripts, styles and data)."""
    scripts = [Markup((STATIC_DIR / s).read_text(encoding="utf-8").replace("</script", "<\\/script"))
               for s in SCRIPTS]
    styles = [Markup((STATIC_DIR / s).read_text(encoding="utf-8")) for s in STYLES]
    return env().get_template("report_file.html").render(report=context, inline_scripts=scripts,
                                                         inline_styles=styles)
