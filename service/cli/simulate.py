"""``iasmon simulate``: torsional response under a condition, its IAS components and a sensor trace."""

from __future__ import annotations

import enum
import json
import warnings
from pathlib import Path
from typing import Any

import click

from diagnostics import SENSOR_NAMES, SensorName, read_components
from service.cli._common import echo_json, mean_load_option, progress_bar, progress_disable, user_errors
from service.cli._params import PATH
from simulator import (
    SENSOR_NODE,
    Condition,
    ConditionError,
    Imperfections,
    Response,
    SimulatorWarning,
    UnsteadyResponseWarning,
    load_parameter_set,
    simulate,
    synthesize_trace,
    write_trace,
)

#: Nodes reported by ``simulate --json``.
REPORTED_NODES = ("flywheel", "driven")


class ConditionName(enum.StrEnum):
    """Operating conditions of the CLI."""

    normal = "normal"
    misfire = "misfire"
    crack = "crack"
    misfire_crack = "misfire+crack"


def build_condition(
    speed_hz: float,
    condition: str,
    *,
    misfire_cylinder: int = 1,
    misfire_fraction: float = 1.0,
    crack_depth_mm: float | None = None,
    crack_stiffness_ratio: float | None = None,
    gas_model: str = "motored",
    crack_model: str = "twist",
    crack_breathing: str = "switching",
    mean_load: str = "none",
    mean_load_nm: float | None = None,
    imperfections: Imperfections | None = None,
    governor: str = "refuel",
) -> Condition:
    """The :class:`Condition` for the CLI's options (raises ConditionError on a contradiction)."""
    misfire = condition in ("misfire", "misfire+crack")
    crack = condition in ("crack", "misfire+crack")
    if crack and crack_depth_mm is None and crack_stiffness_ratio is None:
        crack_depth_mm = 3.0  # the paper's crack
    if not crack and (crack_depth_mm is not None or crack_stiffness_ratio is not None):
        raise ValueError(f"--crack-depth-mm / --crack-stiffness-ratio need --condition crack, not {condition}")
    return Condition(
        speed_hz=speed_hz,
        misfire_cylinder=misfire_cylinder if misfire else None,
        misfire_fraction=misfire_fraction if misfire else 1.0,
        crack_depth_mm=crack_depth_mm if crack else None,
        crack_stiffness_ratio=crack_stiffness_ratio if crack else None,
        gas_model=gas_model,
        crack_model=crack_model,
        crack_breathing=crack_breathing,
        mean_load="propeller" if mean_load_nm is not None else mean_load,
        mean_load_nm=mean_load_nm,
        imperfections=imperfections or Imperfections(),
        governor=governor,
    )


def build_imperfections(path: Path | None, flags: dict[str, float | None]) -> Imperfections:
    """Imperfections from an optional JSON file (``Imperfections.to_dict`` form), overridden by the flags given."""
    data: dict[str, Any] = {}
    if path is not None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ConditionError(f"{path}: not a readable imperfections JSON file ({exc})") from exc
        if not isinstance(data, dict):
            raise ConditionError(f"{path}: an imperfections file must hold a JSON object")
    data.update({k: v for k, v in flags.items() if v is not None})
    return Imperfections.from_dict(data)


def response_components(response: Response) -> dict[str, dict[str, float]]:
    """Component amplitudes (deg/s) of the IAS fluctuation at the reported nodes."""
    return {
        node: read_components(response.ias_deg_s(node), response.sample_rate_hz, response.speed_hz,
                              gear_ratio=response.ratio)
        for node in REPORTED_NODES
    }


# Over 80 lines on purpose: its decorators are the command's option list; the body is about 65 lines.
@click.command("simulate")
@click.option("--speed-hz", type=float, required=True, help="Crankshaft frequency f, Hz (10-60).")
@click.option("--condition", type=click.Choice([c.value for c in ConditionName]), default=ConditionName.normal.value,
              help="Operating condition.")
@click.option("--misfire-cylinder", type=int, default=1, help="Misfiring cylinder, 1 or 2.")
@click.option("--misfire-fraction", type=float, default=1.0, help="Fraction of its combustion lost, 0-1.")
@click.option("--crack-depth-mm", type=float, help="Slant-crack depth, mm (faithful model).")
@click.option("--crack-stiffness-ratio", type=float, help="Crack as open-crack stiffness ratio K_open/Kd0 in (0, 1].")
@click.option("--gas-model", default="motored", help="Misfire leaves the 'motored' pressure or 'no-gas' (paper).")
@click.option("--crack-model", default="twist",
              help="Crack breathing: 'twist' (paper, twist sign), 'rotation' (the shaft's bending) or 'stress' "
                   "(normal stress on the crack plane from bending, thrust and torsion).")
