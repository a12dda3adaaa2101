"""Deletion through real uploads and re-analyses, on both backends (it answered 500 for every upload).

Independent truth: the rows and trace files actually present before and after, counted here with
our own queries, and the verdicts the traces deserve (tone amplitudes against bands built from
recordings, as in ``test_reanalyse``). Nothing is inserted by hand: every diagnosis, trend feature,
alarm and re-analysis judgement is made by the service from uploaded traces.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import uuid
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from service.store.models import (
    Alarm,
    Asset,
    AuditEntry,
    Baseline,
    Diagnosis,
    DiagnosisFeature,
    Recording,
    Sensor,
)
from tests.service.api.test_reanalyse import A_SOURCES, B_SOURCES, _baseline, _reanalyse, _upload
from tests.service.api.test_upload import _npy, _post, tone_pulses
from tests.service.conftest import DRIVEN_ENCODER, Service

DAY0 = dt.datetime(2026, 9, 1, 8, 0, tzinfo=dt.UTC)


def _count(service: Service, model: Any, *where: Any) -> int:
    with service.sessions() as s:
        return int(s.scalar(select(func.count()).select_from(model).where(*where)) or 0)


def _trace_file(service: Service, sha256: str) -> Path:
    return Path(service.settings.trace_dir) / sha256[:2] / sha256[2:4] / sha256


@pytest.fixture(scope="module")
def scene(service: Service) -> dict[str, Any]:
    """An asset judged against baseline A, a misfire that opened an alarm, and a re-analysis against B."""
    name = service.create_asset(f"del-{uuid.uuid4().hex[:8]}", {**DRIVEN_ENCODER, "threshold_v": 2.5})
    a_ids = [_upload(service, name, a, f, 100 + i, DAY0 + dt.timedelta(hours=i))["id"]
             for i, (f, a) in enumerate(A_SOURCES)]
    baseline_a = _baseline(service, a_ids, activate=True)
    # B's recordings come before the misfire: judged against A's tolerance intervals they are normal
    # (a half order above its band is no fault against the machine's own baseline), and after the
    # misfire they would be the normal streak that clears its alarm
    b_ids = [_upload(service, name, a, f, 110 + i, DAY0 + dt.timedelta(hours=12 + i))["id"]
             for i, (f, a) in enumerate(B_SOURCES)]
    normal = _upload(service, name, 101.0, 20.3, 120, DAY0 + dt.timedelta(days=1))
    misfire = _upload(service, name, 50.0, 20.3, 121, DAY0 + dt.timedelta(days=2))
    kept = _upload(service, name, 99.0, 20.3, 122, DAY0 + dt.timedelta(days=2, hours=12))
    baseline_b = _baseline(service, b_ids, activate=False)
    parent, _ = _reanalyse(service, {"baseline_id": baseline_b, "asset": name, "sensor": "enc",
                                     "since": (DAY0 + dt.timedelta(days=1)).isoformat(),
                                     "until": (DAY0 + dt.timedelta(days=3)).isoformat()})
    assert parent["status"] == "succeeded", parent
    return {"asset": name, "a": baseline_a, "b": baseline_b, "normal": normal, "misfire": misfire, "kept": kept,
            "a_ids": a_ids, "b_ids": b_ids}


class TestDeleteRecording:
    def test_uploaded_and_reanalysed_recording_deleted_whole(self, service: Service, scene: dict[str, Any]) -> None:
        rec = scene["normal"]
        assert rec["diagnosis"]["verdict"] == "normal"
        # its upload judgement (A) and its re-analysis judgement (B), each with trend features
        assert _count(service, Diagnosis, Diagnosis.recording_id == rec["id"]) == 2
        n_features = _count(service, DiagnosisFeature, DiagnosisFeature.recording_id == rec["id"])
        assert n_features > 0
        assert _trace_file(service, rec["sha256"]).is_file()
        r = service.client.delete(f"/api/v1/recordings/{rec['id']}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        body = r.json()
        assert (body["diagnoses_deleted"], body["alarms_deleted"], body["trace_deleted"]) == (2, 0, True)
        assert _count(service, Recording, Recording.id == rec["id"]) == 0
        assert _count(service, Diagnosis, Diagnosis.recording_id == rec["id"]) == 0
        assert _count(service, DiagnosisFeature, DiagnosisFeature.recording_id == rec["id"]) == 0
        assert not _trace_file(service, rec["sha256"]).exists()
        with service.sessions() as s:
            entry = s.get(AuditEntry, body["audit_id"])
            assert entry is not None and entry.action == "recording.delete"
            assert entry.detail["reanalysis_diagnoses_deleted"] == 1
            assert entry.detail["features_deleted"] == n_features
        gone = service.client.get(f"/api/v1/recordings/{rec['id']}", headers=service.headers["reader"])
        assert gone.status_code == 404

    def test_evidence_of_an_open_alarm_refused_409_then_deleted_once_cleared(
        self, service: Service, scene: dict[str, Any]
    ) -> None:
        rec = scene["misfire"]
        assert rec["diagnosis"]["verdict"] == "misfire"
        with service.sessions() as s:
            alarm = s.scalars(select(Alarm).where(Alarm.opened_recording_id == rec["id"])).one()
            alarm_id, state = alarm.id, alarm.state
        assert state == "active"
        before = service.snapshot()
        r = service.client.delete(f"/api/v1/recordings/{rec['id']}", headers=service.headers["admin"])
        assert r.status_code == 409 and r.json()["code"] == "recording-in-open-alarm", r.text
        assert str(alarm_id) in r.json()["detail"]
        assert service.snapshot() == before
        # normal verdicts clear the alarm (IASMON_ALARM_CLEAR_AFTER of them); then it may go
        clearing = [_upload(service, scene["asset"], 100.0 + i, 20.3, 130 + i, DAY0 + dt.timedelta(days=5 + i))
                    for i in range(service.settings.alarm_clear_after)]
        assert all(c["diagnosis"]["verdict"] == "normal" for c in clearing)
        with service.sessions() as s:
            assert s.get(Alarm, alarm_id).state == "cleared"  # type: ignore[union-attr]
        r = service.client.delete(f"/api/v1/recordings/{rec['id']}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        assert r.json()["alarms_deleted"] == 1
        assert _count(service, Alarm, Alarm.id == alarm_id) == 0
        # the recording that cleared it can go too (its alarm is gone, nothing refers to it)
        last = clearing[-1]
        r = service.client.delete(f"/api/v1/recordings/{last['id']}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text

    def test_trace_kept_while_another_row_holds_the_bytes(self, service: Service, scene: dict[str, Any]) -> None:
        x = _npy(tone_pulses(20.1, 100.0, 102400.0, 4.0, seed=140))
        fields = {"sensor": "enc", "sample_rate_hz": "102400", "recorded_at": DAY0.isoformat()}
        other = service.create_asset(f"del2-{uuid.uuid4().hex[:8]}", {**DRIVEN_ENCODER, "threshold_v": 2.5})
        one = _post(service, {**fields, "asset": scene["asset"]}, ("same.npy", x))
        two = _post(service, {**fields, "asset": other}, ("same.npy", x))
        assert (one.status_code, two.status_code) == (201, 201), two.text
        sha = hashlib.sha256(x).hexdigest()
        r = service.client.delete(f"/api/v1/recordings/{one.json()['id']}", headers=service.headers["admin"])
        assert r.status_code == 200 and r.json()["trace_deleted"] is False
        assert _trace_file(service, sha).is_file()
        r = service.client.delete(f"/api/v1/assets/{other}", headers=service.headers["admin"])
        assert r.status_code == 200 and r.json()["traces_deleted"] == 1, r.text
        assert not _trace_file(service, sha).exists()


class TestDeleteBaseline:
    def test_candidate_deleted_with_its_reanalysis_judgements(self, service: Service, scene: dict[str, Any]) -> None:
        b = scene["b"]
        judged = _count(service, Diagnosis, Diagnosis.baseline_id == b)
        assert judged >= 1  # the re-analysis judged `kept` against B (whatever other test deleted)
        assert _count(service, Diagnosis, Diagnosis.baseline_id == b, Diagnosis.job_id.is_(None)) == 0
        r = service.client.delete(f"/api/v1/baselines/{b}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        assert r.json()["reanalysis_diagnoses_deleted"] == judged
        assert _count(service, Baseline, Baseline.id == b) == 0
        assert _count(service, Diagnosis, Diagnosis.baseline_id == b) == 0
        with service.sessions() as s:
            entry = s.get(AuditEntry, r.json()["audit_id"])
            assert entry is not None and entry.action == "baseline.delete"

    def test_active_and_judging_baselines_refused_409(self, service: Service, scene: dict[str, Any]) -> None:
        a = scene["a"]
        before = service.snapshot()
        r = service.client.delete(f"/api/v1/baselines/{a}", headers=service.headers["admin"])
        assert r.status_code == 409 and r.json()["code"] == "baseline-active", r.text
        c = _baseline(service, scene["b_ids"], activate=False)
        act = service.client.post(f"/api/v1/baselines/{c}/activate", params={"force": "true"},
                                  headers=service.headers["writer"])
        assert act.status_code == 200, act.text
        uploads = _count(service, Diagnosis, Diagnosis.baseline_id == a, Diagnosis.job_id.is_(None))
        assert uploads > 0
        r = service.client.delete(f"/api/v1/baselines/{a}", headers=service.headers["admin"])
        assert r.status_code == 409 and r.json()["code"] == "baseline-in-use", r.text
        assert str(uploads) in r.json()["detail"]
        assert service.snapshot() == before and _count(service, Baseline, Baseline.id == a) == 1

    @pytest.mark.parametrize("role", ["reader", "writer"])
    def test_admin_only(self, service: Service, scene: dict[str, Any], role: str) -> None:
        r = service.client.delete(f"/api/v1/baselines/{scene['a']}", headers=service.headers[role])
        assert r.status_code == 403


class TestDeleteAsset:
    def test_everything_of_the_asset_goes(self, service: Service, scene: dict[str, Any]) -> None:
        name = scene["asset"]
        with service.sessions() as s:
            asset_id = s.scalars(select(Asset.id).where(Asset.name == name)).one()
            shas = set(s.scalars(select(Recording.sha256).where(Recording.asset_id == asset_id)))
            n_recs = s.scalar(select(func.count()).select_from(Recording).where(Recording.asset_id == asset_id))
            n_alarms = s.scalar(select(func.count()).select_from(Alarm).where(Alarm.asset_id == asset_id))
        assert n_recs and shas and all(_trace_file(service, h).is_file() for h in shas)
        for role in ("reader", "writer"):
            assert service.client.delete(f"/api/v1/assets/{name}", headers=service.headers[role]).status_code == 403
        r = service.client.delete(f"/api/v1/assets/{name}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        body = r.json()
        assert (body["recordings_deleted"], body["alarms_deleted"], body["traces_deleted"]) == (
            n_recs, n_alarms, len(shas))
        for model in (Recording, Diagnosis, Alarm, Baseline, Sensor):
            assert _count(service, model, model.asset_id == asset_id) == 0
        assert _count(service, Asset, Asset.id == asset_id) == 0
        assert not any(_trace_file(service, h).exists() for h in shas)
        with service.sessions() as s:
            entry = s.get(AuditEntry, body["audit_id"])
            assert entry is not None and entry.action == "asset.delete" and entry.detail["recordings_deleted"] == n_recs
        assert service.client.get(f"/api/v1/assets/{name}", headers=service.headers["reader"]).status_code == 404
        again = service.client.delete(f"/api/v1/assets/{name}", headers=service.headers["admin"])
        assert again.status_code == 404
