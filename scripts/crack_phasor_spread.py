"""How far a recorded crack's move of the first crack sideband's phasor strays from the calibrated model's.

The figure behind :data:`diagnostics.detectability.CRACK_PHASOR_SPREAD`, measured as
``scripts/crack_rise_spread.py`` measures the sideband index's: each machine of the off-reference
evaluation (:func:`service.pipeline.machines.draw_machine`, seed and sensor given) is commissioned from
its four records per speed and its model calibrated to them as in evaluation part (c)
(:class:`service.pipeline.calibrated_evaluation.CalibratedPlug`). At each commissioning speed,
rotation-crack recordings (10 s, other days than the commissioning's) are simulated at fixed mild
cracks (``--ratios``) and, with ``--levels``, at the crack the baseline states and at half its
stiffness loss. For each: the recorded move ``|W - H|`` of the first crack sideband's phasor (H the
baseline's healthy mean of W), the model's move ``|W(r) - W(1)|`` (the calibrated model's simulated
crack, :func:`diagnostics.severity.crack_phasor_move`), the healthy records' scatter of W per part and the
rule's threshold (:func:`diagnostics.detectability.crack_phasor_threshold`), the rule set's verdict against
the machine's calibrated baseline and the probability the baseline predicts
(:func:`diagnostics.crack_detection_at`).

The spread: of ``log(recorded / model move)`` over the recordings whose model move stands at least
``--min-snr`` times above the healthy scatter (there the record's scatter adds little to the recorded move;
below it a Rice law, not the log-normal, describes the move), read from its 10th and 90th percentiles,
``(p90 - p10) / (2 z_0.9)``, as the index's; split into its mean per (machine, speed, crack) — the model's
error — and the spread about it — the record's.

The recording's own noise (:data:`diagnostics.detectability.CRACK_PHASOR_NOISE_SPREADS`): each row keeps the
recording's noise at the sideband over the baseline's typical (``noise_ratio``); the report gives its
percentiles and the log-normals read from them (:func:`noise_spread`), and with ``--noise-check`` (rows and
``--cache``) each reading against the measured noise levels themselves at the cached baselines
(:func:`noise_check`). ``--compare`` (with ``--levels``) states each speed's level at the typical noise too
(no spread of the recording's own, the statement before it was integrated over) and records at both levels
and their halves, so before and after come from one run; ``--record-base`` chooses another set of days.

Run: ``python scripts/crack_phasor_spread.py --sensor driven-encoder --seed 2024 --machines 0-5 --out rows.json``
Measure on development seeds only (2024); the held-out seeds (317598555, 618293968) only judge.
Baselines are kept with ``--cache DIR`` (a second run with ``--levels`` then skips the calibration).
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

# the shared options and rows; rates: per level, recordings, cracks called, mean predicted
from crack_rise_spread import machine_numbers, rates, read_rows, study_parser

from diagnostics import Baseline, DiagnosticsWarning, crack_detection_at, diagnose, minimum_detectable, rule_preset
from diagnostics.detectability import RecordNoiseSpread, crack_phasor_noise_spread, crack_phasor_threshold
from diagnostics.phasor_rules import SIDEBAND_CHANGE_FEATURE
from diagnostics.severity import crack_phasor_move
from diagnostics.sidebands import SIDEBAND_NOISE_FEATURE, SIDEBAND_PHASOR_FEATURES
from service.pipeline.calibrated_evaluation import CalibratedPlug, half_crack
from service.pipeline.evaluation import without_cycle_reference
from service.pipeline.machines import COMMISSION_SPEEDS_HZ, draw_machine, machine_record
from service.pipeline.offreference import CRACK_MODEL, machine_cases
from service.pipeline.simulated import simulate_features
from simulator import load_parameter_set

#: First record number of these recordings (other days than the evaluation's and crack_rise_spread.py's).
RECORD_BASE = 300_000


def _baseline(m: Any, sensor: str, plug: CalibratedPlug, cache: Path | None) -> Baseline:
    path = None if cache is None else cache / f"{sensor}-{m.params.name}.json"
    if path is not None and path.exists():
        return Baseline.load(path)
    commission = [c for c in machine_cases(m, sensor) if c.role == "commission"]
    feats = [without_cycle_reference(f) for _, f in simulate_features([c.spec for c in commission], sensor)]
    bl = plug(feats, sensor, m.params.name)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        bl.save(path)
    return bl


def measure(sensor: str, seed: int, machines: list[int], repeats: int, ratios: list[float], *, levels: bool,
            cache: Path | None, record_base: int = RECORD_BASE, compare: bool = False) -> list[dict[str, Any]]:
    """One row per crack recording (module docstring)."""
    base = load_parameter_set(None)
    plug = CalibratedPlug(base=base)
    rules = rule_preset("sideband")
    rows: list[dict[str, Any]] = []
    warnings.simplefilter("ignore", DiagnosticsWarning)
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    # the statement as made (its noise spread measured for the sensor) and, with ``compare``, as it was
    # made before the recording's own noise was integrated over (no spread of it: the typical noise)
    statements: list[tuple[str, RecordNoiseSpread | None]] = [("", None)]
    if compare:
        statements.append((" (typical noise)", RecordNoiseSpread(log_sd=0.0)))
    noise_of = dict(statements)
    for index in machines:
        m = draw_machine(base, seed, index)
        bl = _baseline(m, sensor, plug, cache)
        specs: list[tuple[float, float, Any, str]] = []
        for speed in COMMISSION_SPEEDS_HZ:
            todo = [(f"{r:g}", r) for r in ratios]
            if levels:
                for suffix, noise in statements:
                    d = minimum_detectable(bl, rules, speed, noise_spread=noise)
                    stated = None if d is None else d.crack_stiffness_ratio
                    if stated is not None:
                        todo += [("at level" + suffix, stated), ("at half" + suffix, half_crack(stated))]
            for level, r in todo:
                for _ in range(repeats):
                    spec = machine_record(m, sensor, speed, record_base + len(specs), label="crack", severity=r,
                                          crack_model=CRACK_MODEL, crack_stiffness_ratio=r)
                    specs.append((speed, r, spec, level))
        by = {id(s[2]): s for s in specs}
        for spec, f in simulate_features([s[2] for s in specs], sensor):
            speed, r, _, level = by[id(spec)]
            f = without_cycle_reference(f)
            dx = diagnose(f, bl, rules=rules)
            moved = [x for x in dx.findings if x.feature == SIDEBAND_CHANGE_FEATURE]
            suffix = level[level.index(" ("):] if level.endswith(")") else ""
            row: dict[str, Any] = {"machine": index, "speed_hz": speed, "level": level, "ratio": r,
                                   "verdict": dx.verdict,
                                   "predicted": crack_detection_at(bl, rules, speed, r,
                                                                   noise_spread=noise_of.get(suffix)),
                                   "rule_threshold": moved[0].threshold if moved else None,
                                   "phasor_called": bool(moved and moved[0].exceeded)}
            bands = bl.bands_at(f.crank_hz)
            values = f.values()
            if bands is not None and bl.severity is not None and re_name in values and re_name in bands:
                th = crack_phasor_threshold(bands, rules.for_tolerance_bands() if bl.tolerance_intervals else rules)
                healthy = complex(bands[re_name].mean, bands[im_name].mean)
                row.update({"recorded_move": abs(complex(values[re_name], values[im_name]) - healthy),
                            "model_move": crack_phasor_move(bl.severity, r, speed),
                            "threshold": None if th is None else th.threshold,
                            "scatter": None if th is None else th.scatter})
            if bands is not None and SIDEBAND_NOISE_FEATURE in values and SIDEBAND_NOISE_FEATURE in bands:
                typical = bands[SIDEBAND_NOISE_FEATURE].mean
                row["noise_ratio"] = values[SIDEBAND_NOISE_FEATURE] / typical if typical > 0.0 else None
            rows.append(row)
        print(f"machine {index}: {len(specs)} recordings", file=sys.stderr, flush=True)
    return rows


def spreads(rows: list[dict[str, Any]], min_snr: float) -> dict[str, Any]:
    """Percentile and plain spread of log(recorded / model move), its model and record parts."""
    groups: dict[tuple[int, float, float], list[float]] = defaultdict(list)
    for r in rows:
        mm, rec, sc = r.get("model_move"), r.get("recorded_move"), r.get("scatter")
        if not mm or not rec or sc is None or mm < min_snr * sc:
            continue
        groups[(r["machine"], r["speed_hz"], round(r["ratio"], 4))].append(math.log(rec / mm))
    logs = [x for v in groups.values() for x in v]
    if len(logs) < 3:
        return {"recordings": len(logs)}
    p10, p90 = np.percentile(logs, [10, 90])
    z = statistics.NormalDist().inv_cdf(0.9)
    total = float(p90 - p10) / (2 * z)
    about = [x - float(np.mean(v)) for v in groups.values() if len(v) > 1 for x in v]
    n = float(np.mean([len(v) for v in groups.values()]))
    record = float(np.std(about, ddof=1)) * math.sqrt(n / (n - 1.0)) if len(about) > 1 and n > 1 else float("nan")
    return {"groups": len(groups), "recordings": len(logs), "median_log_ratio": float(np.median(logs)),
            "percentile_log_sd": total, "plain_log_sd": float(np.std(logs, ddof=1)), "record_log_sd": record,
            "model_log_sd": math.sqrt(max(total**2 - record**2, 0.0)) if math.isfinite(record) else None}


def noise_spread(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The recording's own noise at the first crack sideband over the baseline's typical (its band mean),
    ``u``: percentiles of ``ln u`` and log-normals read from them — median and (p90 - p10) / (2 z_0.9), and the
    upper tail's (the noisier recordings, which the rule misses) from the median and p90, p95, p99 — for all
    recordings and for the healthy (K = 1) and cracked apart."""
    out: dict[str, Any] = {}
    nd = statistics.NormalDist()
    for name, keep in (("all", lambda r: True), ("healthy", lambda r: r["ratio"] >= 1.0),
                       ("cracked", lambda r: r["ratio"] < 1.0)):
        logs = [math.log(r["noise_ratio"]) for r in rows if r.get("noise_ratio") and keep(r)]
        if len(logs) < 3:
            continue
        p10, p50, p90, p95, p99 = (float(v) for v in np.percentile(logs, [10, 50, 90, 95, 99]))
        out[name] = {"recordings": len(logs), "ratio_p10": math.exp(p10), "ratio_median": math.exp(p50),
                     "ratio_p90": math.exp(p90), "ratio_p95": math.exp(p95), "ratio_p99": math.exp(p99),
                     "log_median": p50, "log_sd_p10_p90": (p90 - p10) / (2 * nd.inv_cdf(0.9)),
                     "log_sd_p50_p90": (p90 - p50) / nd.inv_cdf(0.9), "log_sd_p50_p95": (p95 - p50) / nd.inv_cdf(0.95),
                     "log_sd_p50_p99": (p99 - p50) / nd.inv_cdf(0.99), "log_sd_plain": float(np.std(logs, ddof=1))}
    return out


