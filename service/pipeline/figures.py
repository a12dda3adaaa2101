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

__all__ = ["component_order", "report_figures"]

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
