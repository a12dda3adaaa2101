"""The service's JSON for one fixed upload, pinned: moving code between modules changes none of it.

A synthetic driven-encoder trace (:func:`tests.service.ui._traces.tone_pulses`: 60-hole pulses
whose shaft speed carries one 0.5x tone, an independent closed-form generator, seed fixed) is
uploaded to the reference asset with its shipped baseline active. The answer of the upload, the
recording, the diagnosis list and the diagnosis detail are compared with the golden file
``golden/upload-tone.json`` after masking what differs between runs (ids, instants). The file was
written by this test before the service was restructured; a deliberate change of behaviour
rewrites it with ``IASMON_WRITE_GOLDEN=1`` and says so in its commit.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.pipeline import reference
from service.store.keys import create_key
from tests.service.conftest import FreshDatabase, make_settings
from tests.service.ui._traces import FS, npy, tone_pulses

GOLDEN = Path(__file__).parent / "golden" / "upload-tone.json"
#: Keys whose values differ between runs of the same upload (row ids and instants).
VOLATILE = {"id", "recording_id", "baseline_id", "diagnosis_id", "job_id", "uploaded_at", "created_at",
            "active_baseline_id"}

pytestmark = pytest.mark.skipif(
    reference.shipped_file_text("driven-encoder") is None, reason="this build ships no reference baselines"
)


def masked(doc: Any) -> Any:
    """``doc`` with every volatile value replaced by a marker of its presence."""
    if isinstance(doc, dict):
        return {k: ("<masked>" if k in VOLATILE and v is not None else masked(v)) for k, v in doc.items()}
    if isinstance(doc, list):
        return [masked(v) for v in doc]
    return doc


@pytest.fixture
def client(fresh_db: FreshDatabase, tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, str]]]:
    settings = make_settings(fresh_db.url, tmp_path / "traces", bootstrap_baselines=True, embedded_worker=False)
    app = create_app(settings)
    with TestClient(app) as c:
        with app.state.sessions.begin() as s:
            headers = {"X-API-Key": create_key(session=s, role="admin").secret}
        yield c, headers


def test_upload_json_unchanged(client: tuple[TestClient, dict[str, str]]) -> None:
    c, h = client
    trace = npy(tone_pulses(crank_hz=20.0, half_order_deg_s=30.0, duration_s=4.0, seed=7))
    r = c.post(
        "/api/v1/recordings",
        headers=h,
        data={"asset": reference.REFERENCE_ASSET, "sensor": "driven-encoder", "sample_rate_hz": str(FS),
              "recorded_at": "2026-12-01T08:00:00+00:00", "note": "golden"},
        files={"file": ("golden-tone.npy", trace, "application/octet-stream")},
    )
    assert r.status_code == 201, r.text
    created = r.json()
    rec_id = created["id"]
    recording = c.get(f"/api/v1/recordings/{rec_id}", headers=h).json()
    listing = c.get("/api/v1/diagnoses", headers=h, params={"asset": reference.REFERENCE_ASSET}).json()
    diag_id = listing["data"][0]["id"]
    detail = c.get(f"/api/v1/diagnoses/{diag_id}", headers=h).json()
    got = masked({"upload": created, "recording": recording, "diagnoses": listing, "diagnosis": detail})
    if os.environ.get("IASMON_WRITE_GOLDEN") == "1":
        GOLDEN.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    expected = json.loads(GOLDEN.read_text())
    assert got == expected
