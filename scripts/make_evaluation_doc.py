"""Write docs/evaluation.md from ``iasmon evaluate --json`` output.

Run (the figures in the docs): ``iasmon evaluate --sensor driven-encoder --seed 1207 --normals 30 --repeats 2
--single-imperfections 15 --misfire-repeats 60 --json --parameters paper > paper.json``, the same with
``--parameters physical > physical.json``, and both again with ``--mean-load propeller --backlash-um 103``
(``loaded-paper.json``, ``loaded-physical.json``); a baseline built unloaded judging loaded machines:
``iasmon baseline simulate --parameters P --out unloaded-P.json`` and ``iasmon evaluate --sensor driven-encoder
--parameters P --baseline unloaded-P.json --mean-load propeller --backlash-um 103 --seed 1207 --normals 30
--repeats 2 --single-imperfections 15 --misfire-repeats 4 --no-cycle-reference --json > mismatch-P.json``;
the flywheel pickup: the first command with ``--sensor flywheel-pickup`` (``flywheel-P.json``). Then
``python scripts/make_evaluation_doc.py paper.json physical.json loaded-paper.json loaded-physical.json
mismatch-paper.json mismatch-physical.json flywheel-paper.json flywheel-physical.json`` (one file or several:
each report becomes a section, headed by its sensor, parameter set and operating point). With ``--merge``
the given held-out reports replace only their own sections (by heading) and summary rows, every other
section staying as it stands: e.g. ``python scripts/make_evaluation_doc.py --merge loaded-paper.json
loaded-physical.json`` re-renders the loaded figures alone. About 6 minutes per
file on this 2-core machine (the mismatch files 3).

Reports of ``iasmon evaluate --machines N --json`` (machines that are not the reference, judged by
the reference baseline and by a baseline commissioned from each machine's own recordings) become
the section "Machines that are not the reference", kept between the markers
:data:`OFF_REFERENCE_BEGIN` and :data:`OFF_REFERENCE_END`. Either kind of report may be given
alone: the part of the doc that no given file renders is kept as it stands. The figures in the
docs: ``iasmon evaluate --machines 48 --sensor driven-encoder --seed S --json > off-reference.json``
(S the held-out seed, drawn once the rules are fixed; 2024 is the development seed), then
``python scripts/make_evaluation_doc.py off-reference.json``; about 5 minutes on 2 free cores
(``benchmarks/bench_evaluate_machines.py``). With ``--calibrated`` the report also fills set (c),
a model calibrated to each machine (:mod:`service.pipeline.calibrated_evaluation`), and its own
tables (calibration accuracy, crack where assessable, the stated minimum detectable crack); each
sensor's section names the one-line command that made it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from diagnostics import VERDICTS

ROOT = Path(__file__).resolve().parent.parent
TITLE = "# Detection performance (`iasmon evaluate`)"
OFF_REFERENCE_BEGIN = "<!-- off-reference evaluation: generated section begins -->"
OFF_REFERENCE_END = "<!-- off-reference evaluation: generated section ends -->"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def _bound(v: dict, key: str) -> str:
    """``≤ x %`` from the 95 % upper bound of a false-alarm rate, where the report has it."""
    b = v.get(f"{key}_upper_95")
    return "–" if b is None else f"≤ {100 * b:.1f} %"


def _detected(r: dict, group: str) -> str:
    """``x %`` of a misfire group, with its cases and one-sided 95 % lower bound where the report has them."""
    rate = r.get("misfire_detection_by_cylinder", {}).get(group)
    low = r.get("misfire_detection_by_cylinder_lower_95", {}).get(group)
    n = r.get("misfire_detection_by_cylinder_cases", {}).get(group)
    if rate is None or low is None or n is None:
        return _pct(rate)
    return f"{_pct(rate)} of {n} (≥ {100 * low:.1f} %)"


def _op(op: dict) -> str:
    """An operating point in words: ``propeller mean load, 103 µm backlash``."""
    load = "no mean load" if op.get("mean_load", "none") == "none" else f"{op['mean_load']} mean load"
    backlash = op.get("backlash_um", 0.0)
    return f"{load}, {f'{backlash:g} µm backlash' if backlash else 'no backlash'}"


def _frac(k: int, n: int) -> str:
    return "–" if not n else f"{k}/{n}"


def _real_machine(r: dict) -> list[str]:
    """Tables of the real-machine evaluation (issue 12), where the report has them."""
    lines: list[str] = []
    groups = r.get("false_alarm_by_group")
    if groups:
        lines += ["False alarms on healthy machines, per group (`normal`: every imperfection drawn from its range; "
                  "`imperfection <name> <m>`: that one alone at m times its range's bound). The bound is the "
                  "one-sided 95 % upper confidence limit of the true rate (Clopper-Pearson; 0 of n: about 3/n):", "",
                  "| normal group | cases | misfire alarms (95 % bound) | crack alarms (95 % bound) | "
                  "cylinder imbalance reported |",
                  "|:--|--:|--:|--:|--:|"]
        lines += [f"| {g} | {v['cases']} | {_pct(v['misfire'])} ({_bound(v, 'misfire')}) | "
                  f"{_pct(v['crack'])} ({_bound(v, 'crack')}) | "
                  f"{_pct(v.get('cylinder_imbalance_reported'))} |" for g, v in groups.items()]
        lines.append("")
    pooled = r.get("false_alarm_by_imperfection")
    if pooled:
        lines += ["False alarms per imperfection, both magnitudes pooled:", "",
                  "| imperfection | cases | misfire alarms (95 % bound) | crack alarms (95 % bound) |",
                  "|:--|--:|--:|--:|"]
        lines += [f"| {g} | {v['cases']} | {_pct(v['misfire'])} ({_bound(v, 'misfire')}) | "
                  f"{_pct(v['crack'])} ({_bound(v, 'crack')}) |" for g, v in pooled.items()]
        lines.append("")
    cyl = r.get("misfire_detection_by_cylinder")
    if cyl:
        named = r.get("misfire_cylinder_named", {})
        exchange = r.get("misfire_cylinder_named_exchange_tdc")
        if r.get("cycle_reference"):
            lines += ["Misfire detection per cylinder, and the cylinder the diagnosis names (of the detected ones; "
                      "reference at cylinder 1's firing TDC, and at its gas-exchange TDC — what a once-per-revolution "
                      "mark gives):", "",
                      "| misfire | detected | named right | named wrong | not identifiable | "
                      "named right, exchange-TDC reference |", "|:--|--:|--:|--:|--:|--:|"]
            for g in cyl:
                n = named.get(g, {"detected": 0, "right": 0, "wrong": 0, "not_identifiable": 0})
                e = (exchange or {}).get(g, {"detected": 0, "right": 0})
                lines.append(f"| {g} | {_detected(r, g)} | {_frac(n['right'], n['detected'])} | "
                             f"{_frac(n['wrong'], n['detected'])} | {_frac(n['not_identifiable'], n['detected'])} | "
                             f"{_frac(e['right'], e['detected'])} |")
            if "verdicts_equal_exchange_tdc" in r:
                lines += ["", "Every verdict the same with the exchange-TDC reference: "
                          f"{'yes' if r['verdicts_equal_exchange_tdc'] else 'no'}."]
        else:
            lines += ["Misfire detection per cylinder, and the cylinder the diagnosis names without any reference "
                      "(of the detected ones; from the 0.5x phasor referenced to the record's own 1.5 order):", "",
                      "| misfire | detected | named right | named wrong | not identifiable |",
                      "|:--|--:|--:|--:|--:|"]
            for g in cyl:
                n = named.get(g, {"detected": 0, "right": 0, "wrong": 0, "not_identifiable": 0})
                lines.append(f"| {g} | {_detected(r, g)} | {_frac(n['right'], n['detected'])} | "
                             f"{_frac(n['wrong'], n['detected'])} | {_frac(n['not_identifiable'], n['detected'])} |")
        lines.append("")
    window = r.get("crack_assessable_by_speed")
    if window:
        lines += ["Crack assessable window (fraction of crack recordings at each held-out speed where the rule may "
                  "give a crack verdict; elsewhere the diagnosis says `crack: not assessable`):", "",
                  "| speed, Hz | assessable |", "|--:|--:|"]
        lines += [f"| {s} | {'not gated' if v is None else _pct(v)} |" for s, v in window.items()]
        lines.append("")
    where = r.get("crack_detection_where_assessable")
    if where:
        lines += ["Crack detection counted only where assessable:", "", "| crack | cases | detected |",
                  "|:--|--:|--:|"]
        lines += [f"| {g} | {v['cases']} | {_pct(v['rate'])} |" for g, v in where.items()]
        lines.append("")
    return lines


def _summary(datas: list[dict]) -> list[str]:
    """The issue-12 targets against the measured figures, one row per sensor, parameter set and rule set."""
    lines = ["## Summary against the targets (issue 12)", "",
             "Targets on real machines: crack and misfire false alarms <= 1 % per imperfection; full misfire of "
             "either cylinder >= 99 %, half misfire >= 90 %. Crack detection: no target, reported as it is. "
             "A false-alarm rate of 0 of n cases bounds the true rate below about 3/n (one-sided 95 %, "
             "Clopper-Pearson): showing <= 1 % takes 0 alarms in about 300 cases of a group; likewise a detection "
             "rate shows >= 99 % (its one-sided 95 % lower bound, in brackets) only from 300 of 300. The worst "
             "imperfection's bound is over its two magnitudes pooled. Rule sets named `… + cycle reference` are "
             "diagnosed with the simulator's cylinder-1 TDC instant given (`iasmon diagnose --cycle-reference-s`); "
             "the others without any reference, where the cylinder is named from the 0.5x phasor referenced to "
             "the record's own 1.5 order (`diagnostics.cylinders`).", "",
             "| sensor, set | rules | normal cases | worst imperfection's misfire / crack alarms (both magnitudes) "
             "| its 95 % bound, misfire / crack | worst group's misfire / crack alarms | full misfire cyl 1 / 2 | "
             "half misfire cyl 1 / 2 | cylinder named right | speeds with a crack verdict possible |",
             "|:--|:--|--:|--:|--:|--:|--:|--:|--:|:--|"]
    for rep in [rep for data in datas for rep in data["sensors"]]:
        b = rep["baseline"]
        for name, r in rep["rules"].items():
            groups = r.get("false_alarm_by_group", {})
            worst_m = max((g["misfire"] for g in groups.values()), default=None)
            worst_c = max((g["crack"] for g in groups.values()), default=None)
            window = r.get("crack_assessable_by_speed", {})
            open_speeds = [s for s, v in window.items() if v]
            gate = ("not gated" if window and all(v is None for v in window.values())
                    else ", ".join(f"{s} Hz" for s in open_speeds) or "none")
            pooled = r.get("false_alarm_by_imperfection", {})
            bound_m = max((g["misfire_upper_95"] for g in pooled.values()), default=None)
            bound_c = max((g["crack_upper_95"] for g in pooled.values()), default=None)
            worst_pm = max((g["misfire"] for n, g in pooled.items() if not n.startswith("any ")), default=None)
            worst_pc = max((g["crack"] for n, g in pooled.items() if not n.startswith("any ")), default=None)
            named = r.get("misfire_cylinder_named", {})
            right = sum(v["right"] for v in named.values())
            detected = sum(v["detected"] for v in named.values())
            naming = _frac(right, detected)
            op = b.get("operating_point") or {}
            loaded = f", {_op(op)}" if op.get("mean_load", "none") != "none" or op.get("backlash_um", 0.0) else ""
            base_op = b.get("baseline_operating_point", op)
            if base_op is not None and base_op != op:
                loaded += f" (baseline: {_op(base_op)})"
            lines.append(f"| {rep['sensor']}, {b.get('parameters', '')}{loaded} | {name} | "
                         f"{r['false_alarm_rate']['normal_cases']} | {_pct(worst_pm)} / {_pct(worst_pc)} | "
                         f"{_pct(bound_m)} / {_pct(bound_c)} | {_pct(worst_m)} / {_pct(worst_c)} | "
                         f"{_detected(r, 'misfire 1 cylinder 1')} / {_detected(r, 'misfire 1 cylinder 2')} | "
                         f"{_detected(r, 'misfire 0.5 cylinder 1')} / {_detected(r, 'misfire 0.5 cylinder 2')} | "
                         f"{naming} | {gate} |")
    lines.append("")
    return lines


def _count(r: dict) -> str:
    """``k/n (x %, ≥ b %)``: a detection count, its rate and one-sided 95 % lower bound."""
    if not r["cases"]:
        return "–"
    return f"{r['detected']}/{r['cases']} ({_pct(r['rate'])}, ≥ {_pct(r['lower_95'])})"


def _count_at_most(r: dict) -> str:
    """``k/n (x %, ≤ b %)``: a count held to an upper target, its rate and one-sided 95 % upper bound."""
    if not r["cases"]:
        return "–"
    return f"{r['detected']}/{r['cases']} ({_pct(r['rate'])}, ≤ {_pct(r.get('upper_95'))})"


def _met(ok: bool | None) -> str:
    return "–" if ok is None else ("yes" if ok else "**no**")


SET_TITLES = {"reference": "(a) the reference simulated baseline",
              "commissioned": "(b) a baseline commissioned from the machine's own recordings",
              "calibrated": "(c) a baseline simulated on a model calibrated to the machine"}


def _off_reference_set(name: str, r: dict, t: dict) -> list[str]:
    lines = [f"#### {SET_TITLES.get(name, name)}", ""]
    if not r["run"]:
        return [*lines, f"Not run: {r['reason']}.", ""]
    for machine, why in r.get("not_built", {}).items():
        lines.append(f"- {machine}: no baseline could be built ({why}); its recordings are not judged by this set.")
    if r.get("warning_codes"):
        lines += ["Diagnoses with a warning (code: count): "
                  + ", ".join(f"`{k}` {n}" for k, n in r["warning_codes"].items()) + ".", ""]
    h = r["healthy"]
    verdicts = ", ".join(f"`{v}` {k}" for v, k in h["verdicts"].items())
    lines += [f"Healthy recordings: {h['cases']}; verdicts {verdicts}. Silent fault verdicts (a fault verdict on a "
              f"healthy machine; a verdict saying the baseline does not fit is counted apart, by name): "
              f"**{h['fault']} ({_pct(h['fault_rate'])}, 95 % bound ≤ {_pct(h['fault_upper_95'])})**, target ≤ "
              f"{_pct(t['silent_fault_max'])}. Worst group: {_pct(r['worst_group_fault_rate'])}, target ≤ "
              f"{_pct(t['false_alarm_per_group_max'])} per group.", "",
              "| group | cases | fault verdicts (misfire / crack) | 95 % bound | other verdicts |", "|:--|--:|--:|--:|:--|"]
    if h["verdicts"].get("no-baseline"):
        lines[-2:-2] = [f"`no-baseline` ({h['verdicts']['no-baseline']} healthy recordings): the recording's speed lies "
                        "outside the speeds the baseline covers — for a commissioned baseline, farther than its "
                        "grouping tolerance from the outermost commissioned speeds (the covered range it states).", ""]
    for groups in r["false_alarm_by"].values():
        for g, v in groups.items():
            other = ", ".join(f"`{k}` {n}" for k, n in v["verdicts"].items() if k != "normal" and not
                              ("misfire" in k or "crack" in k)) or "–"
            lines.append(f"| {g} | {v['cases']} | {v['fault']} ({v['misfire']} / {v['crack']}) | "
                         f"≤ {_pct(v['fault_upper_95'])} | {other} |")
    lines += ["", "| misfire | detected (rate, 95 % lower bound) | target | met | cylinder 1 | cylinder 2 | verdicts |",
              "|:--|--:|--:|:--|--:|--:|:--|"]
    for frac, m in r["misfire"].items():
        target = t[f"misfire_{frac}_min"]
        lines.append(f"| {frac} | {_count(m)} | ≥ {_pct(target)} | "
                     f"{_met(None if m['rate'] is None else m['rate'] >= target)} | "
                     f"{_count(m['by_cylinder']['cylinder 1'])} | {_count(m['by_cylinder']['cylinder 2'])} | "
                     + ", ".join(f"`{k}` {n}" for k, n in m["verdicts"].items()) + " |")
    lines += ["", "Rotation-governed crack per speed: detected over all its recordings, and over those where it "
              "changes the response by more than the machine's own spread (its crack feature's departure from "
              "the median of the machine's own healthy recordings at that speed exceeds their range), target ≥ "
              f"{_pct(t['crack_beyond_spread_min'])} there:", "",
              "| speed, Hz | K_open/Kd0 | detected | `crack: not assessable` | beyond own spread | detected there | "
              "met |", "|--:|--:|--:|--:|--:|--:|:--|"]
    for speed, ratios in r["crack_by_speed"].items():
        for ratio, c in ratios.items():
            b = c["beyond_spread_detected"]
            met = None if not b["cases"] else b["rate"] >= t["crack_beyond_spread_min"]
            lines.append(f"| {speed} | {ratio} | {_count(c)} | {c['not_assessable']} | "
                         f"{c['beyond_spread']}/{c['cases']} | {_count(b)} | {_met(met)} |")
    p = r["crack_beyond_spread_pooled"]
    lines += ["", f"Crack beyond the machine's own spread, every speed and ratio pooled: {_count(p)}.", ""]
    return lines + _calibrated_extras(r, t)


def _calibrated_extras(r: dict, t: dict) -> list[str]:
    """What only set (c) has (service.pipeline.calibrated_evaluation): crack where assessable, the stated
    minimum detectable crack checked, and the calibration's accuracy, true against fitted."""
    lines: list[str] = []
    where = r.get("crack_where_assessable")
    if where:
        lines += ["Set (c) shares the bands of (b), so its false alarms and misfire figures are those of (b); what "
                  "it adds is the fitted model's signatures: the crack gate withholds a crack verdict where the "
                  "model's crack of K_open/Kd0 = 0.3 stays under the threshold (`crack: not assessable` above), "
                  "and every diagnosis states the machine's minimum detectable faults, checked here.", ""]
        lines += ["Crack counted where the calibrated baseline can see it: where the diagnosis' crack gate (the "
                  "fitted model's crack of K_open/Kd0 = 0.3 crosses the threshold) says assessable, and where "
                  "the stated minimum detectable crack at the record's speed is at least as mild as the crack "
                  f"(target ≥ {_pct(t['crack_beyond_spread_min'])}):", "",
                  "| K_open/Kd0 | cases | gate says assessable: detected | stated detectable: detected | met |",
                  "|--:|--:|--:|--:|:--|"]
        for ratio, w in where.items():
            s = w["stated_detectable"]
            met = None if not s["cases"] else s["rate"] >= t["crack_beyond_spread_min"]
            lines.append(f"| {ratio} | {w['cases']} | {_count(w['gate_assessable'])} | {_count(s)} | {_met(met)} |")
        lines.append("")
    md = r.get("minimum_detectable_crack")
    if md:
        tg = md["targets"]
        lev, half = md["levels"]["at level"], md["levels"]["at half"]
        stated = [x["stiffness_ratio"] for x in md["stated"] if x["stiffness_ratio"] is not None]
        lines += [f"The stated minimum detectable crack checked: per machine and speed {md['repeats']} "
                  f"{md['crack_model']}-governed crack recording(s) at the K_open/Kd0 the calibrated baseline states "
                  "(its `minimum_detectable`) and as many at half of it (half the stiffness loss, K = (1 + K_min)/2); "
                  f"stated at {len(stated)} of {len(md['stated'])} machine speeds"
                  + (f" (K_open/Kd0 {min(stated):.2f}–{max(stated):.2f}, median {sorted(stated)[len(stated) // 2]:.2f})"
                     if stated else "") + ".", "",
                  "| level | detected | predicted by the baseline | target | met |", "|:--|--:|--:|--:|:--|",
                  f"| at the stated level | {_count(lev)} | {_pct(lev.get('predicted_mean'))} | "
                  f"≥ {_pct(tg['at_level_min'])} | "
                  f"{_met(None if lev['rate'] is None else lev['rate'] >= tg['at_level_min'])} |",
                  f"| at half of it | {_count(half)} (95 % upper bound ≤ {_pct(half.get('upper_95'))}) | "
                  f"{_pct(half.get('predicted_mean'))} | ≤ {_pct(tg['at_half_max'])} | "
                  f"{_met(None if half['rate'] is None else half['rate'] <= tg['at_half_max'])} |", "",
                  "The predicted rates are the baselines' own (`diagnostics.crack_detection_at`: the model's rise "
                  "and the crack phasor rule's move with their stated spreads, docs/crack.md). Both targets can hold "
                  "together only where the spread of the rule that sets the level is small enough: the crack phasor "
                  "rule's on the driven encoder (log-sd 0.19), not the sideband index's (0.41) nor the phasor's on the "
                  "flywheel pickup (0.43); docs/crack.md gives the algebra.",
                  "",
                  "| speed, Hz | at the stated level | at half of it |", "|--:|--:|--:|"]
        for speed in lev["by_speed"]:
            lines.append(f"| {speed} | {_count(lev['by_speed'][speed])} | "
                         f"{_count(half['by_speed'].get(speed, {'cases': 0}))} |")
        if "verdicts" in lev:
            lines += ["", "Verdicts at the stated level: " + ", ".join(f"`{k}` {n}" for k, n in lev["verdicts"].items())
                      + "; at half of it: " + ", ".join(f"`{k}` {n}" for k, n in half["verdicts"].items()) + "."]
        lines.append("")
    acc = r.get("calibration_accuracy")
    if acc:
        fit = acc["fit"]
        lines += ["Calibration accuracy, true against fitted over the machines (each fitted from `"
                  f"{fit['started_from']}` to its commissioning records at "
                  f"{', '.join(f'{v:g}' for v in fit['speeds_hz'] or [])} Hz, {fit['rounds']} rounds; the truth is "
                  "the machine's drawn value, the load factor's 1 — the machines do not draw it; |err| = "
                  "|fitted/true − 1|; \"set by the recordings\": the share of machines where the fit says the "
                  "recordings, not the prior, set it):", "",
                  "| parameter | machines | median \\|err\\| | p90 \\|err\\| | within ±10 % | set by the recordings |",
                  "|:--|--:|--:|--:|--:|--:|"]
        for key, p in acc["parameters"].items():
            lines.append(f"| `{key}` | {p['machines']} | {_pct(p['median_abs_error'])} | {_pct(p['p90_abs_error'])} "
                         f"| {_pct(p['within_10pct'])} | {_pct(p['by_recordings'])} |")
        scale = acc["parameters"].get("pressure.scale")
        if scale:
            lines += ["", f"Gas-torque scale within ±10 % in {_pct(scale['within_10pct'])} of the machines "
                      "(target ≥ 90 %)."]
        if acc.get("calibrate_s_median") is not None:
            lines += ["", f"Cost per machine (median): the fit {acc['calibrate_s_median']:.1f} s, the fault signatures "
                      f"({fit['signature_duration_s']:g} s runs) {acc['signatures_s_median']:.1f} s."]
        lines.append("")
    return lines


