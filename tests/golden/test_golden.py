"""Golden outputs: ``iasmon extract --json`` and ``iasmon diagnose --json`` of fixed traces stay the same.

The three WAV files are simulated traces (driven encoder, 2 s, sensor noise 0.02 V),
written once by ``iasmon simulate`` and kept as files, so that a change of the
simulator does not move them:

- ``normal-25hz.wav``: ``--speed-hz 25 --duration-s 2 --seed 3 --noise-v 0.02``
- ``misfire-30hz.wav``: ``--speed-hz 30 --condition misfire --misfire-cylinder 2
  --misfire-fraction 0.5 --duration-s 2 --seed 4 --noise-v 0.02``
- ``crack-25hz.wav``: ``--speed-hz 25 --condition crack --crack-depth-mm 6
  --duration-s 2 --seed 5 --noise-v 0.02``

The ``*.extract.json`` and ``*.diagnose.json`` files beside them are the commands'
output before the library was reorganised (diagnose against the shipped reference
baseline of the driven encoder). The test pins the code to itself: every key and
every float equal, bit for bit. A deliberate change of the analysis regenerates
them with ``IASMON_REGENERATE_GOLDEN=1 pytest tests/golden`` and says why in its
commit.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from service.cli import app

HERE = Path(__file__).parent
TRACES = ("normal-25hz", "misfire-30hz", "crack-25hz")
REFERENCE = HERE.parents[1] / "service" / "data" / "reference-baselines" / "driven-encoder.json"
REGENERATE = os.environ.get("IASMON_REGENERATE_GOLDEN") == "1"

runner = CliRunner()


@pytest.fixture(scope="module")
def baseline_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped reference baseline's ``baseline`` member, as the file ``--baseline`` reads."""
    path = tmp_path_factory.mktemp("golden") / "driven-encoder-baseline.json"
    path.write_text(json.dumps(json.loads(REFERENCE.read_text())["baseline"]))
    return path


def _check(args: list[str], golden: Path) -> None:
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    if REGENERATE:
        golden.write_text(json.dumps(got, indent=2) + "\n")
    assert got == json.loads(golden.read_text())


@pytest.mark.parametrize("name", TRACES)
def test_extract_json_unchanged(name: str) -> None:
    _check(["extract", str(HERE / f"{name}.wav"), "--json"], HERE / f"{name}.extract.json")


@pytest.mark.parametrize("name", TRACES)
def test_diagnose_json_unchanged(name: str, baseline_file: Path) -> None:
    _check(["diagnose", str(HERE / f"{name}.wav"), "--baseline", str(baseline_file), "--json"],
           HERE / f"{name}.diagnose.json")


def test_verdicts_are_the_simulated_conditions_where_the_rules_see_them() -> None:
    """The golden files hold real diagnoses, not empty or failed output."""
    verdicts = {n: json.loads((HERE / f"{n}.diagnose.json").read_text())["verdict"] for n in TRACES}
    assert verdicts["normal-25hz"] == "normal"
    assert verdicts["misfire-30hz"] == "misfire"
