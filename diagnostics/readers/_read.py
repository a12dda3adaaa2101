"""The entry point :func:`read_trace`: the source opened, its format sniffed, decoded, checked."""

from __future__ import annotations

import importlib
import math
import os
import warnings
from pathlib import Path

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import (
    DiagnosticsError,
    InvalidTraceError,
    TraceFormatError,
    TraceNotFoundError,
    TruncatedTraceError,
)
from diagnostics.readers._rates import resolve_rate
from diagnostics.readers._sniff import EXTENSIONS, sniff_format
from diagnostics.readers._source import Reader, Result, Source
from diagnostics.readers._trace import TRACE_FORMATS, Trace

#: Format -> the private module of its reader and the reader's name in it. A reader's module is
#: imported when its format is first read (:func:`reader_of`): a command reading a WAV file loads
#: neither the CSV dialect sniffer nor the NPY, MAT, TDMS and HDF5 readers.
READERS: dict[str, tuple[str, str]] = {
    "csv": ("_csv", "read_csv"),
    "npy": ("_npy", "read_npy"),
    "npz": ("_npy", "read_npz"),
    "wav": ("_wav", "read_wav"),
    "mat": ("_mat", "read_mat"),
    "tdms": ("_tdms", "read_tdms"),
    "hdf5": ("_hdf5", "read_hdf5"),
}


def reader_of(fmt: str) -> Reader:
    """The reader of format ``fmt`` (a key of :data:`READERS`), its module imported on first use."""
    module, name = READERS[fmt]
    reader: Reader = getattr(importlib.import_module(f"{__package__}.{module}"), name)
    return reader


def read_trace(
    source: str | os.PathLike[str] | bytes,
    *,
    format: str | None = None,
    sample_rate_hz: float | None = None,
    channel: str | int | None = None,
    filename: str | None = None,
    max_bytes: int | None = None,
    scale_v: float | None = None,
) -> Trace:
    """Read one channel of a voltage trace.

    Parameters
    ----------
    source : str, path-like or bytes
        A file path, or the file's content (an upload). From bytes no path
        is ever built.
    format : str, optional
        Force a format (one of :data:`TRACE_FORMATS`); by default it is
        sniffed from the content.
    sample_rate_hz : float, optional
        Sample rate, Hz, for files that do not store one. A file that stores
        one must agree with it (relative 1e-6).
    channel : str or int, optional
        Channel name (CSV header, array/variable/dataset name, TDMS
        ``group/channel`` or the bare channel name) or 0-based index among
        the file's voltage channels. Required when there are several.
    filename : str, optional
        The original file name of ``bytes`` content: its extension is a
        format hint used only when the content is not recognised.
    max_bytes : int, optional
        Largest decoded size the file may claim, bytes (default
        :data:`~diagnostics.trace_checks.DEFAULT_MAX_BYTES`, 1 GiB; the service
        passes a multiple of its upload limit).
    scale_v : float, optional
        Volts per unit of the samples as stored: full scale of integer data
        (read as fractions of full scale), or a gain for float data.

    Returns
    -------
    Trace

    Raises
    ------
    TraceNotFoundError
        No such file.
    TraceFormatError
        Unknown format, or a file that is not valid in its format.
    MissingSampleRateError
        Neither the file nor the caller gives the sample rate.
    SampleRateConflictError
        The caller's sample rate disagrees with the file's.
    ChannelError
        Unknown channel, or a multi-channel file without a choice.
    InvalidTraceError
        Empty file, a single sample, non-numeric data.
    SampleRateRangeError
        A sample rate outside 1 kHz - 10 MHz (an ``InvalidTraceError``).
    TraceTooLargeError
        The file claims more than ``max_bytes`` of data, or a CSV line of
        more than 1024 columns.
    TruncatedTraceError
        The file holds fewer data than its header says (a ``TraceFormatError``).
    """
    _check_options(format, sample_rate_hz)
    limit = checks.DEFAULT_MAX_BYTES if max_bytes is None else int(max_bytes)
    src, fmt = _open(source, format, filename, limit)
    voltage, file_rate, chan = _decode(reader_of(fmt), fmt, src, channel)
    rate = resolve_rate(file_rate, sample_rate_hz, src.label)
    # the compiled loops take contiguous, writeable arrays: one channel of several may be a strided column
    # (of a 2-D NPY array, say) and a large CSV's table a read-only one (pandas), each copied here; a
    # contiguous, writeable trace (a copy-on-write NPY mapping included) is kept as it is
    voltage = np.require(as_float(voltage, src.label, src.flags), requirements=["C", "W"])
    if scale_v is not None:
        if not (math.isfinite(float(scale_v)) and float(scale_v) > 0):
            raise InvalidTraceError(f"scale_v must be finite and > 0, got {scale_v!r}")
        voltage = voltage * voltage.dtype.type(scale_v)
        src.flags.discard("full-scale-units")
    return Trace(voltage=voltage, sample_rate_hz=rate, channel=chan, format=fmt,
                 flags=tuple(sorted(src.flags)))