def _off_reference_summary(reports: list[dict]) -> list[str]:
    """One row per sensor and baseline set: each target beside its figure."""
    lines = ["| sensor, baseline | silent fault verdicts on healthy machines | worst group | full misfire | "
             "half misfire | quarter misfire | crack beyond own spread |", "|:--|--:|--:|--:|--:|--:|--:|"]
    for rep in reports:
        t = rep["targets"]
        label = f"{rep['sensor']} ({_seed_role(rep['setup'])})"
        for name, r in rep["sets"].items():
            if not r["run"]:
                lines.append(f"| {label}, {name} | not run | | | | | |")
                continue
            h, m = r["healthy"], r["misfire"]
            cells = [f"{h['fault']}/{h['cases']} ({_pct(h['fault_rate'])}); target ≤ {_pct(t['silent_fault_max'])}",
                     f"{_pct(r['worst_group_fault_rate'])}; target ≤ {_pct(t['false_alarm_per_group_max'])}"]
            cells += [f"{_count(m[f])}; target ≥ {_pct(t[f'misfire_{f}_min'])}" for f in ("full", "half", "quarter")]
            cells.append(f"{_count(r['crack_beyond_spread_pooled'])}; target ≥ {_pct(t['crack_beyond_spread_min'])}")
            lines.append(f"| {label}, {name} | " + " | ".join(cells) + " |")
    extra = [(rep, rep["sets"]["calibrated"]) for rep in reports
             if rep["sets"].get("calibrated", {}).get("minimum_detectable_crack")]
    if extra:
        lines += ["", "| sensor, calibrated | crack ≤ 0.5 where stated detectable | stated minimum detectable crack "
                  "found | at half of it | gas-torque scale within ±10 % |", "|:--|--:|--:|--:|--:|"]
        for rep, r in extra:
            where = r.get("crack_where_assessable", {})
            pooled = [w["stated_detectable"] for k, w in where.items() if float(k) <= 0.5]
            found, n = sum(p["detected"] for p in pooled), sum(p["cases"] for p in pooled)
            md = r["minimum_detectable_crack"]
            scale = r.get("calibration_accuracy", {}).get("parameters", {}).get("pressure.scale", {})
            lines.append(f"| {rep['sensor']} ({_seed_role(rep['setup'])}) | {found}/{n} ({_pct(found / n if n else None)}); target ≥ 90.0 % | "
                         f"{_count(md['levels']['at level'])}; target ≥ 90.0 % | "
                         f"{_count_at_most(md['levels']['at half'])}; target ≤ 10.0 % | "
                         f"{_pct(scale.get('within_10pct'))}; target ≥ 90 % |")
    return [*lines, ""]


