"""Uploads judged against the shipped reference baselines: explained verdicts, caveated run-ups, hints, PCM WAV.

Truth comes from generators written in the tests (``tests/diagnostics/drift_signals.py``: the closed-form
angle of a speed law carrying order tones, thresholded at the encoder's hole edges), never from the code
under test:

- a **run-up** is a linear ramp of crank speed (19 → 37 Hz over 10 s), so the record is not steady and
  its trend is a run-up whose order-tracked range must lie inside [19, 37] Hz;
- the tones are the reference baseline's own band means at 28 Hz (a healthy machine), with 0.5x cut to
  0.3 of it for a misfire (far below the band's lower edge) and 1x raised to 4 times its band's upper
  edge: a cylinder that loses its combustion breaks the cancellation of the two cylinders' 1x, the
  signature a misfire verdict against a baseline not of this machine needs (``diagnostics.fit_check``);
- a **wrong sample rate** declares half the true rate: every period doubles, so the crank speed reads
  half the true one (20 Hz → 10 Hz, outside the baseline's 19.9–40.2 Hz) and the true rate is one of the
  common rates the hint tries;
- a **sensor swap** sends the driven encoder's 60-hole trace (shaft at 22/47 of the crank) as the 86-tooth
  flywheel pickup: 24 Hz reads 24·(22/47)·60/86 = 7.84 Hz, and read back as the encoder, 24 Hz;
- a **low rate**, 25.6 kHz: one sample is 1/25600 s = 39.06 µs, the pulse period at 28 Hz crank is
  1/(28·22/47·60) s = 1.272 ms, so a sample is 3.07 % of it and 4 times the 102.4 kHz sample.
"""

from __future__ import annotations

import io
import json
import math
import re
import wave
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from fastapi.testclient import TestClient

from diagnostics import Baseline
from service.app import create_app
from service.cli import app as cli_app
from service.store.keys import create_key
from tests.diagnostics.drift_signals import CRANK_RATIO, OrderTone, SpeedLaw, order_trace
from tests.service.conftest import fresh_database, make_settings

FS = 102400.0
REFERENCE = Path(__file__).parents[3] / "service" / "data" / "reference-baselines" / "driven-encoder.json"
_LABEL = re.compile(r"^\d+(\.\d+)?(x|fd)$")
CR = CRANK_RATIO["driven-encoder"]


def _healthy_tones(crank_hz: float, half_scale: float = 1.0) -> list[OrderTone]:
    """The reference baseline's band means at ``crank_hz`` as order tones (0.5x scaled by ``half_scale``;
    below 1, a misfire, 1x at 4 times its band's upper edge).

    Phases: 1.5x at 0 and 0.5x at a third of the baseline's mean order-referenced phasor's angle
    (``arg w = 3 arg z_0.5 - arg z_1.5``, :func:`diagnostics.cylinders.order_referenced`), so the healthy
    record holds the baseline's own 0.5x-to-1.5x phase; the others at arbitrary spread phases.
    """
    bl = Baseline.from_dict(json.loads(REFERENCE.read_text())["baseline"])
    bands = bl.bands_at(crank_hz)
    assert bands is not None
    means = {k: b.mean for k, b in bands.items() if _LABEL.match(k)}
    if half_scale < 1.0:
        means["1x"] = 4.0 * bands["1x"].max
    w = complex(bands["0.5x_1.5x_re"].mean, bands["0.5x_1.5x_im"].mean)
    phases = {"0.5x": math.atan2(w.imag, w.real) / 3.0, "1.5x": 0.0}
    return [OrderTone(k, v * (half_scale if k == "0.5x" else 1.0), phases.get(k, 0.37 * i))
            for i, (k, v) in enumerate(means.items())]


def _npy(x: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, x)
    return buf.getvalue()


def _pcm_wav(volts: np.ndarray, full_scale_v: float, rate: float) -> bytes:
    """16-bit PCM WAV (the standard library's writer) of ``volts`` with ``full_scale_v`` at full scale."""
    counts = np.clip(np.round(volts / full_scale_v * 32767.0), -32768, 32767).astype("<i2")
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes(counts.tobytes())
    return buf.getvalue()


def _run_up(half_scale: float) -> np.ndarray:
    law = SpeedLaw("ramp", 2 * math.pi * 19.0 / CR, 10.0, w1=2 * math.pi * 37.0 / CR)
    return order_trace("driven-encoder", law, _healthy_tones(28.0, half_scale), noise_v=0.01, seed=11)


def _steady(crank_hz: float, half_scale: float = 1.0, rate: float = FS, duration_s: float = 10.0) -> np.ndarray:
    law = SpeedLaw("steady", 2 * math.pi * crank_hz / CR, duration_s)
    return order_trace("driven-encoder", law, _healthy_tones(crank_hz, half_scale), sample_rate_hz=rate,
                       noise_v=0.01, seed=12)


