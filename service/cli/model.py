"""Model commands: natural frequencies, mesh stiffness, crack stiffness, identification, and the
``iasmon model`` group (``model calibrate``: a model fitted to the machine's healthy recordings)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from service.cli._common import echo_json, fail, progress_disable, user_errors
from service.schemas import DEFAULT_CALIBRATION_ROUNDS, MAX_CALIBRATION_ROUNDS

if TYPE_CHECKING:
    from service.pipeline.calibration import MachineCalibration

# The simulator's names are imported by the command that uses them: ``modal`` and ``identify`` load scipy,
# which ``iasmon model --help`` (this module) does not need.

ParametersOpt = Annotated[
    str | None,
    typer.Option("--parameters", help="Parameter set name or JSON parameter file."),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON.")]


def _table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def modal(parameters: ParametersOpt = None, as_json: JsonOpt = False) -> None:
    """Natural frequencies (min/max over a period) of the crankshaft, gearbox and coupled systems."""
    from simulator import PAPER_TABLE5, DrivetrainModel, load_parameter_set, modal_analysis

    with user_errors():
        result = modal_analysis(DrivetrainModel(load_parameter_set(parameters)))
    if as_json:
        echo_json(result.to_dict())
        return
    for system in ("crankshaft", "gearbox", "coupled"):
        typer.echo(f"\n{system} system (Hz)")
        rows = [["mode", "min", "max", "paper min", "paper max", "err min", "err max"]]
        paper = [(0.0, 0.0), *PAPER_TABLE5[system]]
        for m, (lo, hi) in zip(getattr(result, system), paper, strict=True):
            err = ["", ""] if lo == 0 else [f"{100 * (m.min_hz / lo - 1):+.3f}%", f"{100 * (m.max_hz / hi - 1):+.3f}%"]
            rows.append([str(m.mode), f"{m.min_hz:.4f}", f"{m.max_hz:.4f}", f"{lo:.4f}", f"{hi:.4f}", *err])
        typer.echo(_table(rows))


def mesh_stiffness(parameters: ParametersOpt = None, as_json: JsonOpt = False) -> None:
    """Contact ratio and time-varying mesh stiffness of the gear pair (potential-energy method)."""
    from simulator import DrivetrainModel, load_parameter_set

    with user_errors():
        mesh = DrivetrainModel(load_parameter_set(parameters)).mesh
    out = {"contact_ratio": mesh.contact_ratio, "km_min_n_per_m": mesh.min,
           "km_max_n_per_m": mesh.max, "km_mean_n_per_m": mesh.mean}
    if as_json:
        echo_json(out)
        return
    typer.echo(f"contact ratio  {mesh.contact_ratio:.4f}")
    typer.echo(f"Km min         {mesh.min:.4e} N/m")
    typer.echo(f"Km max         {mesh.max:.4e} N/m")
    typer.echo(f"Km mean        {mesh.mean:.4e} N/m")


def crack_stiffness_cmd(
    depth_mm: Annotated[float, typer.Option("--depth-mm", help="Crack depth at the surface, mm.")],
    parameters: ParametersOpt = None,
    as_json: JsonOpt = False,
) -> None:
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
    typer.echo(f"crack depth            {depth_mm:g} mm")
    typer.echo(f"added flexibility mu   {crack.flexibility:.4e} rad/(N m)")
    typer.echo(f"healthy Kd0            {crack.healthy:.2f} N m/rad")
    typer.echo(f"K_open / Kd0           {crack.open_ratio:.6f}")


def identify_cmd(
    parameters: ParametersOpt = None,
    starts: Annotated[int, typer.Option(min=1, help="Least-squares starts.")] = 8,
    seed: Annotated[int, typer.Option(help="Seed of the start scatter.")] = 0,
    out: Annotated[Path | None, typer.Option("--out", help="Write the identified parameter file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    as_json: JsonOpt = False,
) -> None:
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
    typer.echo("identified values:")
    for key, value in result.values.items():
        typer.echo(f"  {key:20s} {value:.6g} {base.unit(key)}")
    typer.echo("rows left out of the fit:")
    for c in result.checks:
        if not c.consistent:
            typer.echo(f"  {c.system} mode {c.mode}: {c.reason}")
    typer.echo("errors (model / paper - 1):")
    for system, rows in result.errors.items():
        for r in rows:
            err_min, err_max = 100 * r["min_error"], 100 * r["max_error"]
            typer.echo(f"  {system:10s} mode {r['mode']}: min {err_min:+.3f}%  max {err_max:+.3f}%")
    weak = ", ".join(f"{k.split('.')[1]} {v:+.2f}" for k, v in result.weakest_direction.items())
    typer.echo(f"least determined combination (log-parameters): {weak} "
               f"(singular value {result.singular_values[-1]:.3g} of {result.singular_values[0]:.3g})")
    for alt in result.alternatives:
        typer.echo(f"near-equivalent minimum (cost {alt['cost']:.3g} vs {result.cost:.3g}): "
                   + json.dumps({k.split('.')[1]: round(v, 6) for k, v in alt["values"].items()}))




model_app = typer.Typer(help="The drivetrain model of a machine.", no_args_is_help=True)


def _sensors_of(files: list[Path], sensors: list[str]) -> list[str]:
    """One sensor per file: a single ``--sensor`` for all, or one per file in order."""
    if len(sensors) == 1:
        return sensors * len(files)
    if len(sensors) != len(files):
        fail(f"give --sensor once (all recordings) or once per recording: {len(sensors)} for {len(files)} files")
    return sensors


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


def calibrate_cmd(
    files: Annotated[list[Path], typer.Argument(help="Healthy recordings (voltage traces) of the machine.")],
    out: Annotated[Path, typer.Option("--out", help="Parameter file to write (usable by every --parameters).")],
    sensor: Annotated[list[str], typer.Option(
        "--sensor", help="Sensor preset of the recordings: once for all, or once per file in order.")]
    = ["driven-encoder"],  # noqa: B006 - typer reads the default, nothing mutates it
    parameters: ParametersOpt = None,
    rounds: Annotated[int, typer.Option(min=1, max=MAX_CALIBRATION_ROUNDS,
                                        help="Rounds of the sensor-chain correction.")] = DEFAULT_CALIBRATION_ROUNDS,
    sample_rate_hz: Annotated[float | None, typer.Option("--sample-rate-hz", help="Sample rate of raw files, Hz.")]
    = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Fit the model's uncertain parameters (gas torque, damping, load, inertias, stiffnesses) to
    the machine's healthy recordings and write the calibrated parameter file."""
    from tqdm import tqdm

    from service.cli.baseline import _sha256
    from service.cli.diagnose import trace_features
    from service.pipeline.calibration import CalibrationRecord, calibrate_machine
    from simulator import load_parameter_set

    with user_errors():
        base = load_parameter_set(parameters)
        names = _sensors_of(files, sensor)
        bar = tqdm(total=len(files) + 100, desc="calibrate", unit="step", disable=progress_disable(quiet))
        records = []
        for f, s in zip(files, names, strict=True):
            records.append(CalibrationRecord(sensor=s, features=trace_features(f, s, sample_rate_hz=sample_rate_hz),
                                             name=f.name, sha256=_sha256(f)))
            bar.update(1)
        done = [0]

        def progress(fraction: float) -> None:
            n = round(100 * fraction)
            bar.update(max(0, n - done[0]))
            done[0] = max(done[0], n)

        result = calibrate_machine(records, base, rounds=rounds, progress=progress)
        bar.close()
        try:
            result.parameters.save(out)
        except OSError as exc:
            fail(f"cannot write {out}: {exc.strerror or exc}")
    if as_json:
        echo_json(result.to_dict())
        return
    typer.echo(_calibration_table(result, out))


model_app.command("calibrate")(calibrate_cmd)


def register(app: typer.Typer) -> None:
    """Add the model commands to ``app``."""
    app.command("modal")(modal)
    app.command("mesh-stiffness")(mesh_stiffness)
    app.command("crack-stiffness")(crack_stiffness_cmd)
    app.command("identify")(identify_cmd)
    app.add_typer(model_app, name="model")
