"""``iasmon simulate``: the JSON contract, and its sensor traces read back by ``iasmon extract``."""

import json

import pytest
from click.testing import CliRunner

from service.cli import app

runner = CliRunner()


def run_json(args):
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout)


def test_json_contract():
    data = run_json(["simulate", "--speed-hz", "20", "--duration-s", "4"])
    assert data["speed_hz"] == 20.0 and data["condition"] == "normal"
    orders = ["0.5x", "1x", "1.5x", "2x", "2.5x", "3x", "3.5x", "4x", "4.5x", "5x"]
    harmonics = [f"{n}fd" for n in range(1, 11)]
    for node in ("flywheel", "driven"):
        assert list(data[node]) == orders + harmonics
        assert all(v >= 0 for v in data[node].values())
    assert data["flywheel"]["0.5x"] > 100


@pytest.mark.parametrize(("sensor", "node", "per_rev", "shaft_ratio"),
                         [("driven-encoder", "driven", 60, 22 / 47), ("flywheel-pickup", "flywheel", 86, 1.0)])
def test_trace_carries_the_pulses_and_the_ias(tmp_path, sensor, node, per_rev, shaft_ratio):
    trace = tmp_path / "t.wav"
    sim = run_json(["simulate", "--speed-hz", "24", "--duration-s", "6", "--condition", "misfire",
                    "--trace-out", str(trace), "--sensor", sensor, "--seed", "3"])
    assert sim["trace"]["sensor"] == sensor
    ext = run_json(["extract", str(trace), "--sensor", sensor])
    revolutions = 6.0 * 24.0 * shaft_ratio
    assert ext["quality"]["pulses_found"] == pytest.approx(revolutions * per_rev, abs=2)
    assert ext["crank_hz"] == pytest.approx(24.0, rel=1e-3)
    assert ext["components"]["0.5x"] == pytest.approx(sim[node]["0.5x"], rel=0.02)


def test_bad_options_exit_2():
    res = runner.invoke(app, ["simulate", "--speed-hz", "5"])
    assert res.exit_code == 2 and "speed" in res.stderr
    res = runner.invoke(app, ["simulate", "--speed-hz", "20", "--crack-stiffness-ratio", "0.5"])
    assert res.exit_code == 2 and "--condition crack" in res.stderr
    res = runner.invoke(app, ["simulate", "--speed-hz", "20", "--condition", "crack", "--crack-depth-mm", "1",
                              "--crack-stiffness-ratio", "0.5"])
    assert res.exit_code == 2 and "not both" in res.stderr


def test_unsteady_response_is_warned_once_with_its_code():
    # 2 s kept right after the start: the start-up transient has not died out (simulator.errors).
    res = runner.invoke(app, ["simulate", "--speed-hz", "20", "--duration-s", "2", "--warmup-s", "0", "--json"])
    assert res.exit_code == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["warning_codes"] == ["unsteady-response"] and len(data["warnings"]) == 1
    assert max(data["steady_state"].values()) > 0.01
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert lines == [f"iasmon: warning: {data['warnings'][0]} (--warmup-s)"]
    steady = run_json(["simulate", "--speed-hz", "20", "--duration-s", "2", "--warmup-s", "4"])
    assert steady["warnings"] == [] and steady["warning_codes"] == []