class Reference:
    """An app with the reference baselines active, and a writer key."""

    def __init__(self, client: TestClient, headers: dict[str, str]):
        self.client, self.headers = client, headers

    def upload(self, data: bytes, name: str, **fields: str) -> dict[str, Any]:
        form = {"asset": "beta14-tmc40p", "sensor": "driven-encoder", **fields}
        r = self.client.post("/api/v1/recordings", data=form, files={"file": (name, data)}, headers=self.headers)
        assert r.status_code == 201, r.text
        body = dict(r.json())
        diag = body["diagnosis"]
        # the diagnosis JSON: the analysis' (detail) beside the stored row's columns
        body["diagnosis"] = {**diag["detail"], **{k: v for k, v in diag.items() if k != "detail"}}
        return body

    def active_alarms(self) -> list[dict[str, Any]]:
        r = self.client.get("/api/v1/alarms?state=active", headers=self.headers)
        assert r.status_code == 200, r.text
        return list(r.json()["data"])


def _reference_app(backend: str, tmp: Path, **settings: Any) -> Iterator[Reference]:
    db = fresh_database(backend, tmp)
    app = create_app(make_settings(db.url, tmp / "traces", bootstrap_baselines=True, **settings))
    try:
        with TestClient(app) as client:
            with app.state.sessions.begin() as s:
                key = create_key(session=s, role="writer").secret
            yield Reference(client, {"X-API-Key": key})
    finally:
        db.drop()


@pytest.fixture(scope="module")
def reference(backend: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Reference]:
    yield from _reference_app(backend, tmp_path_factory.mktemp(f"ref-{backend}"))


class TestRunUp:
    def test_a_run_up_misfire_is_caveated_and_opens_no_alarm_a_steady_one_does(self, reference: Reference) -> None:
        before = {a["id"] for a in reference.active_alarms()}
        body = reference.upload(_npy(_run_up(0.3)), "run-up.npy", sample_rate_hz=f"{FS:g}")
        ext, diag = body["extraction"], body["diagnosis"]
        assert "run-up" in ext["quality"]["flags"]
        speed = ext["speed"]
        assert 19.0 <= speed["min_hz"] < speed["max_hz"] <= 37.0  # inside the ramp
        assert diag["verdict"] == "misfire"  # an order-domain verdict, kept
        (caveat,) = diag["caveats"]
        assert caveat.startswith(f"run-up: the crank speed rose from {speed['min_hz']:.3g} to {speed['max_hz']:.3g} Hz")
        assert "order-domain verdict" in caveat
        assert diag["explanation"][0].startswith("Misfire at")
        assert {a["id"] for a in reference.active_alarms()} == before  # caveated: no alarm

        steady = reference.upload(_npy(_steady(28.0, 0.3)), "steady.npy", sample_rate_hz=f"{FS:g}")
        assert steady["diagnosis"]["verdict"] == "misfire" and steady["diagnosis"]["caveats"] == []
        opened = [a for a in reference.active_alarms() if a["id"] not in before]
        assert [(a["fault"], a["opened_recording_id"]) for a in opened] == [("misfire", steady["id"])]

    def test_the_setting_lets_a_caveated_verdict_open_an_alarm(self, backend: str, tmp_path: Path) -> None:
        for ref in _reference_app(backend, tmp_path, alarm_on_caveated=True):
            body = ref.upload(_npy(_run_up(0.3)), "run-up.npy", sample_rate_hz=f"{FS:g}")
            assert body["diagnosis"]["caveats"]
            assert [a["opened_recording_id"] for a in ref.active_alarms()] == [body["id"]]


class TestExplained:
    def test_every_finding_has_its_sentence_and_the_healthy_record_says_normal(self, reference: Reference) -> None:
        diag = reference.upload(_npy(_steady(28.0)), "healthy.npy", sample_rate_hz=f"{FS:g}")["diagnosis"]
        assert diag["verdict"] == "normal"
        assert len(diag["explanation"]) == 1 + len(diag["findings"])
        assert diag["explanation"][0].startswith("Normal at 28 Hz crank speed: no fault rule fired")
        for sentence, f in zip(diag["explanation"][1:], diag["findings"], strict=True):
            unit = "" if f["unit"] == "1" else f" {f['unit']}"
            assert f"is {f['value']:.4g}{unit}, " in sentence, sentence
            assert f"threshold {f['threshold']:.4g}{unit}" in sentence, sentence
        # the crack is not assessable on the reference baseline: the note and the crack row's sentence say so
        if "crack-not-assessable" in diag["conditions"]:
            crack_rows = [s for s, f in zip(diag["explanation"][1:], diag["findings"], strict=True)
                          if f["rule"] == "crack"]
            assert crack_rows and all("not assessable at this speed" in s for s in crack_rows)


