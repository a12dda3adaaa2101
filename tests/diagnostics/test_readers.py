"""Reading traces from every supported format, from paths and from bytes."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagnostics.errors import (
    ChannelError,
    DiagnosticsError,
    InvalidTraceError,
    MissingSampleRateError,
    SampleRateConflictError,
    TraceFormatError,
    TraceNotFoundError,
)
from diagnostics.readers import Trace, read_trace, sniff_format

FS = 102400.0
RNG = np.random.default_rng(7)
SIGNAL = (RNG.uniform(0, 5, 2000)).astype(np.float32)
SECOND = (RNG.uniform(-1, 1, 2000)).astype(np.float32)


def _both(path):
    """Read a file from its path and from its bytes; both must agree."""
    return path, path.read_bytes()


class TestCsv:
    def test_single_column_no_header_needs_rate(self, tmp_path):
        p = tmp_path / "a.csv"
        np.savetxt(p, SIGNAL, fmt="%.9g")
        with pytest.raises(MissingSampleRateError, match="sample rate"):
            read_trace(p)
        tr = read_trace(p, sample_rate_hz=FS)
        assert_allclose(tr.voltage, SIGNAL, rtol=1e-7)
        assert tr.sample_rate_hz == FS and tr.format == "csv"

    def test_time_and_voltage_with_header(self, tmp_path):
        p = tmp_path / "b.csv"
        t = np.arange(SIGNAL.size) / FS
        np.savetxt(p, np.column_stack([t, SIGNAL]), delimiter=",", header="time_s,voltage_v",
                   comments="", fmt="%.9g")
        for src in _both(p):
            tr = read_trace(src)
            assert_allclose(tr.sample_rate_hz, FS, rtol=1e-6)
            assert_allclose(tr.voltage, SIGNAL, rtol=1e-7)

    def test_semicolon_decimal_comma(self, tmp_path):
        p = tmp_path / "c.csv"
        t = np.arange(SIGNAL.size) / FS
        lines = ["Zeit;Spannung"] + [
            f"{a:.9f};{b:.6f}".replace(".", ",") for a, b in zip(t, SIGNAL, strict=False)
        ]
        p.write_text("\n".join(lines) + "\n")
        tr = read_trace(p)
        assert_allclose(tr.voltage, SIGNAL, atol=1e-6)
        assert_allclose(tr.sample_rate_hz, FS, rtol=1e-6)
        assert tr.channel == "Spannung"

    def test_tab_no_header_time_column_detected(self, tmp_path):
        p = tmp_path / "d.txt"
        t = np.arange(SIGNAL.size) / 1000.0
        np.savetxt(p, np.column_stack([t, SIGNAL]), delimiter="\t", fmt="%.9g")
        tr = read_trace(p)
        assert_allclose(tr.sample_rate_hz, 1000.0, rtol=1e-6)
        assert_allclose(tr.voltage, SIGNAL, rtol=1e-7)

    def test_multichannel_needs_a_choice(self, tmp_path):
        p = tmp_path / "e.csv"
        t = np.arange(SIGNAL.size) / FS
        np.savetxt(p, np.column_stack([t, SIGNAL, SECOND]), delimiter=",",
                   header="time,encoder,pickup", comments="", fmt="%.9g")
        with pytest.raises(ChannelError, match="encoder, pickup"):
            read_trace(p)
        assert_allclose(read_trace(p, channel="pickup").voltage, SECOND, rtol=1e-6)
        assert_allclose(read_trace(p, channel=0).voltage, SIGNAL, rtol=1e-6)
        with pytest.raises(ChannelError, match="no channel 'x'"):
            read_trace(p, channel="x")
        with pytest.raises(ChannelError, match="out of range"):
            read_trace(p, channel=5)

    def test_non_uniform_time_column(self, tmp_path):
        p = tmp_path / "f.csv"
        t = np.cumsum(RNG.uniform(0.5, 1.5, SIGNAL.size)) / FS
        np.savetxt(p, np.column_stack([t, SIGNAL]), delimiter=",", header="t,v", comments="")
        with pytest.raises(InvalidTraceError, match="not uniformly sampled"):
            read_trace(p)

    def test_text_that_is_not_a_table(self):
        with pytest.raises(TraceFormatError, match="CSV"):
            read_trace(b"hello world\nthis is not numbers\n", sample_rate_hz=10.0)


class TestBinaryArrays:
    def test_npy_memory_mapped_float32(self, tmp_path):
        p = tmp_path / "a.npy"
        np.save(p, SIGNAL)
        tr = read_trace(p, sample_rate_hz=FS)
        assert tr.voltage.dtype == np.float32
        assert isinstance(tr.voltage, np.memmap) or tr.voltage.base is not None
        assert_array_equal(tr.voltage, SIGNAL)
        assert_array_equal(read_trace(p.read_bytes(), sample_rate_hz=FS).voltage, SIGNAL)

    def test_npy_mapping_is_writeable_and_leaves_the_file_alone(self, tmp_path):
        # writeable, as the compiled loops take their arrays; copy-on-write, so the file stays as it was
        p = tmp_path / "a.npy"
        np.save(p, SIGNAL)
        before = p.read_bytes()
        tr = read_trace(p, sample_rate_hz=FS)
        assert tr.voltage.flags.writeable and tr.voltage.flags.c_contiguous
        tr.voltage[:10] = 99.0
        del tr
        assert p.read_bytes() == before

    def test_npy_two_channels(self, tmp_path):
        p = tmp_path / "b.npy"
        np.save(p, np.column_stack([SIGNAL, SECOND]))
        with pytest.raises(ChannelError):
            read_trace(p, sample_rate_hz=FS)
        assert_array_equal(read_trace(p, sample_rate_hz=FS, channel=1).voltage, SECOND)

    def test_npz_with_rate_and_names(self, tmp_path):
        p = tmp_path / "c.npz"
        np.savez(p, voltage=SIGNAL, sample_rate_hz=FS)
        for src in _both(p):
            tr = read_trace(src)
            assert tr.sample_rate_hz == FS and tr.voltage.dtype == np.float32
            assert_array_equal(tr.voltage, SIGNAL)
        q = tmp_path / "d.npz"
        np.savez(q, enc=SIGNAL, pick=SECOND, dt=1 / FS)
        assert_array_equal(read_trace(q, channel="pick").voltage, SECOND)
        assert_allclose(read_trace(q, channel="enc").sample_rate_hz, FS)

    def test_npz_rate_from_time_array(self, tmp_path):
        p = tmp_path / "e.npz"
        np.savez(p, time_s=np.arange(SIGNAL.size) / 5000.0, v=SIGNAL)
        assert_allclose(read_trace(p).sample_rate_hz, 5000.0)


def _wav_24bit(path, data_int, rate):
    raw = b"".join(struct.pack("<i", int(v))[:3] for v in data_int)
    fmt = struct.pack("<HHIIHH", 1, 1, rate, rate * 3, 3, 24)
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack(
        "<I", len(raw)) + raw
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)


class TestWav:
    def test_float32_rate_from_header(self, tmp_path):
        from scipy.io import wavfile

        p = tmp_path / "a.wav"
        wavfile.write(p, 102400, SIGNAL)
        tr = read_trace(p)
        assert tr.sample_rate_hz == FS and tr.voltage.dtype == np.float32
        assert_array_equal(tr.voltage, SIGNAL)
        assert_array_equal(read_trace(p.read_bytes()).voltage, SIGNAL)

    def test_int16_is_full_scale_fraction(self, tmp_path):
        from scipy.io import wavfile

        p = tmp_path / "b.wav"
        ints = np.array([0, 16384, -32768, 32767], dtype=np.int16)
        wavfile.write(p, 48000, np.tile(ints, 10))
        tr = read_trace(p)
        assert tr.voltage.dtype == np.float32
        assert_allclose(tr.voltage[:4], [0.0, 0.5, -1.0, 32767 / 32768])

    def test_24_bit_pcm(self, tmp_path):
        p = tmp_path / "c.wav"
        ints = np.array([0, 2**22, -(2**23), 2**23 - 1] * 5)
        _wav_24bit(p, ints, 8000)
        tr = read_trace(p)
        assert tr.sample_rate_hz == 8000.0
        assert_allclose(tr.voltage[:4], [0.0, 0.5, -1.0, (2**23 - 1) / 2**23], rtol=1e-7)

    def test_stereo_channel_by_index(self, tmp_path):
        from scipy.io import wavfile

        p = tmp_path / "d.wav"
        wavfile.write(p, 1000, np.column_stack([SIGNAL, SECOND]))
        with pytest.raises(ChannelError):
            read_trace(p)
        assert_array_equal(read_trace(p, channel="1").voltage, SECOND)

    def test_conflicting_rate(self, tmp_path):
        from scipy.io import wavfile

        p = tmp_path / "e.wav"
        wavfile.write(p, 1000, SIGNAL)
        with pytest.raises(SampleRateConflictError, match="1000"):
            read_trace(p, sample_rate_hz=2000.0)
        assert read_trace(p, sample_rate_hz=1000.0).sample_rate_hz == 1000.0

    def test_truncated_wav_is_a_format_error(self, tmp_path):
        from scipy.io import wavfile

        p = tmp_path / "f.wav"
        wavfile.write(p, 1000, SIGNAL)
        with pytest.raises(TraceFormatError, match="WAV"):
            read_trace(p.read_bytes()[:30])



def _riff(*chunks: tuple[bytes, bytes]) -> bytes:
    """A RIFF/WAVE file of the given (id, payload) chunks, each padded to an even length."""
    body = b"WAVE" + b"".join(cid + struct.pack("<I", len(p)) + p + b"\0" * (len(p) & 1) for cid, p in chunks)
    return b"RIFF" + struct.pack("<I", len(body)) + body


def _fmt(channels: int, rate: int, tag: int = 3, bits: int = 32) -> bytes:
    width = bits // 8
    return struct.pack("<HHIIHH", tag, channels, rate, rate * width * channels, width * channels, bits) + b"\0\0"


#: Float WAVs as writers make them (fact chunk or none, LIST chunks, an odd chunk with its pad byte, a
#: fact that disagrees), with nan, inf and -0.0 among the samples, and forms libsndfile alone reads.
_FLOATS = np.concatenate([[np.nan, np.inf, -np.inf, -0.0, 1e-45], RNG.standard_normal(995)]).astype("<f4")
_STEREO = np.column_stack([_FLOATS, SECOND[:1000]]).astype("<f4")
WAV_FORMS = {
    "float mono": _riff((b"fmt ", _fmt(1, 1000)), (b"fact", struct.pack("<I", 1000)), (b"data", _FLOATS.tobytes())),
    "float stereo, no fact": _riff((b"fmt ", _fmt(2, 44100)), (b"data", _STEREO.tobytes())),
    "float, LIST before and after data": _riff((b"fmt ", _fmt(1, 8000)), (b"LIST", b"odd"),
                                               (b"data", _FLOATS.tobytes()), (b"LIST", b"INFOtail")),
    "float, fact disagreeing": _riff((b"fmt ", _fmt(2, 8000)), (b"fact", struct.pack("<I", 3)),
                                     (b"data", _STEREO.tobytes())),
    "float, a partial frame": _riff((b"fmt ", _fmt(2, 8000)), (b"data", _STEREO.tobytes() + b"\1\2")),
    "float64": _riff((b"fmt ", _fmt(1, 8000, bits=64)), (b"data", _FLOATS.astype("<f8").tobytes())),
    "pcm16": _riff((b"fmt ", _fmt(1, 8000, tag=1, bits=16)), (b"data", np.arange(-500, 500, dtype="<i2").tobytes())),
}


class TestWavAsLibsndfile:
    """Every WAV reads as libsndfile reads it: samples bit for bit, dtype, rate, channels and units.

    Plain 32-bit float files are read with numpy (the form the simulator writes), the rest through
    libsndfile; the truth here is ``soundfile.read`` of the same bytes.
    """

    @pytest.mark.parametrize("form", sorted(WAV_FORMS))
    def test_samples_rate_and_units(self, tmp_path: Path, form: str) -> None:
        import soundfile

        content = WAV_FORMS[form]
        p = tmp_path / "t.wav"
        p.write_bytes(content)
        info = soundfile.info(str(p))
        want, rate = soundfile.read(p, dtype="float64" if info.subtype == "DOUBLE" else "float32",
                                    always_2d=True)
        for source in (p, content):
            for channel in range(want.shape[1]):
                tr = read_trace(source, channel=channel if want.shape[1] > 1 else None)
                assert tr.sample_rate_hz == float(rate)
                assert tr.voltage.dtype == want.dtype and tr.voltage.flags.writeable
                assert tr.voltage.tobytes() == np.ascontiguousarray(want[:, channel]).tobytes()
                assert ("full-scale-units" in tr.flags) == info.subtype.startswith("PCM")
            if want.shape[1] > 1:
                with pytest.raises(ChannelError, match="several channels"):
                    read_trace(source)

    def test_which_forms_numpy_reads(self) -> None:
        from diagnostics.readers._wav import float_layout

        plain = {form for form, content in WAV_FORMS.items() if float_layout(content, len(content)) is not None}
        assert plain == {"float mono", "float stereo, no fact", "float, LIST before and after data",
                         "float, fact disagreeing"}
        mono = WAV_FORMS["float mono"]
        assert float_layout(mono, len(mono)) == (mono.index(b"data") + 8, 1000, 1, 1000)
        assert float_layout(mono[:-4], len(mono) - 4) is None  # the data chunk not all present

    def test_a_float_wav_is_read_without_soundfile(self, tmp_path: Path) -> None:
        p = tmp_path / "t.wav"
        p.write_bytes(WAV_FORMS["float mono"])
        probe = ("import sys\nfrom diagnostics.readers import read_trace\n"
                 f"read_trace({str(p)!r})\nprint('soundfile' in sys.modules)")
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip() == "False"

class TestMatTdmsHdf5:
    def test_mat_v5(self, tmp_path):
        from scipy.io import savemat

        p = tmp_path / "a.mat"
        savemat(p, {"enc": SIGNAL.astype(np.float64), "fs": FS})
        for src in _both(p):
            tr = read_trace(src)
            assert tr.sample_rate_hz == FS
            assert_allclose(tr.voltage, SIGNAL)

    def test_mat_v73_is_hdf5(self, tmp_path):
        import h5py

        p = tmp_path / "b.mat"
        with h5py.File(p, "w", userblock_size=512) as f:
            f.create_dataset("pickup", data=SIGNAL[None, :])  # MATLAB stores a row vector
            f.create_dataset("Fs", data=np.array([[FS]]))
        with open(p, "r+b") as fh:
            fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: test HDF5 schema 1.00 .")
        assert sniff_format(p.read_bytes()[:1024]) == "mat"
        tr = read_trace(p)
        assert tr.sample_rate_hz == FS and tr.format == "mat"
        assert_array_equal(tr.voltage, SIGNAL)

    def test_tdms_rate_from_wf_increment(self, tmp_path):
        from nptdms import ChannelObject, TdmsWriter

        p = tmp_path / "a.tdms"
        with TdmsWriter(p) as w:
            w.write_segment([
                ChannelObject("rig", "encoder", SIGNAL, properties={"wf_increment": 1 / FS}),
                ChannelObject("rig", "pickup", SECOND, properties={"wf_increment": 1 / FS}),
            ])
        tr = read_trace(p, channel="rig/pickup")
        assert_allclose(tr.sample_rate_hz, FS)
        assert tr.voltage.dtype == np.float32
        assert_array_equal(tr.voltage, SECOND)
        assert_array_equal(read_trace(p.read_bytes(), channel="encoder").voltage, SIGNAL)
        with pytest.raises(ChannelError, match="rig/encoder, rig/pickup"):
            read_trace(p)

    def test_hdf5_attrs(self, tmp_path):
        import h5py

        p = tmp_path / "a.h5"
        with h5py.File(p, "w") as f:
            d = f.create_dataset("run1/encoder", data=SIGNAL)
            d.attrs["sample_rate_hz"] = FS
        for src in _both(p):
            tr = read_trace(src)
            assert tr.sample_rate_hz == FS
            assert_array_equal(tr.voltage, SIGNAL)
            assert tr.voltage.dtype == np.float32


class TestErrors:
    def test_missing_file(self, tmp_path):
        with pytest.raises(TraceNotFoundError, match="no such"):
            read_trace(tmp_path / "nope.wav")

    def test_empty(self, tmp_path):
        p = tmp_path / "empty.csv"
        p.write_bytes(b"")
        with pytest.raises(InvalidTraceError, match="empty"):
            read_trace(p)
        with pytest.raises(InvalidTraceError, match="empty"):
            read_trace(b"")

    def test_unknown_binary(self):
        with pytest.raises(TraceFormatError, match="unknown trace format") as info:
            read_trace(bytes(range(256)) * 4)
        assert info.value.code == "unknown-format"

    def test_filename_is_only_a_hint(self, tmp_path):
        # the content is a WAV whatever the name says; no path is built from the name
        from scipy.io import wavfile

        p = tmp_path / "a.wav"
        wavfile.write(p, 1000, SIGNAL)
        tr = read_trace(p.read_bytes(), filename="../../etc/passwd.csv")
        assert tr.format == "wav"

    def test_forced_unknown_format(self):
        with pytest.raises(TraceFormatError, match="known formats"):
            read_trace(b"1\n2\n", format="xls")

    def test_every_error_has_a_code(self):
        import diagnostics.errors as e

        classes = [c for c in vars(e).values()
                   if isinstance(c, type) and issubclass(c, Exception) and not issubclass(c, Warning)]
        codes = {c.code for c in classes}
        assert len(codes) == len(classes)
        assert all(issubclass(c, DiagnosticsError) for c in classes)

    def test_trace_validation(self):
        with pytest.raises(InvalidTraceError, match="1-D"):
            Trace(np.ones((3, 3)), 10.0)
        with pytest.raises(InvalidTraceError, match="single sample"):
            Trace(np.ones(1), 10.0)
        with pytest.raises(InvalidTraceError, match="sample_rate_hz"):
            Trace(np.ones(5), -1.0)


@pytest.mark.parametrize("as_bytes", [False, True])
def test_concurrent_npy_reads_parse_one_header_at_a_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                          as_bytes: bool) -> None:
    """numpy reads an NPY header with ``ast.literal_eval``, whose AST construction CPython 3.11 does not
    make safe across threads (a valid upload among four concurrent ones was refused as unreadable).
    Truth: a wrapper around ``ast.literal_eval`` that holds each call open for a millisecond and counts
    the callers inside it; four threads reading the same file, ten times each."""
    import ast
    import threading
    import time

    path = tmp_path / "t.npy"
    np.save(path, np.sin(np.arange(4096) / 7.0))
    source = path.read_bytes() if as_bytes else path
    original = ast.literal_eval
    inside, most, lock = [0], [0], threading.Lock()

    def slow_literal_eval(node_or_string):  # type: ignore[no-untyped-def]
        with lock:
            inside[0] += 1
            most[0] = max(most[0], inside[0])
        time.sleep(0.001)
        try:
            return original(node_or_string)
        finally:
            with lock:
                inside[0] -= 1

    monkeypatch.setattr(ast, "literal_eval", slow_literal_eval)
    errors: list[BaseException] = []

    def reader() -> None:
        try:
            for _ in range(10):
                assert read_trace(source, format="npy", sample_rate_hz=1000.0).voltage.size == 4096
        except BaseException as exc:  # collected for the assertion below
            errors.append(exc)

    threads = [threading.Thread(target=reader) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert most[0] == 1