def _within(low: float | None, high: float | None) -> bool | None:
    """``low <= high``, or None when either is unknown (no cases)."""
    return None if low is None or high is None else low <= high


def _seed_role(setup: dict) -> str:
    """``seed S, development`` or ``seed S, held out``."""
    dev = setup["seed"] == setup.get("development_seed")
    return f"seed {setup['seed']}, {'development' if dev else 'held out'}"


def _closing_note(reports: list[dict]) -> list[str]:
    """The figures against the targets, one sentence per report, held-out reports first."""
    lines = ["### Closing note", ""]
    ordered = sorted(reports, key=lambda rep: rep["setup"]["seed"] == rep["setup"].get("development_seed"))
    for rep in ordered:
        t, sets = rep["targets"], rep["sets"]
        parts = []
        ref, own = sets.get("reference", {}), sets.get("commissioned", {})
        if ref.get("run"):
            h = ref["healthy"]
            parts.append(f"against the reference baseline {h['fault']} of {h['cases']} healthy recordings got a silent "
                         f"fault verdict ({_pct(h['fault_rate'])}; target ≤ {_pct(t['silent_fault_max'])}, "
                         f"{_met(_within(h['fault_rate'], t['silent_fault_max']))}), "
                         f"{h['verdicts'].get('baseline-mismatch', 0)} were `baseline-mismatch`")
        if own.get("run"):
            h, m = own["healthy"], own["misfire"]
            words = [f"false alarms {h['fault']}/{h['cases']} ({_pct(h['fault_rate'])}, "
                     f"{_met(_within(h['fault_rate'], t['false_alarm_per_group_max']))} overall; worst group "
                     f"{_pct(own['worst_group_fault_rate'])})"]
            words += [f"{f} misfire {_pct(m[f]['rate'])} ({_met(_within(t[f'misfire_{f}_min'], m[f]['rate']))})"
                      for f in ("full", "half", "quarter")]
            c = own["crack_beyond_spread_pooled"]
            words.append(f"crack beyond its own spread {_pct(c['rate'])} "
                         f"({_met(_within(t['crack_beyond_spread_min'], c['rate']))})")
            short = [f"{speed} Hz K_open/Kd0 {ratio} {_pct(c2['beyond_spread_detected']['rate'])}"
                     for speed, ratios in own["crack_by_speed"].items() for ratio, c2 in ratios.items()
                     if _within(t["crack_beyond_spread_min"], c2["beyond_spread_detected"]["rate"]) is False]
            if short:
                words.append("per speed below the crack target at " + ", ".join(short))
            parts.append("against its own commissioned baseline " + ", ".join(words))
        lines.append(f"- {rep['sensor']}, {rep['setup']['machines']} machines, {_seed_role(rep['setup'])}: "
                     + "; ".join(parts) + ".")
    lines += ["", "A group of the false-alarm tables holds 10 (a machine) to 48 (a speed) healthy recordings, so one "
              "alarm in a machine's group is 10 %: the per-group target of 1 % can be shown only as no alarm there, "
              "and its 95 % bound for 0 of 10 is still 25.9 %."]
    return [*lines, ""]


