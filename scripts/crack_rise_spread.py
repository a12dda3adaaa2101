"""How far a recorded crack's rise of the sideband index strays from the calibrated model's.

The figures behind :data:`diagnostics.detectability.CRACK_RISE_SPREAD`. Each machine of the
off-reference evaluation (:func:`service.pipeline.machines.draw_machine`, seed and sensor given)
is commissioned from its four records per speed and its model calibrated to them as in
evaluation part (c) (:class:`service.pipeline.calibrated_evaluation.CalibratedPlug`). At each
commissioning speed, rotation-crack recordings (10 s, other days than the commissioning's) are
simulated at the crack the baseline states, at half of it and at K_open/Kd0 = 0.5. For each the
recorded rise ``sqrt(x² - mean²)`` (x the recorded index, mean the machine's healthy band mean) is
set against the model's ``sqrt(sig² - mean²)`` (sig the re-based signature at the recording's
speed). The log of their ratio is split into the spread of its mean per (machine, speed, crack)
— the model's error — and the spread about that mean — the record's (with the n/(n-1) correction).

It also gives each machine's calibration against its true parameters (``coverage``: the share of
machines whose |log(fitted/true)| lies within one and two stated sigmas, 68 % and 95 % if the stated
uncertainties are honest) and counts, per level, the recordings the rule set calls a crack against
the calibrated baseline and the detection probability the baseline predicts
(:func:`diagnostics.crack_detection_at`): part (c)'s minimum-detectable figure on fewer recordings
than the whole evaluation.

Run: ``python scripts/crack_rise_spread.py --sensor driven-encoder --seed 2024 --machines 0-7 --repeats 3
--out rows.json`` (about 1 min per machine on two idle cores). Measure the spreads on development
seeds only; the held-out seed (618293968) only judges them (``--repeats 1 --no-05``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diagnostics import DiagnosticsWarning, crack_detection_at, diagnose, minimum_detectable, rule_preset
from diagnostics.rules import crack_signature
from service.pipeline.calibrated_evaluation import CalibratedPlug, half_crack
from service.pipeline.evaluation import without_cycle_reference
from service.pipeline.machines import COMMISSION_SPEEDS_HZ, draw_machine, machine_record
from service.pipeline.offreference import CRACK_MODEL, machine_cases
from service.pipeline.simulated import simulate_features
from simulator import load_parameter_set

FEATURE = "sideband_index"
#: First record number of these recordings (other days than the evaluation's).
RECORD_BASE = 200_000


def measure(sensor: str, seed: int, machines: list[int], repeats: int, *, with_05: bool = True) -> list[dict[str, Any]]:
    """One row per crack recording: machine, speed, level, ratio, recorded index, band mean, model
    signature, the verdict of the rule set against the machine's calibrated baseline and the
    detection probability the baseline predicts for it."""
    base = load_parameter_set(None)
    plug = CalibratedPlug(base=base)
    rules = rule_preset("sideband")
    rows: list[dict[str, Any]] = []
    warnings.simplefilter("ignore", DiagnosticsWarning)
    for index in machines:
        m = draw_machine(base, seed, index)
        commission = [c for c in machine_cases(m, sensor) if c.role == "commission"]
        feats = [without_cycle_reference(f) for _, f in simulate_features([c.spec for c in commission], sensor)]
        bl = plug(feats, sensor, m.params.name)
        cal = plug.calibrations[m.params.name]
        rows.append({"machine": index, "calibration": {
            k: {"fitted": v, "true": 1.0 if k == "load.amplitudes" else float(m.params.get(k)),
                "sigma_log": cal.sigma_log.get(k), "determined_by": cal.determined_by.get(k)}
            for k, v in cal.values.items()}})
        specs: list[tuple[float, float, Any, str]] = []
        for speed in COMMISSION_SPEEDS_HZ:
            d = minimum_detectable(bl, rules, speed)
            stated = None if d is None else d.crack_stiffness_ratio
            levels = [("at level", stated), ("at half", half_crack(stated))] if stated is not None else []
            for level, r in levels + ([("0.5", 0.5)] if with_05 else []):
                for _ in range(repeats):
                    spec = machine_record(m, sensor, speed, RECORD_BASE + len(specs), label="crack", severity=r,
                                          crack_model=CRACK_MODEL, crack_stiffness_ratio=r)
                    specs.append((speed, r, spec, level))
        by = {id(s[2]): s for s in specs}
        lo, hi = min(COMMISSION_SPEEDS_HZ), max(COMMISSION_SPEEDS_HZ)
        for spec, f in simulate_features([s[2] for s in specs], sensor):
            speed, r, _, level = by[id(spec)]
            verdict = diagnose(without_cycle_reference(f), bl, rules=rules).verdict
            bands = bl.bands_at(f.crank_hz)
            if bands is None or bl.severity is None:
                rows.append({"machine": index, "speed_hz": speed, "level": level, "ratio": r, "verdict": verdict})
                continue
            sig = crack_signature(bl.severity, FEATURE, r, min(max(f.crank_hz, lo), hi))
            rows.append({"machine": index, "speed_hz": speed, "level": level, "ratio": r, "verdict": verdict,
                         "predicted": crack_detection_at(bl, rules, speed, r),
                         "recorded": f.value(FEATURE), "mean": bands[FEATURE].mean, "signature": sig})
        print(f"machine {index}: {len(specs)} recordings", file=sys.stderr)
    return rows


def spreads(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean, model (between-group) and record (within-group) log-sd of recorded / model rise."""
    groups: dict[tuple[int, float, float], list[float]] = defaultdict(list)
    for r in rows:
        if r.get("signature") is None:
            continue
        model = math.sqrt(max(r["signature"] ** 2 - r["mean"] ** 2, 0.0))
        recorded = math.sqrt(max(r["recorded"] ** 2 - r["mean"] ** 2, 0.0))
        if model > 0.0 and recorded > 0.0:
            groups[(r["machine"], r["speed_hz"], round(r["ratio"], 4))].append(math.log(recorded / model))
    means = [float(np.mean(v)) for v in groups.values()]
    about = [x - float(np.mean(v)) for v in groups.values() if len(v) > 1 for x in v]
    n = float(np.mean([len(v) for v in groups.values()]))
    record = float(np.std(about, ddof=1)) * math.sqrt(n / (n - 1.0)) if about and n > 1 else float("nan")
    # the group means carry record/sqrt(n) of the record's spread besides the model's error
    between = float(np.std(means, ddof=1)) if len(means) > 1 else float("nan")
    model = math.sqrt(max(between**2 - record**2 / n, 0.0))
    return {"groups": len(groups), "recordings": sum(len(v) for v in groups.values()),
            "mean_log_ratio": float(np.mean(means)), "model_log_sd": model, "record_log_sd": record,
            "total_log_sd": math.hypot(model, record)}


