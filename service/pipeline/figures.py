"""The figures of a diagnosis report, as plain data: order spectrum, IAS waveform, speed statistics.

:func:`report_figures` reads and extracts a trace once (as the diagnosis does) and
returns what the report pages plot:

- the order spectrum: the single-sided amplitude spectrum of the IAS fluctuation
  (°/s, :func:`diagnostics.spectrum.amplitude_spectrum`, Hann) against crank
  order f/f_crank from 0.1 order,
  min/max-decimated, with every diagnostic component (``0.5x`` … ``5x``,
  ``1fd`` … ``10fd``) at its order, its measured amplitude and — where a rule
  judged it — the band and threshold of the finding;
- the IAS waveform over a few engine cycles (one cycle = two crank revolutions)
  with the smooth waveform and its prominent peaks and troughs, the ones the
  ripple index is measured around (:func:`diagnostics.smooth_waveform`);
- speed statistics of the record, its wander from the extraction's
  :class:`diagnostics.SpeedStatistics`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from diagnostics import COMPONENT_LABELS, Extraction, amplitude_spectrum, default_cutoff_order, smooth_waveform
from service.pipeline.analysis import ReadOptions, SensorSpec, decimate_minmax, read_and_extract, unsteady_order_map
from service.pipeline.plain import plain

__all__ = ["calibration_svg", "calibration_view", "component_order", "report_figures"]

#: Lowest order of the plotted spectrum (below it: the speed wander and the window's DC leakage).
_MIN_ORDER = 0.1


def component_order(label: str, driven_ratio: float) -> float:
    """Crank order of a component label: ``k x`` → k, ``n fd`` → n·Np/Ng.

    Examples
    --------
    >>> component_order("0.5x", 22 / 47), round(component_order("5fd", 22 / 47), 4)
    (0.5, 2.3404)
    """
    if label.endswith("fd"):
        return float(label[:-2]) * driven_ratio
    if label.endswith("x"):
        return float(label[:-1])
    raise ValueError(f"not a component label: {label!r}")


# Over 80 lines with its docstring; the body is about 60 lines.
def report_figures(path: Path, *, spec: SensorSpec, options: ReadOptions | None = None,
                   findings: list[dict[str, Any]] | None = None, cycles: int = 4, max_order: float = 12.0,
                   max_points: int = 20000, admit: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Order spectrum, IAS waveform and speed statistics of one trace (see the module docstring).

    Parameters
    ----------
    path : pathlib.Path
        The trace file.
    spec : SensorSpec
        The sensor it was recorded with.
    options : ReadOptions, optional
        Reader options.
    findings : list of dict, optional
        The diagnosis findings (``Finding.to_dict()``); their bands and thresholds are drawn.
    cycles : int
        Engine cycles (two crank revolutions each) of waveform shown.
    max_order : float
        Highest crank order of the spectrum.
    max_points : int
        Most points of the decimated spectrum.
    admit : callable, optional
        Called with the decoded sample count before the extraction (a memory admission,
        :func:`~service.pipeline.analysis.read_and_extract`).

    Returns
    -------
    dict
        ``crank_hz``, ``shaft_hz``, ``speed``, ``quality``, ``spectrum``
        (``orders``, ``amps_deg_s``, ``resolution_orders``), ``components`` and
        ``waveform`` (``time_s``, ``ias_deg_s``, ``smooth_deg_s``, ``peaks``,
        ``troughs`` as [time_s, deg_s] pairs, ``cycles``, ``cutoff_order``).
    """
    _, ex = read_and_extract(path, spec, options or {}, admit=admit)
    crank = float(ex.crank_hz)
    rate = float(ex.ias_sample_rate_hz)
    w = np.asarray(ex.ias_deg_s, dtype=float)
    t = np.asarray(ex.ias_time_s, dtype=float)

    freqs, amps = amplitude_spectrum(w - float(np.mean(w)), rate)
    orders = np.asarray(freqs, dtype=float) / crank
    keep = (orders <= max_order) & (orders >= _MIN_ORDER)
    o_d, a_d = decimate_minmax(orders[keep], np.asarray(amps, dtype=float)[keep], max_points)

    by_feature = {f.get("feature"): f for f in findings or [] if isinstance(f, dict)}
    comps = []
    for label in COMPONENT_LABELS:
        if label not in ex.components:
            continue
        f = by_feature.get(label)
        comps.append({
            "label": label, "order": component_order(label, spec.driven_ratio),
            "freq_hz": component_order(label, spec.driven_ratio) * crank,
            "value_deg_s": ex.components[label],
            "band": None if f is None else f.get("band"),
            "threshold": None if f is None else f.get("threshold"),
            "rule": None if f is None else f.get("rule"),
            "exceeded": None if f is None else f.get("exceeded"),
        })

    limit_hz = float(getattr(ex.quality, "harmonic_limit_hz", None) or 0.45 * rate)
    cutoff = default_cutoff_order(limit_hz / crank, gear_ratio=spec.driven_ratio)
    wave = smooth_waveform(w, rate, crank, cutoff_order=cutoff)
    smooth = wave.smooth_deg_s
    span = round(cycles * 2.0 * rate / crank)
    edge = wave.edge_samples  # shown from where the extrema are searched
    start = edge if w.size > edge + span else 0
    stop = min(w.size, start + span)
    sel = slice(start, stop)
    p, q = (idx[(idx >= start) & (idx < stop)] for idx in (wave.peaks, wave.troughs))
    speed = _speed_figures(ex, w, t)
    out = {
        "crank_hz": crank,
        "shaft_hz": float(ex.shaft_hz),
        "driven_ratio": spec.driven_ratio,
        "speed": speed,
        # the order-tracked speed statistics (min, max, drift, wander, trend) and, for a
        # record whose speed is not steady, its order map (components against crank speed)
        "speed_statistics": None if ex.speed is None else ex.speed.to_dict(),
        "order_map": unsteady_order_map(ex),
        "quality": ex.quality.to_dict(),
        "spectrum": {"orders": o_d, "amps_deg_s": a_d,
                     "resolution_orders": float(freqs[1] - freqs[0]) / crank if len(freqs) > 1 else None},
        "components": comps,
        "waveform": {
            "time_s": t[sel], "ias_deg_s": w[sel], "smooth_deg_s": smooth[sel],
            "peaks": [[float(t[i]), float(smooth[i])] for i in p],
            "troughs": [[float(t[i]), float(smooth[i])] for i in q],
            "cycles": cycles, "cutoff_order": cutoff,
        },
    }
    return dict(plain(out))


