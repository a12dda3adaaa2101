"""A fresh service, as a new user starts it: ready at once, documented offline (issue 13).

The real server runs in a subprocess on an empty data directory (``IASMON_DATA_DIR``,
no other setting). Truth: the shipped reference baselines (their files' SHA-256), the
simulated misfire the README uploads (a full misfire of cylinder 1 at 20 Hz, from the
simulator), and what a browser that may reach nothing but 127.0.0.1 renders.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from click.testing import CliRunner

from service.cli import app
from service.pipeline import reference
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate
from tests.browser import OfflinePage
from tests.service.live import LiveServer
from tests.simulator.tdc_truth import cylinder1_tdcs

pytestmark = pytest.mark.skipif(
    any(reference.shipped_file_text(s) is None for s in reference.REFERENCE_SENSORS),
    reason="this build ships no reference baselines",
)


@pytest.fixture(scope="module")
def misfire_wav(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The README's upload: 10 s of a misfiring engine's driven-shaft encoder at 20 Hz."""
    out = tmp_path_factory.mktemp("trace") / "run-0412.wav"
    res = CliRunner().invoke(app, ["simulate", "--speed-hz", "20", "--condition", "misfire", "--duration-s", "10",
                                   "--trace-out", str(out), "--sensor", "driven-encoder"])
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory, misfire_wav: Path) -> Iterator[LiveServer]:
    srv = LiveServer(tmp_path_factory.mktemp("fresh") / "iasmon-data")
    try:
        yield srv
    finally:
        srv.stop()


def test_start_up_says_where_its_data_is(server: LiveServer) -> None:
    err = server.stderr()
    assert f"iasmon: database sqlite:///{server.data_dir / 'iasmon.db'}" in err
    assert f"iasmon: trace store {server.data_dir / 'traces'}" in err
    assert (server.data_dir / "iasmon.db").is_file()
    for sensor in reference.REFERENCE_SENSORS:  # the service's own log reaches stderr
        assert "installed the shipped reference baseline" in err and f"beta14-tmc40p/{sensor}" in err


def test_reference_baselines_active_at_once(server: LiveServer) -> None:
    h = {"X-API-Key": server.admin_key}
    asset = httpx.get(f"{server.url}/api/v1/assets/beta14-tmc40p", headers=h, timeout=10).json()
    for sensor in asset["sensors"]:
        bid = sensor["active_baseline_id"]
        assert bid is not None, sensor
        bl = httpx.get(f"{server.url}/api/v1/baselines/{bid}", headers=h, timeout=10).json()
        text = reference.shipped_file_text(sensor["name"])
        assert text is not None
        assert bl["provenance"]["sha256"] == hashlib.sha256(text.encode()).hexdigest()
        assert bl["provenance"]["shipped"].endswith(f"reference-baselines/{sensor['name']}.json")
        assert bl["source"] == "simulation" and bl["job_id"] is None
    jobs = httpx.get(f"{server.url}/api/v1/jobs", headers=h, timeout=10).json()
    assert [j for j in jobs["data"] if j["kind"] == "baseline-simulate"] == []  # nothing to build


def test_first_upload_diagnosed_against_the_reference_baseline(server: LiveServer, misfire_wav: Path) -> None:
    """The README's upload right after start: a misfire verdict, with units (speed: benchmarks/)."""
    h = {"X-API-Key": server.admin_key}
    with misfire_wav.open("rb") as f:
        r = httpx.post(f"{server.url}/api/v1/recordings", headers=h, timeout=120,
                       data={"asset": "beta14-tmc40p", "sensor": "driven-encoder",
                             "recorded_at": "2026-12-12T09:30:00+01:00"},
                       files={"file": ("run-0412.wav", f, "audio/wav")})
    elapsed = time.monotonic() - server.health_at
    assert r.status_code == 201, r.text
    body = r.json()
    diag = body["diagnosis"]
    asset = httpx.get(f"{server.url}/api/v1/assets/beta14-tmc40p", headers=h, timeout=10).json()
    active = {s["name"]: s["active_baseline_id"] for s in asset["sensors"]}
    assert diag["baseline_id"] == active["driven-encoder"]
    assert diag["verdict"] == "misfire", diag["findings"]
    assert abs(diag["crank_hz"] - 20.0) < 0.2
    assert body["extraction"]["components_unit"] == "deg/s"
    units = {f["feature"]: f["unit"] for f in diag["findings"]}
    assert units["0.5x"] == "deg/s" and units["sideband_index"] == "1"
    print(f"first upload diagnosed {elapsed:.1f} s after /health answered")


def test_recordings_listed_with_total(server: LiveServer, misfire_wav: Path) -> None:
    """The listing's ``count`` is the total: the one stored trace, whichever test stored it first."""
    h = {"X-API-Key": server.admin_key}
    with misfire_wav.open("rb") as f:  # 201 if this worker's server has not seen it, 200 (dedup) if it has
        up = httpx.post(f"{server.url}/api/v1/recordings", headers=h, timeout=120,
                        data={"asset": "beta14-tmc40p", "sensor": "driven-encoder",
                              "recorded_at": "2026-12-12T09:30:00+01:00"},
                        files={"file": ("run-0412.wav", f, "audio/wav")})
    assert up.status_code in (200, 201), up.text
    r = httpx.get(f"{server.url}/api/v1/recordings", headers=h, params={"asset": "beta14-tmc40p"}, timeout=10)
    assert r.status_code == 200
    body = r.json()
    assert body["count"] == 1
    assert [rec["id"] for rec in body["data"]] == [up.json()["id"]]


