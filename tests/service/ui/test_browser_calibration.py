"""The model calibrated to the machine on the asset's page and in the report file, in real headless Chromium.

The service is the one of tests/service/ui/test_browser.py (the same seed). The test then stores a
calibration summary it writes itself (the job's form: fitted values, one-sigma log uncertainties, what
set them, provenance, residuals at two speeds) and an active baseline whose metadata states minimum
detectable faults at two speeds. Truth: those hand-written numbers — the page must show each fitted
value and its sigma as ``exp(sigma) - 1`` in %, the residual RMS per speed computed here from the rows,
one figure point per amplitude residual, and each stated crack and misfire. The report file written by
``iasmon report --calibration`` must show the same.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.app import create_app
from service.cli.report import write_report
from service.store.assets import find_asset, store_asset_calibration
from service.store.baselines import get_baseline, store_baseline
from service.store.keys import create_key
from service.store.models import Sensor
from tests.service.conftest import fresh_database, make_settings
from tests.service.ui._traces import FS, npy, tone_pulses
from tests.service.ui.test_browser import (
    ASSET,
    SHOTS,
    Live,
    _page,
    _seed,
    _sign_in,
    four_normals_baseline,
    serve_in_thread,
)

VALUES = {"pressure.scale": 2.1, "damping.absorber_damping": 14.0, "gearbox.Ig": 0.012}
START = {"pressure.scale": 2.378543744231482, "damping.absorber_damping": 10.0, "gearbox.Ig": 0.0118}
SIGMA = {"pressure.scale": 0.012, "damping.absorber_damping": 0.2, "gearbox.Ig": 0.049}
BY = {"pressure.scale": "recordings", "damping.absorber_damping": "recordings", "gearbox.Ig": "prior"}
SOURCE = "fitted to recordings: 8 healthy recording(s) a.wav (sha256 0123abcd) ...; set digest sha256 fe01"
#: (speed, feature, measured, model) of the amplitude residuals, and one phase row that is not drawn.
AMPLITUDES = [(22.0, "0.5x", 40.0, 41.0), (22.0, "1.5x", 12.0, 11.7), (22.0, "2x", 3.0, 3.3),
              (34.0, "0.5x", 30.0, 29.4), (34.0, "1.5x", 9.0, 9.05)]
STATED = [{"crank_hz": 22.0, "misfire_fraction": 0.25, "misfire_note": "by the 0.5x drop",
           "crack_stiffness_ratio": 0.62, "crack_depth_mm": None, "crack_note": "sideband_index threshold 0.08"},
          {"crank_hz": 34.0, "misfire_fraction": 0.18, "misfire_note": "by the 1x rise",
           "crack_stiffness_ratio": None, "crack_depth_mm": None, "crack_note": "no simulated stiffness ratio"}]


def _summary() -> dict[str, Any]:
    residuals: list[dict[str, Any]] = [
        {"sensor": "driven-encoder", "crank_hz": hz, "records": 4, "feature": f, "unit": "deg/s", "measured": m,
         "model": mod, "relative_error": mod / m - 1.0, "weight_log": 0.03, "weighted_residual": 0.0}
        for hz, f, m, mod in AMPLITUDES]
    residuals.append({"sensor": "driven-encoder", "crank_hz": 22.0, "records": 4, "feature": "0.5x_vs_1.5x_phase",
                      "unit": "deg", "measured": 10.0, "model": 12.0, "error_deg": 2.0, "weight_deg": 3.0,
                      "weighted_residual": 0.67})
    return {"values": VALUES, "start": START, "sigma_log": SIGMA, "determined_by": BY,
            "provenance": dict.fromkeys(VALUES, SOURCE), "residuals": residuals, "rms_log_residual": 0.0412,
            "chi2_reduced": 1.7, "notes": ["gearbox.Ig is set by its prior"],
            "identifiability": {"load.rated_torque_nm": {"identifiable": False, "reason": "a Jacobian column of 0"}},
            "started_from": "paper", "recording_ids": [1, 2, 3, 4, 5, 6, 7, 8],
            "created_at": "2026-12-24T10:00:00+00:00"}


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def live(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    backend = str(request.param)
    tmp = tmp_path_factory.mktemp(f"calibration-{backend}")
    db = fresh_database(backend, tmp)
    settings = make_settings(db.url, tmp / "traces", workers=1)
    app = create_app(settings)
    url, stop = serve_in_thread(app)
    try:
        keys = {}
        with app.state.sessions.begin() as s:
            for role in ("reader", "writer"):
                keys[role] = create_key(session=s, role=role).secret
        with httpx.Client(base_url=url, timeout=60) as http:
            recs, baseline_id, alarm_id = _seed(http, keys, app, tmp)
        with app.state.sessions.begin() as s:
            data = dict(get_baseline(session=s, baseline_id=baseline_id).data)
            data["metadata"] = {**(data.get("metadata") or {}), "minimum_detectable": STATED}
            sensor = s.query(Sensor).filter_by(name="enc").one()
            stated_id = store_baseline(session=s, sensor=sensor, source="recordings", data=data,
                                       provenance={"recording_ids": [1, 2, 3, 4]}, activate=True).id
            asset = find_asset(session=s, name=ASSET)
            store_asset_calibration(session=s, asset_id=asset.id, parameters={}, calibration=_summary())
        shots = SHOTS if backend == "sqlite" else tmp / "screenshots"
        shots.mkdir(parents=True, exist_ok=True)
        yield Live(url, backend, keys, shots, recs, stated_id, alarm_id, tmp)
    finally:
        stop()
        db.drop()


def _rms_pct(hz: float) -> float:
    errs = [mod / m - 1.0 for s, _, m, mod in AMPLITUDES if s == hz]
    return 100.0 * math.sqrt(sum(e * e for e in errs) / len(errs))


def _check_section(page: Any, *, baseline_link: bool) -> None:
    section = page.locator("section#calibration")
    assert section.count() == 1
    rows = section.locator("table.calibration-parameters tbody tr")
    assert rows.count() == len(VALUES) + 1  # and the not-identifiable row
    for i, (key, value) in enumerate(VALUES.items()):
        cells = [c.strip() for c in rows.nth(i).locator("td").all_inner_texts()]
        assert cells[0] == key
        assert float(cells[2]) == pytest.approx(value, rel=1e-3)
        assert cells[3] == f"±{100 * (math.exp(SIGMA[key]) - 1):.1f} %"
        assert cells[4] == BY[key]
        assert cells[5] == SOURCE
    assert "not fitted" in rows.nth(len(VALUES)).inner_text()
    # the figure: one point per amplitude residual (the phase row is not an amplitude)
    assert section.locator("svg.calibration-figure circle[cx]").count() >= len(AMPLITUDES)
    points = section.locator("svg.calibration-figure circle:has(title)")
    assert points.count() == len(AMPLITUDES)
    box = section.locator("svg.calibration-figure").bounding_box()
    assert box is not None and box["width"] > 300 and box["height"] > 300
    res = section.locator("table.calibration-residuals tbody tr")
    assert res.count() == 2
    for i, hz in enumerate((22.0, 34.0)):
        cells = [c.strip() for c in res.nth(i).locator("td").all_inner_texts()]
        assert cells[1] == f"{hz:.1f} Hz"
        assert cells[3] == f"{_rms_pct(hz):.2f} %"
    det = section.locator("table.calibration-detectable tbody tr")
    assert det.count() == len(STATED)
    first = [c.strip() for c in det.nth(0).locator("td").all_inner_texts()]
    assert first[1:4] == ["22.0 Hz", "25 %", "0.62"]
    second = [c.strip() for c in det.nth(1).locator("td").all_inner_texts()]
    assert second[1:4] == ["34.0 Hz", "18 %", "none"]
    assert (det.nth(0).locator("a").count() == 1) is baseline_link


class TestCalibrationShown:
    def test_on_the_asset_page(self, browser: Any, live: Live) -> None:
        ctx, page, watch = _page(browser, live.url + "/")
        try:
            _sign_in(page, live, "reader")
            page.goto(f"{live.url}/ui/assets/{ASSET}")
            _check_section(page, baseline_link=True)
            link = page.locator("table.calibration-detectable a").first.get_attribute("href")
            assert link == f"/ui/baselines/{live.baseline_id}"
            page.locator("section#calibration").screenshot(path=str(live.shots / "asset-calibration.png"))
            watch.assert_clean()
        finally:
            ctx.close()

    def test_in_the_report_file(self, browser: Any, live: Live, tmp_path: Path) -> None:
        if live.backend != "sqlite":
            pytest.skip("the report file does not depend on the database (run once)")
        bl = four_normals_baseline(tmp_path)
        bl_path = tmp_path / "bl.json"
        dataclasses.replace(bl, metadata={**bl.metadata, "minimum_detectable": STATED}).save(bl_path)
        trace = tmp_path / "normal.npy"
        trace.write_bytes(npy(tone_pulses(20.3, 101.0, 4.0, seed=9)))
        cal = tmp_path / "calibration.json"
        cal.write_text(json.dumps(_summary()), encoding="utf-8")
        out = tmp_path / "report.html"
        write_report(trace, bl_path, "driven-encoder", out, sample_rate_hz=FS, calibration=cal)
        ctx, page, watch = _page(browser, out.as_uri())
        try:
            page.goto(out.as_uri())
            _check_section(page, baseline_link=False)
            assert "bl.json" in page.locator("table.calibration-detectable tbody tr").first.inner_text()
            watch.assert_clean()
        finally:
            ctx.close()
