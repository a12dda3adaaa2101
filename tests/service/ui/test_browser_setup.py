"""Setup and reading in real headless Chromium, on SQLite and PostgreSQL: create and edit an asset from a
page, list, build and activate baselines (the coverage refusal shown as a sentence), the alarm history with
a cleared alarm and who acknowledged it, the spectrum's labels and floor, the margin and speed trends, and
every page at 800 px.

The service is the one of tests/service/ui/test_browser.py (the same seed: an asset whose baseline was
built from four normal recordings of the independent generator tests/service/ui/_traces.py, then a normal
and a misfire recording), with a writer key named ``alice``. Truth: the sensor presets' published facts
(DESIGN.md: a 60-hole driven-shaft encoder, an 86-tooth flywheel pickup), the recorded times the test
gives, the values and thresholds the API answers for the same recordings, and geometry measured in the
browser (label boxes, page and table widths). Screenshots go where test_browser.py puts its own.
"""

from __future__ import annotations

import datetime as dt
import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.store.baselines import store_baseline
from service.store.models import Sensor
from tests.service.ui._traces import FS, npy, tone_pulses
from tests.service.ui.test_browser import ASSET, T0, Live, _page, _plots, _sign_in, seeded

REFERENCE = Path(__file__).resolve().parents[3] / "service" / "data" / "reference-baselines" / "driven-encoder.json"


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def live(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    backend = str(request.param)
    with seeded(backend, tmp_path_factory.mktemp(f"setup-{backend}"), {"reader": "rita", "writer": "alice"}) as (
            out, served):
        # a candidate covering 20-40 Hz (the shipped reference bands) beside the seeded one (about 20.3 Hz)
        with served.app.state.sessions.begin() as s:
            sensor = s.query(Sensor).filter_by(name="enc").one()
            wide = json.loads(REFERENCE.read_text(encoding="utf-8"))["baseline"]
            wide_id = store_baseline(session=s, sensor=sensor, source="simulation", data=wide,
                                     provenance={"operating_point": {"mean_load": "none", "backlash_um": 0.0},
                                                 "asset_params": {"parameter_set": "paper"}, "variants": 20},
                                     activate=False).id
        out.recordings["wide_baseline"] = wide_id
        yield out


def api(live: Live, method: str, path: str, **kw: Any) -> Any:
    r = httpx.request(method, f"{live.url}{path}", headers={"X-API-Key": live.keys["writer"]}, timeout=60, **kw)
    assert r.status_code < 300, r.text
    return r.json()


def upload(live: Live, crank_hz: float, half: float, when: dt.datetime, seed: int) -> dict[str, Any]:
    return dict(api(live, "POST", "/api/v1/recordings", files={"file": ("x.npy", npy(tone_pulses(crank_hz, half, 4.0,
                                                                                                 seed)))},
                    data={"asset": ASSET, "sensor": "enc", "sample_rate_hz": str(FS), "recorded_at": when.isoformat()}))


class TestAssetSetup:
    def test_create_from_a_preset_and_edit(self, browser: Any, live: Live) -> None:
        name = f"rig-9-{live.backend}"
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "writer")
            page.click("a#new-asset")
            page.wait_for_url(f"{live.url}/ui/new-asset")
            # the first sensor's preset fills 60 holes on the driven shaft; the flywheel pickup 86 teeth on the crank
            assert page.input_value("input[name='sensors.0.pulses_per_rev']") == "60"
            assert page.input_value("select[name='sensors.0.location']") == "driven-shaft"
            page.fill("input[name=name]", name)
            page.fill("input[name=description]", "second bench")
            page.fill("input[name='sensors.1.name']", "fly")
            page.select_option("select[name='sensors.1.preset']", "flywheel-pickup")
            assert page.input_value("input[name='sensors.1.pulses_per_rev']") == "86"
            assert page.input_value("select[name='sensors.1.location']") == "crankshaft"
            page.screenshot(path=str(live.shots / "asset-new.png"), full_page=True)
            page.click("#asset-form button[type=submit]")
            page.wait_for_url(f"{live.url}/ui/assets/{name}")
            a = api(live, "GET", f"/api/v1/assets/{name}")
            s = {x["name"]: x for x in a["sensors"]}
            assert (s["driven-encoder"]["pulses_per_rev"], s["fly"]["pulses_per_rev"]) == (60, 86)
            assert (s["driven-encoder"]["crank_ratio"], s["fly"]["crank_ratio"]) == (pytest.approx(47 / 22), 1.0)
            assert "No data yet" in page.locator("#plot-timeline").inner_text()  # an asset without recordings

            # the same name again: refused, the problem's sentence beside the form, nothing stored
            page.goto(f"{live.url}/ui/new-asset")
            page.fill("input[name=name]", name)
            page.click("#asset-form button[type=submit]")
            status = page.locator("#asset-form .status")
            status.filter(has_text="Refused").wait_for()
            assert "409" in status.inner_text() and "exists already" in status.inner_text()
            watch.errors = [e for e in watch.errors if "status of 409" not in e]  # the refusal's own answer

            # edit: description and a fixed threshold
            page.goto(f"{live.url}/ui/assets/{name}")
            page.click("a#edit-asset")
            page.wait_for_url(f"{live.url}/ui/assets/{name}/edit")
            page.fill("input[name=description]", "second bench, new encoder")
            page.fill("input[name='sensors.0.threshold_v']", "2.5")
            page.click("#asset-form button[type=submit]")
            page.wait_for_url(f"{live.url}/ui/assets/{name}")
            a = api(live, "GET", f"/api/v1/assets/{name}")
            assert a["description"] == "second bench, new encoder"
            assert {x["name"]: x["threshold_v"] for x in a["sensors"]} == {"driven-encoder": 2.5, "fly": None}
            watch.assert_clean()
        finally:
            ctx.close()

    def test_a_reader_gets_no_setup_forms(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "reader")
            assert page.locator("a[href='/ui/new-asset']").count() == 0
            page.goto(f"{live.url}/ui/new-asset")
            assert "writer role" in page.locator(".error").inner_text()
            page.goto(f"{live.url}/ui/baselines")
            assert page.locator("form.activate").count() == 0 and page.locator("#simulate-form").count() == 0
            csrf = page.locator("form.logout input[name=csrf_token]").get_attribute("value")
            r = ctx.request.post(f"{live.url}/ui/baselines/{live.baseline_id}/activate",
                                 headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"}, data="{}")
            assert r.status == 403 and r.headers["content-type"].startswith("application/problem+json")
            watch.errors = [e for e in watch.errors if "status of 403" not in e]  # the writer-only page's answer
            watch.assert_clean()
        finally:
            ctx.close()


class TestBaselines:
    def test_list_activate_with_the_coverage_check(self, browser: Any, live: Live) -> None:
        wide = live.recordings["wide_baseline"]
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "writer")
            page.goto(f"{live.url}/ui/baselines?asset={ASSET}")
            rows = page.locator("table#baselines tbody tr")
            assert rows.count() >= 2
            seeded = page.locator(f"tr[data-baseline='{live.baseline_id}']")
            cand = page.locator(f"tr[data-baseline='{wide}']")
            assert "active" in seeded.inner_text()
            assert "built from 4 of the machine's own recordings" in seeded.inner_text()
            assert "simulated, paper drivetrain; mean load none, backlash 0 µm" in cand.inner_text()
            grid = json.loads(REFERENCE.read_text(encoding="utf-8"))["baseline"]["grid"]  # the range its ends measured
            lo, hi = grid[0]["speed_range_hz"][0], grid[-1]["speed_range_hz"][1]
            assert f"{lo:.3g}–{hi:.3g} Hz crank, 6 grid speeds (20, 24, 28, 32, 36, 40 Hz)" in cand.inner_text()
            page.screenshot(path=str(live.shots / "baselines.png"), full_page=True)

            cand.locator("button").click()  # covers the active one's range: accepted
            page.wait_for_selector(f"tr[data-baseline='{wide}'].active")
            assert api(live, "GET", f"/api/v1/baselines/{wide}")["active"] is True
            # back to the narrow one: refused with the reason as a sentence, nothing changed
            seeded = page.locator(f"tr[data-baseline='{live.baseline_id}']")
            seeded.locator("button").click()
            status = seeded.locator(".status")
            status.filter(has_text="Refused").wait_for()
            text = status.inner_text()
            assert "409" in text and "covers crank speeds" in text and "would get no verdict" in text
            page.screenshot(path=str(live.shots / "baseline-refused.png"), full_page=True)
            assert api(live, "GET", f"/api/v1/baselines/{wide}")["active"] is True
            # forced: activated, and the list says so
            seeded.locator("input[name=force]").check()
            seeded.locator("button").click()
            page.wait_for_selector(f"tr[data-baseline='{live.baseline_id}'].active")
            assert api(live, "GET", f"/api/v1/baselines/{live.baseline_id}")["active"] is True
            watch.errors = [e for e in watch.errors if "status of 409" not in e]  # the refusal's own answer
            watch.assert_clean()
        finally:
            ctx.close()

    def test_build_from_simulation_with_progress(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "writer")
            page.goto(f"{live.url}/ui/baselines?asset={ASSET}")
            form = page.locator("#simulate-form")
            form.locator("input[name=speeds_hz]").fill("20")
            form.locator("input[name=variants]").fill("2")
            form.locator("button").click()
            status = form.locator(".status")
            status.filter(has_text=re.compile("Queued|Running|Done")).wait_for(timeout=30000)
            assert form.locator("progress.job-progress").is_visible()
            status.filter(has_text=re.compile("Done|Failed")).wait_for(timeout=240000)
            text = status.inner_text()
            assert text.startswith("Done: baseline #") and "stored as a candidate" in text, text
            assert page.evaluate("document.querySelector('#simulate-form progress').value") == 100
            bid = int(re.search(r"#(\d+)", text).group(1))
            b = api(live, "GET", f"/api/v1/baselines/{bid}")
            assert (b["source"], b["active"], b["provenance"]["variants"]) == ("simulation", False, 2)
            page.screenshot(path=str(live.shots / "baseline-simulated.png"), full_page=True)
            form.locator("a.job-result").click()
            page.wait_for_url(f"{live.url}/ui/baselines/{bid}")
            assert len(_plots(page)) == 3
            watch.assert_clean()
        finally:
            ctx.close()


    def test_commission_from_the_asset_page_with_progress(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "writer")
            page.goto(f"{live.url}/ui/assets/{ASSET}")
            form = page.locator("form.commission")
            form.locator("input[name=since]").fill("2026-11-02")  # the five normal recordings (20.0-20.6 Hz)
            form.locator("input[name=until]").fill("2026-11-07")
            form.locator("button").click()
            page.wait_for_url(re.compile(r".*[?&]job=\d+"))
            status = page.locator("p.job")
            status.filter(has_text=re.compile("Done|Failed")).wait_for(timeout=240000)
            text = status.inner_text()
            assert "Done: baseline #" in text and "candidate" in text, text
            assert page.evaluate("document.querySelector('progress.job-progress').value") == 100
            bid = int(re.search(r"baseline #(\d+)", text).group(1))
            b = api(live, "GET", f"/api/v1/baselines/{bid}")
            assert (b["source"], b["active"], sorted(b["provenance"]["recording_ids"])) == (
                "recordings", False, sorted(live.recordings[k] for k in ("n0", "n1", "n2", "n3", "normal")))
            watch.assert_clean()
        finally:
            ctx.close()