def render_off_reference(reports: list[dict]) -> str:
    """The section on machines that are not the reference, from ``evaluate --machines N`` reports."""
    lines = ["## Machines that are not the reference (`iasmon evaluate --machines N`)", "",
             "Each held-out machine is another engine of the type, drawn around the reference parameter set: "
             "gas-torque scale, every damping, every inertia and every stiffness each times its own uniform "
             "factor (`service.pipeline.machines.MACHINE_SPREAD`), and its own healthy imperfections. It gives a "
             "commissioning set (records per speed, each another day: speed within the stated distance of the "
             "set speed, its own sensor noise, cylinder imbalance within ±2 % of the machine's own, its own "
             "hunting phase and speed ramp, the day-to-day spread of combustion, load and damping), then new "
             "healthy records, misfires of each cylinder and a rotation-governed crack, all judged against (a) "
             "the reference baseline and (b) a baseline built from the machine's own commissioning set "
             "(`service.pipeline.offreference.commissioned_baseline`) and (c) the same bands with the misfire and "
             "crack signatures simulated on a model calibrated to the machine from those records "
             "(`iasmon evaluate --machines N --calibrated`, `service.pipeline.calibrated_evaluation`), which "
             "state its minimum detectable faults. Every diagnosis without a cycle "
             "reference. Bounds are one-sided 95 % Clopper-Pearson.", "",
             "Targets beside the figures: count, rate, and for detections the one-sided 95 % lower bound. The silent-fault target is set for the reference baseline, the others for a baseline of the "
             "machine itself; every set is held to all of them here.", "",
             "How each set judges (docs/diagnosis.md): against (a), a baseline not of this machine, a misfire "
             "verdict needs the misfire's own signature, the 1x cancellation residual risen; a drop or turn of "
             "the half orders alone, which another machine's damping and inertia make as well, is "
             "`baseline-mismatch` with that evidence. (b) is built with tolerance intervals whose spread is pooled "
             "over the commissioned speeds (log domain, ν = records − speeds: k(4, 15) = 4.13 instead of "
             "k(4, 3) = 8.22 at p = 0.99, γ = 0.95; 1x, the cancellation residual, relative to 0.5x's level "
             "at each speed and at p = 0.9999); the intervals' edges are the rules' thresholds, and records "
             "within the grouping tolerance (1 Hz) of the outermost commissioned speeds are judged on that "
             "end's bands.", ""]
    lines += _off_reference_summary(reports)
    for rep in reports:
        s, t = rep["setup"], rep["targets"]
        ref = s["reference_baseline"]
        role = ("the development seed: figures of the rules as they were being built, not held-out ones"
                if s["seed"] == s.get("development_seed") else "held out: drawn after the rules were fixed")
        command = (f"iasmon evaluate --machines {s['machines']} --sensor {rep['sensor']} --seed {s['seed']}"
                   + (" --calibrated" if "calibrated" in s else "")
                   + (f" --rules {s['rules_name']}" if s.get("rules_name") not in (None, "sideband") else "")
                   + " --json > off-reference.json && python scripts/make_evaluation_doc.py off-reference.json")
        lines += [f"### {rep['sensor']}: {s['machines']} machines around `{s['parameters']}`, seed {s['seed']}", "",
                  f"Seed {s['seed']} is {role}. Made by `{command}`"
                  + (f" ({s['calibrated']['recordings']} recordings with the minimum-detectable crack cases)"
                     if "calibrated" in s else "") + ".", "",
                  f"{s['recordings']} recordings of {s['duration_s']:g} s at {', '.join(f'{v:g}' for v in s['speeds_hz'])}"
                  f" Hz (± {s['speed_within_hz']:g} Hz): per machine and speed {s['commission_records']} commissioning, "
                  f"{s['healthy_records']} healthy, {s['misfire_repeats']} per misfire fraction and cylinder, "
                  f"{s['crack_repeats']} per crack ratio ({', '.join(str(x) for x in s['crack_ratios'])}, "
                  f"{s['crack_model']} breathing); {_op(s['operating_point'])}; rule set "
                  f"`{s.get('rules_name') or 'given'}`. Reference baseline: {ref['source']} "
                  f"(parameter set {ref.get('parameter_set')}, seed {ref['seed']}, grid "
                  f"{', '.join(f'{g:g}' for g in ref['grid_hz'])} Hz).", "",
                  "Drawn, each uniformly within ± its half-width of the reference's value: " + "; ".join(
                      f"±{100 * h:g} %: " + ", ".join(f"`{k}`" for k, v in s["machine_spread"].items() if v == h)
                      for h in sorted(set(s["machine_spread"].values()), reverse=True)) + ".", "",
                  "| machine | gas-torque scale (of the reference's) | pressure scale | largest imperfection |",
                  "|--:|--:|--:|:--|"]
        lines += [f"| {m['index']} | {m['gas_scale']:.3f} | {m['pressure_scale']:.3f} | "
                  f"{m.get('largest_imperfection', '–')} |" for m in rep["machines"]]
        lines.append("")
        for name, r in rep["sets"].items():
            lines += _off_reference_set(name, r, t)
    lines += _closing_note(reports)
    return "\n".join(lines)


