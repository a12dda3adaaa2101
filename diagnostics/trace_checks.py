"""Plausibility and size checks of trace files, made before their data are decoded.

A file may not make the reader allocate far beyond what it is allowed to:
every format's header says how many values it holds (NPY/NPZ header, WAV
``data`` chunk, HDF5 dataspace, MAT variable dimensions, TDMS metadata) and
that claim is checked against :data:`DEFAULT_MAX_BYTES` (or the caller's
``max_bytes``) before a byte is decoded; a claim beyond the data present is a
truncated file (RF64 through its ``ds64`` chunk, TDMS through its segments' lead-ins;
a CSV file whose last line lacks its line break is cut too). A CSV file's first line may not hold more than
:data:`MAX_CSV_COLUMNS` columns. Time columns carry their unit in their name
(``Time [ms]``, ``t_ms``, ``time_us``), and a sample rate must lie within
:data:`SAMPLE_RATE_RANGE_HZ`.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Iterator
from typing import BinaryIO

from diagnostics.errors import SampleRateRangeError, TraceTooLargeError, TruncatedTraceError

__all__ = [
    "DEFAULT_MAX_BYTES",
    "MAX_CSV_COLUMNS",
    "SAMPLE_RATE_RANGE_HZ",
    "check_claim",
    "check_sample_rate",
    "check_text_ends",
    "tdms_segments_claim",
    "time_unit_s",
    "wav_chunks",
    "wav_data_claim",
]

#: Largest decoded size a reader allocates by default, bytes (4 x 256 MiB).
DEFAULT_MAX_BYTES = 4 * 256 * 2**20
#: Most columns a CSV trace may have.
MAX_CSV_COLUMNS = 1024
#: Plausible sample rates of an encoder or pickup recording, Hz (inclusive).
SAMPLE_RATE_RANGE_HZ = (1.0e3, 1.0e7)

_TIME_BASES = ("time", "t", "zeit", "times", "timestamp", "tiempo", "temps", "tijd")
_UNITS = {
    "s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
    "ms": 1e-3, "msec": 1e-3, "millisecond": 1e-3, "milliseconds": 1e-3,
    "us": 1e-6, "usec": 1e-6, "microsecond": 1e-6, "microseconds": 1e-6,
    "ns": 1e-9, "nsec": 1e-9, "nanosecond": 1e-9, "nanoseconds": 1e-9,
}
_TIME_RE = re.compile(
    r"(?P<base>[a-z]+)\s*(?:[\[\(_/\-\s]\s*(?:in\s+)?(?P<unit>[a-z]+)\s*[\]\)]?)?"
)


def time_unit_s(name: str) -> tuple[bool, float | None]:
    """Whether a column (variable, dataset) name is a time axis, and its unit in seconds.

    Parameters
    ----------
    name : str
        ``"Time [ms]"``, ``"t_ms"``, ``"time (us)"``, ``"Zeit"``, ``"seconds"``...

    Returns
    -------
    is_time : bool
    unit_s : float or None
        Seconds per unit (1e-3 for ms); ``None`` when the name states no unit.

    Examples
    --------
    >>> time_unit_s("Time [ms]"), time_unit_s("t_us"), time_unit_s("t"), time_unit_s("volts")
    ((True, 0.001), (True, 1e-06), (True, None), (False, None))
    """
    n = name.strip().lower().replace("µ", "u").replace("μ", "u")
    if n in ("seconds", "sec", "time_sec"):
        return True, 1.0
    m = _TIME_RE.fullmatch(n)
    if m is None or m.group("base") not in _TIME_BASES:
        return False, None
    unit = m.group("unit")
    if unit is None:
        return True, None
    if unit in _UNITS:
        return True, _UNITS[unit]
    return False, None


def check_sample_rate(rate_hz: float, label: str, *, source: str) -> None:
    """Refuse a sample rate outside :data:`SAMPLE_RATE_RANGE_HZ`.

    Raises
    ------
    SampleRateRangeError
    """
    lo, hi = SAMPLE_RATE_RANGE_HZ
    if not (lo <= rate_hz <= hi):
        raise SampleRateRangeError(
            f"{label}: sample rate {rate_hz:.6g} Hz ({source}) is outside {lo:g} Hz to "
            f"{hi:g} Hz; an encoder or pickup recording is sampled within it (a time column "
            f"in ms or us? name it e.g. 'Time [ms]' or 't_us', or give the sample rate)"
        )


def check_claim(claimed_bytes: float, present_bytes: float | None, max_bytes: int,
                label: str, what: str) -> None:
    """Refuse a header whose data exceed ``max_bytes`` or the bytes actually present.

    Parameters
    ----------
    claimed_bytes : float
        Decoded size the header claims, bytes.
    present_bytes : float or None
        Bytes of data present in the file (``None`` when compressed or unknown).
    max_bytes : int
        Allowed decoded size, bytes.
    label, what : str
        File label and what claims it (``"array 'voltage'"``).

    Raises
    ------
    TraceTooLargeError
    TruncatedTraceError
    """
    if claimed_bytes > max_bytes:
        raise TraceTooLargeError(
            f"{label}: {what} claims {_size(claimed_bytes)} of data, more than the "
            f"{_size(max_bytes)} a trace may decode to"
        )
    if present_bytes is not None and present_bytes < claimed_bytes:
        raise TruncatedTraceError(
            f"{label}: {what} should hold {_size(claimed_bytes)} but the file has "
            f"{_size(max(present_bytes, 0))}: the file is truncated"
        )


def _size(n: float) -> str:
    if n >= 2**30:
        return f"{n / 2**30:.3g} GiB"
    if n >= 2**20:
        return f"{n / 2**20:.3g} MiB"
    if n >= 2**10:
        return f"{n / 2**10:.3g} KiB"
    return f"{int(n)} bytes"


def wav_chunks(head: bytes) -> Iterator[tuple[bytes, int, int]]:
    """The chunk headers of a RIFF-style (RIFF, RF64, BW64) file whose 8 header bytes lie within
    ``head``, in order: (chunk id, offset of the chunk header, its 32-bit size), from byte 12 on,
    each chunk padded to an even size. The caller checks the file's magic and stops where a size
    says nothing (0xFFFFFFFF)."""
    pos = 12
    while pos + 8 <= len(head):
        (size,) = struct.unpack("<I", head[pos + 4 : pos + 8])
        yield head[pos : pos + 4], pos, size
        pos += 8 + size + (size & 1)


def wav_data_claim(head: bytes, total_bytes: int) -> tuple[int, int, int] | None:
    """The ``data`` chunk of a RIFF/WAVE or RF64/BW64 header: (declared bytes, bytes present, frame size).

    Parameters
    ----------
    head : bytes
        The file's first bytes (the chunk headers before ``data``; 64 KiB is plenty).
    total_bytes : int
        The file's size.

    Returns
    -------
    tuple of int, or None
        ``None`` for a ``data`` size of 0xFFFFFFFF in a RIFF file (streamed) or in an
        RF64 file without a ``ds64`` chunk, or when no ``fmt ``/``data`` chunk header is
        within ``head`` (left to the decoder). RF64 (EBU Tech 3306) and BW64 (ITU-R
        BS.2088) files give the data size in the 64-bit ``ds64`` chunk before ``data``.

    Examples
    --------
    >>> import struct
    >>> fmt = b"fmt " + struct.pack("<IHHIIHH", 16, 3, 1, 1000, 4000, 4, 32)
    >>> ds64 = b"ds64" + struct.pack("<IQQQI", 28, 0, 400, 100, 0)
    >>> unknown = struct.pack("<I", 0xFFFFFFFF)
    >>> rf64 = b"RF64" + unknown + b"WAVE" + ds64 + fmt + b"data" + unknown
    >>> wav_data_claim(rf64, len(rf64) + 240)
    (400, 240, 4)
    """
    if head[:4] not in (b"RIFF", b"RF64", b"BW64") or head[8:12] != b"WAVE":
        return None
    frame = 0
    ds64_data: int | None = None
    for cid, pos, size in wav_chunks(head):
        if cid == b"ds64" and pos + 24 <= len(head):
            (ds64_data,) = struct.unpack("<Q", head[pos + 16 : pos + 24])
        if cid == b"fmt " and pos + 22 <= len(head):
            channels, = struct.unpack("<H", head[pos + 10 : pos + 12])
            block_align, = struct.unpack("<H", head[pos + 20 : pos + 22])
            frame = block_align or channels
        if cid == b"data":
            if size == 0xFFFFFFFF and head[:4] != b"RIFF" and ds64_data is not None:
                size = ds64_data
            if size == 0xFFFFFFFF or frame == 0:
                return None
            present = total_bytes - (pos + 8)
            return size, present, frame
        if size == 0xFFFFFFFF:  # another chunk sized in ds64's table: leave it to the decoder
            return None
    return None


def tdms_segments_claim(fh: BinaryIO, total_bytes: int) -> tuple[float, int] | None:
    """Where the last segment of a TDMS file says the file ends, and the file's size, bytes.

    Every segment starts with a 28-byte lead-in (``TDSm``, ToC mask, version, the offset
    of the next segment, the raw data offset; NI's "TDMS File Format Internal Structure");
    walking them gives the length the file should have. A next-segment offset of
    0xFFFFFFFFFFFFFFFF marks a segment whose writer stopped before finishing it: the file
    is cut there (infinite claim). ``None`` when the file does not start with a lead-in.

    Parameters
    ----------
    fh : binary file
        The file, positioned anywhere (it is read from its start).
    total_bytes : int
        The file's size.
    """
    pos = 0
    end = 0.0
    while pos + 28 <= total_bytes:
        fh.seek(pos)
        lead = fh.read(28)
        if len(lead) < 28 or lead[:4] != b"TDSm":
            return None if pos == 0 else (end, total_bytes)
        (next_offset,) = struct.unpack("<Q", lead[12:20])
        if next_offset == 0xFFFFFFFFFFFFFFFF:
            return math.inf, total_bytes
        end = float(pos + 28 + next_offset)
        if end > total_bytes:
            return end, total_bytes
        pos = int(end)
    if pos == 0:
        return None
    if pos < total_bytes:  # bytes after the last whole segment: the start of a lead-in that was cut
        return float(pos + 28), total_bytes
    return end, total_bytes


def check_text_ends(tail: bytes, label: str) -> None:
    r"""Refuse a text table whose last line has no line break: the file was cut inside it.

    A table written whole ends every line, the last too, with ``\n`` or ``\r\n``
    (CSV writers of pandas, numpy, MATLAB, LabVIEW and Python's ``csv`` all do); a file
    cut at an arbitrary byte almost never ends on one. Trailing blanks and NULs are
    ignored.

    Raises
    ------
    TruncatedTraceError

    Examples
    --------
    >>> check_text_ends(b"1.0,2.0\n3.0,4.0\r\n", "a.csv")
    >>> check_text_ends(b"1.0,2.0\n3.0,4", "a.csv")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    diagnostics.errors.TruncatedTraceError: a.csv: the CSV file's last line has no line break: ...
    """
    body = tail.rstrip(b" \t\x00")
    if body and body[-1:] not in (b"\n", b"\r"):
        raise TruncatedTraceError(
            f"{label}: the CSV file's last line has no line break: the file is truncated "
            "(a complete table ends its last line with one)"
        )


def frames_bytes(frames: float, channels: int, itemsize: int) -> float:
    """Decoded size of ``frames`` x ``channels`` samples of ``itemsize`` bytes."""
    return float(frames) * max(1, channels) * itemsize if math.isfinite(frames) else math.inf