class TestAlarmHistory:
    def test_cleared_alarm_with_who_acknowledged(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "writer")
            form = page.locator(f"form[action='/ui/alarms/{live.alarm_id}/acknowledge']")
            form.locator("input[name=note]").fill("injector swapped")
            form.locator("button").click()
            page.wait_for_url(f"{live.url}/ui/")
            for k in range(3):  # normal verdicts until the alarm clears (IASMON_ALARM_CLEAR_AFTER = 3)
                if api(live, "GET", "/api/v1/alarms", params={"state": "cleared"})["data"]:
                    break
                d = upload(live, 20.3, 100.0 + k, T0 + dt.timedelta(days=7 + k), seed=40 + k)
                assert d["diagnosis"]["verdict"] == "normal"
            (cleared,) = api(live, "GET", "/api/v1/alarms", params={"state": "cleared"})["data"]
            assert cleared["id"] == live.alarm_id
            page.click("header nav a[href='/ui/alarms']")
            page.wait_for_url(f"{live.url}/ui/alarms")
            row = page.locator(f"table.alarms tr.alarm-cleared:has-text('#{live.alarm_id}')")
            assert row.count() == 1
            # opened by the misfire recorded 2026-11-08 09:00 (T0 + 6 d), not its upload time
            assert row.locator("td.opened a").inner_text() == "2026-11-08 09:00 UTC"
            assert "uploaded " in row.locator("td.opened").inner_text()
            acked = row.locator("td.acked").inner_text()
            assert acked.startswith("by alice, ") and acked.endswith(": injector swapped")
            recorded = dt.datetime.fromisoformat(cleared["cleared_recorded_at"]).strftime("%Y-%m-%d %H:%M")
            assert row.locator("td.cleared a").inner_text() == f"{recorded} UTC"
            page.screenshot(path=str(live.shots / "alarms.png"), full_page=True)
            # filters: state, asset, fault
            page.select_option("#alarm-filters select[name=state]", "cleared")
            page.select_option("#alarm-filters select[name=asset]", ASSET)
            page.click("#alarm-filters button")
            page.wait_for_url(re.compile(r".*state=cleared.*"))
            assert page.locator("table.alarms tbody tr").count() == 1
            page.goto(f"{live.url}/ui/alarms?fault=crack")
            assert page.locator("table.alarms").count() == 0 and "No alarms match" in page.inner_text("main")
            page.goto(f"{live.url}/ui/alarms?state=active")
            assert page.locator(f"tr:has-text('#{live.alarm_id}')").count() == 0
            watch.assert_clean()
        finally:
            ctx.close()