def test_docs_html_names_no_other_host(server: LiveServer) -> None:
    for page in ("/docs", "/redoc"):
        html = httpx.get(f"{server.url}{page}", timeout=10).text
        assert "cdn.jsdelivr" not in html and "fonts.googleapis" not in html and "tiangolo" not in html
        assert "/docs-assets/" in html


class TestDocsOffline:
    """/docs and /redoc in headless Chromium that may reach 127.0.0.1 only."""

    def test_swagger_ui_renders(self, server: LiveServer, offline_page: OfflinePage) -> None:
        page = offline_page.page
        page.goto(f"{server.url}/docs", wait_until="load")
        page.wait_for_selector(".swagger-ui .information-container .title", timeout=30_000)
        assert "iasmon" in page.inner_text(".swagger-ui .information-container .title")
        page.wait_for_selector(".opblock", timeout=30_000)
        assert page.locator(".opblock").count() >= 20
        assert "Upload a trace and diagnose it" in page.inner_text(".swagger-ui")
        assert offline_page.blocked == []
        assert any(u.endswith("/docs-assets/swagger-ui-bundle.js") for u in offline_page.requested)

    def test_redoc_renders(self, server: LiveServer, offline_page: OfflinePage) -> None:
        page = offline_page.page
        page.goto(f"{server.url}/redoc", wait_until="load")
        page.wait_for_function(
            "() => { const r = document.querySelector('redoc');"
            " return r && r.innerText.includes('Upload a trace and diagnose it'); }",
            timeout=60_000,
        )
        assert "iasmon" in page.inner_text("redoc h1")
        assert offline_page.blocked == []
        assert any(u.endswith("/docs-assets/redoc.standalone.js") for u in offline_page.requested)


def test_upload_with_cycle_reference_names_the_misfiring_cylinder(server: LiveServer,
                                                                   tmp_path: Path) -> None:
    """A half misfire of cylinder 2 at 20 Hz: named with the form's cylinder-1 TDC, and without it
    from the 0.5x phase against 1.5x."""
    trace = tmp_path / "cyl2.wav"
    res = CliRunner().invoke(app, ["simulate", "--speed-hz", "20", "--condition", "misfire", "--duration-s", "8",
                                   "--misfire-cylinder", "2", "--misfire-fraction", "0.5", "--seed", "5",
                                   "--trace-out", str(trace), "--sensor", "driven-encoder", "--quiet"])
    assert res.exit_code == 0, res.output
    # Truth: cylinder 1's firing TDC read off the same run's crank angle (same parameters,
    # duration and warm-up as the CLI's; the seed only draws the sensor noise).
    run = simulate(load_parameter_set(None), Condition(20.0, misfire_cylinder=2, misfire_fraction=0.5),
                   duration_s=8.0)
    tdc, _ = cylinder1_tdcs(run)
    h = {"X-API-Key": server.admin_key}
    url = f"{server.url}/api/v1/recordings"
    form = {"asset": "beta14-tmc40p", "sensor": "driven-encoder"}

    def upload(**extra: str) -> httpx.Response:
        with trace.open("rb") as f:
            return httpx.post(url, headers=h, timeout=120, data={**form, **extra},
                              files={"file": ("cyl2.wav", f, "audio/wav")})

    before = httpx.get(url, headers=h, params={"asset": "beta14-tmc40p"}, timeout=10).json()["count"]
    bad = upload(cycle_reference_s="500")  # outside the 8 s record: refused, nothing stored
    assert bad.status_code == 422, bad.text
    assert bad.json()["code"] == "cycle-reference-outside-record" and bad.json()["field"] == "cycle_reference_s"
    assert httpx.get(url, headers=h, params={"asset": "beta14-tmc40p"}, timeout=10).json()["count"] == before

    named = upload(cycle_reference_s=repr(tdc))
    assert named.status_code == 201, named.text
    diag = named.json()["diagnosis"]
    assert diag["verdict"] == "misfire", diag["findings"]
    assert diag["detail"]["cylinder"] == 2, diag["detail"]
    again = upload()  # the same bytes without the reference: the stored recording and its judgement
    assert again.status_code == 200 and again.json()["diagnosis"]["detail"]["cylinder"] == 2

    other = tmp_path / "cyl2-seed6.wav"  # the same run, other sensor noise: other bytes
    res = CliRunner().invoke(app, ["simulate", "--speed-hz", "20", "--condition", "misfire", "--duration-s", "8",
                                   "--misfire-cylinder", "2", "--misfire-fraction", "0.5", "--seed", "6",
                                   "--noise-v", "0.02", "--trace-out", str(other), "--sensor", "driven-encoder",
                                   "--quiet"])
    assert res.exit_code == 0, res.output
    with other.open("rb") as f:
        unreferenced = httpx.post(url, headers=h, timeout=120, data=form,
                                  files={"file": ("cyl2-seed6.wav", f, "audio/wav")})
    # without a reference the shipped baseline's 0.5x phasor against 1.5x names it too
    assert unreferenced.status_code == 201, unreferenced.text
    diag = unreferenced.json()["diagnosis"]
    assert diag["verdict"] == "misfire" and diag["detail"]["cylinder"] == 2, diag["detail"]
    change = next(f for f in diag["findings"] if f["feature"] == "0.5x_1.5x_change")
    assert change["exceeded"] and change["value"] > change["threshold"]
