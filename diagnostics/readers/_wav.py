"""WAV files (PCM 8-32 bit, float, WAVE_FORMAT_EXTENSIBLE, RF64) through libsndfile."""

from __future__ import annotations

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import ChannelError
from diagnostics.readers._channels import select_channel
from diagnostics.readers._source import Result, Source


def read_wav(src: Source, channel: str | int | None) -> Result:
    # libsndfile (soundfile): every PCM width, float, WAVE_FORMAT_EXTENSIBLE and RF64;
    # integer PCM comes back as a fraction of full scale. Light to import, unlike scipy.io.
    import soundfile

    claim = checks.wav_data_claim(src.head(65536), src.size)
    if claim is not None:
        declared, present, _frame = claim
        # float32 out of at least 8-bit samples: at most 4x the declared bytes
        checks.check_claim(float(declared), float(present), src.max_bytes, src.label,
                           "the WAV data chunk")
    with soundfile.SoundFile(src.handle()) as wav:
        rate = float(wav.samplerate)
        dtype = "float64" if wav.subtype == "DOUBLE" else "float32"
        itemsize = 8 if dtype == "float64" else 4
        checks.check_claim(checks.frames_bytes(wav.frames, wav.channels, itemsize), None,
                           src.max_bytes, src.label, "the WAV file")
        if wav.subtype.startswith("PCM") or wav.subtype in ("ULAW", "ALAW"):
            src.flags.add("full-scale-units")
        data = wav.read(dtype=dtype, always_2d=False)
    if data.ndim == 1:
        if channel not in (None, 0, "0"):
            raise ChannelError(f"{src.label}: a mono WAV file has no channel {channel!r}")
        return data, rate, None
    cols = {str(i): data[:, i] for i in range(data.shape[1])}
    if isinstance(channel, str) and channel.isdigit():
        channel = int(channel)
    chan, voltage = select_channel(cols, channel, src.label)
    return np.ascontiguousarray(voltage), rate, chan