class TestPlots:
    def test_spectrum_labels_never_overlap_and_the_floor(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "reader")
            page.goto(f"{live.url}/ui/recordings/{live.recordings['misfire']}")
            _plots(page)
            boxes = json.loads(page.get_attribute("#plot-spectrum", "data-label-boxes"))
            figures = json.loads(page.locator("#report-data").text_content())
            assert len(boxes) == len(figures["components"])  # every component labelled
            for i, a in enumerate(boxes):
                for b in boxes[i + 1:]:
                    if a["row"] == b["row"]:
                        assert a["x1"] < b["x0"] or b["x1"] < a["x0"], (a, b)
            assert len({b["row"] for b in boxes}) >= 2  # 0.5x and 1fd (order 0.468) cannot share a row
            y_min = page.evaluate("window.iasmonPlots.find(p => p.kind === 'spectrum').plot.scales.y.min")
            shown = [v for c in figures["components"]
                     for v in (c["value_deg_s"], (c["band"] or {}).get("min"), c["threshold"]) if v and v > 0]
            assert y_min < min(shown) and y_min >= min(shown) / 100  # a decade or two below, never 1e-6
            watch.assert_clean()
        finally:
            ctx.close()

    def test_margin_and_speed_trends_with_gaps(self, browser: Any, live: Live) -> None:
        late = T0 + dt.timedelta(days=40)  # a long pause after the daily recordings
        upload(live, 20.3, 99.0, late, seed=60)
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "reader")
            page.goto(f"{live.url}/ui/assets/{ASSET}?sensor=enc")
            stats = {s["id"]: s for s in _plots(page)}
            assert stats["plot-speed"]["series"] == 1 and stats["plot-margin"]["series"] >= 2
            pts = api(live, "GET", f"/api/v1/assets/{ASSET}/trends", params={"sensor": "enc", "feature": "0.5x"})
            judged = {dt.datetime.fromisoformat(p["recorded_at"]).timestamp(): p["value"] / p["threshold"]
                      for p in pts["points"] if p["threshold"]}
            speed = {dt.datetime.fromisoformat(p["recorded_at"]).timestamp(): p["crank_hz"] for p in pts["points"]}
            plot = page.evaluate("""() => { const m = window.iasmonPlots.find(p => p.id === 'plot-margin').plot;
                const s = window.iasmonPlots.find(p => p.id === 'plot-speed').plot;
                const i = m.series.findIndex(x => x.label === '0.5x ÷ threshold');
                return {t: m.data[0], m: m.data[i], st: s.data[0], s: s.data[1]}; }""")
            got = {t: v for t, v in zip(plot["t"], plot["m"], strict=True) if v is not None}
            assert set(got) == set(judged)
            for t, v in judged.items():
                assert got[t] == pytest.approx(v, rel=1e-12)
            assert max(judged.values()) > 1 > min(judged.values())  # normal above 1, the misfire below
            # the speed trend: every recording's crank speed, and a break (null) in the long pause only
            nulls = [t for t, v in zip(plot["st"], plot["s"], strict=True) if v is None]
            assert len(nulls) == 1 and max(t for t in speed if t < late.timestamp()) < nulls[0] < late.timestamp()
            assert {t: v for t, v in zip(plot["st"], plot["s"], strict=True) if v is not None} == speed
            page.screenshot(path=str(live.shots / "asset-trends.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()


class TestNarrow:
    def test_every_page_fits_800_px(self, browser: Any, live: Live) -> None:
        ctx = browser.new_context(viewport={"width": 800, "height": 900})
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        try:
            _sign_in(page, live, "writer")
            for path, shot in [("/ui/", "narrow-fleet.png"),
                               (f"/ui/recordings/{live.recordings['misfire']}", "narrow-report.png"),
                               (f"/ui/assets/{ASSET}", "narrow-asset.png"),
                               (f"/ui/baselines?asset={ASSET}", "narrow-baselines.png"),
                               ("/ui/alarms", "narrow-alarms.png"),
                               (f"/ui/baselines/{live.baseline_id}", None), ("/ui/new-asset", None)]:
                page.goto(live.url + path)
                page.wait_for_selector("body[data-plots-ready='1']")
                width = page.evaluate("document.documentElement.scrollWidth")
                assert width <= 800, (path, width)  # nothing pushes the page sideways
                # every table's box (itself, or the scrolling box around it) inside the page; wider content
                # scrolls inside that box
                tables = page.evaluate("""() => Array.from(document.querySelectorAll('table')).map(t => {
                    const box = t.closest('.table-wrap') || t, r = box.getBoundingClientRect();
                    return {right: r.right, scroll: box.scrollWidth, client: box.clientWidth,
                            overflow: getComputedStyle(box).overflowX}; })""")
                for t in tables:
                    assert t["right"] <= 800, (path, t)
                    if t["scroll"] > t["client"]:
                        assert t["overflow"] == "auto", (path, t)
                if shot:
                    page.screenshot(path=str(live.shots / shot), full_page=True)
            assert errors == []
        finally:
            ctx.close()
