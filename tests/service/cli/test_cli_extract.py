"""``iasmon extract`` and ``iasmon calibrate-encoder`` end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from service.cli import app
from simulator.encoder import synthesize_trace, write_trace

RUNNER = CliRunner()
CRANK = 20.0
SHAFT = CRANK * 22 / 47


@pytest.fixture(scope="module")
def wav(tmp_path_factory):
    t = np.arange(0.0, 6.0, 1e-4)
    tone = np.deg2rad(60.0) / (2 * np.pi * 0.5 * CRANK)  # 60 deg/s at 0.5x
    angle = 2 * np.pi * SHAFT * t + tone * np.sin(2 * np.pi * 0.5 * CRANK * t)
    v = synthesize_trace(t, angle, "driven-encoder", noise_v=0.02, seed=1)
    path = tmp_path_factory.mktemp("cli") / "trace.wav"
    write_trace(path, v, 102400.0)
    return path


def run(*args):
    return RUNNER.invoke(app, [str(a) for a in args])


def test_console_extract_imports_no_heavy_library(wav):
    """The console script runs ``iasmon extract`` without the simulator, the service stack, pydantic or typer."""
    from tests.service.cli.probe import loaded_by
    from tests.service.cli.test_cli_diagnose import HEAVY

    out, heavy, _ = loaded_by(["extract", wav, "--json"], HEAVY)
    assert "components" in json.loads(out)
    assert heavy == []


def test_console_extract_of_a_wav_loads_neither_numpy_ma_nor_other_readers(wav):
    from tests.service.cli.probe import loaded_by
    from tests.service.cli.test_cli_diagnose import NOT_FOR_A_WAV

    out, loaded, _ = loaded_by(["extract", wav, "--json"], NOT_FOR_A_WAV)
    assert "components" in json.loads(out)
    assert loaded == []


def test_an_output_that_cannot_be_written_is_a_clean_exit_2(wav, tmp_path):
    """Every file a command writes goes through one handler: exit 2 and one line naming the path."""
    missing = tmp_path / "no-such-folder" / "ias.csv"
    res = run("extract", wav, "--ias-out", missing)
    assert res.exit_code == 2
    assert f"cannot write {missing}: No such file or directory" in res.stderr
    assert "Traceback" not in res.output


def test_extract_json(wav):
    res = run("extract", wav, "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    # the existing keys first and unchanged; "speed" (issue 10) added after them
    assert list(data) == ["shaft_hz", "crank_hz", "quality", "components", "speed", "units"]
    assert abs(data["speed"]["mean_hz"] / CRANK - 1) < 1e-4
    assert data["speed"]["trend"] == "steady" and data["speed"]["wander_rms"] < 1e-4
    assert abs(data["shaft_hz"] / SHAFT - 1) < 1e-4
    assert abs(data["crank_hz"] / CRANK - 1) < 1e-4
    assert abs(data["components"]["0.5x"] / 60.0 - 1) < 0.01
    assert data["components"]["5fd"] < 0.2
    assert data["quality"]["pulses_per_rev"] == 60


def test_extract_summary_and_ias_out(wav, tmp_path):
    out = tmp_path / "ias.csv"
    res = run("extract", wav, "--ias-out", out)
    assert res.exit_code == 0, res.output
    assert "crankshaft" in res.stdout and "0.5x" in res.stdout
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape[1] == 2
    assert abs(table[:, 1].mean() / (360 * SHAFT) - 1) < 1e-3


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_extract_order_map(wav, tmp_path, suffix):
    out = tmp_path / f"map{suffix}"
    res = run("extract", wav, "--order-map", out)
    assert res.exit_code == 0, res.output
    if suffix == ".csv":
        table = np.genfromtxt(out, delimiter=",", names=True)
        crank, half = table["crank_hz"], table["05x"]
    else:
        with np.load(out) as z:
            crank, half = z["crank_hz"], z["components_deg_s"][:, 0]
    assert crank.size >= 4  # 6 s at 20 Hz: 120 crank revolutions in 32-revolution windows
    assert np.all(np.abs(crank / CRANK - 1) < 1e-3)
    assert np.all(np.abs(half / 60.0 - 1) < 0.01)


def test_extract_order_map_bad_suffix_exits_2(wav, tmp_path):
    res = run("extract", wav, "--order-map", tmp_path / "map.txt")
    assert res.exit_code == 2
    assert ".csv or .npz" in res.stderr


def test_extract_overrides(wav):
    res = run("extract", wav, "--json", "--pulses-per-rev", 30)
    assert res.exit_code == 0
    assert abs(json.loads(res.stdout)["shaft_hz"] / (2 * SHAFT) - 1) < 1e-4
    res = run("extract", wav, "--json", "--adaptive-threshold", "--crank-ratio", 1.0)
    assert abs(json.loads(res.stdout)["crank_hz"] / SHAFT - 1) < 1e-4


@pytest.mark.parametrize(
    ("make", "extra", "needle"),
    [
        (lambda p: p.write_bytes(b""), [], "empty"),
        (lambda p: p.write_bytes(bytes(range(256)) * 4), [], "unknown trace format"),
        (lambda p: np.save(p, np.zeros(1000, np.float32)), [], "sample rate"),
        (lambda p: np.save(p, np.full(1000, np.nan, np.float32)), ["--sample-rate-hz", 1e4], "NaN"),
        (lambda p: np.save(p, np.zeros(50000, np.float32)), ["--sample-rate-hz", 1e4], "pulses"),
    ],
    ids=["empty", "unknown-format", "missing-rate", "nan", "no-pulses"],
)
def test_bad_input_exits_2_with_one_line(tmp_path, make, extra, needle):
    path = tmp_path / "bad.npy"
    make(path)
    res = run("extract", path, *extra)
    assert res.exit_code == 2
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("iasmon: error:") and needle in err[0]
    assert "Traceback" not in res.output


def test_missing_file_and_bad_sensor(wav, tmp_path):
    res = run("extract", tmp_path / "none.wav")
    assert res.exit_code == 2 and "no such" in res.stderr
    res = run("extract", wav, "--sensor", "tacho")
    assert res.exit_code == 2 and "unknown sensor" in res.stderr


def test_calibrate_then_extract(wav, tmp_path):
    cal = tmp_path / "cal.json"
    res = run("calibrate-encoder", wav, "--out", cal)
    assert res.exit_code == 0, res.output
    assert json.loads(cal.read_text())["pulses_per_rev"] == 60
    res = run("extract", wav, "--calibration", cal, "--json")
    assert res.exit_code == 0, res.output
    q = json.loads(res.stdout)["quality"]
    assert q["calibration_applied"] and q["calibration_offset"] == 0
    bad = tmp_path / "bad.json"
    bad.write_text("[]")
    res = run("extract", wav, "--calibration", bad)
    assert res.exit_code == 2 and "calibration" in res.stderr