def noise_check(rows: list[dict[str, Any]], sensor: str, cache: Path) -> dict[str, Any]:
    """Each log-normal reading of :func:`noise_spread` (and the typical noise alone) against the measured noise
    levels themselves: at every speed of every cached baseline of ``sensor``, the level it states and the
    probability there averaged over the recordings' own ``u`` (the rule set's crack features and the crack
    phasor rule as the statement takes them, the phasor rule's at each measured ``u``)."""
    from diagnostics import detectability as det
    from diagnostics.severity import signature_speed

    us = [r["noise_ratio"] for r in rows if r.get("noise_ratio")]
    fit = noise_spread(rows)["all"]
    readings = {"typical": RecordNoiseSpread(log_sd=0.0), "as stated": crack_phasor_noise_spread(sensor)}
    for key in ("p10_p90", "p50_p90", "p50_p95", "p50_p99"):
        readings[key] = RecordNoiseSpread(log_sd=fit[f"log_sd_{key}"], log_median=fit["log_median"])
    rules = rule_preset("sideband")
    out: dict[str, Any] = {}
    for name, noise in readings.items():
        found, levels = [], []
        for path in sorted(cache.glob(f"{sensor}-*.json")):
            bl = Baseline.load(path)
            for g in bl.grid:
                d = minimum_detectable(bl, rules, g.crank_hz, noise_spread=noise)
                judged = det._judged_at(bl, rules, g.crank_hz)
                if d is None or d.crack_stiffness_ratio is None or judged is None:
                    continue
                model, bands, judging = judged
                hz, r = signature_speed(model, g.crank_hz), d.crack_stiffness_ratio
                phasor = det.crack_phasor_threshold(bands, judging)
                spread = det.crack_phasor_spread(det._signatures_sensor(bl, model))
                at_u = [det._phasor_chance(model, phasor, r, hz, spread, RecordNoiseSpread(0.0, math.log(u)))
                        for u in us]
                by_phasor = None if at_u[0] is None else float(np.mean([p for p in at_u if p is not None]))
                by_index = det._crack_chance(model, bands, judging, r, hz, det.CRACK_RISE_SPREAD)
                found.append(max(p for p in (by_index, by_phasor) if p is not None))
                levels.append(r)
        out[name] = {"log_sd": noise.log_sd, "median": math.exp(noise.log_median), "points": len(found),
                     "found_mean": float(np.mean(found)), "found_min": float(np.min(found)),
                     "found_max": float(np.max(found)),
                     "found_below_0.895": int(sum(p < 0.895 for p in found)), "level_median": float(np.median(levels))}
    return out


