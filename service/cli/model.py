"""Model commands: natural frequencies, mesh stiffness, crack stiffness, identification, and the
``iasmon model`` group (``model calibrate``: a model fitted to the machine's healthy recordings)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import click

from service.cli._common import echo_json, fail, progress_disable, user_errors, writing
from service.cli._params import PATH, Group
from service.schemas import DEFAULT_CALIBRATION_ROUNDS, MAX_CALIBRATION_ROUNDS

if TYPE_CHECKING:
    from service.pipeline.calibration import MachineCalibration

# The simulator's names are imported by the command that uses them: ``modal`` and ``identify`` load scipy,
# which ``iasmon model --help`` (this module) does not need.

parameters_option = click.option("--parameters", help="Parameter set name or JSON parameter file.")
json_option = click.option("--json", "as_json", is_flag=True, help="Print JSON.")


def _table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


@click.command("modal")
@parameters_option
@json_option
def modal(parameters: str | None, as_json: bool) -> None:
    """Natural frequencies (min/max over a period) of the crankshaft, gearbox and coupled systems."""
    from simulator import PAPER_TABLE5, DrivetrainModel, load_parameter_set, modal_analysis

    with user_errors():
        result = modal_analysis(DrivetrainModel(load_parameter_set(parameters)))
    if as_json:
        echo_json(result.to_dict())
        return
    for system in ("crankshaft", "gearbox", "coupled"):
        click.echo(f"\n{system} system (Hz)")
        rows = [["mode", "min", "max", "paper min", "paper max", "err min", "err max"]]
        paper = [(0.0, 0.0), *PAPER_TABLE5[system]]
        for m, (lo, hi) in zip(getattr(result, system), paper, strict=True):
            err = ["", ""] if lo == 0 else [f"{100 * (m.min_hz / lo - 1):+.3f}%", f"{100 * (m.max_hz / hi - 1):+.3f}%"]
            rows.append([str(m.mode), f"{m.min_hz:.4f}", f"{m.max_hz:.4f}", f"{lo:.4f}", f"{hi:.4f}", *err])
        click.echo(_table(rows))


@click.command("mesh-stiffness")
@parameters_option
@json_option
def mesh_stiffness(parameters: str | None, as_json: bool) -> None:
    """Contact ratio and time-varying mesh stiffness of the gear pair (potential-energy method)."""
    from simulator import DrivetrainModel, load_parameter_set

    with user_errors():
        mesh = DrivetrainModel(load_parameter_set(parameters)).mesh
    out = {"contact_ratio": mesh.contact_ratio, "km_min_n_per_m": mesh.min,
           "km_max_n_per_m": mesh.max, "km_mean_n_per_m": mesh.mean}
    if as_json:
        echo_json(out)
        return
    click.echo(f"contact ratio  {mesh.contact_ratio:.4f}")
    click.echo(f"Km min         {mesh.min:.4e} N/m")
    click.echo(f"Km max         {mesh.max:.4e} N/m")
    click.echo(f"Km mean        {mesh.mean:.4e} N/m")


@click.command("crack-stiffness")
@click.option("--depth-mm", type=float, required=True, help="Crack depth at the surface, mm.")
@parameters_option
@json_option
def crack_stiffness_cmd(depth_mm: float, parameters: str | None, as_json: bool) -> None:
    """Additional flexibility of a breathing slant crack and the open-crack stiffness ratio."""
    from simulator import crack_stiffness, load_parameter_set

    with user_errors():
        params = load_parameter_set(parameters)
        crack = crack_stiffness(depth_mm * 1e-3, params.shaft)
    out = {"depth_mm": depth_mm, "flexibility_rad_per_nm": crack.flexibility,
           "kd0_nm_per_rad": crack.healthy, "open_stiffness_ratio": crack.open_ratio}
    if as_json:
        echo_json(out)
        return
    click.echo(f"crack depth            {depth_mm:g} mm")
    click.echo(f"added flexibility mu   {crack.flexibility:.4e} rad/(N m)")
    click.echo(f"healthy Kd0            {crack.healthy:.2f} N m/rad")
    click.echo(f"K_open / Kd0           {crack.open_ratio:.6f}")


@click.command("identify")
@parameters_option
@click.option("--starts", type=click.IntRange(min=1), default=8, help="Least-squares starts.")
@click.option("--seed", type=int, default=0, help="Seed of the start scatter.")
@click.option("--out", type=PATH, help="Write the identified parameter file.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@json_option
def identify_cmd(parameters: str | None, starts: int, seed: int, out: Path | None, quiet: bool,
                 as_json: bool) -> None:
    """Identify Ip, Ig, Ic, Id, Kc and the face width against the paper's Table 5."""
    from tqdm import tqdm

    from simulator import identify, load_parameter_set

    with user_errors():
        base = load_parameter_set(parameters)
        bar = tqdm(total=starts, desc="identify", unit="start", disable=progress_disable(quiet))
        done = [0]

        def progress(fraction: float) -> None:
            n = round(fraction * starts)
            bar.update(n - done[0])
            done[0] = n

        result = identify(base, starts=starts, seed=seed, progress=progress)
        bar.close()
        if out is not None:
            result.apply(base).save(out)
    if as_json:
        echo_json(result.to_dict())
        return
    click.echo("identified values:")
    for key, value in result.values.items():
        click.echo(f"  {key:20s} {value:.6g} {base.unit(key)}")
    click.echo("rows left out of the fit:")
    for c in result.checks:
        if not c.consistent:
            click.echo(f"  {c.system} mode {c.mode}: {c.reason}")
    click.echo("errors (model / paper - 1):")
    for system, rows in result.errors.items():
        for r in rows:
            err_min, err_max = 100 * r["min_error"], 100 * r["max_error"]
            click.echo(f"  {system:10s} mode {r['mode']}: min {err_min:+.3f}%  max {err_max:+.3f}%")
    weak = ", ".join(f"{k.split('.')[1]} {v:+.2f}" for k, v in result.weakest_direction.items())
    click.echo(f"least determined combination (log-parameters): {weak} "
               f"(singular value {result.singular_values[-1]:.3g} of {result.singular_values[0]:.3g})")
    for alt in result.alternatives:
        click.echo(f"near-equivalent minimum (cost {alt['cost']:.3g} vs {result.cost:.3g}): "
                   + json.dumps({k.split('.')[1]: round(v, 6) for k, v in alt["values"].items()}))