class TestHints:
    def test_a_wrong_sample_rate_is_named_with_the_speed_it_would_give(self, reference: Reference) -> None:
        v = _steady(20.0, duration_s=6.0)
        diag = reference.upload(_npy(v), "half-rate.npy", sample_rate_hz="51200")["diagnosis"]
        assert diag["verdict"] == "no-baseline"
        assert abs(diag["crank_hz"] - 10.0) < 0.05  # half the true speed, as declared
        i = diag["warning_codes"].index("suspect-sample-rate")
        hint = diag["warnings"][i]
        assert "read at 102.4 kHz instead of 51.2 kHz" in hint
        speed = float(re.search(r"it would be ([\d.]+) Hz", hint).group(1))  # type: ignore[union-attr]
        assert abs(speed - 20.0) < 0.1

    def test_a_driven_encoder_trace_sent_as_the_flywheel_pickup_is_told_by_its_pulse_rate(
            self, reference: Reference) -> None:
        v = _steady(24.0, duration_s=6.0)
        diag = reference.upload(_npy(v), "swapped.npy", sample_rate_hz=f"{FS:g}", sensor="flywheel-pickup")["diagnosis"]
        assert diag["verdict"] == "no-baseline"
        assert abs(diag["crank_hz"] - 24.0 * (22 / 47) * 60 / 86) < 0.02  # 7.84 Hz
        i = diag["warning_codes"].index("suspect-sensor")
        hint = diag["warnings"][i]
        assert "'driven-encoder'" in hint and "upload it as 'driven-encoder'" in hint
        assert "as a photoelectric sensor's does" in hint  # the generator's 0.05-5 V square wave
        speed = float(re.search(r"give ([\d.]+) Hz, inside", hint).group(1))  # type: ignore[union-attr]
        assert abs(speed - 24.0) < 0.05

    def test_a_low_rate_is_accepted_with_what_it_costs(self, reference: Reference) -> None:
        v = _steady(28.0, rate=25600.0, duration_s=10.0)
        body = reference.upload(_npy(v), "low-rate.npy", sample_rate_hz="25600")
        diag = body["diagnosis"]
        assert diag["verdict"] != "no-baseline"
        i = diag["warning_codes"].index("low-sample-rate")
        hint = diag["warnings"][i]
        period_us = 1e6 / (28.0 * (22 / 47) * 60)
        assert "one sample is 39.1 µs" in hint
        assert f"{100 * 39.0625 / period_us:.2g} % of the" in hint
        assert "(4 times the reference's 9.77 µs)" in hint

    def test_a_steady_record_at_the_reference_rate_has_no_hint(self, reference: Reference) -> None:
        diag = reference.upload(_npy(_steady(30.0, duration_s=10.0)), "fine.npy", sample_rate_hz=f"{FS:g}")["diagnosis"]
        assert not {"suspect-sample-rate", "suspect-sensor", "low-sample-rate"} & set(diag["warning_codes"])


class TestPcmWav:
    def test_integer_wav_needs_scale_v_and_with_it_matches_the_cli(self, reference: Reference, tmp_path: Path) -> None:
        wav = _pcm_wav(_steady(26.0, 0.3), 8.0, FS)
        r = reference.client.post("/api/v1/recordings", data={"asset": "beta14-tmc40p", "sensor": "driven-encoder"},
                                  files={"file": ("pcm.wav", wav)}, headers=reference.headers)
        assert r.status_code == 422, r.text
        assert "scale_v" in r.json()["detail"]
        body = reference.upload(wav, "pcm.wav", scale_v="8")
        api = body["diagnosis"]
        assert api["verdict"] == "misfire"
        path = tmp_path / "pcm.wav"
        path.write_bytes(wav)
        bl = tmp_path / "bl.json"
        bl.write_text(json.dumps(json.loads(REFERENCE.read_text())["baseline"]))
        res = CliRunner().invoke(cli_app, ["diagnose", str(path), "--baseline", str(bl), "--scale-v", "8", "--json"])
        assert res.exit_code == 0, res.output
        cli = json.loads(res.stdout)
        assert (cli["verdict"], cli["crank_hz"]) == (api["verdict"], api["crank_hz"])
        assert [(f["feature"], f["value"], f["threshold"]) for f in cli["findings"]] == [
            (f["feature"], f["value"], f["threshold"]) for f in api["findings"]]
        assert cli["explanation"] == api["explanation"]

    def test_scale_v_must_be_positive(self, reference: Reference) -> None:
        r = reference.client.post("/api/v1/recordings",
                                  data={"asset": "beta14-tmc40p", "sensor": "driven-encoder", "scale_v": "-1"},
                                  files={"file": ("pcm.wav", b"RIFF")}, headers=reference.headers)
        assert r.status_code == 422
        assert r.json()["field"] == "scale_v"