def _speed_figures(ex: Extraction, w: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    """Speed, IAS range and the record's length; the wander is the extraction's own.

    ``wander_percent`` is the slow speed's range, max - min over the mean, of
    :class:`diagnostics.SpeedStatistics` (NaN for a record too short for it).
    """
    crank = float(ex.crank_hz)
    mean = float(np.mean(w))
    return {
        "crank_hz": crank,
        "shaft_hz": float(ex.shaft_hz),
        "crank_rpm": crank * 60.0,
        "ias_mean_deg_s": mean,
        "ias_std_deg_s": float(np.std(w)),
        "ias_min_deg_s": float(np.min(w)),
        "ias_max_deg_s": float(np.max(w)),
        "fluctuation_pp_deg_s": float(np.max(w) - np.min(w)),
        "wander_percent": math.nan if ex.speed is None else 100.0 * float(ex.speed.range),
        "duration_s": float(t[-1] - t[0]) if t.size > 1 else 0.0,
        "crank_revolutions": float((t[-1] - t[0]) * crank) if t.size > 1 else 0.0,
    }


#: Colours of the speeds in the calibration figure (cycled).
_SPEED_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


def calibration_svg(residuals: list[dict[str, Any]], *, size: int = 360) -> str:
    """Fitted against measured order amplitudes of a calibration, one colour per speed, as an SVG.

    ``residuals``: the calibration's rows (``crank_hz``, ``feature``, ``measured``, ``model``, ``unit``);
    the amplitude rows (``unit`` °/s) are drawn on log axes with the 1:1 line (a perfect fit lies on it)
    and lines of ±10 %. Empty string when no row is an amplitude.
    """
    from html import escape

    pts = [(float(r["crank_hz"]), str(r["feature"]), float(r["measured"]), float(r["model"]))
           for r in residuals if r.get("unit") != "deg" and isinstance(r.get("measured"), int | float)
           and isinstance(r.get("model"), int | float) and r["measured"] > 0 and r["model"] > 0]
    if not pts:
        return ""
    lo = math.log10(min(min(p[2], p[3]) for p in pts)) - 0.1
    hi = math.log10(max(max(p[2], p[3]) for p in pts)) + 0.1
    pad, w = 48, size - 60

    def x(v: float) -> float:
        return pad + w * (math.log10(v) - lo) / (hi - lo)

    def y(v: float) -> float:
        return 12 + w * (hi - math.log10(v)) / (hi - lo)

    speeds = sorted({round(p[0], 1) for p in pts})
    colour = {s: _SPEED_COLOURS[i % len(_SPEED_COLOURS)] for i, s in enumerate(speeds)}
    a, b = 10 ** lo, 10 ** hi
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" class="calibration-figure" width="{size + 110}" '
           f'height="{size}" viewBox="0 0 {size + 110} {size}" role="img" '
           f'aria-label="fitted against measured order amplitudes, per speed">',
           f'<rect x="{pad}" y="12" width="{w}" height="{w}" fill="none" stroke="#999"/>',
           f'<line x1="{x(a):.1f}" y1="{y(a):.1f}" x2="{x(b):.1f}" y2="{y(b):.1f}" stroke="#333"/>']
    for f in (1.1, 1 / 1.1):
        out.append(f'<line x1="{x(a):.1f}" y1="{y(a * f):.1f}" x2="{x(b / f):.1f}" y2="{y(b):.1f}" '
                   'stroke="#aaa" stroke-dasharray="4 3"/>' if f > 1 else
                   f'<line x1="{x(a / f):.1f}" y1="{y(a):.1f}" x2="{x(b):.1f}" y2="{y(b * f):.1f}" '
                   'stroke="#aaa" stroke-dasharray="4 3"/>')
    for k in range(math.ceil(lo), math.floor(hi) + 1):
        out.append(f'<text x="{x(10**k):.1f}" y="{12 + w + 14}" font-size="10" text-anchor="middle">1e{k}</text>')
        out.append(f'<text x="{pad - 4}" y="{y(10**k) + 3:.1f}" font-size="10" text-anchor="end">1e{k}</text>')
    out.append(f'<text x="{pad + w / 2}" y="{size - 4}" font-size="11" text-anchor="middle">measured, °/s</text>')
    out.append(f'<text x="12" y="{12 + w / 2}" font-size="11" text-anchor="middle" '
               f'transform="rotate(-90 12 {12 + w / 2})">fitted model, °/s</text>')
    for hz, feat, meas, mod in pts:
        c = colour[round(hz, 1)]
        out.append(f'<circle cx="{x(meas):.1f}" cy="{y(mod):.1f}" r="3.5" fill="{c}" fill-opacity="0.8">'
                   f'<title>{escape(feat)} at {hz:.1f} Hz: measured {meas:.4g}, model {mod:.4g} '
                   f'({100 * (mod / meas - 1):+.1f} %)</title></circle>')
    for i, s in enumerate(speeds):
        out.append(f'<circle cx="{size - 2}" cy="{24 + 16 * i}" r="4" fill="{colour[s]}"/>'
                   f'<text x="{size + 6}" y="{28 + 16 * i}" font-size="11">{s:g} Hz</text>')
    out.append(f'<text x="{size - 6}" y="{28 + 16 * len(speeds)}" font-size="10">dashed: ±10 %</text>')
    out.append("</svg>")
    return "".join(out)


