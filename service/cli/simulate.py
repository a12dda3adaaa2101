"""``iasmon simulate``: torsional response under a condition, its IAS components and a sensor trace."""

from __future__ import annotations

import enum
import json
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer

from diagnostics import SensorName, read_components
from service.cli._common import DEFAULT_OPERATING_POINT, MeanLoadOpt, echo_json, progress_disable, user_errors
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


# Over 80 lines on purpose: its signature is the command's option list (typer reads it); the body is about 65
# lines.
def simulate_cmd(
    speed_hz: Annotated[float, typer.Option("--speed-hz", help="Crankshaft frequency f, Hz (10-60).")],
    condition: Annotated[ConditionName, typer.Option(help="Operating condition.")] = ConditionName.normal,
    misfire_cylinder: Annotated[int, typer.Option(help="Misfiring cylinder, 1 or 2.")] = 1,
    misfire_fraction: Annotated[float, typer.Option(help="Fraction of its combustion lost, 0-1.")] = 1.0,
    crack_depth_mm: Annotated[float | None, typer.Option(help="Slant-crack depth, mm (faithful model).")] = None,
    crack_stiffness_ratio: Annotated[
        float | None, typer.Option(help="Crack as open-crack stiffness ratio K_open/Kd0 in (0, 1].")
    ] = None,
    gas_model: Annotated[str, typer.Option(help="Misfire leaves the 'motored' pressure or 'no-gas' (paper).")] = (
        "motored"
    ),
    crack_model: Annotated[str, typer.Option(help="Crack breathing: 'twist' (paper, twist sign), 'rotation' "
                                                  "(the shaft's bending) or 'stress' (normal stress on the crack "
                                                  "plane from bending, thrust and torsion).")] = "twist",
    governor: Annotated[str, typer.Option(help="Under a mean load: 'refuel' (part-load governor, a misfire is "
                                               "compensated) or 'trim' (fuel kept, a flywheel trim torque).")] = (
        "refuel"),
    crack_breathing: Annotated[str, typer.Option(help="Rotation crack: 'switching' (Gasch) or 'cosine' "
                                                      "(Mayes & Davies).")] = "switching",
    mean_load: MeanLoadOpt = DEFAULT_OPERATING_POINT.mean_load,
    mean_load_nm: Annotated[float | None, typer.Option(help="Mean load torque at the driven shaft, N m "
                                                            "(implies --mean-load propeller).")] = None,
    imperfections: Annotated[Path | None, typer.Option(help="Imperfections JSON file (every field; the flags "
                                                            "below override it).")] = None,
    encoder_eccentricity_um: Annotated[float | None, typer.Option(help="Driven encoder disc eccentricity, um.")] = None,
    encoder_read_radius_mm: Annotated[float | None, typer.Option(help="Encoder read radius, mm (40).")] = None,
    hole_error_deg: Annotated[float | None, typer.Option(help="RMS random hole-position error, deg.")] = None,
    pinion_te_um: Annotated[float | None, typer.Option(help="Pinion eccentricity TE amplitude (1x), um.")] = None,
    gear_te_um: Annotated[float | None, typer.Option(help="Gear eccentricity TE amplitude (1 f_driven), um.")] = None,
    backlash_um: Annotated[float | None, typer.Option(help="Total normal backlash, um (ISO/TR 10064-2: 103).")] = None,
    coupling_modulation: Annotated[float | None, typer.Option(help="Coupling stiffness modulation once per "
                                                                   "driven revolution, relative.")] = None,
    hunting: Annotated[float | None, typer.Option(help="Governor hunting, relative speed amplitude.")] = None,
    hunting_hz: Annotated[float | None, typer.Option(help="Governor hunting frequency, Hz (0.4).")] = None,
    speed_ramp: Annotated[float | None, typer.Option(help="Speed wander: relative ramp over the record.")] = None,
    cylinder_imbalance: Annotated[float | None, typer.Option(help="Cylinder 1 minus 2 combustion, relative.")] = None,
    parameters: Annotated[str | None, typer.Option(help="paper (default), physical, identified or a file.")] = None,
    duration_s: Annotated[float, typer.Option(help="Kept record length, s.")] = 10.0,
    warmup_s: Annotated[float, typer.Option(help="Start-up time integrated and dropped, s.")] = 2.0,
    dt: Annotated[float, typer.Option(help="Time step, s.")] = 1e-4,
    seed: Annotated[int | None, typer.Option(help="Seed of the sensor noise.")] = None,
    out: Annotated[Path | None, typer.Option(help="Write the response (NPZ).")] = None,
    trace_out: Annotated[Path | None, typer.Option(help="Write a sensor voltage trace (.wav or .npz).")] = None,
    sensor: Annotated[SensorName, typer.Option(help="Sensor of --trace-out.")] = "driven-encoder",
    noise_v: Annotated[float, typer.Option(help="RMS sensor noise of --trace-out, V.")] = 0.0,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Simulate the drivetrain and report the IAS components at flywheel and driven shaft."""
    from tqdm import tqdm

    with user_errors():
        params = load_parameter_set(parameters)
        imp = build_imperfections(imperfections, {
            "encoder_eccentricity_um": encoder_eccentricity_um, "encoder_read_radius_mm": encoder_read_radius_mm,
            "hole_error_deg": hole_error_deg, "pinion_te_um": pinion_te_um, "gear_te_um": gear_te_um,
            "backlash_um": backlash_um, "coupling_modulation": coupling_modulation, "hunting": hunting,
            "hunting_hz": hunting_hz, "speed_ramp": speed_ramp, "cylinder_imbalance": cylinder_imbalance,
        })
        cond = build_condition(
            speed_hz, condition.value, misfire_cylinder=misfire_cylinder, misfire_fraction=misfire_fraction,
            crack_depth_mm=crack_depth_mm, crack_stiffness_ratio=crack_stiffness_ratio, gas_model=gas_model,
            crack_model=crack_model, crack_breathing=crack_breathing, mean_load=mean_load,
            mean_load_nm=mean_load_nm, imperfections=imp, governor=governor,
        )
        # About 1.5e6 steps per second of wall time: a bar only for runs longer than a second.
        steps = (duration_s + warmup_s) / dt
        with tqdm(total=100, desc="simulate", unit="%", disable=True if steps < 1.5e6 else progress_disable(quiet),
                  bar_format="{l_bar}{bar}| {elapsed}<{remaining}") as bar:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SimulatorWarning)  # reported below from the response
                # No callback without a bar: the run then stays in this thread, on the kernel
                # compiled ahead of time (simulator._aot), without numba's start-up.
                response = simulate(params, cond, duration_s=duration_s, dt=dt, warmup_s=warmup_s,
                                    progress=None if bar.disable else lambda f: bar.update(round(100 * f) - bar.n))
        components = response_components(response)
        if out is not None:
            response.save(out)
        trace_path = None
        if trace_out is not None:
            from service.pipeline.simulated import trace_hole_errors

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
        typer.echo(f"iasmon: warning: {message}{hint}", err=True)
    if trace_path is not None:
        result["trace"] = {"path": str(trace_path), "sensor": sensor, "sample_rate_hz": 102400.0}
    if as_json:
        echo_json(result)
        return
    typer.echo(f"{cond.label} at {speed_hz:g} Hz ({params.name}), IAS fluctuation amplitudes in deg/s")
    labels = list(components["flywheel"])
    typer.echo(f"{'component':>9}  {'flywheel':>10}  {'driven':>10}")
    for label in labels:
        typer.echo(f"{label:>9}  {components['flywheel'][label]:10.3f}  {components['driven'][label]:10.3f}")
    if machine is not None:
        for line in machine_lines(machine, response.metadata["crack_open_fraction"]):
            typer.echo(line)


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



def register(app: typer.Typer) -> None:
    """Add ``simulate`` to ``app``."""
    app.command("simulate")(simulate_cmd)