def _check_options(format: str | None, sample_rate_hz: float | None) -> None:
    """Refuse an unknown forced format and a sample rate that is not finite and > 0."""
    if format is not None and format not in TRACE_FORMATS:
        raise TraceFormatError(
            f"unknown trace format {format!r}; known formats: {', '.join(TRACE_FORMATS)}"
        )
    if sample_rate_hz is not None:
        try:
            rate_ok = math.isfinite(float(sample_rate_hz)) and float(sample_rate_hz) > 0
        except (TypeError, ValueError):
            rate_ok = False
        if not rate_ok:
            raise InvalidTraceError(
                f"sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}"
            )


def _open(source: str | os.PathLike[str] | bytes, format: str | None, filename: str | None,
          limit: int) -> tuple[Source, str]:
    """The source (bytes or an existing, non-empty regular file) and its format, forced or sniffed."""
    if isinstance(source, bytes | bytearray | memoryview):
        data = bytes(source)
        if not data:
            raise InvalidTraceError("the trace is empty (0 bytes)")
        name = filename or "upload"
        fmt = format or sniff_format(data[:4096], filename=filename)
        src = Source(data=data, path=None, label=name, max_bytes=limit)
    else:
        path = Path(os.fspath(source))
        if not path.exists():
            raise TraceNotFoundError(f"no such trace file: {path}")
        if not path.is_file():
            raise TraceNotFoundError(f"not a regular file: {path}")
        if path.stat().st_size == 0:
            raise InvalidTraceError(f"{path.name}: the file is empty (0 bytes)")
        with path.open("rb") as fh:
            head = fh.read(4096)
        fmt = format or sniff_format(head, filename=path.name)
        src = Source(data=None, path=path, label=path.name, max_bytes=limit)
    if fmt is None:
        ext = Path(src.label).suffix.lower()
        named = EXTENSIONS.get(ext)
        hint = f"; despite its {ext} name it is not a {named.upper()} file" if named else ""
        raise TraceFormatError(
            f"{src.label}: unknown trace format (not CSV, NPY, NPZ, WAV, MAT, TDMS or HDF5)"
            + hint
        )
    return src, fmt


def _decode(reader: Reader, fmt: str, src: Source, channel: str | int | None) -> Result:
    """Run the format's reader; a library's own parse error becomes a trace-format error."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return reader(src, channel)
    except DiagnosticsError:
        raise
    except (MemoryError, KeyboardInterrupt):
        raise
    except Exception as exc:  # a library's parse error: the file is not valid in that format
        text = str(exc)
        if len(text) > 200:
            text = text[:200] + "..."
        if any(w in text.lower() for w in ("truncated", "could not read bytes", "unexpected eof")):
            raise TruncatedTraceError(
                f"{src.label}: the {fmt.upper()} file is truncated ({text})"
            ) from None
        raise TraceFormatError(f"{src.label}: not a readable {fmt.upper()} file ({text})") from None


def as_float(v: np.ndarray, label: str, flags: set[str]) -> np.ndarray:
    """Float samples; integers as fractions of full scale (flagged ``full-scale-units``)."""
    if v.dtype.kind == "f":
        if v.dtype.itemsize > 8:
            return v.astype(np.float64)
        if v.dtype.itemsize < 4:
            return v.astype(np.float32)
        return v
    if v.dtype.kind in "iu":
        bits = 8 * v.dtype.itemsize - (1 if v.dtype.kind == "i" else 0)
        wide = np.float32 if v.dtype.itemsize <= 2 else np.float64
        out: np.ndarray = np.multiply(v, wide(2.0**-bits), dtype=wide)
        flags.add("full-scale-units")
        return out
    if v.dtype.kind == "b":
        return v.astype(np.float32)
    raise InvalidTraceError(f"{label}: samples are not numeric (dtype {v.dtype})")
