"""``iasmon evaluate``: detection performance on a held-out simulated set."""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Annotated, Any

import typer

from service.cli._common import BacklashOpt, MeanLoadOpt, echo_json, progress_disable, user_errors


class SensorChoice(enum.StrEnum):
    """Sensors to evaluate."""

    both = "both"
    driven_encoder = "driven-encoder"
    flywheel_pickup = "flywheel-pickup"


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:5.1f} %"


def _print(report: dict[str, Any]) -> None:
    typer.echo(f"\n== {report['sensor']}: {report['cases']} held-out recordings "
               f"(baseline seed {report['baseline']['seed']}, held-out seed {report['baseline']['held_out_seed']}, "
               f"{report['baseline']['duration_s']:g} s records)")
    for name, r in report["rules"].items():
        typer.echo(f"\n-- rule set {name}: crack features {', '.join(r['config']['crack_features'])}"
                   f"{' + ripple index' if r['config']['crack_requires_ripple'] else ''}")
        verdicts = ["normal", "misfire", "crack", "misfire+crack", "no-baseline"]
        typer.echo("confusion (rows: truth, columns: verdict)")
        typer.echo(f"{'':>14}" + "".join(f"{v:>15}" for v in verdicts))
        for truth, row in r["confusion"].items():
            typer.echo(f"{truth:>14}" + "".join(f"{row.get(v, 0):>15}" for v in verdicts))
        typer.echo("detection rate")
        for group, rate in r["detection_rate"].items():
            typer.echo(f"  {group:>18}  {_pct(rate)}")
        fa = r["false_alarm_rate"]
        typer.echo(f"false alarms on {fa['normal_cases']} normal recordings: misfire {_pct(fa['misfire'])}, "
                   f"crack {_pct(fa['crack'])}")
        typer.echo(f"outside the grid answered no-baseline: {_pct(r['outside_grid_no_baseline_rate'])}")
        crack = r["mildest_crack_detected_90"]
        depth = crack["depth_mm_faithful_model"]
        typer.echo(f"mildest crack detected >= 90 %: K_open/Kd0 = {crack['stiffness_ratio']}"
                   + ("" if crack["stiffness_ratio"] is None else
                      f" (faithful crack model: {'no depth reaches it' if depth is None else f'{depth:.2f} mm'})"))
        typer.echo(f"smallest misfire fraction detected >= 90 %: {r['smallest_misfire_detected_90']}")
        groups = r.get("false_alarm_by_group", {})
        if groups:
            typer.echo("false alarms per normal group (misfire, crack; cases)")
            for group, g in groups.items():
                typer.echo(f"  {group:>36}  {_pct(g['misfire'])}  {_pct(g['crack'])}  {g['cases']}")
        named = r.get("misfire_cylinder_named", {})
        for group, rate in r.get("misfire_detection_by_cylinder", {}).items():
            n = named.get(group)
            typer.echo(f"  {group:>36}  {_pct(rate)}"
                       + ("" if not n or not n["detected"] else f"  cylinder named right {n['right']}/{n['detected']}"))
        window = r.get("crack_assessable_by_speed", {})
        if window:
            typer.echo("crack assessable (fraction of crack recordings) by speed: "
                       + ", ".join(f"{s} Hz {_pct(v)}" for s, v in window.items()))


def evaluate_cmd(
    sensor: Annotated[SensorChoice, typer.Option(help="Sensor(s) to evaluate.")] = SensorChoice.both,
    seed: Annotated[int, typer.Option(help="Seed of the held-out set.")] = 2024,
    baseline_seed: Annotated[int, typer.Option(help="Seed of the simulated baseline.")] = 0,
    variants: Annotated[int, typer.Option(help="Baseline variants per grid speed.")] = 20,
    normals: Annotated[int, typer.Option(help="Normal recordings per held-out speed.")] = 12,
    repeats: Annotated[int, typer.Option(help="Recordings per misfire fraction and crack ratio per speed.")] = 3,
    duration_s: Annotated[float, typer.Option(help="Record length, s.")] = 10.0,
    parameters: Annotated[str | None, typer.Option(help="Parameter set of the simulations.")] = None,
    imperfections: Annotated[bool, typer.Option(
        "--imperfections/--no-imperfections",
        help="Real machines: healthy imperfections drawn into baseline and held-out set (default), "
             "plus one imperfection at a time; or the idealised machine.")] = True,
    single_imperfections: Annotated[int, typer.Option(
        min=0, help="Normal recordings per held-out speed, imperfection and magnitude (one at a time).")] = 1,
    misfire_repeats: Annotated[int | None, typer.Option(
        min=1, help="Misfire recordings per fraction and speed (default --repeats).")] = None,
    cycle_reference: Annotated[bool, typer.Option(
        "--cycle-reference/--no-cycle-reference",
        help="Also evaluate the phasor rule with the simulator's cylinder-1 TDC reference.")] = True,
    mean_load: MeanLoadOpt = "none",
    backlash_um: BacklashOpt = 0.0,
    baseline: Annotated[Path | None, typer.Option(
        "--baseline", help="Judge the held-out set against this baseline JSON (one --sensor) instead of "
                           "simulating one, e.g. one built at another operating point.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Diagnose a held-out simulated set and report detection and false-alarm rates."""
    from tqdm import tqdm

    from service.pipeline.evaluation import evaluate
    from service.pipeline.simulated import OperatingPoint

    sensors = ["driven-encoder", "flywheel-pickup"] if sensor == SensorChoice.both else [sensor.value]
    reports = []
    with user_errors():
        operating = OperatingPoint(mean_load=mean_load, backlash_um=backlash_um)
        given = None
        if baseline is not None:
            from diagnostics import Baseline

            if len(sensors) != 1:
                raise ValueError("--baseline judges one sensor's recordings: give --sensor driven-encoder "
                                 "or --sensor flywheel-pickup")
            given = Baseline.load(baseline)
            if given.sensor in ("driven-encoder", "flywheel-pickup") and given.sensor != sensors[0]:
                raise ValueError(f"{baseline} is a baseline of the {given.sensor}, not of the {sensors[0]}")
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


def register(app: typer.Typer) -> None:
    """Add ``evaluate`` to ``app``."""
    app.command("evaluate")(evaluate_cmd)