def _split(text: str) -> tuple[str | None, str]:
    """An existing doc's off-reference section (None without one) and its held-out body."""
    body = text.split("\n", 4)[4] if text.startswith(TITLE) else text
    if OFF_REFERENCE_BEGIN in body and OFF_REFERENCE_END in body:
        head, rest = body.split(OFF_REFERENCE_BEGIN, 1)
        section, tail = rest.split(OFF_REFERENCE_END, 1)
        return section.strip("\n"), (head + tail.lstrip("\n")).strip("\n")
    return None, body.strip("\n")


def render(datas: list[dict], existing: str = "", *, merge: bool = False) -> str:
    """The doc from evaluate reports; the part no report renders is taken from ``existing`` (with
    ``merge``, each held-out section and summary row no report renders too: :func:`merge_held_out`)."""
    held = [d for d in datas if any(rep.get("kind") != "off-reference" for rep in d["sensors"])]
    off = [rep for d in datas for rep in d["sensors"] if rep.get("kind") == "off-reference"]
    kept_off, kept_body = _split(existing)
    section = render_off_reference(off).strip("\n") if off else kept_off
    lines = [TITLE, "",
             "Generated by `scripts/make_evaluation_doc.py` from `iasmon evaluate --json`; do not edit by hand.", ""]
    if section:
        lines += [OFF_REFERENCE_BEGIN, section, OFF_REFERENCE_END, ""]
    head = "\n".join(lines) + "\n"
    if held and merge and kept_body:
        return head + merge_held_out(held, kept_body)
    return head + (render_held_out(held) if held else kept_body + "\n")


