"""``iasmon model calibrate`` on traces of a machine this test draws, and the minimum detectable faults
that ``iasmon diagnose`` states.

Truth: the drawn machine's parameters (tests/service/pipeline/machines.py) and, for the
detectability line, a severity table written here with a closed-form crossing.
"""

from __future__ import annotations

import json
import warnings
from html import unescape
from pathlib import Path

import pytest
from click.testing import CliRunner

from diagnostics.baseline import Baseline
from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation
from service.cli import app
from simulator.encoder import SENSOR_NODE, synthesize_trace, write_trace
from simulator.errors import UnsteadyResponseWarning
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate_many
from tests.service.pipeline.machines import draw_machine

runner = CliRunner()
FS = 102_400.0
SENSORS = ("driven-encoder", "flywheel-pickup")


@pytest.fixture(scope="module")
def machine_traces(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], list[str], dict[str, float]]:
    machine, truth = draw_machine(load_parameter_set("paper"), 11)
    d = tmp_path_factory.mktemp("machine")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        responses = simulate_many(machine, [Condition(22.0), Condition(36.0)], duration_s=3.0, warmup_s=2.0)
    files, sensors = [], []
    for r in responses:
        for i, sensor in enumerate(SENSORS):
            volts = synthesize_trace(r.time_s, r.absolute_angle(SENSOR_NODE[sensor]), sensor, sample_rate_hz=FS,
                                     noise_v=0.01, seed=i)
            files.append(write_trace(d / f"{sensor}-{r.speed_hz:g}.wav", volts, FS))
            sensors.append(sensor)
    return files, sensors, truth


def test_calibrate_writes_a_parameter_file_every_command_reads(
        machine_traces: tuple[list[Path], list[str], dict[str, float]], tmp_path: Path) -> None:
    files, sensors, truth = machine_traces
    out = tmp_path / "machine.json"
    args = ["model", "calibrate", *map(str, files), "--out", str(out), "--quiet", "--json"]
    for s in sensors:
        args += ["--sensor", s]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert abs(report["values"]["pressure.scale"] / truth["pressure.scale"] - 1.0) < 0.10
    assert {r["sensor"] for r in report["residuals"]} == set(SENSORS)
    params = DrivetrainParameters.from_file(out)
    assert params.source("pressure.scale").startswith("fitted to recordings: 4 healthy recording(s)")
    assert files[0].name in params.source("pressure.scale")
    assert all(f.name in params.description for f in files)
    # usable by every --parameters: the modal analysis reads it
    res = runner.invoke(app, ["modal", "--parameters", str(out), "--json"])
    assert res.exit_code == 0, res.output
    # and the table form names what the recordings did not determine
    res = runner.invoke(app, ["model", "calibrate", *map(str, files[:2]), "--sensor", sensors[0], "--sensor",
                              sensors[1], "--out", str(tmp_path / "m2.json"), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "pressure.scale" in res.stdout and "set by" in res.stdout and "residuals" in res.stdout


def test_calibrate_bad_input_exits_2(machine_traces: tuple[list[Path], list[str], dict[str, float]],
                                     tmp_path: Path) -> None:
    files, _, _ = machine_traces
    out = tmp_path / "m.json"
    res = runner.invoke(app, ["model", "calibrate", str(tmp_path / "missing.wav"), "--out", str(out), "--quiet"])
    assert res.exit_code == 2 and not out.exists()
    res = runner.invoke(app, ["model", "calibrate", *map(str, files[:3]), "--sensor", "driven-encoder",
                              "--sensor", "flywheel-pickup", "--out", str(out), "--quiet"])
    assert res.exit_code == 2 and "once per recording" in res.output and not out.exists()
    res = runner.invoke(app, ["model", "calibrate", str(files[0]), "--parameters", "nope", "--out", str(out)])
    assert res.exit_code == 2 and not out.exists()


def _with_severity(baseline: Path, out: Path) -> Path:
    """The recordings baseline with a hand-written severity model: 0.5x falls as 1 - 0.4 m at 20 and 30 Hz."""
    bl = Baseline.load(baseline)
    fractions = (0.0, 0.5, 1.0)
    curves = tuple(SeverityCurve(crank_hz=s, measures=tuple(1.0 - 0.4 * m for m in fractions), severities=fractions)
                   for s in (20.0, 30.0))
    model = SeverityModel(relations=(SeverityRelation(fault="misfire", feature="0.5x", severity="misfire_fraction",
                                                      measure="ratio_to_normal", curves=curves),),
                          crack_depth=DepthMap(stiffness_ratios=(0.9, 1.0), depths_mm=(14.0, 0.0)))
    data = bl.to_dict()
    data["severity"] = model.to_dict()
    out.write_text(json.dumps(data))
    return out


def test_diagnose_states_the_minimum_detectable_faults(tmp_path: Path) -> None:
    from tests.service.cli.test_cli_diagnose import _trace

    files = [_trace(tmp_path / f"n{i}.wav", 25.0 + 0.1 * i, seed=i) for i in range(4)]
    plain = tmp_path / "bl.json"
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, files), "--sensor", "driven-encoder",
                              "--out", str(plain), "--tolerance-hz", "0.5", "--min-count", "3", "--quiet"])
    assert res.exit_code == 0, res.output
    trace = _trace(tmp_path / "t.wav", 25.1, seed=9)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(plain), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["minimum_detectable"] is None and "not stated" in out["detectability"]
    rich = _with_severity(plain, tmp_path / "bl-severity.json")
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(rich), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    band = Baseline.load(rich).bands_at(out["crank_hz"])
    assert band is not None
    b = band["0.5x"]
    # a commissioned baseline's bands are tolerance intervals: the rules judge them at their edges, with no
    # margin on top (docs/diagnosis.md), so the threshold is the band's lower edge itself
    assert Baseline.load(rich).tolerance_intervals
    threshold = b.min
    expected = (1.0 - threshold / b.mean) / 0.4  # closed form of 1 - 0.4 m = threshold / mean
    assert out["minimum_detectable"]["misfire_fraction"] == pytest.approx(expected, rel=1e-6)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(rich)])
    assert res.exit_code == 0, res.output
    sentence = f"a misfire of {100 * expected:.0f} % of one cylinder's combustion"
    assert sentence in res.stdout
    # the same sentence on the report page
    html = tmp_path / "report.html"
    res = runner.invoke(app, ["report", str(trace), "--baseline", str(rich), "--sensor", "driven-encoder",
                              "--out", str(html)])
    assert res.exit_code == 0, res.output
    assert sentence in unescape(html.read_text())