def rates(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per level: recordings, how many the rule called a crack, and the mean predicted probability."""
    out: dict[str, Any] = {}
    for level in sorted({r.get("level", "") for r in rows if r.get("level")}):
        here = [r for r in rows if r.get("level") == level]
        pred = [r["predicted"] for r in here if r.get("predicted") is not None]
        out[level] = {"recordings": len(here), "crack": sum("crack" in r["verdict"] for r in here),
                      "rate": sum("crack" in r["verdict"] for r in here) / len(here),
                      "predicted_mean": float(np.mean(pred)) if pred else None}
    return out


def coverage(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per fitted parameter: machines, median |log(fitted/true)|, and the share within 1 and 2 stated sigmas."""
    out: dict[str, Any] = {}
    cals = [r["calibration"] for r in rows if "calibration" in r]
    for key in sorted({k for c in cals for k in c}):
        z = [abs(math.log(c[key]["fitted"] / c[key]["true"])) / c[key]["sigma_log"] for c in cals
             if key in c and c[key]["sigma_log"]]
        err = [abs(c[key]["fitted"] / c[key]["true"] - 1.0) for c in cals if key in c]
        out[key] = {"machines": len(err), "median_abs_error": float(np.median(err)) if err else None,
                    "within_10pct": float(np.mean(np.asarray(err) <= 0.10)) if err else None,
                    "within_1_sigma": float(np.mean(np.asarray(z) <= 1.0)) if z else None,
                    "within_2_sigma": float(np.mean(np.asarray(z) <= 2.0)) if z else None,
                    "median_z": float(np.median(z)) if z else None}
    return out


def study_parser(description: str, *, repeats: int) -> argparse.ArgumentParser:
    """The options of a crack-spread study (this script's and ``crack_phasor_spread.py``'s): sensor, seed,
    machines, recordings per point, and rows read instead of simulated or written."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--sensor", default="driven-encoder")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--machines", default="0-3", help="first-last machine numbers")
    ap.add_argument("--repeats", type=int, default=repeats)
    ap.add_argument("--rows", type=Path, nargs="+", help="read rows from these JSONs instead of simulating")
    ap.add_argument("--out", type=Path, help="write the rows to this JSON")
    return ap


def machine_numbers(spec: str) -> list[int]:
    """``"first-last"`` (or one number) as the machine numbers it spans."""
    first, _, last = spec.partition("-")
    return list(range(int(first), int(last or first) + 1))


def read_rows(paths: list[Path]) -> list[dict[str, Any]]:
    """The rows of earlier runs' ``--out`` files, in order."""
    return [r for p in paths for r in json.loads(p.read_text())]


def main() -> None:
    ap = study_parser(__doc__.splitlines()[0], repeats=3)
    ap.add_argument("--no-05", action="store_true", help="skip the K_open/Kd0 = 0.5 recordings")
    args = ap.parse_args()
    if args.rows is not None:
        rows = read_rows(args.rows)
    else:
        rows = measure(args.sensor, args.seed, machine_numbers(args.machines), args.repeats, with_05=not args.no_05)
    if args.out is not None:
        args.out.write_text(json.dumps(rows))
    print(json.dumps({"spreads": spreads(rows), "rates": rates(rows), "coverage": coverage(rows)}, indent=2))


if __name__ == "__main__":
    main()
