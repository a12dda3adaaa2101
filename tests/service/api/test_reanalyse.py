"""Re-analysis as a job: stored recordings judged again against another baseline, in chunks.

Independent truth: the traces are 60-hole encoder pulses whose shaft speed carries one tone of
known amplitude at 0.5 x the crank frequency (``tone_pulses``). Baseline A is built from
recordings at ~100 °/s, baseline B from recordings at ~150 °/s; a trace at ~100 °/s is normal
against A and a misfire (0.5x far below the band) against B, one at ~150 °/s normal against B,
one at ~50 °/s a misfire against both. The 0.5x band a judgement quotes is the span of the
amplitudes its baseline was built from.
"""

from __future__ import annotations

import datetime as dt
import re
import time
import uuid
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from sqlalchemy import func, select, update
from sqlalchemy.exc import IntegrityError

from service.jobs.reanalyse import CHUNK_KIND, PARENT_KIND, submit_reanalysis
from service.jobs.runner import submit_job
from service.store.catalog import RecordingFilter
from service.store.models import Alarm, Asset, Diagnosis, DiagnosisFeature, Job
from tests.service.api.test_upload import _npy, _post, tone_pulses
from tests.service.conftest import DRIVEN_ENCODER, Service
from tests.service.jobs.test_jobs import wait_job

FS = 102400.0
#: (crank Hz, 0.5x amplitude °/s) of the recordings each baseline is built from.
A_SOURCES = [(20.0, 100.0), (20.2, 104.0), (20.4, 98.0), (20.6, 102.0)]
B_SOURCES = [(20.0, 150.0), (20.2, 156.0), (20.4, 147.0), (20.6, 153.0)]
#: The recordings re-analysed (or not): 0.5x amplitude, one a day from 2026-11-01.
TEST_AMPS = [101.0, 50.0, 151.0, 99.0, 49.0, 150.0]
DAY0 = dt.datetime(2026, 11, 1, 8, 0, tzinfo=dt.UTC)
#: The re-analysis window: days 1..4 of TEST_AMPS (since inclusive, until exclusive).
SINCE, UNTIL = DAY0 + dt.timedelta(days=1), DAY0 + dt.timedelta(days=5)


def truth(amp: float, sources: list[tuple[float, float]]) -> str:
    """The verdict a tone of ``amp`` deserves against bands built from ``sources``: a misfire when
    its 0.5x lies far (more than 10 %) below every healthy recording's, normal within their span."""
    lo, hi = min(a for _, a in sources), max(a for _, a in sources)
    if amp < 0.9 * lo:
        return "misfire"
    assert 0.99 * lo <= amp <= 1.01 * hi, "no test trace lies in between"
    return "normal"


def _upload(service: Service, asset: str, amp: float, crank_hz: float, seed: int, at: dt.datetime) -> dict[str, Any]:
    fields = {"asset": asset, "sensor": "enc", "sample_rate_hz": str(FS), "recorded_at": at.isoformat()}
    x = tone_pulses(crank_hz, amp, FS, 4.0, seed=seed)
    r = _post(service, fields, (f"t{seed}.npy", _npy(x)))
    assert r.status_code == 201, r.text
    return r.json()  # type: ignore[no-any-return]


def _baseline(service: Service, ids: list[int], activate: bool) -> int:
    w = service.headers["writer"]
    r = service.client.post("/api/v1/baselines/from-recordings", json={"recording_ids": ids, "activate": activate},
                            headers=w)
    assert r.status_code == 202, r.text
    job = wait_job(service.client, w, r.json()["id"], {"succeeded", "failed"}, timeout_s=90)
    assert job["status"] == "succeeded", job
    return int(job["baseline_id"])


def _diagnoses(service: Service, asset: str, recording_ids: list[int] | None = None
               ) -> list[tuple[int, int, int | None, str, int | None]]:
    """(id, recording, baseline, verdict, job) of the asset's diagnoses (of ``recording_ids`` if given)."""
    stmt = (select(Diagnosis.id, Diagnosis.recording_id, Diagnosis.baseline_id, Diagnosis.verdict, Diagnosis.job_id)
            .join(Asset, Asset.id == Diagnosis.asset_id).where(Asset.name == asset))
    if recording_ids is not None:
        stmt = stmt.where(Diagnosis.recording_id.in_(recording_ids))
    with service.sessions() as s:
        return [tuple(r) for r in s.execute(stmt.order_by(Diagnosis.id)).all()]  # type: ignore[misc]


