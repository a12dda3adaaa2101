"""One validation path for every way in: truncated files of every format, and the page's upload.

Before: the first 60 % of a valid RF64 WAV or TDMS file answered 201 and was diagnosed, and
the web upload took ``recorded_at=2100-01-01`` that the API refused. Independent truth: each
file is written here by its format's own writer (libsndfile, npTDMS, h5py, scipy, numpy,
plain text) from a pulse train built here, read whole to show it is valid, then cut.
"""

from __future__ import annotations

import io
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from diagnostics import read_trace
from diagnostics.errors import TruncatedTraceError
from service.cli import app as cli_app
from service.config import SESSION_COOKIE
from tests.service.api.test_upload import REF, _post, tone_pulses
from tests.service.conftest import Service

FS = 102400.0
#: 2 s of a 60-hole encoder at 20 Hz crank, 0/5 V with a little noise (float32).
SIGNAL = tone_pulses(20.0, 100.0, FS, 2.0, seed=7)


def _wav(container: str, subtype: str) -> bytes:
    import soundfile

    buf = io.BytesIO()
    # PCM holds fractions of full scale; a float WAV holds the volts themselves
    soundfile.write(buf, SIGNAL / 5.5 if subtype.startswith("PCM") else SIGNAL, int(FS), format=container,
                    subtype=subtype)
    return buf.getvalue()


def _tdms() -> bytes:
    from nptdms import ChannelObject, TdmsWriter

    buf = io.BytesIO()
    with TdmsWriter(buf) as w:
        for part in np.array_split(SIGNAL, 4):  # four segments, as a logger writes them
            w.write_segment([ChannelObject("enc", "v", part, properties={"wf_increment": 1 / FS})])
    return buf.getvalue()


def _csv() -> bytes:
    t = np.arange(SIGNAL.size) / FS
    return ("t,v\n" + "".join(f"{a:.9f},{b:.5f}\n" for a, b in zip(t, SIGNAL, strict=True))).encode()


def _npy() -> bytes:
    buf = io.BytesIO()
    np.save(buf, SIGNAL)
    return buf.getvalue()


def _npz() -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, voltage=SIGNAL, fs=FS)
    return buf.getvalue()


def _mat5() -> bytes:
    from scipy.io import savemat

    buf = io.BytesIO()
    savemat(buf, {"v": SIGNAL.astype(np.float64), "fs": FS})
    return buf.getvalue()


def _hdf5(userblock: bool = False) -> bytes:
    import h5py

    buf = io.BytesIO()
    with h5py.File(buf, "w", userblock_size=512 if userblock else 0) as f:
        f.create_dataset("v", data=SIGNAL).attrs["fs"] = FS
    data = buf.getvalue()
    if userblock:  # MATLAB v7.3: an HDF5 file behind a 512-byte MATLAB header
        header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created by: iasmon tests HDF5 schema 1.00 ."
        data = header + data[len(header):]
    return data


#: (format, writer, read options); the sample rate only where the file carries none.
FORMATS: list[tuple[str, Callable[[], bytes], dict[str, float]]] = [
    ("csv", _csv, {}),
    ("npy", _npy, {"sample_rate_hz": FS}),
    ("npz", _npz, {}),
    ("wav", lambda: _wav("WAV", "PCM_16"), {}),
    ("wav", lambda: _wav("RF64", "FLOAT"), {}),
    ("wav", lambda: _wav("RF64", "PCM_24"), {}),
    ("mat", _mat5, {}),
    ("mat", lambda: _hdf5(userblock=True), {}),
    ("hdf5", _hdf5, {}),
    ("tdms", _tdms, {}),
]
IDS = ["csv", "npy", "npz", "wav-pcm16", "rf64-float", "rf64-pcm24", "mat-v5", "mat-v7.3", "hdf5", "tdms"]


class TestEveryFormatRefusesATruncatedFile:
    @pytest.mark.parametrize(("fmt", "writer", "opts"), FORMATS, ids=IDS)
    @pytest.mark.parametrize("fraction", [0.6, 0.97])
    def test_cut_file_refused(self, fmt: str, writer: Callable[[], bytes], opts: dict[str, float],
                              fraction: float) -> None:
        data = writer()
        whole = read_trace(data, **opts)  # type: ignore[arg-type]
        assert (whole.format, whole.voltage.size) == (fmt, SIGNAL.size)
        cut = data[: int(len(data) * fraction) + 3]  # +3: not on a CSV line's end
        with pytest.raises(TruncatedTraceError, match="truncated") as info:
            read_trace(cut, **opts)  # type: ignore[arg-type]
        assert info.value.code == "truncated-trace"