#: The held-out set's size per inside speed of the figures the docs quote (the module docstring's command).
FULL_HELD_OUT = {"normals": 30, "repeats": 2, "single_imperfections": 15, "misfire_repeats": 60}


def _held_out_counts(b: dict) -> str:
    """The held-out set's counts per inside speed, and whether this is a reduced run of the full command."""
    counts = b.get("held_out_counts")
    if not counts:
        return ""
    said = (f" Per inside speed {counts['normals']} normal recordings, {counts['misfire_repeats']} per misfire "
            f"fraction, {counts['repeats']} per crack ratio, {counts['single_imperfections']} per imperfection "
            "alone and magnitude")
    if any(counts.get(k, 0) < v for k, v in FULL_HELD_OUT.items()):
        said += (" — **a reduced run** (the full one: "
                 + ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in FULL_HELD_OUT.items())
                 + "), so its rates rest on fewer cases than the other sections'")
    return said + "."


def render_held_out(datas: list[dict]) -> str:
    """The held-out evaluation of the reference machine, from ``evaluate`` reports."""
    lines = _summary(datas)
    for rep in [rep for data in datas for rep in data["sensors"]]:
        b = rep["baseline"]
        machine = ("real machines: healthy imperfections drawn independently into baseline and held-out set"
                   if b.get("imperfections") else "idealised machine")
        op = b.get("operating_point") or {}
        base_op = b.get("baseline_operating_point", op)
        if base_op is not None and base_op != op:
            machine += f"; held-out recordings with {_op(op)}, **the baseline with {_op(base_op)}**"
        elif op.get("mean_load", "none") != "none" or op.get("backlash_um", 0.0):
            machine += f"; every run, baseline and held-out, with {_op(op)}"
        lines += [f"## {rep['sensor']}, parameter set `{b.get('parameters', 'paper')}` ({machine})", "",
                  f"{rep['cases']} held-out recordings (seed {b['held_out_seed']}) against a simulated baseline "
                  f"(seed {b['seed']}, {b['variants']} variants at {', '.join(f'{g:g}' for g in b['grid_hz'])} Hz), "
                  f"{b['duration_s']:g} s records through the sensor chain." + _held_out_counts(b), ""]
        for name, r in rep["rules"].items():
            fa = r["false_alarm_rate"]
            crack = r["mildest_crack_detected_90"]
            lines += [f"### Rule set `{name}`", "",
                      "| condition | detected |", "|:--|--:|"]
            lines += [f"| {g} | {_pct(v)} |" for g, v in r["detection_rate"].items()]
            lines += [f"| **{g}** | **{_pct(v)}** |" for g, v in r.get("detection_rate_pooled", {}).items()]
            depth = crack["depth_mm_faithful_model"]
            lines += ["",
                      f"- False alarms on {fa['normal_cases']} normal recordings: misfire {_pct(fa['misfire'])}, "
                      f"crack {_pct(fa['crack'])}.",
                      f"- Outside the grid answered `no-baseline`: {_pct(r['outside_grid_no_baseline_rate'])}.",
                      f"- Mildest crack detected in ≥ 90 %: K_open/Kd0 = {crack['stiffness_ratio']}"
                      + ("" if crack["stiffness_ratio"] is None else
                         f" — faithful crack model: {'no depth < 14 mm reaches it' if depth is None else f'{depth:.2f} mm'}"),
                      f"- Smallest misfire fraction detected in ≥ 90 %: {r['smallest_misfire_detected_90']}.",
                      "", "Confusion (rows: truth; columns: verdict):", "",
                      "| truth | " + " | ".join(VERDICTS) + " |",
                      "|:--|" + "--:|" * len(VERDICTS)]
            for truth, row in r["confusion"].items():
                lines.append(f"| {truth} | " + " | ".join(str(row.get(v, 0)) for v in VERDICTS) + " |")
            lines.append("")
            for feature, groups in r.get("crack_evidence", {}).items():
                floor = groups.get("normal", {}).get("median")
                lines += [f"Crack evidence, `{feature}` (median over the group; the normal recordings' median is "
                          "the floor a crack must rise out of):", "",
                          "| group | cases | median value | median threshold | value / floor |", "|:--|--:|--:|--:|--:|"]
                for g, e in groups.items():
                    ratio = "–" if not floor else f"{e['median'] / floor:.2f}"
                    lines.append(f"| {g} | {e['cases']} | {e['median']:.4g} | {e['threshold_median']:.4g} | {ratio} |")
                lines.append("")
            lines += _real_machine(r)
        lines += ["Faithful crack model, K_open/Kd0 by depth: "
                  + ", ".join(f"{k}: {v:.6f}" for k, v in b["crack_depth_for_ratio"].items()), ""]
    return "\n".join(lines)