def main() -> None:
    ap = study_parser(__doc__.splitlines()[0], repeats=2)
    ap.add_argument("--ratios", type=float, nargs="*", default=[0.97, 0.93, 0.85])
    ap.add_argument("--levels", action="store_true", help="also the stated level and half of it")
    ap.add_argument("--min-snr", type=float, default=4.0, help="model move over healthy scatter kept")
    ap.add_argument("--cache", type=Path, help="keep the calibrated baselines here")
    ap.add_argument("--record-base", type=int, default=RECORD_BASE, help="first record number (another set of days)")
    ap.add_argument("--compare", action="store_true",
                    help="with --levels, also the levels stated at the typical noise (no spread of the record's own)")
    ap.add_argument("--noise-check", action="store_true",
                    help="the noise spread's readings against the rows' own noise levels at the cached baselines")
    args = ap.parse_args()
    if args.rows is not None:
        rows = read_rows(args.rows)
    else:
        rows = measure(args.sensor, args.seed, machine_numbers(args.machines), args.repeats, args.ratios,
                       levels=args.levels, cache=args.cache, record_base=args.record_base, compare=args.compare)
    if args.out is not None:
        args.out.write_text(json.dumps(rows))
    report = {"spreads": spreads(rows, args.min_snr), "noise": noise_spread(rows), "rates": rates(rows)}
    if args.noise_check and args.cache is not None:
        report["noise_check"] = noise_check(rows, args.sensor, args.cache)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
