"""``iasmon baseline from-recordings`` as commissioning, then ``iasmon diagnose`` through it.

Truth: the encoder's hole errors (random plus a once-per-revolution eccentricity) are drawn
here; the traces come from the closed-form shaft angle through the simulator's encoder model
(``tests/diagnostics/signals.py``), engine orders only (no driven-shaft line), so a
driven-shaft line the diagnosis reads is the geometry the self-calibration failed to remove.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from service.cli import app
from simulator.encoder import write_trace
from tests.diagnostics.signals import FS, component_trace

runner = CliRunner()
N = 60
HOLES = (np.random.default_rng(77).normal(0.0, np.deg2rad(0.15), N)
         + np.deg2rad(0.25) * np.sin(2 * np.pi * np.arange(N) / N + 1.3))
ENGINE = (("0.5x", 60.0, 0.3), ("1x", 30.0, 1.0), ("1.5x", 20.0, 0.2))


def _file(path: Path, speed_hz: float, rng: np.random.Generator) -> Path:
    tones = [(lab, a * (1.0 + 0.03 * rng.normal()), p) for lab, a, p in ENGINE]
    trace, _ = component_trace("driven-encoder", speed_hz + rng.uniform(-0.3, 0.3), tones, duration_s=10.0,
                               geometric_error_rad=HOLES, noise_v=0.02, seed=int(rng.integers(2**31)),
                               start_angle_rad=float(rng.uniform(0, 2 * np.pi)))
    return write_trace(path, trace.voltage, FS)


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    d = tmp_path_factory.mktemp("commission")
    rng = np.random.default_rng(12)
    return [_file(d / f"r{s:g}-{i}.wav", s, rng) for s in (22.0, 30.0) for i in range(3)]


@pytest.fixture(scope="module")
def commissioned(records: list[Path], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("out") / "machine.json"
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, records), "--sensor", "driven-encoder",
                              "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    return out, res.stdout


def test_prints_the_coverage(commissioned: tuple[Path, str]) -> None:
    _, text = commissioned
    assert "tolerance intervals covering 99 % of all healthy records with 95 % confidence" in text
    assert text.count("3 records, k = 12.6") == 2  # k(3, p = 0.99, γ = 0.95) = 12.65 (ISO 16269-6)
    assert "encoder: self-calibrated from 6 records" in text
    assert "crack gate: no crack signatures of this machine: the crack rule runs ungated" in text


def test_prints_the_pooled_spread_and_the_covered_range(commissioned: tuple[Path, str]) -> None:
    import re

    out, text = commissioned
    meta = json.loads(out.read_text())["metadata"]["tolerance"]
    # 3 records at each of 2 speeds: ν = 6 − 2 = 4 for every pooled feature
    assert meta["pooled"]["dof"] == 4 and "0.5x" in meta["pooled"]["features"]
    assert "spread pooled over the speeds (nu = 4)" in text
    # 1x, the cancellation residual, relative to 0.5x's level, at a hundredth of p = 0.99's exceedance
    assert meta["pooled"]["relative_to"] == {"1x": "0.5x"}
    assert "1x: spread relative to 0.5x's level at each speed, its band covering 99.99 % of healthy records" in text
    grid = [g["crank_hz"] for g in json.loads(out.read_text())["grid"]]
    assert meta["covered_hz"] == pytest.approx([grid[0] - 1.0, grid[-1] + 1.0])
    m = re.search(r"judges records at ([0-9.]+)–([0-9.]+) Hz", text)
    assert m is not None and float(m.group(1)) == pytest.approx(grid[0] - 1.0, abs=1e-3)


def test_reference_crack_gate(records: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "gated.json"
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, records), "--out", str(out), "--quiet",
                              "--severity-from", "reference"])
    assert res.exit_code == 0, res.output
    assert "crack gate: the crack signatures of the given simulated model, re-based on this machine" in res.stdout
    assert json.loads(out.read_text())["severity"]["metadata"]["crack_signatures_basis"].startswith("commissioned")


def test_stores_the_calibration(commissioned: tuple[Path, str]) -> None:
    data = json.loads(commissioned[0].read_text())
    assert data["encoder_calibration"]["pulses_per_rev"] == N
    assert data["metadata"]["tolerance"]["coverage"] == 0.99


def test_diagnose_applies_the_calibration(commissioned: tuple[Path, str], tmp_path: Path) -> None:
    new = _file(tmp_path / "new.wav", 26.0, np.random.default_rng(5))
    res = runner.invoke(app, ["diagnose", str(new), "--baseline", str(commissioned[0]), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["verdict"] == "normal"
    assert out["components"]["1fd"] < 0.2  # the eccentricity (several deg/s uncalibrated) is gone
    text = runner.invoke(app, ["diagnose", str(new), "--baseline", str(commissioned[0])]).stdout
    assert "extracted with the baseline's self-calibration" in text


def test_a_grid_speed_with_too_few_records_is_refused(records: list[Path], tmp_path: Path) -> None:
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, records), "--grid-hz", "22,30,38",
                              "--out", str(tmp_path / "b.json"), "--quiet"])
    assert res.exit_code == 2
    assert "38 Hz: 0" in res.stderr and not (tmp_path / "b.json").exists()


@pytest.mark.parametrize(("flag", "value", "message"), [
    ("--coverage", "1.2", "coverage"), ("--confidence", "0", "confidence"), ("--min-count", "1", "at least 2"),
    ("--severity-from", "missing.json", "cannot read baseline"),
])
def test_bad_options_exit_2(records: list[Path], tmp_path: Path, flag: str, value: str, message: str) -> None:
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, records[:3]), flag, value,
                              "--out", str(tmp_path / "b.json"), "--quiet"])
    assert res.exit_code == 2 and message in res.stderr, res.stderr