def _sections(body: str) -> list[tuple[str, str]]:
    """``(heading, text)`` of each ``## `` section of a held-out body, in order (text includes the heading)."""
    out: list[tuple[str, str]] = []
    for block in ("\n" + body.strip("\n")).split("\n## ")[1:]:
        text = "## " + block
        out.append((text.split("\n", 1)[0], text.rstrip("\n") + "\n"))
    return out


def _summary_rows(lines: list[str]) -> list[str]:
    """The table rows (after the header's rule) of a summary section's lines."""
    rule = next(i for i, line in enumerate(lines) if line.startswith("|:--"))
    return [line for line in lines[rule + 1:] if line.startswith("| ")]


def _row_key(row: str) -> tuple[str, str]:
    cells = row.split("|")
    return cells[1].strip(), cells[2].strip()


def merge_held_out(datas: list[dict], kept_body: str) -> str:
    """The held-out body with the sections of ``datas`` replacing those of the same heading in ``kept_body``
    (new ones appended) and their summary rows replacing those of the same sensor, set and rule set."""
    new = _sections(render_held_out(datas))
    new_summary = dict(new[0:1])
    fresh = {h: t for h, t in new[1:]}
    kept = _sections(kept_body)
    out: list[str] = []
    for heading, text in kept:
        if heading.startswith("## Summary against the targets") and new_summary:
            lines = text.rstrip("\n").split("\n")
            rows = _summary_rows(lines)
            given = {_row_key(r): r for r in _summary_rows(next(iter(new_summary.values())).rstrip("\n").split("\n"))}
            merged = [given.pop(_row_key(r), r) for r in rows] + list(given.values())
            head = lines[:lines.index(rows[0])] if rows else lines
            out.append("\n".join(head + merged) + "\n")
        else:
            out.append(fresh.pop(heading, text))
    out += list(fresh.values())
    return "\n".join(t.rstrip("\n") + "\n" for t in out)


def main(argv: list[str]) -> int:
    merge = "--merge" in argv[1:]
    datas = [json.loads(Path(a).read_text()) for a in argv[1:] if a != "--merge"]
    out = ROOT / "docs" / "evaluation.md"
    existing = out.read_text(encoding="utf-8") if out.is_file() else ""
    out.write_text(render(datas, existing, merge=merge), encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