def _rf64() -> bytes:
    return _wav("RF64", "FLOAT")


class TestUploadRefusesTruncated:
    @pytest.mark.parametrize("writer", [_rf64, _tdms], ids=["rf64", "tdms"])
    def test_cut_upload_422_nothing_kept_whole_one_201(self, service: Service, writer: Callable[[], bytes]) -> None:
        data = writer()
        before = service.snapshot()
        r = _post(service, REF, ("run.bin", data[: int(len(data) * 0.6)]))
        assert r.status_code == 422, r.text
        body = r.json()
        assert body["code"] == "truncated-trace" and "truncated" in body["detail"]
        assert r.headers["content-type"].startswith("application/problem+json")
        assert service.snapshot() == before
        whole = _post(service, REF, ("run.bin", data))
        assert whole.status_code in (200, 201), whole.text


class TestCliRefusesTruncated:
    def test_extract_and_diagnose_exit_2(self, tmp_path: Path) -> None:
        import soundfile

        runner = CliRunner()
        healthy = []
        for i in range(3):  # a baseline from three whole recordings, so that diagnose gets to the trace
            p = tmp_path / f"n{i}.wav"
            soundfile.write(p, tone_pulses(20.0 + 0.1 * i, 100.0, FS, 2.0, seed=20 + i), int(FS), format="RF64",
                            subtype="FLOAT")
            healthy.append(str(p))
        baseline = tmp_path / "bl.json"
        res = runner.invoke(cli_app, ["baseline", "from-recordings", *healthy, "--sensor", "driven-encoder",
                                      "--out", str(baseline), "--tolerance-hz", "0.5", "--min-count", "3", "--quiet"])
        assert res.exit_code == 0, res.output
        data = _rf64()
        whole, cut = tmp_path / "whole.wav", tmp_path / "cut.wav"
        whole.write_bytes(data)
        cut.write_bytes(data[: int(len(data) * 0.6)])
        for command in (["extract", "--sensor", "driven-encoder"], ["diagnose", "--baseline", str(baseline)]):
            ok = runner.invoke(cli_app, [command[0], str(whole), *command[1:]])
            assert ok.exit_code == 0, (command, ok.output)
            res = runner.invoke(cli_app, [command[0], str(cut), *command[1:]])
            assert res.exit_code == 2, (command, res.output)
            assert "truncated" in res.output and "Traceback" not in res.output


class TestPageUploadSharesTheApiChecks:
    def _signed_in(self, service: Service) -> tuple[object, str]:
        from fastapi.testclient import TestClient

        c = TestClient(service.client.app)
        form = c.get("/ui/login").text
        token = re.search(r'name="csrf_token" value="([^"]+)"', form)
        assert token
        r = c.post("/ui/login", data={"api_key": service.headers["writer"]["X-API-Key"], "csrf_token": token.group(1)},
                   follow_redirects=False)
        assert r.status_code == 303 and c.cookies.get(SESSION_COOKIE)
        page = c.get("/ui/").text
        csrf = re.search(r'name="csrf_token" value="([^"]+)"', page)
        assert csrf
        return c, csrf.group(1)

    @pytest.mark.parametrize("recorded_at", ["2100-01-01T00:00:00+00:00", "2100-01-01T00:00"])
    def test_future_recorded_at_422(self, service: Service, recorded_at: str) -> None:
        c, csrf = self._signed_in(service)
        before = service.snapshot()
        r = c.post(  # type: ignore[attr-defined]
            f"/ui/assets/{REF['asset']}/recordings",
            data={"sensor": REF["sensor"], "recorded_at": recorded_at},
            files={"file": ("f.npy", _npy())}, headers={"X-CSRF-Token": csrf},
        )
        assert r.status_code == 422 and r.json()["field"] == "recorded_at", r.text
        assert "future" in r.json()["detail"]
        assert service.snapshot() == before

    def test_truncated_file_422_on_the_page_too(self, service: Service) -> None:
        c, csrf = self._signed_in(service)
        data = _tdms()
        r = c.post(  # type: ignore[attr-defined]
            f"/ui/assets/{REF['asset']}/recordings", data={"sensor": REF["sensor"]},
            files={"file": ("t.tdms", data[: int(len(data) * 0.6)])}, headers={"X-CSRF-Token": csrf},
        )
        assert r.status_code == 422 and r.json()["code"] == "truncated-trace", r.text
