"""Silent fault verdicts of healthy machines of another parameter set, and the fit check's
mismatch rate on the reference machine, against the shipped reference baseline.

Simulates held-out healthy machines (each with its own healthy variation and imperfections,
:func:`service.pipeline.evaluation.heldout_cases`) of ``--parameters`` and misfires of the
reference set, diagnoses them with the default rule set against the shipped reference baseline
of ``--sensor``, and prints per set and group how many records got each verdict: a fault verdict
on a healthy machine is *silent* (the fit check did not flag the baseline as not describing the
machine). ``--features-out`` keeps the simulated features (JSON) and ``--features-in`` rereads
them, so that the rules can be re-run without simulating again.

    .venv/bin/python scripts/measure_fit_check.py --sensor driven-encoder --seed 5151 \
        --normals 30 --features-out /tmp/fit.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

from diagnostics import FAULT_VERDICTS, Baseline, Features, diagnose
from diagnostics.rules import DEFAULT_RULE_PRESET, rule_preset
from service.pipeline.evaluation import heldout_cases, without_cycle_reference
from service.pipeline.reference import load_shipped
from service.pipeline.simulated import simulate_features


def _simulate(sensor: str, seed: int, normals: int, misfires: int) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for parameters, n_normal, n_misfire in (("physical", normals, misfires), ("paper", normals, misfires)):
        cases = [c for c in heldout_cases(sensor, seed=seed, normals=n_normal, repeats=1, parameters=parameters,
                                          single_imperfections=0, misfire_repeats=n_misfire, outside_hz=())
                 if c.truth in ("normal", "misfire")]
        by_spec = {id(c.spec): c for c in cases}
        for i, (spec, feats) in enumerate(simulate_features([c.spec for c in cases], sensor, duration_s=10.0)):
            case = by_spec[id(spec)]
            rows.append({"parameters": parameters, "group": case.group, "truth": case.truth,
                         "cylinder": spec.condition.misfire_cylinder, "features": feats.to_dict()})
            if sys.stderr.isatty():
                print(f"\r{parameters}: {i + 1}/{len(cases)}", end="", file=sys.stderr)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensor", default="driven-encoder")
    ap.add_argument("--seed", type=int, default=5151)
    ap.add_argument("--normals", type=int, default=30, help="healthy records per held-out speed and set")
    ap.add_argument("--misfires", type=int, default=2, help="misfires per fraction and speed and set")
    ap.add_argument("--features-in", type=Path)
    ap.add_argument("--features-out", type=Path)
    ap.add_argument("--rules", default=DEFAULT_RULE_PRESET)
    ap.add_argument("--no-fit-check", action="store_true", help="the rules without the fit check, to compare")
    args = ap.parse_args()
    if args.features_in is not None:
        rows = json.loads(args.features_in.read_text())
    else:
        rows = _simulate(args.sensor, args.seed, args.normals, args.misfires)
        if args.features_out is not None:
            args.features_out.write_text(json.dumps(rows))
    shipped = load_shipped(args.sensor)
    if shipped is None:
        raise SystemExit(f"this build ships no reference baseline of {args.sensor}")
    baseline = Baseline.from_dict(shipped.data)
    cfg = dataclasses.replace(rule_preset(args.rules), fit_check=not args.no_fit_check)
    counts: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    for row in rows:
        feats = without_cycle_reference(Features.from_dict(row["features"]))
        d = diagnose(feats, baseline, rules=cfg)
        counts[(str(row["parameters"]), str(row["group"]))][d.verdict] += 1
    for (params, group), c in sorted(counts.items()):
        n = sum(c.values())
        faults = sum(v for k, v in c.items() if k in FAULT_VERDICTS)
        print(f"{params:9s} {group:12s} n={n:4d} fault={faults / n:7.2%} "
              f"mismatch={c['baseline-mismatch'] / n:7.2%}  {dict(c)}")


if __name__ == "__main__":
    main()
