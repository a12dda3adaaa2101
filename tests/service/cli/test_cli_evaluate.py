"""``iasmon evaluate`` on a small held-out set: against a given baseline, at an operating point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from service.cli import app
from service.pipeline.simulated import OperatingPoint, simulate_baseline

runner = CliRunner()


@pytest.fixture(scope="module")
def unloaded_baseline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bl = simulate_baseline(None, "driven-encoder", (20.0, 40.0), variants=2, seed=7, duration_s=2.0,
                           with_severity=False)
    path = tmp_path_factory.mktemp("eval") / "unloaded.json"
    bl.save(path)
    return path


SMALL = ["--sensor", "driven-encoder", "--seed", "5", "--normals", "1", "--repeats", "0", "--single-imperfections",
         "0", "--misfire-repeats", "1", "--duration-s", "2", "--no-cycle-reference", "--quiet", "--json"]


def test_a_given_baseline_judges_a_loaded_held_out_set(unloaded_baseline: Path) -> None:
    res = runner.invoke(app, ["evaluate", *SMALL, "--baseline", str(unloaded_baseline),
                              "--mean-load", "propeller", "--backlash-um", "103"])
    assert res.exit_code == 0, res.output
    (report,) = json.loads(res.stdout)["sensors"]
    assert report["baseline"]["seed"] == 7  # the file's, not a fresh simulation's
    assert report["baseline"]["operating_point"] == OperatingPoint("propeller", 103.0).to_dict()
    assert report["baseline"]["baseline_operating_point"] == OperatingPoint().to_dict()  # the file's own
    # per inside speed: 1 normal, 4 misfire fractions x 1, 3 crack depths; 2 outside the grid each
    assert report["cases"] == 10 * (1 + 4 + 3) + 2 * 2
    confusion = report["rules"]["sideband"]["confusion"]
    assert sum(confusion["normal"].values()) == 10 and sum(confusion["misfire"].values()) == 40


def test_a_given_baseline_needs_one_matching_sensor(unloaded_baseline: Path) -> None:
    res = runner.invoke(app, ["evaluate", "--sensor", "both", "--baseline", str(unloaded_baseline), "--quiet"])
    assert res.exit_code == 2 and "one sensor" in res.stderr
    res = runner.invoke(app, ["evaluate", "--sensor", "flywheel-pickup", "--baseline", str(unloaded_baseline),
                              "--quiet"])
    assert res.exit_code == 2 and "not of the flywheel-pickup" in res.stderr
    res = runner.invoke(app, ["evaluate", *SMALL, "--baseline", str(unloaded_baseline.with_name("missing.json"))])
    assert res.exit_code == 2


MACHINES = ["--sensor", "driven-encoder", "--machines", "1", "--seed", "6", "--commission-records", "3",
            "--healthy-records", "1", "--misfire-repeats", "1", "--crack-repeats", "0", "--duration-s", "2",
            "--quiet"]


def test_machines_judged_by_the_shipped_reference_and_their_own_baseline() -> None:
    res = runner.invoke(app, ["evaluate", *MACHINES, "--json"])
    assert res.exit_code == 0, res.output
    (report,) = json.loads(res.stdout)["sensors"]
    assert report["kind"] == "off-reference" and len(report["machines"]) == 1
    speeds = report["setup"]["speeds_hz"]
    # per speed: 3 commissioning, 1 healthy, 3 misfire fractions x 2 cylinders
    assert report["setup"]["recordings"] == len(speeds) * (3 + 1 + 6)
    assert report["setup"]["reference_baseline"]["parameter_set"] == "beta14-tmc40p-paper"  # the shipped one
    assert report["sets"]["reference"]["healthy"]["cases"] == len(speeds)
    assert report["sets"]["commissioned"]["misfire"]["full"]["cases"] == 2 * len(speeds)
    assert report["sets"]["calibrated"]["run"] is False
    assert res.stderr == ""  # --quiet: no progress bar


def test_machines_table_names_every_set(unloaded_baseline: Path) -> None:
    res = runner.invoke(app, ["evaluate", *MACHINES, "--baseline", str(unloaded_baseline)])
    assert res.exit_code == 0, res.output
    for words in ("baseline: reference", "baseline: commissioned", "not run: not asked for",
                  "silent fault verdicts", "misfire    full", "(target >=  99.0 %)"):
        assert words in res.stdout, words


@pytest.mark.parametrize(("extra", "message"), [
    (["--rules", "strict"], "unknown rule set"),
    (["--sensor", "both", "--baseline", "x.json"], "one sensor"),
    (["--commission-records", "2"], "commission-records"),
])
def test_machines_bad_input_is_refused(extra: list[str], message: str) -> None:
    res = runner.invoke(app, ["evaluate", *MACHINES, *extra])
    assert res.exit_code == 2 and message in res.stderr, res.output


def test_calibrated_runs_set_c(unloaded_baseline: Path) -> None:
    res = runner.invoke(app, ["evaluate", *MACHINES, "--baseline", str(unloaded_baseline), "--calibrated"])
    assert res.exit_code == 0, res.output
    assert "not run: not asked for" not in res.stdout
    for words in ("baseline: calibrated", "calibration, true against fitted", "pressure.scale",
                  "stated minimum detectable crack"):
        assert words in res.stdout, words
