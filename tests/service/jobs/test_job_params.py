"""Every job kind reads its stored parameters through its schema: bad ones fail the job, naming the field.

Truth: the schemas' own constraints (a recording id is a positive integer, a mean load is
one of the simulator's, an asset name is required) — the parameters below break one each.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from service.errors import InvalidInput
from service.jobs.context import job_params
from service.jobs.reanalyse import CHUNK_KIND
from service.jobs.runner import JOB_KINDS, submit_job, worker_main
from service.schemas import (
    BaselineSimulate,
    CalibrationJobParams,
    CommissionJobParams,
    ReanalysisChunkParams,
    ReanalysisParams,
)
from service.store.db import make_engine, make_session_factory, migrate
from service.store.jobs import jobs_by_id
from tests.service.conftest import FreshDatabase, make_settings

#: (job kind, stored parameters, the field the failure must name).
BAD_PARAMS: list[tuple[str, dict[str, Any], str]] = [
    ("baseline-simulate", {"asset": "beta14-tmc40p", "sensor": "driven-encoder", "mean_load": "diesel"},
     "mean_load"),
    ("baseline-from-recordings", {"recording_ids": ["one", 2, 3]}, "recording_ids.0"),
    ("baseline-commission", {"sensor": "driven-encoder", "recording_ids": [1, 2]}, "asset"),
    ("asset-calibrate", {"asset": "beta14-tmc40p", "recording_ids": [1], "rounds": 99}, "rounds"),
    (CHUNK_KIND, {"parent_id": 1, "baseline_id": 1}, "recording_ids"),
]


@pytest.mark.parametrize(("kind", "params", "field"), BAD_PARAMS, ids=[k for k, _, _ in BAD_PARAMS])
def test_bad_stored_params_fail_the_job_with_the_field_named(
    kind: str, params: dict[str, Any], field: str, fresh_db: FreshDatabase, tmp_path: Path
) -> None:
    engine = make_engine(fresh_db.url)
    migrate(engine)
    sessions = make_session_factory(engine)
    with sessions.begin() as s:
        job_id = submit_job(session=s, kind=kind, params=params).id
    worker_main(make_settings(fresh_db.url, tmp_path / "t"), job_id, JOB_KINDS[kind])
    with sessions() as s:
        job = jobs_by_id(session=s, job_ids=[job_id])[0]
    assert job.status == "failed"
    assert job.error is not None
    assert job.error.startswith(f"InvalidInput: the job's stored parameters are not valid: {field}: ")
    engine.dispose()


class TestJobParams:
    def test_defaults_fill_what_an_older_job_lacks(self) -> None:
        p = job_params(BaselineSimulate, {"asset": "a", "sensor": "s"})
        assert (p.mean_load, p.backlash_um, p.activate) == ("none", 0.0, False)

    def test_commission_params_keep_the_window_beside_the_ids(self) -> None:
        stored = {"asset": "a", "sensor": "s", "recording_ids": [3, 4], "recorded_from": "2026-01-01T00:00:00+00:00",
                  "recorded_until": None, "grid_hz": None, "unknown_later_key": 1}
        p = job_params(CommissionJobParams, stored)
        assert p.recording_ids == [3, 4] and p.recorded_from is not None
        assert p.recorded_from.isoformat() == "2026-01-01T00:00:00+00:00"

    def test_calibration_params(self) -> None:
        p = job_params(CalibrationJobParams, {"asset": "a", "recording_ids": [1, 2], "parameters": None, "rounds": 2})
        assert (p.asset, p.recording_ids, p.parameters, p.rounds) == ("a", [1, 2], None, 2)

    def test_reanalysis_params_round_trip_their_stored_form(self) -> None:
        parent = ReanalysisParams(baseline_id=2, asset="a", sensor="s", recordings=5, chunk_size=2, children=[7, 8])
        assert job_params(ReanalysisParams, parent.model_dump()) == parent
        chunk = ReanalysisChunkParams(parent_id=6, baseline_id=2, recording_ids=[1, 2])
        assert job_params(ReanalysisChunkParams, chunk.model_dump()) == chunk

    def test_the_error_names_the_first_bad_field(self) -> None:
        with pytest.raises(InvalidInput, match=r"stored parameters are not valid: recording_ids\.1: ") as info:
            job_params(ReanalysisChunkParams, {"parent_id": 1, "baseline_id": 1, "recording_ids": [1, "x"]})
        assert info.value.field == "recording_ids.1"