def _counts(service: Service) -> tuple[int, int, int]:
    with service.sessions() as s:
        return (s.scalar(select(func.count()).select_from(Job)) or 0,
                s.scalar(select(func.count()).select_from(Alarm)) or 0,
                s.scalar(select(func.count()).select_from(DiagnosisFeature)) or 0)


def _reanalyse(service: Service, body: dict[str, Any]) -> tuple[dict[str, Any], list[float]]:
    """POST the re-analysis, then poll the parent until it ends; the parent and the progress seen."""
    w = service.headers["writer"]
    r = service.client.post("/api/v1/recordings/reanalyse", json=body, headers=w)
    assert r.status_code == 202, r.text
    assert r.headers["location"] == f"/api/v1/jobs/{r.json()['id']}"
    seen = [r.json()["progress"]]
    deadline = time.monotonic() + 120
    while True:
        job = service.client.get(f"/api/v1/jobs/{r.json()['id']}", headers=w).json()
        seen.append(job["progress"])
        if job["status"] in ("succeeded", "failed") or time.monotonic() > deadline:
            return job, seen
        time.sleep(0.1)


@pytest.fixture(scope="module")
def chunked(service: Service) -> Iterator[None]:
    """Two recordings per chunk for this module."""
    app = service.client.app
    original = app.state.settings  # type: ignore[attr-defined]
    app.state.settings = original.model_copy(update={"reanalyse_chunk": 2})  # type: ignore[attr-defined]
    try:
        yield
    finally:
        app.state.settings = original  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def scene(service: Service, chunked: None) -> dict[str, Any]:
    """An asset with baseline A active, six recordings judged against it, and candidate B."""
    name = service.create_asset(f"re-{uuid.uuid4().hex[:8]}", {**DRIVEN_ENCODER, "threshold_v": 2.5})
    early = dt.datetime(2026, 10, 1, tzinfo=dt.UTC)
    a_ids = [_upload(service, name, a, f, i, early + dt.timedelta(hours=i))["id"] for i, (f, a) in enumerate(A_SOURCES)]
    baseline_a = _baseline(service, a_ids, activate=True)
    tests = [_upload(service, name, amp, 20.3, 20 + i, DAY0 + dt.timedelta(days=i)) for i, amp in enumerate(TEST_AMPS)]
    b_ids = [_upload(service, name, a, f, 10 + i, early + dt.timedelta(days=1, hours=i))["id"]
             for i, (f, a) in enumerate(B_SOURCES)]
    baseline_b = _baseline(service, b_ids, activate=False)  # a candidate: it judges no upload
    return {"asset": name, "a": baseline_a, "b": baseline_b, "tests": tests, "a_ids": a_ids, "b_ids": b_ids}


@pytest.fixture(scope="module")
def done(service: Service, scene: dict[str, Any]) -> dict[str, Any]:
    """The re-analysis of the window against B, and the state before it."""
    before = _diagnoses(service, scene["asset"])
    jobs_before, alarms_before, trends_before = _counts(service)
    with service.sessions() as s:
        alarms = [tuple(r) for r in s.execute(
            select(Alarm.id, Alarm.state, Alarm.fault_count, Alarm.normal_streak).order_by(Alarm.id)).all()]
    body = {"baseline_id": scene["b"], "asset": scene["asset"], "sensor": "enc",
            "since": SINCE.isoformat(), "until": UNTIL.isoformat()}
    parent, seen = _reanalyse(service, body)
    return {"parent": parent, "seen": seen, "before": before, "after": _diagnoses(service, scene["asset"]),
            "alarms": alarms, "counts_before": (jobs_before, alarms_before, trends_before), "body": body}