@click.option("--governor", default="refuel",
              help="Under a mean load: 'refuel' (part-load governor, a misfire is compensated) or 'trim' "
                   "(fuel kept, a flywheel trim torque).")
@click.option("--crack-breathing", default="switching",
              help="Rotation crack: 'switching' (Gasch) or 'cosine' (Mayes & Davies).")
@mean_load_option
@click.option("--mean-load-nm", type=float,
              help="Mean load torque at the driven shaft, N m (implies --mean-load propeller).")
@click.option("--imperfections", type=PATH, help="Imperfections JSON file (every field; the flags below override it).")
@click.option("--encoder-eccentricity-um", type=float, help="Driven encoder disc eccentricity, um.")
@click.option("--encoder-read-radius-mm", type=float, help="Encoder read radius, mm (40).")
@click.option("--hole-error-deg", type=float, help="RMS random hole-position error, deg.")
@click.option("--pinion-te-um", type=float, help="Pinion eccentricity TE amplitude (1x), um.")
@click.option("--gear-te-um", type=float, help="Gear eccentricity TE amplitude (1 f_driven), um.")
@click.option("--backlash-um", type=float, help="Total normal backlash, um (ISO/TR 10064-2: 103).")
@click.option("--coupling-modulation", type=float,
              help="Coupling stiffness modulation once per driven revolution, relative.")
@click.option("--hunting", type=float, help="Governor hunting, relative speed amplitude.")
@click.option("--hunting-hz", type=float, help="Governor hunting frequency, Hz (0.4).")
@click.option("--speed-ramp", type=float, help="Speed wander: relative ramp over the record.")
@click.option("--cylinder-imbalance", type=float, help="Cylinder 1 minus 2 combustion, relative.")
@click.option("--parameters", help="paper (default), physical, identified or a file.")
@click.option("--duration-s", type=float, default=10.0, help="Kept record length, s.")
@click.option("--warmup-s", type=float, default=2.0, help="Start-up time integrated and dropped, s.")
@click.option("--dt", type=float, default=1e-4, help="Time step, s.")
@click.option("--seed", type=int, help="Seed of the sensor noise.")
@click.option("--out", type=PATH, help="Write the response (NPZ).")
@click.option("--trace-out", type=PATH, help="Write a sensor voltage trace (.wav or .npz).")
@click.option("--sensor", type=click.Choice(SENSOR_NAMES), default="driven-encoder", help="Sensor of --trace-out.")
@click.option("--noise-v", type=float, default=0.0, help="RMS sensor noise of --trace-out, V.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def simulate_cmd(speed_hz: float, condition: str, misfire_cylinder: int, misfire_fraction: float,
                 crack_depth_mm: float | None, crack_stiffness_ratio: float | None, gas_model: str, crack_model: str,
                 governor: str, crack_breathing: str, mean_load: str, mean_load_nm: float | None,
                 imperfections: Path | None, encoder_eccentricity_um: float | None,
                 encoder_read_radius_mm: float | None, hole_error_deg: float | None, pinion_te_um: float | None,
                 gear_te_um: float | None, backlash_um: float | None, coupling_modulation: float | None,
                 hunting: float | None, hunting_hz: float | None, speed_ramp: float | None,
                 cylinder_imbalance: float | None, parameters: str | None, duration_s: float, warmup_s: float,
                 dt: float, seed: int | None, out: Path | None, trace_out: Path | None, sensor: SensorName,
                 noise_v: float, quiet: bool, as_json: bool) -> None:
    """Simulate the drivetrain and report the IAS components at flywheel and driven shaft."""
    with user_errors():
        params = load_parameter_set(parameters)
        imp = build_imperfections(imperfections, {
            "encoder_eccentricity_um": encoder_eccentricity_um, "encoder_read_radius_mm": encoder_read_radius_mm,
            "hole_error_deg": hole_error_deg, "pinion_te_um": pinion_te_um, "gear_te_um": gear_te_um,
            "backlash_um": backlash_um, "coupling_modulation": coupling_modulation, "hunting": hunting,
            "hunting_hz": hunting_hz, "speed_ramp": speed_ramp, "cylinder_imbalance": cylinder_imbalance,
        })
        cond = build_condition(
            speed_hz, condition, misfire_cylinder=misfire_cylinder, misfire_fraction=misfire_fraction,
            crack_depth_mm=crack_depth_mm, crack_stiffness_ratio=crack_stiffness_ratio, gas_model=gas_model,
            crack_model=crack_model, crack_breathing=crack_breathing, mean_load=mean_load,
            mean_load_nm=mean_load_nm, imperfections=imp, governor=governor,
        )
        # About 1.5e6 steps per second of wall time: a bar only for runs longer than a second.
        steps = (duration_s + warmup_s) / dt
        with progress_bar(True if steps < 1.5e6 else progress_disable(quiet), total=100, desc="simulate", unit="%",
                          bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SimulatorWarning)  # reported below from the response
                # No callback without a bar: the run then stays in this thread, on the kernel
                # compiled ahead of time (simulator._aot), without numba's start-up.
                response = simulate(params, cond, duration_s=duration_s, dt=dt, warmup_s=warmup_s,
                                    progress=None if bar is None else lambda f: bar.update(round(100 * f) - bar.n))
        components = response_components(response)
        if out is not None:
            response.save(out)
        trace_path = None
        if trace_out is not None:
            from service.pipeline.encoder_errors import trace_hole_errors

            node = SENSOR_NODE[sensor]
            holes = trace_hole_errors(sensor, imp)
            voltage = synthesize_trace(response.time_s, response.absolute_angle(node), sensor,
                                       noise_v=noise_v, seed=seed, geometric_error_rad=holes)
            trace_path = write_trace(trace_out, voltage, 102400.0)
    result: dict[str, Any] = {"speed_hz": speed_hz, "condition": cond.label, **components}
    result["parameters"] = params.name
    result["crack_open_stiffness_ratio"] = response.metadata["crack_open_stiffness_ratio"]
    result["steady_state"] = response.steady_state
    machine = response.metadata.get("machine")
    if machine is not None:  # what the machine added (mean load, crack model, imperfections, contact loss)
        result["machine"] = machine
        result["imperfections"] = {"on": machine["imperfections"], "values": imp.to_dict()}
    # The library's warnings (simulator.errors.SimulatorWarning), each once on stderr and with its code in the JSON.
    result["warnings"] = list(response.metadata["warnings"])
    result["warning_codes"] = list(response.metadata["warning_codes"])
    for message, code in zip(result["warnings"], result["warning_codes"], strict=True):
        hint = " (--warmup-s)" if code == UnsteadyResponseWarning.code else ""
        click.echo(f"iasmon: warning: {message}{hint}", err=True)
    if trace_path is not None:
        result["trace"] = {"path": str(trace_path), "sensor": sensor, "sample_rate_hz": 102400.0}
    if as_json:
        echo_json(result)
        return
    click.echo(f"{cond.label} at {speed_hz:g} Hz ({params.name}), IAS fluctuation amplitudes in deg/s")
    labels = list(components["flywheel"])
    click.echo(f"{'component':>9}  {'flywheel':>10}  {'driven':>10}")
    for label in labels:
        click.echo(f"{label:>9}  {components['flywheel'][label]:10.3f}  {components['driven'][label]:10.3f}")
    if machine is not None:
        for line in machine_lines(machine, response.metadata["crack_open_fraction"]):
            click.echo(line)


