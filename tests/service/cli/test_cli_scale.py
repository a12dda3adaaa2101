"""``--scale-v``: integer samples (ADC counts) read in volts (issue 10, "int16 data")."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner
from numpy.testing import assert_allclose

from service.cli import app

RUNNER = CliRunner()
FS = 102400.0


def _int16_encoder(path: Path, shaft_hz: float = 10.0, duration_s: float = 4.0) -> Path:
    """A 60-hole encoder's square pulses, 0.2 V low / 5 V high, as int16 counts of a 10 V full scale."""
    t = np.arange(int(duration_s * FS)) / FS
    high = (t * shaft_hz * 60) % 1.0 < 0.5
    volts = np.where(high, 5.0, 0.2)
    np.save(path, np.round(volts / 10.0 * 32768).astype(np.int16))
    return path


def test_scale_v_reads_counts_as_volts(tmp_path: Path) -> None:
    f = _int16_encoder(tmp_path / "counts.npy")
    r = RUNNER.invoke(app, ["extract", str(f), "--sample-rate-hz", "102400", "--scale-v", "10", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert_allclose(out["shaft_hz"], 10.0, rtol=1e-4)
    assert "full-scale-units" not in out["quality"]["flags"]
    assert_allclose(out["quality"]["signal_max_v"], 5.0, rtol=1e-3)


def test_without_scale_the_counts_are_fractions_and_the_3_5_v_trigger_sees_no_pulses(tmp_path: Path) -> None:
    f = _int16_encoder(tmp_path / "counts.npy")
    r = RUNNER.invoke(app, ["extract", str(f), "--sample-rate-hz", "102400", "--json"])
    assert r.exit_code == 2
    assert "no pulses" in r.output and "--scale-v" in r.output
