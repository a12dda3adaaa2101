"""Explained verdicts on the pages, in headless Chromium: uploads from the page against the reference baselines.

A live service on 127.0.0.1 with the shipped reference baselines active (the reference asset
``beta14-tmc40p``). Every trace comes from the closed-form generator of
``tests/diagnostics/drift_signals.py`` with the reference baseline's band means as its order tones
(see ``tests/service/api/test_explained_upload.py``), uploaded with the page's own form:

- a **16-bit PCM WAV** of a misfire (0.5x at 0.3 of normal), with the volts at full scale in the form:
  the report names the cylinder and explains every finding (the verdict's sentence, then one per row);
- a **run-up** (crank speed ramped 19 → 37 Hz) with the same misfire: the verdict line carries the
  caveat, and says that a caveated verdict opens no alarm;
- a trace whose **sample rate** is given as half the true one: no verdict, and the hint naming the rate.

Screenshots (``report-explained.png``, ``report-caveated-run-up.png``, ``report-hint.png``) go where
``tests/service/ui/test_browser.py`` puts its own (build/screenshots/; ``make screenshots``: docs/).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.service.api.test_explained_upload import FS, _npy, _pcm_wav, _run_up, _steady
from tests.service.ui.test_browser import SHOTS, Served, _page, _sign_in, serving

ASSET = "beta14-tmc40p"


@pytest.fixture(scope="module")
def ref_live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """The service with the shipped reference baselines installed on start, and a writer key."""
    with serving("sqlite", tmp_path_factory.mktemp("ui-ref"), {"writer": ""}, bootstrap_baselines=True) as served:
        SHOTS.mkdir(parents=True, exist_ok=True)
        yield served


def _upload_from_page(page: Any, live: Served, path: Path, **fields: str) -> None:
    page.goto(f"{live.url}/ui/assets/{ASSET}?sensor=driven-encoder")
    page.set_input_files("#upload input[type=file]", str(path))
    page.select_option("#upload select[name=sensor]", "driven-encoder")
    for name, value in fields.items():
        page.fill(f"#upload input[name={name}]", value)
    page.click("#upload button[type=submit]")
    page.wait_for_url(re.compile(r".*/ui/recordings/\d+$"), timeout=60000)
    page.wait_for_selector("#verdict")


class TestExplainedPages:
    def test_pcm_wav_from_the_page_explained(self, browser: Any, ref_live: Served) -> None:
        ctx, page, watch = _page(browser, ref_live.url + "/")
        try:
            _sign_in(page, ref_live, "writer")
            wav = ref_live.tmp / "pcm-misfire.wav"
            wav.write_bytes(_pcm_wav(_steady(26.0, 0.3), 8.0, FS))
            _upload_from_page(page, ref_live, wav, scale_v="8")
            assert page.inner_text("#verdict") == "misfire"
            # the cylinder, or why it cannot be named (a 0.5x cut in amplitude alone turns no phase)
            named = page.locator("#cylinder").all_inner_texts()
            why = page.locator("p.note:has-text('misfire: cylinder not identifiable')").all_inner_texts()
            assert (len(named), len(why)) in ((1, 0), (0, 1))
            assert not named or re.fullmatch(r"cylinder [12]", named[0])
            rows = page.locator("#findings tbody tr").count()
            items = page.locator("#explanation li").all_inner_texts()
            assert len(items) == rows + 1 and items[0].startswith("Misfire at")
            assert any("the misfire rule fired on it" in s for s in items)
            severity = page.locator("#findings tbody tr:has-text('0.5x') td").nth(9).inner_text()
            assert severity.startswith("a misfire of about") and "=" not in severity
            page.screenshot(path=str(SHOTS / "report-explained.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()

    def test_run_up_from_the_page_is_caveated(self, browser: Any, ref_live: Served) -> None:
        ctx, page, watch = _page(browser, ref_live.url + "/")
        try:
            _sign_in(page, ref_live, "writer")
            trace = ref_live.tmp / "run-up.npy"
            trace.write_bytes(_npy(_run_up(0.3)))
            _upload_from_page(page, ref_live, trace, sample_rate_hz=f"{FS:g}")
            assert page.inner_text("#verdict") == "misfire"
            assert page.inner_text("#caveated") == "order-domain verdict, with 1 caveat"
            caveat = page.locator("p.caveat").inner_text()
            assert caveat.startswith("Caveat: run-up: the crank speed rose from")
            assert "opens no alarm" in caveat
            page.screenshot(path=str(SHOTS / "report-caveated-run-up.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()

    def test_wrong_rate_from_the_page_shows_the_hint(self, browser: Any, ref_live: Served) -> None:
        ctx, page, watch = _page(browser, ref_live.url + "/")
        try:
            _sign_in(page, ref_live, "writer")
            trace = ref_live.tmp / "half-rate.npy"
            trace.write_bytes(_npy(_steady(20.0, duration_s=6.0)))
            _upload_from_page(page, ref_live, trace, sample_rate_hz="51200")
            assert page.inner_text("#verdict") == "no-baseline"
            hint = page.locator("p.warning:has(code:text-is('suspect-sample-rate'))").inner_text()
            assert "read at 102.4 kHz instead of 51.2 kHz" in hint
            page.screenshot(path=str(SHOTS / "report-hint.png"), full_page=True)
            watch.assert_clean()
        finally:
            ctx.close()