def calibration_view(summary: Any, detectable: list[dict[str, Any]] | None = None) -> dict[str, Any] | None:
    """What a page or a report shows of a model calibrated to the machine; None without a calibration.

    ``summary``: the calibration's plain form (the job's ``asset.params["calibration"]`` or
    ``MachineCalibration.to_dict()``); ``detectable``: ``{"sensor", "baseline", "rows"}`` (and optionally
    ``"baseline_url"``) per baseline
    whose ``metadata["minimum_detectable"]`` rows (:class:`diagnostics.Detectability` plain forms)
    state the machine's minimum detectable faults per speed. Gives the parameter rows (start, fitted,
    one sigma in %, set by the recordings or the prior, provenance), the residuals' RMS per speed and
    sensor, the not-identifiable parameters, the notes, the stated faults and :func:`calibration_svg`.
    """
    if not isinstance(summary, dict) or not isinstance(summary.get("values"), dict):
        return None
    values, start = summary["values"], summary.get("start") or {}
    sigma, by = summary.get("sigma_log") or {}, summary.get("determined_by") or {}
    provenance = summary.get("provenance") or {}
    if not provenance and isinstance(summary.get("parameters"), dict):
        provenance = {k: _source_in(summary["parameters"], k) for k in values}
    params = [{"key": k, "start": start.get(k), "fitted": v,
               "sigma_pct": None if sigma.get(k) is None else 100.0 * (math.exp(float(sigma[k])) - 1.0),
               "set_by": by.get(k, "?"), "provenance": provenance.get(k) or ""} for k, v in values.items()]
    residuals = [r for r in summary.get("residuals") or [] if isinstance(r, dict)]
    per: dict[tuple[str, float], list[float]] = {}
    for r in residuals:
        if r.get("unit") != "deg" and isinstance(r.get("relative_error"), int | float):
            key = (str(r.get("sensor")), round(float(r["crank_hz"]), 1))
            per.setdefault(key, []).append(float(r["relative_error"]))
    speeds = [{"sensor": s, "crank_hz": hz, "features": len(e),
               "rms_pct": 100.0 * math.sqrt(sum(x * x for x in e) / len(e)), "worst_pct": 100.0 * max(e, key=abs)}
              for (s, hz), e in sorted(per.items())]
    stated = []
    for d in detectable or []:
        for row in d.get("rows") or []:
            if isinstance(row, dict) and isinstance(row.get("crank_hz"), int | float):
                stated.append({"sensor": d.get("sensor"), "baseline": d.get("baseline"),
                               "baseline_url": d.get("baseline_url"), **row})
    view: dict[str, Any] = plain({
        "parameters": params, "rms_log_residual_pct": 100.0 * float(summary.get("rms_log_residual") or 0.0),
        "chi2_reduced": summary.get("chi2_reduced"), "speeds": speeds, "notes": list(summary.get("notes") or []),
        "not_identifiable": [{"key": k, "reason": (v or {}).get("reason", "")}
                             for k, v in (summary.get("identifiability") or {}).items()],
        "started_from": summary.get("started_from"), "recordings": len(summary.get("recording_ids")
                                                                        or summary.get("records") or []),
        "created_at": summary.get("created_at"), "detectable": stated, "svg": calibration_svg(residuals),
    })
    return view


def _source_in(parameters: dict[str, Any], key: str) -> str:
    """The ``source`` of ``group.field`` in a parameter file's plain form, or ''."""
    group, _, name = key.partition(".")
    entry = (parameters.get(group) or {}).get(name) if isinstance(parameters.get(group), dict) else None
    return str(entry.get("source", "")) if isinstance(entry, dict) else ""
