"""CSV export: ``?format=csv`` or ``Accept: text/csv`` on the JSON endpoints, same auth and filters.

Truth: the JSON of the same endpoint (every row and column compared, numbers bit for bit), and
traces of known content — a steady 10 Hz shaft (IAS 3600 °/s at every point) and a shaft carrying
one 0.5-order tone of 80 °/s at 20 Hz crank (the spectrum's peak at order 0.5 with that amplitude),
both generated in tests/service/api/test_upload.py from closed-form angles.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import uuid
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from service.pipeline import analysis
from tests.service.api._fake_analysis import fake_analyse, trace_bytes
from tests.service.api.test_upload import _npy, _post, square_pulses, tone_pulses
from tests.service.conftest import DRIVEN_ENCODER, Service

REF = {"asset": "beta14-tmc40p", "sensor": "driven-encoder", "sample_rate_hz": "102400"}


def parse(text: str) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def num(cell: str) -> float | None:
    return None if cell == "" else float(cell)


def when(cell: str) -> dt.datetime | None:
    return None if cell == "" else dt.datetime.fromisoformat(cell.replace("Z", "+00:00"))


def get_csv(service: Service, url: str, params: dict[str, Any], how: str) -> Any:
    if how == "query":
        r = service.client.get(url, params={**params, "format": "csv"}, headers=service.headers["reader"])
    else:
        r = service.client.get(url, params=params, headers={**service.headers["reader"], "Accept": "text/csv"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/csv")
    assert "attachment" in r.headers["content-disposition"]
    return r


@pytest.fixture
def judged(service: Service, monkeypatch: pytest.MonkeyPatch) -> str:
    """An asset with normal, misfire and normal verdicts (stand-in analysis), an alarm opened by them."""
    monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
    name = service.create_asset(f"csv-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    t0 = dt.datetime(2026, 11, 1, 8, tzinfo=dt.UTC)
    for i, verdict in enumerate(["normal", "misfire", "misfire", "normal"]):
        half = 100.0 if verdict == "normal" else 50.0
        r = service.client.post(
            "/api/v1/recordings",
            data={"asset": name, "sensor": "enc", "recorded_at": (t0 + dt.timedelta(hours=i)).isoformat()},
            files={"file": ("t.npy", trace_bytes(verdict, half, 10.0, n=i + 1))},
            headers=service.headers["writer"])
        assert r.status_code == 201, r.text
    return name


@pytest.mark.parametrize("how", ["query", "accept"])
class TestAgainstJson:
    def test_trend(self, service: Service, judged: str, how: str) -> None:
        url, params = f"/api/v1/assets/{judged}/trends", {"sensor": "enc", "feature": "0.5x"}
        js = service.client.get(url, params=params, headers=service.headers["reader"]).json()
        header, rows = parse(get_csv(service, url, params, how).text)
        assert header == ["recorded_at [UTC]", "uploaded_at [UTC]", "recording_id", "verdict", "crank_hz [Hz]",
                          "value [deg/s]", "band_min [deg/s]", "band_max [deg/s]", "threshold [deg/s]",
                          "to_threshold [1]"]
        assert len(rows) == len(js["points"]) == 4
        for row, p in zip(rows, js["points"], strict=True):
            assert when(row[0]) == dt.datetime.fromisoformat(p["recorded_at"])
            assert when(row[1]) == dt.datetime.fromisoformat(p["uploaded_at"])
            assert (int(row[2]), row[3]) == (p["recording_id"], p["verdict"])
            assert num(row[4]) == p["crank_hz"] and num(row[5]) == p["value"]
            band = p["band"] or {}
            assert (num(row[6]), num(row[7]), num(row[8])) == (band.get("min"), band.get("max"), p["threshold"])
            assert num(row[9]) == p["to_threshold"]
            if p["threshold"]:  # the margin is the value over the threshold, computed here
                assert num(row[9]) == pytest.approx(p["value"] / p["threshold"], rel=1e-12)
        assert [r[3] for r in rows] == ["normal", "misfire", "misfire", "normal"]

    def test_diagnoses(self, service: Service, judged: str, how: str) -> None:
        url, params = "/api/v1/diagnoses", {"asset": judged}
        js = service.client.get(url, params=params, headers=service.headers["reader"]).json()
        header, rows = parse(get_csv(service, url, params, how).text)
        assert header[:8] == ["id", "recording_id", "asset", "sensor", "recorded_at [UTC]", "created_at [UTC]",
                              "verdict", "crank_hz [Hz]"]
        assert [int(r[0]) for r in rows] == [d["id"] for d in js["data"]]
        for row, d in zip(rows, js["data"], strict=True):
            assert when(row[4]) == dt.datetime.fromisoformat(d["recorded_at"])
            assert (row[6], num(row[7])) == (d["verdict"], d["crank_hz"])
        assert [r[6] for r in rows] == ["normal", "misfire", "misfire", "normal"][::-1]  # newest first

    def test_alarms(self, service: Service, judged: str, how: str) -> None:
        url, params = "/api/v1/alarms", {"asset": judged}
        js = service.client.get(url, params=params, headers=service.headers["reader"]).json()
        header, rows = parse(get_csv(service, url, params, how).text)
        assert "acknowledged_by" in header and "opened_recorded_at [UTC]" in header
        assert len(rows) == len(js["data"]) == 1
        row = dict(zip(header, rows[0], strict=True))
        a = js["data"][0]
        assert (row["fault"], row["state"], int(row["fault_count"])) == ("misfire", "active", 2)
        # the recorded time of the second upload (08:00 + 1 h), not the upload time
        assert when(row["opened_recorded_at [UTC]"]) == dt.datetime(2026, 11, 1, 9, tzinfo=dt.UTC)
        assert when(row["opened_recorded_at [UTC]"]) == dt.datetime.fromisoformat(a["opened_recorded_at"])
        assert row["acknowledged_by"] == ""


class TestKnownTraces:
    def test_ias_of_a_steady_shaft(self, service: Service) -> None:
        r = _post(service, REF, ("steady.npy", _npy(square_pulses(10.0, 60, 102400.0, 4.0))))
        assert r.status_code in (200, 201), r.text
        url = f"/api/v1/recordings/{r.json()['id']}/ias"
        js = service.client.get(url, headers=service.headers["reader"]).json()
        header, rows = parse(get_csv(service, url, {}, "query").text)
        assert header == ["time [s]", "ias [deg/s]"]
        t = np.array([num(x[0]) for x in rows], dtype=float)
        w = np.array([num(x[1]) for x in rows], dtype=float)
        assert t.tolist() == js["time_s"] and w.tolist() == js["ias_deg_s"]  # bit for bit
        assert_allclose(w, 3600.0, rtol=600 / 102400.0)  # 10 Hz shaft; one sample of edge error per pulse
        assert np.all(np.diff(t) > 0) and t[-1] < 4.0

    def test_spectrum_of_a_half_order_tone(self, service: Service) -> None:
        x = tone_pulses(20.0, 80.0, 102400.0, 4.0, seed=5)
        r = _post(service, REF, ("tone.npy", _npy(x)))
        assert r.status_code in (200, 201), r.text
        url = f"/api/v1/recordings/{r.json()['id']}/spectrum"
        js = service.client.get(url, params={"max_hz": 60}, headers=service.headers["reader"]).json()
        header, rows = parse(get_csv(service, url, {"max_hz": 60}, "accept").text)
        assert header == ["frequency [Hz]", "order [1]", "amplitude [deg/s]"]
        f = np.array([num(x[0]) for x in rows], dtype=float)
        order = np.array([num(x[1]) for x in rows], dtype=float)
        a = np.array([num(x[2]) for x in rows], dtype=float)
        assert f.tolist() == js["freqs_hz"] and a.tolist() == js["amps_deg_s"]
        assert_allclose(order, f / js["crank_hz"], rtol=1e-12)
        peak = int(np.argmax(np.where(f > 1, a, 0)))
        assert_allclose(order[peak], 0.5, atol=js["resolution_hz"] / 20.0)
        assert_allclose(a[peak], 80.0, rtol=0.05)


class TestRefusals:
    def test_same_auth_and_validation(self, service: Service) -> None:
        assert service.client.get("/api/v1/alarms", params={"format": "csv"}).status_code == 401
        r = service.client.get("/api/v1/alarms", params={"format": "xml"}, headers=service.headers["reader"])
        assert r.status_code == 422 and r.headers["content-type"].startswith("application/problem+json")
        assert r.json()["field"] == "format"
        r = service.client.get("/api/v1/assets/nope/trends", params={"sensor": "enc", "feature": "0.5x",
                                                                     "format": "csv"},
                               headers=service.headers["reader"])
        assert r.status_code == 404 and r.json()["code"]

    def test_json_wins_when_asked(self, service: Service) -> None:
        r = service.client.get("/api/v1/alarms", params={"format": "json"},
                               headers={**service.headers["reader"], "Accept": "text/csv"})
        assert r.status_code == 200 and r.headers["content-type"].startswith("application/json")
