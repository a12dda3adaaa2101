"""The web pages in real headless Chromium (Debian's, via Playwright), on SQLite and PostgreSQL data.

A live service on 127.0.0.1 holds an asset whose baseline was built from four normal recordings
(independent generator: tests/service/ui/_traces.py) and then a normal and a misfire recording. The
browser signs in, opens every page, checks that each plot is drawn (a canvas with the series colour,
the expected number of series) and what it shows against the generator's truth (the spectrum peaks at
order 0.5, four engine cycles show four peaks and four troughs), uploads a recording with the form,
and signs out; every request must stay on 127.0.0.1 and no console error may appear. The CSRF and role
refusals are exercised from the page's own cookies. Screenshots go to build/screenshots/ (SQLite
run; ``make screenshots`` writes docs/screenshots/) and to the test's temporary directory
(PostgreSQL run). ``iasmon report`` output is checked for
external references and rendered from disk in the same browser.
"""

from __future__ import annotations

import datetime as dt
import os
import re
import socket
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import httpx
import numpy as np
import pytest
import uvicorn

from diagnostics import VERDICTS, Baseline
from service.app import create_app
from service.pipeline import analysis
from service.pipeline.commissioning import commission_from_recordings
from service.store.baselines import store_baseline
from service.store.keys import create_key
from service.store.models import Sensor
from tests.service.conftest import DRIVEN_ENCODER, fresh_database, make_settings
from tests.service.ui._traces import FS, npy, tone_pulses

REPO = Path(__file__).resolve().parents[3]
#: Where the SQLite run's screenshots go: build/screenshots/, so a test run leaves the tracked
#: docs/screenshots/ as it was; ``make screenshots`` points IASMON_SCREENSHOTS_DIR there to refresh them.
SHOTS = Path(os.environ.get("IASMON_SCREENSHOTS_DIR") or REPO / "build" / "screenshots")
ASSET = "rig-7"
T0 = dt.datetime(2026, 11, 2, 9, 0, tzinfo=dt.UTC)


@dataclass
class Live:
    """A running service on 127.0.0.1 with data, its keys and what was stored."""

    url: str
    backend: str
    keys: dict[str, str]
    shots: Path
    recordings: dict[str, int] = field(default_factory=dict)
    baseline_id: int = 0
    alarm_id: int = 0
    trace_dir: Path = Path()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve_in_thread(app: Any) -> tuple[str, Callable[[], None]]:
    """Serve ``app`` with uvicorn on a free local port in a daemon thread: its base URL, and the stop."""
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=_free_port(), log_level="warning",
                                           lifespan="on"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()

    def stop() -> None:
        server.should_exit = True
        thread.join(30)

    deadline = time.monotonic() + 30
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            stop()
            raise AssertionError("the service did not start")
        time.sleep(0.05)
    return f"http://127.0.0.1:{server.config.port}", stop


@dataclass
class Served:
    """A service on 127.0.0.1 over a fresh database: the app, its URL, an API key per role, a scratch folder."""

    app: Any
    url: str
    keys: dict[str, str]
    tmp: Path


class _SignsIn(Protocol):
    """What signing in needs: the service's URL and a key per role."""

    url: str
    keys: dict[str, str]


@contextmanager
def serving(backend: str, tmp: Path, roles: Mapping[str, str], **settings: object) -> Iterator[Served]:
    """The browser tests' one set-up: a fresh database on ``backend``, the app with the test settings (one
    worker; ``settings`` on top) served on 127.0.0.1, and a key per role of ``roles`` (role -> key name);
    everything stopped and dropped after."""
    db = fresh_database(backend, tmp)
    app = create_app(make_settings(db.url, tmp / "traces", **{"workers": 1, **settings}))
    url, stop = serve_in_thread(app)
    try:
        with app.state.sessions.begin() as s:
            keys = {role: create_key(session=s, role=role, name=name).secret  # type: ignore[arg-type]
                    for role, name in roles.items()}
        yield Served(app, url, keys, tmp)
    finally:
        stop()
        db.drop()


@contextmanager
def seeded(backend: str, tmp: Path, roles: Mapping[str, str]) -> Iterator[tuple[Live, Served]]:
    """:func:`serving` with the seeded asset (:func:`_seed`): the :class:`Live` view and the service."""
    with serving(backend, tmp, roles) as served, httpx.Client(base_url=served.url, timeout=60) as http:
        recs, baseline_id, alarm_id = _seed(http, served.keys, served.app, tmp)
        shots = SHOTS if backend == "sqlite" else tmp / "screenshots"
        shots.mkdir(parents=True, exist_ok=True)
        yield Live(served.url, backend, served.keys, shots, recs, baseline_id, alarm_id, tmp / "traces"), served