def machine_lines(machine: dict[str, Any], crack_open_fraction: float) -> list[str]:
    """Sentences on what the machine added to a run (mean load and fuel, cylinders, crack, contact)."""
    lines = []
    if machine["mean_load"] != "none":
        lines.append(f"mean load {machine['mean_load_nm']:.4g} N m at the driven shaft; fuel "
                     f"{100 * machine['fuel']:.1f} % of full ({machine['governor']} governor), trim torque "
                     f"{machine['governor_trim_nm']:.3g} N m")
    lines.append(f"cylinder 1 minus 2 combustion: {100 * machine['cylinder_difference']:+.1f} % of their mean")
    stresses = machine.get("crack_stresses")
    if stresses is not None:
        lines.append(f"stress-based crack open {100 * crack_open_fraction:.1f} % of the time: bending "
                     f"{stresses['bending_mpa']:.3g} MPa, thrust {stresses['axial_mpa']:.3g} MPa, mean shear "
                     f"{stresses['mean_shear_mpa']:.3g} MPa"
                     + ((" (the mean torque alone would keep it closed: the vibration opens it)"
                         if crack_open_fraction > 0 else " (the mean torque keeps it closed)")
                        if stresses["stays_closed_statically"] else ""))
    if "contact_loss_fraction" in machine:
        lines.append(f"teeth out of contact {100 * machine['contact_loss_fraction']:.1f} % of the time, on the "
                     f"coast flank {100 * machine['coast_flank_fraction']:.1f} %")
    return lines



def register(app: click.Group) -> None:
    """Add ``simulate`` to ``app``."""
    app.add_command(simulate_cmd)
