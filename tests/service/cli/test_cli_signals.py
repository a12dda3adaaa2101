"""Issue 10 refusals end to end: exit status 2 on the CLI, 422/413 problem bodies in the API."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from fastapi import FastAPI
from fastapi.testclient import TestClient

from diagnostics.errors import (
    NotTurningError,
    SampleRateRangeError,
    TraceTooLargeError,
    TruncatedTraceError,
)
from service.api.problems import install_problem_handlers
from service.cli import app
from simulator.encoder import write_trace

RUNNER = CliRunner()
FS = 102400.0


def _hum_wav(path):
    t = np.arange(int(4 * FS)) / FS
    v = 0.3 * np.sin(2 * np.pi * 50.0 * t) + 0.002 * np.random.default_rng(1).standard_normal(t.size)
    write_trace(path, v.astype(np.float32), FS)
    return path


def test_stopped_engine_exits_2(tmp_path):
    """A stopped engine's pickup with 50 Hz hum: refused, never a speed."""
    res = RUNNER.invoke(app, ["extract", str(_hum_wav(tmp_path / "hum.wav")), "--sensor",
                              "flywheel-pickup", "--json"])
    assert res.exit_code == 2
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "does not appear to turn" in err[0]
    assert res.stdout.strip() == ""


def test_hostile_file_exits_2(tmp_path):
    import h5py

    p = tmp_path / "fill.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("v", shape=(10**12,), dtype="f8", fillvalue=1.0, chunks=(2**20,))
        f.attrs["fs"] = FS
    res = RUNNER.invoke(app, ["extract", str(p)])
    assert res.exit_code == 2
    assert "claims" in res.stderr and len(res.stderr) < 400


@pytest.mark.parametrize(
    ("exc", "status"),
    [(NotTurningError("the shaft does not appear to turn"), 422),
     (SampleRateRangeError("sample rate 500 Hz is outside 1000 Hz to 1e+07 Hz"), 422),
     (TruncatedTraceError("the WAV file is truncated"), 422),
     (TraceTooLargeError("dataset 'v' claims 7.28 TiB"), 413)],
)
def test_problem_status(exc, status):
    api = FastAPI()
    install_problem_handlers(api)

    @api.get("/x")
    def x() -> None:
        raise exc

    r = TestClient(api, raise_server_exceptions=False).get("/x")
    assert r.status_code == status
    assert r.json()["code"] == exc.code