model_app = Group("model", help="The drivetrain model of a machine.", no_args_is_help=True)


def _sensors_of(files: Sequence[Path], sensors: Sequence[str]) -> list[str]:
    """One sensor per file: a single ``--sensor`` for all, or one per file in order."""
    if len(sensors) == 1:
        return list(sensors) * len(files)
    if len(sensors) != len(files):
        fail(f"give --sensor once (all recordings) or once per recording: {len(sensors)} for {len(files)} files")
    return list(sensors)


def _calibration_table(result: MachineCalibration, out: Path) -> str:
    lines = [f"wrote {out}: {result.parameters.name} fitted to {len(result.records)} recording(s) "
             f"at {len({round(r['crank_hz'], 1) for r in result.records})} speed(s)",
             f"{'parameter':<26} {'start':>11} {'fitted':>11} {'1 sigma':>8}  set by"]
    for key, value in result.values.items():
        unit = "x start" if key == "load.amplitudes" else result.parameters.unit(key)
        unit = "dimensionless" if unit == "1" else unit
        lines.append(f"{key:<26} {result.start[key]:>11.4g} {value:>11.4g} "
                     f"{100 * result.sigma_log[key]:>7.1f}%  {result.determined_by[key]} ({unit})")
    lines.append(f"residuals    rms {100 * result.rms_log_residual:.2f} % of the order amplitudes, "
                 f"reduced chi-square {result.chi2_reduced:.3g}")
    lines += [f"note         {n}" for n in result.notes]
    lines += [f"not fitted   {key}: {v['reason']}" for key, v in result.identifiability().items()]
    return "\n".join(lines)


@model_app.command("calibrate")
@click.argument("files", nargs=-1, required=True, type=PATH, help="Healthy recordings (voltage traces) of the machine.")
@click.option("--out", type=PATH, required=True, help="Parameter file to write (usable by every --parameters).")
@click.option("--sensor", multiple=True, default=["driven-encoder"],
              help="Sensor preset of the recordings: once for all, or once per file in order.")
@parameters_option
@click.option("--rounds", type=click.IntRange(1, MAX_CALIBRATION_ROUNDS), default=DEFAULT_CALIBRATION_ROUNDS,
              help="Rounds of the sensor-chain correction.")
@click.option("--sample-rate-hz", type=float, help="Sample rate of raw files, Hz.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@json_option
def calibrate_cmd(files: tuple[Path, ...], out: Path, sensor: tuple[str, ...], parameters: str | None, rounds: int,
                  sample_rate_hz: float | None, quiet: bool, as_json: bool) -> None:
    """Fit the model's uncertain parameters (gas torque, damping, load, inertias, stiffnesses) to
    the machine's healthy recordings and write the calibrated parameter file."""
    from tqdm import tqdm

    from service.cli.diagnose import trace_features
    from service.pipeline.calibration import CalibrationRecord, calibrate_machine
    from service.store.traces import file_sha256
    from simulator import load_parameter_set

    with user_errors():
        base = load_parameter_set(parameters)
        names = _sensors_of(files, sensor)
        bar = tqdm(total=len(files) + 100, desc="calibrate", unit="step", disable=progress_disable(quiet))
        records = []
        for f, s in zip(files, names, strict=True):
            records.append(CalibrationRecord(sensor=s, features=trace_features(f, s, sample_rate_hz=sample_rate_hz),
                                             name=f.name, sha256=file_sha256(f)))
            bar.update(1)
        done = [0]

        def progress(fraction: float) -> None:
            n = round(100 * fraction)
            bar.update(max(0, n - done[0]))
            done[0] = max(done[0], n)

        result = calibrate_machine(records, base, rounds=rounds, progress=progress)
        bar.close()
        with writing(out):
            result.parameters.save(out)
    if as_json:
        echo_json(result.to_dict())
        return
    click.echo(_calibration_table(result, out))


def register(app: click.Group) -> None:
    """Add the model commands to ``app``."""
    for command in (modal, mesh_stiffness, crack_stiffness_cmd, identify_cmd, model_app):
        app.add_command(command)
