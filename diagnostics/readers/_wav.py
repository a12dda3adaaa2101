"""WAV files (PCM 8-32 bit, float, WAVE_FORMAT_EXTENSIBLE, RF64) through libsndfile.

One form is read without it: a plain RIFF file of 32-bit IEEE float samples (format tag 3), the
form ``iasmon simulate --trace-out`` writes (by hand, :mod:`simulator.encoder`) and
``scipy.io.wavfile`` writes for float32 data. Its samples are the data chunk's bytes as they are,
which numpy reads directly; importing soundfile (ctypes.util, with subprocess, shutil and
tempfile, and libsndfile itself) is about 5 % of a short command such as ``iasmon diagnose``.
Anything else in the header (another format or width, RF64, a data chunk that is empty, not whole
frames or not all present, a second ``fmt `` chunk) goes to libsndfile, as every WAV did before.
"""

from __future__ import annotations

import struct

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import ChannelError
from diagnostics.readers._channels import select_channel
from diagnostics.readers._source import Result, Source

#: ``fmt `` format tag of IEEE float samples (Microsoft's WAVE_FORMAT_IEEE_FLOAT).
_IEEE_FLOAT = 3


def float_layout(head: bytes, total_bytes: int) -> tuple[int, int, int, int] | None:
    """Where a plain 32-bit float WAV keeps its samples: (data offset, frames, channels, rate in Hz).

    ``head`` is the file's first bytes (64 KiB holds the chunk headers before ``data``), ``total_bytes``
    its size. ``None`` unless the file is RIFF/WAVE with one ``fmt `` chunk of format tag 3, 32 bits,
    a block of 4 bytes per channel and a positive rate, before a non-empty ``data`` chunk of whole
    frames that are all present: every other file is libsndfile's to read.
    """
    if head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        return None
    layout: tuple[int, int] | None = None  # channels, rate of the fmt chunk
    for cid, pos, size in checks.wav_chunks(head):
        if cid == b"fmt ":
            if layout is not None or size < 16 or pos + 24 > len(head):
                return None
            tag, channels, rate, _byte_rate, block_align, bits = struct.unpack("<HHIIHH", head[pos + 8 : pos + 24])
            if tag != _IEEE_FLOAT or bits != 32 or channels < 1 or block_align != 4 * channels or rate < 1:
                return None
            layout = channels, rate
        elif cid == b"data":
            if layout is None or size == 0 or size % (4 * layout[0]) or pos + 8 + size > total_bytes:
                return None
            return pos + 8, size // (4 * layout[0]), layout[0], layout[1]
    return None


def _read_float(src: Source, offset: int, count: int) -> np.ndarray:
    """``count`` little-endian float32 samples from byte ``offset`` of the source, in a new array."""
    if src.data is not None:
        return np.frombuffer(src.data, dtype="<f4", count=count, offset=offset).astype(np.float32)
    assert src.path is not None
    with src.path.open("rb") as fh:
        fh.seek(offset)
        samples = np.fromfile(fh, dtype="<f4", count=count)
    if samples.size != count:  # the file shrank since its size was read
        raise ValueError(f"the data chunk ends after {samples.size} of its {count} samples")
    return samples.astype(np.float32, copy=False)


def read_wav(src: Source, channel: str | int | None) -> Result:
    head = src.head(65536)
    size = src.size
    claim = checks.wav_data_claim(head, size)
    if claim is not None:
        declared, present, _frame = claim
        # float32 out of at least 8-bit samples: at most 4x the declared bytes
        checks.check_claim(float(declared), float(present), src.max_bytes, src.label,
                           "the WAV data chunk")
    plain = float_layout(head, size)
    if plain is not None:
        offset, frames, channels, samplerate = plain
        rate = float(samplerate)
        checks.check_claim(checks.frames_bytes(frames, channels, 4), None, src.max_bytes, src.label,
                           "the WAV file")
        data = _read_float(src, offset, frames * channels)
        if channels > 1:
            data = data.reshape(frames, channels)
    else:
        rate, data = _read_sndfile(src)
    if data.ndim == 1:
        if channel not in (None, 0, "0"):
            raise ChannelError(f"{src.label}: a mono WAV file has no channel {channel!r}")
        return data, rate, None
    cols = {str(i): data[:, i] for i in range(data.shape[1])}
    if isinstance(channel, str) and channel.isdigit():
        channel = int(channel)
    chan, voltage = select_channel(cols, channel, src.label)
    return voltage, rate, chan


def _read_sndfile(src: Source) -> tuple[float, np.ndarray]:
    """The rate (Hz) and the samples (frames, or frames x channels) of any WAV libsndfile reads."""
    # libsndfile (soundfile): every PCM width, float, WAVE_FORMAT_EXTENSIBLE and RF64;
    # integer PCM comes back as a fraction of full scale. Light to import, unlike scipy.io.
    import soundfile

    with soundfile.SoundFile(src.handle()) as wav:
        rate = float(wav.samplerate)
        dtype = "float64" if wav.subtype == "DOUBLE" else "float32"
        itemsize = 8 if dtype == "float64" else 4
        checks.check_claim(checks.frames_bytes(wav.frames, wav.channels, itemsize), None,
                           src.max_bytes, src.label, "the WAV file")
        if wav.subtype.startswith("PCM") or wav.subtype in ("ULAW", "ALAW"):
            src.flags.add("full-scale-units")
        data = wav.read(dtype=dtype, always_2d=False)
    return rate, data