class TestReanalysis:
    def test_upload_verdicts_against_a_are_right(self, scene: dict[str, Any]) -> None:
        for rec, amp in zip(scene["tests"], TEST_AMPS, strict=True):
            if amp < 140:  # within or far below A's span (above it is no question A answers)
                assert rec["diagnosis"]["verdict"] == truth(amp, A_SOURCES), (amp, rec["diagnosis"])
            assert rec["diagnosis"]["baseline_id"] == scene["a"]

    def test_exactly_the_selected_recordings_get_a_judgement_against_b(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        parent = done["parent"]
        assert parent["status"] == "succeeded", parent
        new = [d for d in done["after"] if d not in done["before"]]
        selected = [r["id"] for r in scene["tests"] if SINCE <= dt.datetime.fromisoformat(r["recorded_at"]) < UNTIL]
        assert len(selected) == 4
        assert sorted(d[1] for d in new) == sorted(selected)
        assert {d[2] for d in new} == {scene["b"]} and {d[4] for d in new} == {parent["id"]}
        assert done["before"] == [d for d in done["after"] if d in done["before"]]  # every earlier one kept

    def test_verdicts_and_bands_against_b_are_right(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        r = service.client.get("/api/v1/diagnoses", params={"job_id": done["parent"]["id"], "limit": 50},
                               headers=service.headers["reader"])
        assert r.status_code == 200 and r.json()["count"] == 4
        amp_of = {rec["id"]: amp for rec, amp in zip(scene["tests"], TEST_AMPS, strict=True)}
        b_amps = [a for _, a in B_SOURCES]
        for item in r.json()["data"]:
            assert item["origin"] == "reanalysis" and item["baseline_id"] == scene["b"]
            assert item["verdict"] == truth(amp_of[item["recording_id"]], B_SOURCES), item
            full = service.client.get(f"/api/v1/diagnoses/{item['id']}", headers=service.headers["reader"]).json()
            half = next(f for f in full["findings"] if f["feature"] == "0.5x")
            # the band is B's (not A's ~100 °/s): a tolerance interval about the mean of the amplitudes B
            # was built from, holding all of them (its width, k(n) s, is checked against ISO 16269-6 in
            # test_baselines_from_recordings)
            lo, hi = half["band"]["min"], half["band"]["max"]
            np.testing.assert_allclose(0.5 * (lo + hi), np.mean(b_amps), rtol=0.03)
            assert lo < min(b_amps) and hi > max(b_amps), (lo, hi)
            np.testing.assert_allclose(half["value"], amp_of[item["recording_id"]], rtol=0.03)
        # a healthy ~100 °/s trace: normal at upload against A, misfire against B
        assert any(amp_of[i["recording_id"]] == 99.0 and i["verdict"] == "misfire" for i in r.json()["data"])

    def test_chunks_spread_and_progress_reaches_one(
        self, service: Service, done: dict[str, Any]
    ) -> None:
        parent = done["parent"]
        children = parent["params"]["children"]
        assert parent["kind"] == PARENT_KIND and len(children) == 2  # 4 recordings, 2 per chunk
        assert parent["progress"] == 1.0 and parent["baseline_id"] == done["body"]["baseline_id"]
        assert done["seen"] == sorted(done["seen"]) and done["seen"][-1] == 1.0
        res = parent["result"]
        assert (res["recordings"], res["chunks"], res["diagnosed"], res["skipped"], res["failed"]) == (4, 2, 4, 0, 0)
        assert sum(res["verdicts"].values()) == 4
        got = set()
        for cid in children:
            child = service.client.get(f"/api/v1/jobs/{cid}", headers=service.headers["reader"]).json()
            assert child["kind"] == CHUNK_KIND and child["status"] == "succeeded" and child["progress"] == 1.0
            assert child["result"]["diagnosed"] == 2 and len(child["params"]["recording_ids"]) == 2
            got |= set(child["params"]["recording_ids"])
        assert len(got) == 4  # the chunks split the selection

    def test_alarms_trends_and_shown_verdict_unchanged(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        _, alarms_before, trends_before = done["counts_before"]
        _, alarms_now, trends_now = _counts(service)
        assert (alarms_now, trends_now) == (alarms_before, trends_before)
        with service.sessions() as s:
            alarms = [tuple(r) for r in s.execute(
                select(Alarm.id, Alarm.state, Alarm.fault_count, Alarm.normal_streak).order_by(Alarm.id)).all()]
        assert alarms == done["alarms"]
        h = service.headers["reader"]
        for rec in scene["tests"]:
            now = service.client.get(f"/api/v1/recordings/{rec['id']}", headers=h).json()
            assert now["diagnosis"]["id"] == rec["diagnosis"]["id"] and now["diagnosis"]["origin"] == "upload"
        listing = service.client.get("/api/v1/recordings", params={"asset": scene["asset"], "limit": 50},
                                     headers=h).json()
        shown = {r["id"]: r["diagnosis_id"] for r in listing["data"]}
        assert all(shown[rec["id"]] == rec["diagnosis"]["id"] for rec in scene["tests"])

    def test_report_page_shows_the_rejudgement_beside_the_upload_verdict(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        from tests.service.ui.test_auth import sign_in

        picked = next(r for r, a in zip(scene["tests"], TEST_AMPS, strict=True) if a == 99.0)  # in the window
        outside = scene["tests"][0]
        sign_in(service, "reader")
        try:
            page = service.client.get(f"/ui/recordings/{picked['id']}").text
            other = service.client.get(f"/ui/recordings/{outside['id']}").text
        finally:
            service.client.cookies.clear()
        assert 'id="verdict">normal<' in page  # the upload's verdict against A stays the report's
        m = re.search(r'<dd class="rejudged">against <a href="/ui/baselines/(\d+)">#\d+</a>: '
                      r'<span class="verdict v-(\w+)">', page)
        assert m and (int(m.group(1)), m.group(2)) == (scene["b"], "misfire")
        assert "Judged again" not in other

    def test_history_tells_the_judgements_apart(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        h = service.headers["reader"]
        base = {"asset": scene["asset"], "since": SINCE.isoformat(), "until": UNTIL.isoformat(), "limit": 50}
        both = service.client.get("/api/v1/diagnoses", params=base, headers=h).json()
        assert both["count"] == 8  # four recordings, each judged at upload (A) and again (B)
        assert sorted((d["origin"], d["baseline_id"]) for d in both["data"]) == sorted(
            [("upload", scene["a"])] * 4 + [("reanalysis", scene["b"])] * 4)
        up = service.client.get("/api/v1/diagnoses", params={**base, "origin": "upload"}, headers=h).json()
        assert up["count"] == 4 and {d["job_id"] for d in up["data"]} == {None}
        by_b = service.client.get("/api/v1/diagnoses", params={**base, "baseline_id": scene["b"]}, headers=h).json()
        assert by_b["count"] == 4 and {d["origin"] for d in by_b["data"]} == {"reanalysis"}

    def test_repeating_the_request_or_a_chunk_adds_nothing(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        window = [r["id"] for r in scene["tests"][1:5]]
        judged = _diagnoses(service, scene["asset"], window)
        assert len(judged) == 8  # 4 at upload, 4 by the re-analysis
        again, _ = _reanalyse(service, done["body"])
        assert again["status"] == "succeeded", again
        assert (again["result"]["diagnosed"], again["result"]["skipped"]) == (0, 4)
        assert _diagnoses(service, scene["asset"], window) == judged
        # one chunk run again as it is (a retried job): every recording is skipped
        first = done["parent"]["params"]["children"][0]
        with service.sessions() as s:
            params = s.get(Job, first).params  # type: ignore[union-attr]
        with service.sessions.begin() as s:
            retry = submit_job(session=s, kind=CHUNK_KIND, params=dict(params)).id
        service.client.app.state.jobs.enqueue(retry)  # type: ignore[attr-defined]
        job = wait_job(service.client, service.headers["reader"], retry, {"succeeded", "failed"}, timeout_s=60)
        assert job["status"] == "succeeded", job
        assert (job["result"]["diagnosed"], job["result"]["skipped"]) == (0, 2)
        # against A, the upload's baseline: judged already at upload, nothing to add
        on_a, _ = _reanalyse(service, {**done["body"], "baseline_id": scene["a"]})
        assert (on_a["result"]["diagnosed"], on_a["result"]["skipped"]) == (0, 4)
        assert _diagnoses(service, scene["asset"], window) == judged

    def test_the_store_refuses_a_second_judgement_against_one_baseline(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        d = next(x for x in done["after"] if x[4] is not None)
        with pytest.raises(IntegrityError), service.sessions.begin() as s:
            row = s.get(Diagnosis, d[0])
            assert row is not None
            s.add(Diagnosis(recording_id=row.recording_id, asset_id=row.asset_id, sensor_id=row.sensor_id,
                            baseline_id=row.baseline_id, verdict="normal", findings=[], detail={},
                            recorded_at=row.recorded_at))
        assert _diagnoses(service, scene["asset"], [d[1]]) == [x for x in done["after"] if x[1] == d[1]]


@pytest.fixture(scope="module")
def setup(service: Service) -> dict[str, Any]:
    """An asset with a baseline and no recording, and another asset."""
    from service.store.assets import find_asset, find_sensor
    from service.store.baselines import store_baseline

    name = service.create_asset(f"rx-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    other = service.create_asset(f"ry-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    with service.sessions.begin() as s:
        sensor = find_sensor(session=s, asset=find_asset(session=s, name=name), name="enc")
        b = store_baseline(session=s, sensor=sensor, source="simulation", data={"grid": []}, provenance={})
        return {"asset": name, "other": other, "baseline": b.id}


class TestRefused:
    """Bad requests: 4xx with a problem body; no job, no diagnosis."""

    def _refused(self, service: Service, body: Any, status: int, role: str = "writer") -> dict[str, Any]:
        before = (service.snapshot(), _counts(service))
        r = service.client.post("/api/v1/recordings/reanalyse", json=body, headers=service.headers[role])
        assert r.status_code == status, r.text
        assert r.headers["content-type"].startswith("application/problem+json")
        assert (service.snapshot(), _counts(service)) == before
        return r.json()  # type: ignore[no-any-return]

    def test_unknown_baseline_404(self, service: Service) -> None:
        p = self._refused(service, {"baseline_id": 2147483000}, 404)
        assert p["field"] == "baseline_id" and p["status"] == 404 and "2147483000" in p["detail"]

    def test_empty_selection_404(self, service: Service, setup: dict[str, Any]) -> None:
        p = self._refused(service, {"baseline_id": setup["baseline"]}, 404)  # the asset has no recording
        assert p["code"] == "empty-selection" and "nothing to re-analyse" in p["detail"]
        empty = {"since": "2026-11-02T00:00:00Z", "until": "2026-11-01T00:00:00Z"}  # an empty window
        assert self._refused(service, {"baseline_id": setup["baseline"], **empty}, 404)["code"] == "empty-selection"
        p = self._refused(service, {"baseline_id": setup["baseline"], "asset": "no-such-asset"}, 404)
        assert p["field"] == "asset"

    @pytest.mark.parametrize(
        ("extra", "field"),
        [
            ({"asset": "other"}, "asset"),
            ({"sensor": "nope"}, "sensor"),
            ({"since": "2026-11-02T00:00:00"}, "since"),  # no zone
            ({"colour": "red"}, "colour"),
        ],
    )
    def test_bad_filters_422(self, service: Service, setup: dict[str, Any], extra: dict[str, Any],
                             field: str) -> None:
        if extra.get("asset") == "other":
            extra = {"asset": setup["other"]}
        p = self._refused(service, {"baseline_id": setup["baseline"], **extra}, 422)
        assert p["field"] == field, p

    def test_bad_baseline_ids_and_roles(self, service: Service, setup: dict[str, Any]) -> None:
        for bad in (0, -1, 2**31, "x", None):
            self._refused(service, {"baseline_id": bad}, 422)
        self._refused(service, {}, 422)
        self._refused(service, [1], 422)
        self._refused(service, {"baseline_id": setup["baseline"]}, 403, role="reader")


class TestParentAggregate:
    """The parent follows its chunks even when a chunk ended without running (killed, failed)."""

    def test_a_chunk_failed_by_the_runner_fails_the_parent(self, service: Service) -> None:
        from service.store.assets import find_asset, find_sensor
        from service.store.baselines import store_baseline
        from service.store.models import Recording

        name = service.create_asset(f"rp-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        with service.sessions.begin() as s:
            sensor = find_sensor(session=s, asset=find_asset(session=s, name=name), name="enc")
            b = store_baseline(session=s, sensor=sensor, source="simulation", data={"grid": []}, provenance={})
            for i in range(3):
                s.add(Recording(asset_id=sensor.asset_id, sensor_id=sensor.id, sha256=f"{i:064x}", size_bytes=1,
                                format="npy", sample_rate_hz=1e5, recorded_at=DAY0, extraction={}))
            s.flush()
            # written as the route does, but not handed to the runner
            parent, children = submit_reanalysis(session=s, baseline_id=b.id, filters=RecordingFilter(),
                                                 chunk_size=2)
            pid, cids = parent.id, [c.id for c in children]
            for c in children:  # as if workers held them (no dispatcher may take them here)
                c.status, c.lease_expires_at = "running", DAY0 + dt.timedelta(days=3650)
        assert len(cids) == 2
        h = service.headers["reader"]
        view = service.client.get(f"/api/v1/jobs/{pid}", headers=h).json()
        assert (view["status"], view["progress"]) == ("running", 0.0)
        with service.sessions.begin() as s:  # what the runner does to a killed worker's job
            s.execute(update(Job).where(Job.id == cids[1]).values(status="failed", error="exit code -9"))
        view = service.client.get(f"/api/v1/jobs/{pid}", headers=h).json()
        assert view["status"] == "running" and view["progress"] == pytest.approx(1 / 3)
        with service.sessions.begin() as s:
            s.execute(update(Job).where(Job.id == cids[0]).values(
                status="succeeded", result={"diagnosed": 2, "skipped": 0, "verdicts": {"normal": 2}, "errors": []}))
        view = service.client.get("/api/v1/jobs", params={"limit": 500}, headers=h).json()
        mine = next(j for j in view["data"] if j["id"] == pid)
        assert mine["status"] == "failed" and mine["progress"] == 1.0
        assert f"job {cids[1]}: exit code -9" in mine["error"] and "1 of 2 chunks failed" in mine["error"]
        assert (mine["result"]["diagnosed"], mine["result"]["failed"]) == (2, 1)


class TestUnreadableRecordings:
    def test_listed_in_the_result_and_the_chunk_goes_on(self, service: Service) -> None:
        """A trace missing from the store or unreadable is an error of that recording, not of the job."""
        from service.store.assets import find_asset, find_sensor
        from service.store.baselines import store_baseline
        from service.store.models import Recording
        from service.store.traces import TraceStore

        name = service.create_asset(f"ru-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        store = TraceStore(service.settings.trace_dir)
        garbage = uuid.uuid4().hex * 2  # a sha256-shaped name
        path = store.path_for(garbage)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"\x93NUMPY not an array")
        with service.sessions.begin() as s:
            sensor = find_sensor(session=s, asset=find_asset(session=s, name=name), name="enc")
            b = store_baseline(session=s, sensor=sensor, source="simulation", data={"grid": []}, provenance={})
            recs = [Recording(asset_id=sensor.asset_id, sensor_id=sensor.id, sha256=sha, size_bytes=1, format="npy",
                              sample_rate_hz=1e5, recorded_at=DAY0,
                              extraction={"read_options": {"format": "npy", "sample_rate_hz": 1e5}})
                    for sha in (uuid.uuid4().hex * 2, garbage)]  # the first has no file at all
            s.add_all(recs)
            s.flush()
            ids = [r.id for r in recs]
            parent, children = submit_reanalysis(session=s, baseline_id=b.id, filters=RecordingFilter(asset=name),
                                                 chunk_size=50)
            pid, cids = parent.id, [c.id for c in children]
        before = _diagnoses(service, name)
        for cid in cids:
            service.client.app.state.jobs.enqueue(cid)  # type: ignore[attr-defined]
        job = wait_job(service.client, service.headers["reader"], pid, {"succeeded", "failed"}, timeout_s=60)
        assert job["status"] == "succeeded" and job["progress"] == 1.0, job
        res = job["result"]
        assert (res["recordings"], res["diagnosed"], res["failed"]) == (2, 0, 2)
        errors = {e["recording_id"]: e["error"] for e in res["errors"]}
        assert set(errors) == set(ids)
        assert "missing from the store" in errors[ids[0]]
        assert errors[ids[1]] and "missing" not in errors[ids[1]]  # the reader complains about the bytes
        assert _diagnoses(service, name) == before


class TestChunkInProcess:
    """The chunk function run in this process under a lease (as a worker runs it): fenced writes."""

    def test_lost_lease_stores_nothing_then_a_retry_stores_once(
        self, service: Service, scene: dict[str, Any], done: dict[str, Any]
    ) -> None:
        from service.jobs.context import JobContext, Lease, LeaseLost
        from service.jobs.reanalyse import reanalyse_chunk_job
        from service.store.baselines import store_baseline
        from service.store.models import Baseline, Sensor
        from service.store.traces import TraceStore

        with service.sessions.begin() as s:
            b = s.get(Baseline, scene["b"])
            assert b is not None
            sensor = s.get(Sensor, b.sensor_id)
            assert sensor is not None
            c = store_baseline(session=s, sensor=sensor, source="recordings", data=b.data,
                               provenance={"copy_of": b.id}, activate=False)  # B's bands under a new id
            # two of A's source recordings, at 20.2 and 20.4 Hz: inside B's speed range (20.0-20.6 Hz, whose
            # ends a trace may measure just outside: no-baseline), one chunk each
            early = dt.datetime(2026, 10, 1, tzinfo=dt.UTC)
            parent, children = submit_reanalysis(
                session=s, baseline_id=c.id, chunk_size=1,
                filters=RecordingFilter(since=early + dt.timedelta(hours=1), until=early + dt.timedelta(hours=3)))
            for ch in children:  # claimed, as a worker would hold them
                ch.status, ch.lease_token = "running", f"token-{ch.id}"
                ch.lease_expires_at = dt.datetime.now(dt.UTC) + dt.timedelta(minutes=10)
            pid, cids, cid_ = parent.id, [ch.id for ch in children], c.id
            chunked_ids = [i for ch in children for i in ch.params["recording_ids"]]
        picked = scene["a_ids"][1:3]
        assert sorted(chunked_ids) == sorted(picked)

        def ctx(job_id: int) -> JobContext:
            with service.sessions() as s:
                params = dict(s.get(Job, job_id).params)  # type: ignore[union-attr]
            return JobContext(job_id=job_id, params=params, settings=service.settings, sessions=service.sessions,
                              store=TraceStore(service.settings.trace_dir), progress=lambda f: None,
                              lease=Lease(job_id, f"token-{job_id}", 30.0))

        before = _diagnoses(service, scene["asset"], picked)
        with service.sessions.begin() as s:  # the lease was taken over (a recovery, another worker)
            s.execute(update(Job).where(Job.id == cids[0]).values(lease_token="someone-else"))
        with pytest.raises(LeaseLost):
            reanalyse_chunk_job(ctx(cids[0]))
        assert _diagnoses(service, scene["asset"], picked) == before
        with service.sessions.begin() as s:  # retried: claimed again
            s.execute(update(Job).where(Job.id == cids[0]).values(lease_token=f"token-{cids[0]}"))
        first = reanalyse_chunk_job(ctx(cids[0]))
        assert (first["diagnosed"], first["skipped"]) == (1, 0)
        h = service.headers["reader"]
        view = service.client.get(f"/api/v1/jobs/{pid}", headers=h).json()
        assert (view["status"], view["progress"]) == ("running", 0.5)
        second = reanalyse_chunk_job(ctx(cids[1]))
        assert second["diagnosed"] == 1
        view = service.client.get(f"/api/v1/jobs/{pid}", headers=h).json()
        assert (view["status"], view["progress"], view["result"]["diagnosed"]) == ("succeeded", 1.0, 2)
        new = [d for d in _diagnoses(service, scene["asset"], picked) if d not in before]
        assert sorted(d[1] for d in new) == sorted(picked) and {d[2] for d in new} == {cid_}
        amp_of = {rid: a for rid, (_, a) in zip(scene["a_ids"], A_SOURCES, strict=True)}
        got = [(amp_of[d[1]], d[3]) for d in new]
        assert all(v == truth(a, B_SOURCES) == "misfire" for a, v in got), got
        with pytest.raises(LeaseLost):  # a finished chunk can store nothing more
            reanalyse_chunk_job(ctx(cids[1]))


class TestConcurrentChunks:
    def test_chunks_storing_at_once_neither_deadlock_nor_lose_a_count(
        self, service: Service, monkeypatch: pytest.MonkeyPatch
    ) -> None:
        """Four chunks of one parent reach their fenced write at the same instant (a barrier).

        On PostgreSQL each diagnosis insert key-share-locks the parent job row it references; chunks
        that inserted before locking the parent for the aggregate deadlocked (found by
        benchmarks/bench_reanalyse.py). The analysis is a stand-in here: this is about the transactions.
        """
        import threading

        from service.jobs import reanalyse
        from service.jobs.context import JobContext, Lease
        from service.pipeline.analysis import AnalysisResult
        from service.store.assets import find_asset, find_sensor
        from service.store.baselines import store_baseline
        from service.store.models import Recording
        from service.store.traces import TraceStore

        def stand_in(ctx: Any, rec: dict[str, Any], spec: Any, baseline: Any) -> AnalysisResult:
            return AnalysisResult(format="npy", sample_rate_hz=1e5, channel=None, extraction={}, verdict="normal",
                                  crank_hz=20.0, findings=[], diagnosis={"verdict": "normal"})

        monkeypatch.setattr(reanalyse, "_analyse", stand_in)
        name = service.create_asset(f"rc-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        with service.sessions.begin() as s:
            sensor = find_sensor(session=s, asset=find_asset(session=s, name=name), name="enc")
            b = store_baseline(session=s, sensor=sensor, source="simulation", data={"grid": []}, provenance={})
            s.add_all([Recording(asset_id=sensor.asset_id, sensor_id=sensor.id, sha256=f"{i:064x}", size_bytes=1,
                                 format="npy", sample_rate_hz=1e5, recorded_at=DAY0, extraction={})
                       for i in range(8)])
            s.flush()
            parent, children = submit_reanalysis(session=s, baseline_id=b.id, filters=RecordingFilter(asset=name),
                                                 chunk_size=2)
            for ch in children:
                ch.status, ch.lease_token = "running", f"token-{ch.id}"
                ch.lease_expires_at = dt.datetime.now(dt.UTC) + dt.timedelta(minutes=10)
            pid, jobs = parent.id, [(ch.id, dict(ch.params)) for ch in children]
        assert len(jobs) == 4
        barrier = threading.Barrier(len(jobs), timeout=30)

        class AtOnce(JobContext):
            def fenced(self) -> Any:  # type: ignore[override]
                barrier.wait()
                return super().fenced()

        results: dict[int, Any] = {}

        def run(job_id: int, params: dict[str, Any]) -> None:
            ctx = AtOnce(job_id=job_id, params=params, settings=service.settings, sessions=service.sessions,
                         store=TraceStore(service.settings.trace_dir), progress=lambda f: None,
                         lease=Lease(job_id, f"token-{job_id}", 30.0))
            try:
                results[job_id] = reanalyse.reanalyse_chunk_job(ctx)
            except Exception as exc:  # reported below
                results[job_id] = exc

        threads = [threading.Thread(target=run, args=j) for j in jobs]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert all(isinstance(r, dict) and r["diagnosed"] == 2 for r in results.values()), results
        view = service.client.get(f"/api/v1/jobs/{pid}", headers=service.headers["reader"]).json()
        assert (view["status"], view["progress"], view["result"]["diagnosed"]) == ("succeeded", 1.0, 8), view
        assert len(_diagnoses(service, name)) == 8