def _seed(client: httpx.Client, keys: dict[str, str], app: Any, tmp: Path) -> tuple[dict[str, int], int, int]:
    w = {"X-API-Key": keys["writer"]}
    r = client.post("/api/v1/assets", json={"name": ASSET, "description": "Beta 14 + TMC40P, test bench",
                                            "pinion_teeth": 22, "gear_teeth": 47,
                                            "sensors": [{**DRIVEN_ENCODER, "threshold_v": 2.5}]}, headers=w)
    assert r.status_code == 201, r.text
    recs: dict[str, int] = {}
    paths = []
    for i, (f, a) in enumerate([(20.0, 100.0), (20.2, 104.0), (20.4, 98.0), (20.6, 102.0)]):
        data = npy(tone_pulses(f, a, 4.0, seed=i))
        r = client.post("/api/v1/recordings", headers=w, files={"file": (f"normal{i}.npy", data)},
                        data={"asset": ASSET, "sensor": "enc", "sample_rate_hz": str(FS),
                              "recorded_at": (T0 + dt.timedelta(days=i)).isoformat()})
        assert r.status_code == 201, r.text
        recs[f"n{i}"] = r.json()["id"]
        p = tmp / f"n{i}.npy"
        p.write_bytes(data)
        paths.append({"path": str(p), "sample_rate_hz": FS, "filename": p.name})
    sessions = app.state.sessions
    with sessions() as s:
        sensor = s.query(Sensor).filter_by(name="enc").one()
        from service.store.models import Asset

        spec = analysis.sensor_spec(sensor, s.get(Asset, sensor.asset_id))
    # one grid speed among the records (20.0-20.6 Hz), judged within 0.35 Hz of it: the covered range
    # 19.95-20.65 Hz lies inside the shipped reference baseline's, whose activation the pages test
    bl = commission_from_recordings(paths, spec=spec, asset=ASSET, sensor="enc", progress=lambda f: None,
                                    grid_hz=[20.3], tolerance_hz=0.35)
    with sessions.begin() as s:
        sensor = s.query(Sensor).filter_by(name="enc").one()
        baseline_id = store_baseline(session=s, sensor=sensor, source="recordings", data=bl,
                                     provenance={"recording_ids": list(recs.values())}).id
    for name, (f, a, seed, days) in {"normal": (20.3, 101.0, 9, 5), "misfire": (20.3, 50.0, 10, 6)}.items():
        r = client.post("/api/v1/recordings", headers=w,
                        files={"file": (f"{name}.npy", npy(tone_pulses(f, a, 4.0, seed)))},
                        data={"asset": ASSET, "sensor": "enc", "sample_rate_hz": str(FS),
                              "recorded_at": (T0 + dt.timedelta(days=days)).isoformat()})
        assert r.status_code == 201, r.text
        assert r.json()["diagnosis"]["verdict"] == name, r.json()["diagnosis"]
        recs[name] = r.json()["id"]
    alarms = client.get("/api/v1/alarms", params={"state": "active"}, headers=w).json()["data"]
    assert [a["fault"] for a in alarms] == ["misfire"]
    return recs, baseline_id, alarms[0]["id"]


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def live(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    backend = str(request.param)
    with seeded(backend, tmp_path_factory.mktemp(f"ui-{backend}"), {"reader": "", "writer": ""}) as (live, _):
        yield live


@dataclass
class Watch:
    """What a page did: requests outside 127.0.0.1 (blocked) and console errors."""

    outside: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def assert_clean(self) -> None:
        assert self.outside == [], self.outside
        assert self.errors == [], self.errors


def _page(chromium: Any, allowed_prefix: str) -> tuple[Any, Any, Watch]:
    ctx = chromium.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    watch = Watch()

    def route(r: Any) -> None:
        if r.request.url.startswith(allowed_prefix):
            r.continue_()
        else:
            watch.outside.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.on("console", lambda m: watch.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: watch.errors.append(str(e)))
    return ctx, page, watch


def _sign_in(page: Any, live: _SignsIn, role: str) -> None:
    page.goto(f"{live.url}/ui/")
    assert page.url.endswith("/ui/login")
    page.fill("input[name=api_key]", live.keys[role])
    page.click("button[type=submit]")
    page.wait_for_url(f"{live.url}/ui/")


PLOT_STATS = """() => window.iasmonPlots.map(p => {
  const c = p.plot.ctx.canvas;
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  const near = (i, r, g, b) => Math.abs(d[i] - r) < 40 && Math.abs(d[i + 1] - g) < 40 && Math.abs(d[i + 2] - b) < 40
                               && d[i + 3] > 100;
  let inked = 0, blue = 0, green = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i + 3] > 0) inked++;
    if (near(i, 21, 101, 192)) blue++;
    if (near(i, 46, 125, 50)) green++;
  }
  return {id: p.id, kind: p.kind, series: p.series, inked: inked, blue: blue, green: green,
          points: p.plot.data[0].length};
})"""


def _plots(page: Any) -> list[dict[str, Any]]:
    page.wait_for_selector("body[data-plots-ready='1']", timeout=20000)
    stats: list[dict[str, Any]] = page.evaluate(PLOT_STATS)
    for s in stats:  # drawn, and the main series on the canvas: blue (normal verdicts green; band markers either)
        ink = {"timeline": s["green"], "baseline": s["green"] + s["blue"]}.get(s["kind"], s["blue"])
        assert s["inked"] > 1000 and ink > 20, s
    return stats


class TestPages:
    def test_every_page(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "writer")
            # fleet: the asset, its sensor, active baseline, latest verdict with time, the open alarm
            row = page.locator(f"table.fleet tbody tr:has-text('{ASSET}')")
            assert ASSET in row.inner_text() and "enc" in row.inner_text()
            assert "misfire" in row.inner_text() and "2026-11-08 09:00 UTC" in row.inner_text()
            assert row.locator(f"a[href='/ui/baselines/{live.baseline_id}']").count() == 1
            assert page.locator(f"table.alarms tr.alarm-active:has-text('#{live.alarm_id}')").count() == 1
            page.screenshot(path=str(live.shots / "fleet.png"), full_page=True)

            # report of the misfire recording
            page.goto(f"{live.url}/ui/recordings/{live.recordings['misfire']}")
            stats = {s["kind"]: s for s in _plots(page)}
            assert (stats["spectrum"]["series"], stats["waveform"]["series"]) == (5, 4)
            assert page.inner_text("#verdict") == "misfire"
            cells = page.locator("#findings tbody tr:has-text('0.5x') td").all_inner_texts()
            assert cells[0] == "misfire" and cells[8] == "yes" and cells[10] == "deg/s"
            peak_order = page.evaluate("""() => { const u = window.iasmonPlots[0].plot; let k = 0;
                for (let i = 0; i < u.data[0].length; i++) if ((u.data[1][i] || 0) > (u.data[1][k] || 0)) k = i;
                return u.data[0][k]; }""")
            assert abs(peak_order - 0.5) < 0.02  # the generator's only component
            extrema = page.evaluate("() => { const w = JSON.parse(document.getElementById('report-data').textContent)"
                                    ".waveform; return [w.peaks.length, w.troughs.length, w.cycles]; }")
            assert extrema == [4, 4, 4]  # one peak and one trough per engine cycle
            assert page.locator(f"a[href='/ui/baselines/{live.baseline_id}']").count() == 1
            with page.expect_download() as dl:
                page.click("a[download]")
            saved = live.trace_dir.parent / "downloaded.npy"
            dl.value.save_as(saved)
            assert np.load(saved).shape == (int(FS * 4.0),)
            page.screenshot(path=str(live.shots / "recording.png"), full_page=True)

            # asset history: timeline (one series per verdict), trends of 0.5x, 1x and the crack feature
            page.goto(f"{live.url}/ui/assets/{ASSET}")
            stats_list = _plots(page)
            kinds = [s["kind"] for s in stats_list]
            assert kinds[0] == "timeline" and stats_list[0]["series"] == len(VERDICTS) and stats_list[0]["points"] == 6
            trends = [s for s in stats_list if s["kind"] == "trend"]
            titles = page.locator("section h3").all_inner_texts()
            assert [t.split(" [")[0] for t in titles][:2] == ["0.5x", "1x"] and len(titles) >= 3
            assert len(trends) == len(titles) and all(t["series"] == 4 for t in trends)
            # amplitudes of all six recordings; the crack index exists only where a rule judged (the last two)
            assert [t["points"] for t in trends] == [6, 6] + [2] * (len(trends) - 2)
            page.screenshot(path=str(live.shots / "asset.png"), full_page=True)

            # filter by dates (whole days, the last one included): only the last two recordings remain
            page.fill("input[name=since]", "2026-11-07")
            page.fill("input[name=until]", "2026-11-08")
            page.click("#filters button")
            page.wait_for_url(re.compile(r".*since=2026-11-07.*"))
            assert [s["points"] for s in _plots(page)][:2] == [2, 2]
            page.goto(f"{live.url}/ui/assets/{ASSET}?since=2026-11-09")
            page.wait_for_selector("body[data-plots-ready='1']")
            # nothing in these dates: every plot says so instead of a bare frame
            assert page.evaluate("window.iasmonPlots.length") == 0
            empty = page.locator("div.plot").count()
            assert empty >= 5 and page.locator("div.plot.empty p.no-data").count() == empty
            assert "No data yet" in page.locator("#plot-timeline").inner_text()

            # baseline: three plots (the judged features first) of band min/mean/max and threshold against
            # speed, each with a selector of every feature
            page.goto(f"{live.url}/ui/baselines/{live.baseline_id}")
            page.wait_for_selector("body[data-plots-ready='1']", timeout=20000)
            bstats = _plots(page)
            assert len(bstats) == page.locator("figure").count() == 3
            assert all(s["series"] == 4 and s["points"] >= 1 for s in bstats)
            assert page.locator("select.band-feature").first.locator("option").count() >= 20
            page.screenshot(path=str(live.shots / "baseline.png"), full_page=True)

            # upload from the browser with progress, landing on the new report
            page.goto(f"{live.url}/ui/assets/{ASSET}")
            up = live.trace_dir.parent / "browser-upload.npy"
            up.write_bytes(npy(tone_pulses(20.3, 99.0, 4.0, seed=21)))
            page.set_input_files("#upload input[type=file]", str(up))
            page.fill("#upload input[name=recorded_at]", "2026-11-08T16:00")
            page.fill("#upload input[name=sample_rate_hz]", str(FS))
            page.click("#upload button[type=submit]")
            page.wait_for_url(re.compile(r".*/ui/recordings/\d+$"), timeout=60000)
            assert page.evaluate("document.getElementById('upload-progress')") is None
            _plots(page)
            assert page.inner_text("#verdict") == "normal"
            page.screenshot(path=str(live.shots / "upload-result.png"), full_page=True)

            # acknowledge from the fleet page
            page.goto(f"{live.url}/ui/")
            form = page.locator(f"form[action='/ui/alarms/{live.alarm_id}/acknowledge']")
            form.locator("input[name=note]").fill("injector checked")
            form.locator("button").click()
            page.wait_for_url(f"{live.url}/ui/")
            assert page.locator("tr.alarm-acknowledged:has-text('injector checked')").count() == 1

            # sign out: the session ends
            page.click("form.logout button")
            page.wait_for_url(f"{live.url}/ui/login")
            page.goto(f"{live.url}/ui/")
            assert page.url.endswith("/ui/login")
            page.screenshot(path=str(live.shots / "login.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()

    def test_csrf_and_role_refusals(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "reader")
            assert page.locator("form.ack").count() == 0
            page.goto(f"{live.url}/ui/assets/{ASSET}")
            assert page.locator("#upload").count() == 0  # no upload form for a reader
            csrf = page.locator("form.logout input[name=csrf_token]").get_attribute("value")
            api = ctx.request  # the page's cookies
            r = api.post(f"{live.url}/ui/alarms/{live.alarm_id}/acknowledge", form={"note": "x"})
            assert r.status == 403
            r = api.post(f"{live.url}/ui/alarms/{live.alarm_id}/acknowledge", form={"note": "x", "csrf_token": csrf})
            assert r.status == 403 and "writer" in r.text()
            r = api.post(f"{live.url}/ui/assets/{ASSET}/recordings", headers={"X-CSRF-Token": csrf},
                         multipart={"sensor": "enc", "file": {"name": "x.npy", "mimeType": "application/octet-stream",
                                                              "buffer": b"x"}})
            assert r.status == 403
            r = api.post(f"{live.url}/ui/logout", form={})
            assert r.status == 403
            watch.assert_clean()
        finally:
            ctx.close()


EXTERNAL = re.compile(r"""(?:src|href|action)\s*=\s*["']?\s*(?:https?:|//)|url\(\s*["']?\s*(?:https?:|//)|@import""",
                      re.IGNORECASE)


def four_normals_baseline(tmp_path: Path) -> Baseline:
    """A driven-encoder baseline from four healthy tone traces near 20 Hz (0.5x at 98–104 deg/s), for
    the report-file tests."""
    from diagnostics.baseline import baseline_from_features

    normals = [tmp_path / f"n{i}.npy" for i in range(4)]
    for i, (p, (f, a)) in enumerate(zip(normals, [(20.0, 100.0), (20.2, 104.0), (20.4, 98.0), (20.6, 102.0)],
                                        strict=True)):
        p.write_bytes(npy(tone_pulses(f, a, 4.0, seed=i)))
    spec = analysis.SensorSpec.of_preset("driven-encoder")
    feats = [analysis.trace_features(p, spec=spec, options={"sample_rate_hz": FS}) for p in normals]
    return baseline_from_features(feats, asset=ASSET, sensor="driven-encoder")


class TestReportFile:
    def test_self_contained_and_rendered(self, browser: Any, live: Live, tmp_path: Path) -> None:
        from service.cli.report import write_report

        if live.backend != "sqlite":
            pytest.skip("the report file does not depend on the database (run once)")
        bl_path = tmp_path / "bl.json"
        four_normals_baseline(tmp_path).save(bl_path)
        trace = tmp_path / "misfire.npy"
        trace.write_bytes(npy(tone_pulses(20.3, 50.0, 4.0, seed=10)))
        out = tmp_path / "report.html"
        summary = write_report(trace, bl_path, "driven-encoder", out, sample_rate_hz=FS)
        assert summary["verdict"] == "misfire"
        html = out.read_text(encoding="utf-8")
        assert EXTERNAL.search(html) is None
        assert "<script src" not in html and "<link rel=\"stylesheet\"" not in html
        ctx, page, watch = _page(browser, out.as_uri())
        try:
            page.goto(out.as_uri())
            stats = {s["kind"]: s for s in _plots(page)}
            assert (stats["spectrum"]["series"], stats["waveform"]["series"]) == (5, 4)
            assert page.inner_text("#verdict") == "misfire"
            page.screenshot(path=str(live.shots / "report-file.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()

    def test_run_up_report_shows_its_order_map(self, browser: Any, live: Live, tmp_path: Path) -> None:
        """A run-up (closed-form generator): the report's order map follows the true speed and amplitudes."""
        import json
        import math
        import re as re_

        from diagnostics.baseline import baseline_from_features
        from service.cli.report import write_report
        from tests.diagnostics.drift_signals import CRANK_RATIO, OrderTone, SpeedLaw, order_trace

        if live.backend != "sqlite":
            pytest.skip("the report file does not depend on the database (run once)")
        spec = analysis.SensorSpec.of_preset("driven-encoder")
        normals = [tmp_path / f"n{i}.npy" for i in range(3)]
        for i, p in enumerate(normals):
            p.write_bytes(npy(tone_pulses(20.0 + 0.2 * i, 100.0, 4.0, seed=i)))
        feats = [analysis.trace_features(p, spec=spec, options={"sample_rate_hz": FS}) for p in normals]
        bl_path = tmp_path / "bl.json"
        baseline_from_features(feats, asset=ASSET, sensor="driven-encoder").save(bl_path)
        cr = CRANK_RATIO["driven-encoder"]
        law = SpeedLaw("ramp", 2 * math.pi * 15.0 / cr, 12.0, w1=2 * math.pi * 30.0 / cr)
        tones = (OrderTone("0.5x", 110.0, 0.3), OrderTone("1x", 35.0, 1.1), OrderTone("2fd", 15.0, -0.7))
        trace = tmp_path / "run-up.npy"
        trace.write_bytes(npy(order_trace("driven-encoder", law, tones, sample_rate_hz=FS, noise_v=0.01, seed=3)))
        out = tmp_path / "run-up.html"
        write_report(trace, bl_path, "driven-encoder", out, sample_rate_hz=FS)
        html = out.read_text(encoding="utf-8")
        data = json.loads(re_.search(r'<script type="application/json" id="report-data">(.*?)</script>', html,
                                     re_.S).group(1))
        m = data["order_map"]
        assert data["speed_statistics"]["trend"] == "run-up"
        t = np.asarray(m["time_s"])
        np.testing.assert_allclose(m["crank_hz"], law.speed(t) * cr / (2 * math.pi), rtol=1e-3)
        for tone in tones:
            np.testing.assert_allclose(m["components"][tone.label], tone.amp_deg_s, rtol=0.03, err_msg=tone.label)
        ctx, page, watch = _page(browser, out.as_uri())
        try:
            page.goto(out.as_uri())
            stats = {s["kind"]: s for s in _plots(page)}
            assert stats["ordermap"]["series"] == 7 and stats["ordermap"]["points"] == len(m["crank_hz"])
            page.screenshot(path=str(live.shots / "report-run-up.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()
