"""``iasmon evaluate``: detection performance on a held-out simulated set, or on machines that
are not the reference (``--machines N``), each judged by the reference baseline and by a
baseline commissioned from its own recordings."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import click

from diagnostics import SENSOR_NAMES, VERDICTS, SensorName
from service.cli._common import (
    backlash_option,
    echo_json,
    mean_load_option,
    progress_disable,
    user_errors,
)
from service.cli._params import PATH

if TYPE_CHECKING:
    from diagnostics import Baseline

#: Sensors to evaluate: both, or one of them.
SensorChoice = Literal["both", SensorName]
#: Why ``--baseline`` wants one ``--sensor``.
_ONE_SENSOR = "--baseline judges one sensor's recordings: give " + " or ".join(f"--sensor {s}" for s in SENSOR_NAMES)


def _check_sensor(path: Path, baseline: Baseline, sensor: str) -> None:
    """Refuse a baseline file of one of the presets other than ``sensor``."""
    if baseline.sensor in SENSOR_NAMES and baseline.sensor != sensor:
        raise ValueError(f"{path} is a baseline of the {baseline.sensor}, not of the {sensor}")


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:5.1f} %"


def _print(report: dict[str, Any]) -> None:
    click.echo(f"\n== {report['sensor']}: {report['cases']} held-out recordings "
               f"(baseline seed {report['baseline']['seed']}, held-out seed {report['baseline']['held_out_seed']}, "
               f"{report['baseline']['duration_s']:g} s records)")
    for name, r in report["rules"].items():
        click.echo(f"\n-- rule set {name}: crack features {', '.join(r['config']['crack_features'])}"
                   f"{' + ripple index' if r['config']['crack_requires_ripple'] else ''}")
        verdicts = VERDICTS
        click.echo("confusion (rows: truth, columns: verdict)")
        click.echo(f"{'':>14}" + "".join(f"{v:>15}" for v in verdicts))
        for truth, row in r["confusion"].items():
            click.echo(f"{truth:>14}" + "".join(f"{row.get(v, 0):>15}" for v in verdicts))
        click.echo("detection rate")
        for group, rate in r["detection_rate"].items():
            click.echo(f"  {group:>18}  {_pct(rate)}")
        fa = r["false_alarm_rate"]
        click.echo(f"false alarms on {fa['normal_cases']} normal recordings: misfire {_pct(fa['misfire'])}, "
                   f"crack {_pct(fa['crack'])}")
        click.echo(f"outside the grid answered no-baseline: {_pct(r['outside_grid_no_baseline_rate'])}")
        crack = r["mildest_crack_detected_90"]
        depth = crack["depth_mm_faithful_model"]
        click.echo(f"mildest crack detected >= 90 %: K_open/Kd0 = {crack['stiffness_ratio']}"
                   + ("" if crack["stiffness_ratio"] is None else
                      f" (faithful crack model: {'no depth reaches it' if depth is None else f'{depth:.2f} mm'})"))
        click.echo(f"smallest misfire fraction detected >= 90 %: {r['smallest_misfire_detected_90']}")
        groups = r.get("false_alarm_by_group", {})
        if groups:
            click.echo("false alarms per normal group (misfire, crack; cases)")
            for group, g in groups.items():
                click.echo(f"  {group:>36}  {_pct(g['misfire'])}  {_pct(g['crack'])}  {g['cases']}")
        named = r.get("misfire_cylinder_named", {})
        for group, rate in r.get("misfire_detection_by_cylinder", {}).items():
            n = named.get(group)
            click.echo(f"  {group:>36}  {_pct(rate)}"
                       + ("" if not n or not n["detected"] else f"  cylinder named right {n['right']}/{n['detected']}"))
        window = r.get("crack_assessable_by_speed", {})
        if window:
            click.echo("crack assessable (fraction of crack recordings) by speed: "
                       + ", ".join(f"{s} Hz {_pct(v)}" for s, v in window.items()))


# Over 80 lines on purpose: its decorators are the command's option list; the body is about 45 lines.
@click.command("evaluate")
@click.option("--sensor", type=click.Choice(["both", *SENSOR_NAMES]), default="both", help="Sensor(s) to evaluate.")
@click.option("--seed", type=int, default=2024, help="Seed of the held-out set.")
@click.option("--baseline-seed", type=int, default=0, help="Seed of the simulated baseline.")
@click.option("--variants", type=int, default=20, help="Baseline variants per grid speed.")
@click.option("--normals", type=int, default=12, help="Normal recordings per held-out speed.")
@click.option("--repeats", type=int, default=3, help="Recordings per misfire fraction and crack ratio per speed.")
@click.option("--duration-s", type=float, default=10.0, help="Record length, s.")
@click.option("--parameters", help="Parameter set of the simulations.")
@click.option("--imperfections/--no-imperfections", default=True,
              help="Real machines: healthy imperfections drawn into baseline and held-out set (default), "
                   "plus one imperfection at a time; or the idealised machine.")
@click.option("--single-imperfections", type=click.IntRange(min=0), default=1,
              help="Normal recordings per held-out speed, imperfection and magnitude (one at a time).")
@click.option("--misfire-repeats", type=click.IntRange(min=1),
              help="Misfire recordings per fraction and speed (default --repeats).")
@click.option("--cycle-reference/--no-cycle-reference", default=True,
              help="Also evaluate the phasor rule with the simulator's cylinder-1 TDC reference.")
@mean_load_option
@backlash_option
@click.option("--baseline", type=PATH,
              help="Judge the held-out set against this baseline JSON (one --sensor) instead of "
                   "simulating one, e.g. one built at another operating point.")
@click.option("--machines", type=click.IntRange(min=0), default=0,
              help="Evaluate on N machines drawn around the reference (other gas torque, damping, inertias, "
                   "stiffnesses, imperfections), each judged by the reference baseline (--baseline or the "
                   "shipped one) and by a baseline commissioned from its own recordings; 0: the held-out "
                   "set of the reference machine.")
@click.option("--commission-records", type=click.IntRange(min=3), default=4,
              help="With --machines: commissioning records per speed and machine.")
@click.option("--healthy-records", type=click.IntRange(min=0), default=2,
              help="With --machines: new healthy records per speed and machine.")
@click.option("--crack-repeats", type=click.IntRange(min=0), default=1,
              help="With --machines: records per crack ratio, speed and machine (--misfire-repeats, default 1: "
                   "per misfire fraction, cylinder, speed and machine).")
@click.option("--rules", default="", show_default=False,
              help="With --machines: the rule set (paper, sideband; default the service's).")
@click.option("--calibrated", is_flag=True,
              help="With --machines: also judge each machine by a model calibrated to its commissioning records "
                   "(set c: the fitted model's misfire and crack signatures on its commissioned bands), with the "
                   "calibration's accuracy and cases at the stated minimum detectable crack.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def evaluate_cmd(sensor: SensorChoice, seed: int, baseline_seed: int, variants: int, normals: int, repeats: int,
                 duration_s: float, parameters: str | None, imperfections: bool, single_imperfections: int,
                 misfire_repeats: int | None, cycle_reference: bool, mean_load: str, backlash_um: float,
                 baseline: Path | None, machines: int, commission_records: int, healthy_records: int,
                 crack_repeats: int, rules: str, calibrated: bool, quiet: bool, as_json: bool) -> None:
    """Diagnose a held-out simulated set and report detection and false-alarm rates."""
    from tqdm import tqdm

    from service.pipeline.evaluation import evaluate
    from simulator import OperatingPoint, check_mean_load

    sensors: list[str] = list(SENSOR_NAMES) if sensor == "both" else [sensor]
    if machines:
        _off_reference(sensors, machines=machines, seed=seed, commission_records=commission_records,
                       healthy_records=healthy_records, misfire_repeats=misfire_repeats or 1,
                       crack_repeats=crack_repeats, duration_s=duration_s, parameters=parameters,
                       rules=rules, operating=(mean_load, backlash_um), baseline=baseline, quiet=quiet,
                       as_json=as_json, calibrated=calibrated)
        return
    reports = []
    with user_errors():
        operating = OperatingPoint(mean_load=check_mean_load(mean_load), backlash_um=backlash_um)
        given = None
        if baseline is not None:
            from diagnostics import Baseline

            if len(sensors) != 1:
                raise ValueError(_ONE_SENSOR)
            given = Baseline.load(baseline)
            _check_sensor(baseline, given, sensors[0])
        for name in sensors:
            with tqdm(total=100, desc=f"evaluate {name}", unit="%", disable=progress_disable(quiet),
                      bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:

                def advance(fraction: float, bar: tqdm = bar) -> None:
                    bar.update(round(100 * fraction) - bar.n)

                rep = evaluate(name, baseline=given, seed=seed, baseline_seed=baseline_seed, variants=variants,
                               normals=normals, repeats=repeats, duration_s=duration_s, parameters=parameters,
                               progress=advance,
                               imperfections=imperfections, single_imperfections=single_imperfections,
                               misfire_repeats=misfire_repeats, cycle_reference=cycle_reference,
                               operating=operating)
            reports.append(rep.to_dict())
    if as_json:
        echo_json({"sensors": reports})
        return
    for rep_dict in reports:
        _print(rep_dict)


def _off_reference(sensors: list[str], *, machines: int, seed: int, commission_records: int, healthy_records: int,
                   misfire_repeats: int, crack_repeats: int, duration_s: float, parameters: str | None, rules: str,
                   operating: tuple[str, float], baseline: Path | None, quiet: bool, as_json: bool,
                   calibrated: bool = False) -> None:
    """``evaluate --machines N``: the off-reference evaluation of each sensor."""
    from tqdm import tqdm

    from diagnostics import DEFAULT_RULE_PRESET, Baseline, rule_preset
    from service.pipeline.offreference import CALIBRATED_BASELINE, evaluate_off_reference
    from service.pipeline.reference import load_shipped
    from simulator import OperatingPoint, check_mean_load

    reports = []
    with user_errors():
        point = OperatingPoint(mean_load=check_mean_load(operating[0]), backlash_um=operating[1])
        rule_set = rules or DEFAULT_RULE_PRESET
        rule_preset(rule_set)  # refuses an unknown name before any simulation
        if baseline is not None and len(sensors) != 1:
            raise ValueError(_ONE_SENSOR)
        for name in sensors:
            if baseline is not None:
                reference = Baseline.load(baseline)
                _check_sensor(baseline, reference, name)
            else:
                shipped = load_shipped(name)
                if shipped is None:
                    raise ValueError(f"this build ships no reference baseline of the {name}; give --baseline FILE")
                reference = Baseline.from_dict(shipped.data)
            with tqdm(total=100, desc=f"evaluate {name} on {machines} machines", unit="%",
                      disable=progress_disable(quiet), bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:

                def advance(fraction: float, bar: tqdm = bar) -> None:
                    bar.update(round(100 * fraction) - bar.n)

                if calibrated:
                    from service.pipeline.calibrated_evaluation import evaluate_calibrated

                    rep = evaluate_calibrated(name, reference=reference, machines=machines, seed=seed,
                                              duration_s=duration_s, parameters=parameters, rules=rule_set,
                                              operating=point, progress=advance,
                                              commission_records=commission_records,
                                              healthy_records=healthy_records, misfire_repeats=misfire_repeats,
                                              crack_repeats=crack_repeats)
                else:
                    rep = evaluate_off_reference(name, reference=reference, machines=machines, seed=seed,
                                                 commission_records=commission_records,
                                                 healthy_records=healthy_records, misfire_repeats=misfire_repeats,
                                                 crack_repeats=crack_repeats, duration_s=duration_s,
                                                 parameters=parameters, rules=rule_set,
                                                 calibrated=CALIBRATED_BASELINE, operating=point, progress=advance)
            reports.append(rep.to_dict())
    if as_json:
        echo_json({"sensors": reports})
        return
    for rep_dict in reports:
        _print_off_reference(rep_dict)


def _count(r: dict[str, Any]) -> str:
    """``k/n (x %, >= b %)`` of a detection count with its one-sided 95 % lower bound."""
    if not r["cases"]:
        return "-"
    return f"{r['detected']}/{r['cases']} ({_pct(r['rate'])}, >= {_pct(r['lower_95'])})"


def _print_off_reference(report: dict[str, Any]) -> None:
    s, t = report["setup"], report["targets"]
    click.echo(f"\n== {report['sensor']}: {s['machines']} machines drawn around {s['parameters']} (seed {s['seed']}), "
               f"{s['recordings']} recordings of {s['duration_s']:g} s at {', '.join(f'{v:g}' for v in s['speeds_hz'])}"
               f" Hz (+/- {s['speed_within_hz']:g} Hz); {s['commission_records']} commissioning records per speed")
    for name, r in report["sets"].items():
        click.echo(f"\n-- baseline: {name}")
        if not r["run"]:
            click.echo(f"not run: {r['reason']}")
            continue
        for machine, why in r.get("not_built", {}).items():
            click.echo(f"{machine}: no baseline ({why})")
        if r.get("warning_codes"):
            click.echo("diagnosis warnings: " + ", ".join(f"{k} {n}" for k, n in r["warning_codes"].items()))
        h = r["healthy"]
        others = {v: k for v, k in h["verdicts"].items() if v != "normal" and "misfire" not in v and "crack" not in v}
        click.echo(f"healthy: {h['cases']} recordings, silent fault verdicts {h['fault']} ({_pct(h['fault_rate'])}, "
                   f"95 % bound {_pct(h['fault_upper_95'])}; target <= {_pct(t['silent_fault_max'])})"
                   + "".join(f", {v} {k}" for v, k in others.items()))
        click.echo(f"worst group's false alarms: {_pct(r['worst_group_fault_rate'])} "
                   f"(target <= {_pct(t['false_alarm_per_group_max'])} per group)")
        for kind, groups in r["false_alarm_by"].items():
            click.echo(f"  per {kind}: " + ", ".join(f"{g} {v['fault']}/{v['cases']}" for g, v in groups.items()))
        for frac, m in r["misfire"].items():
            click.echo(f"misfire {frac:>7}: {_count(m)} (target >= {_pct(t[f'misfire_{frac}_min'])}); "
                       + ", ".join(f"{c} {_count(v)}" for c, v in m["by_cylinder"].items()))
        click.echo(f"crack ({s['crack_model']}) per speed and K_open/Kd0: detected; beyond the machine's own "
                   f"spread: detected there (target >= {_pct(t['crack_beyond_spread_min'])})")
        for speed, ratios in r["crack_by_speed"].items():
            for ratio, c in ratios.items():
                click.echo(f"  {speed:>4} Hz, {ratio}: {_count(c)}; beyond spread {c['beyond_spread']}/{c['cases']}: "
                           f"{_count(c['beyond_spread_detected'])}; not assessable {c['not_assessable']}")
        _print_calibrated(r)


def _print_calibrated(r: dict[str, Any]) -> None:
    """What only set (c) has: where the crack is assessable, the stated minimum detectable crack, the fit."""
    for ratio, w in r.get("crack_where_assessable", {}).items():
        click.echo(f"crack {ratio}: where the gate says assessable {_count(w['gate_assessable'])}; where the stated "
                   f"minimum detectable crack is at least as mild {_count(w['stated_detectable'])}")
    md = r.get("minimum_detectable_crack")
    if md:
        t = md["targets"]
        click.echo(f"stated minimum detectable crack ({md['crack_model']}): at that level "
                   f"{_count(md['levels']['at level'])} (target >= {_pct(t['at_level_min'])}); at half of it "
                   f"{_count(md['levels']['at half'])} "
                   f"(target <= {_pct(t['at_half_max'])}); not stated at {md['not_stated']} machine speeds")
    acc = r.get("calibration_accuracy")
    if acc:
        click.echo("calibration, true against fitted (median |err|, p90 |err|, within 10 %, set by the recordings):")
        for key, p in acc["parameters"].items():
            click.echo(f"  {key:<26} {_pct(p['median_abs_error'])} {_pct(p['p90_abs_error'])} "
                       f"{_pct(p['within_10pct'])} {_pct(p['by_recordings'])}")
        click.echo(f"  fit median {acc['calibrate_s_median']:.1f} s, signatures median "
                   f"{acc['signatures_s_median']:.1f} s per machine")


def register(app: click.Group) -> None:
    """Add ``evaluate`` to ``app``."""
    app.add_command(evaluate_cmd)
