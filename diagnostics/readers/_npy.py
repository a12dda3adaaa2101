"""NumPy ``.npy`` arrays (memory-mapped from a path) and ``.npz`` archives of named arrays."""

from __future__ import annotations

import io
import math
import threading
from typing import Any

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import ChannelError, TruncatedTraceError
from diagnostics.readers._channels import from_named, select_channel, split_columns
from diagnostics.readers._source import Result, Source

#: numpy reads an NPY header with ``ast.literal_eval``. CPython 3.11 keeps the depth counter of the
#: AST it builds per interpreter, not per thread, so two threads reading headers at once can fail
#: with "AST constructor recursion depth mismatch" (seen: four concurrent uploads of valid files,
#: one answered 422 "not a readable NPY file"). Headers are read one at a time.
_HEADER_LOCK = threading.Lock()


def npy_claim(fh: Any, label: str, what: str, max_bytes: int, present: int | None) -> float:
    """Check an NPY header (``fh`` at its start) against ``max_bytes`` and the bytes present."""
    start = fh.tell()
    with _HEADER_LOCK:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, _fortran, dtype = np.lib.format.read_array_header_2_0(fh)
    header = fh.tell() - start
    claimed = float(math.prod(int(d) for d in shape)) * dtype.itemsize
    checks.check_claim(claimed, None if present is None else present - header, max_bytes,
                       label, what)
    return claimed


def read_npy(src: Source, channel: str | int | None) -> Result:
    with (io.BytesIO(src.data) if src.data is not None else open(src.path or "", "rb")) as fh:
        npy_claim(fh, src.label, "the array", src.max_bytes, src.size)
    with _HEADER_LOCK:  # np.load reads the header again
        if src.path is not None:
            # copy-on-write: the file is never written, and the array is writeable, as the compiled
            # loops (``diagnostics._aot``) take their arrays; read-only, the trigger ran its numpy passes
            arr = np.load(src.path, mmap_mode="c", allow_pickle=False)
        else:
            arr = np.load(io.BytesIO(src.data or b""), allow_pickle=False)
    cols = split_columns(arr, "")
    if len(cols) == 1:
        if channel not in (None, 0, "0"):
            raise ChannelError(f"{src.label}: a single-channel array has no channel {channel!r}")
        return next(iter(cols.values())), None, None
    if isinstance(channel, str) and channel.isdigit():
        channel = int(channel)
    name, arr1 = select_channel(cols, channel, src.label)
    return arr1, None, name


def read_npz(src: Source, channel: str | int | None) -> Result:
    import zipfile

    handle = src.handle()
    total = 0.0
    try:
        zf = zipfile.ZipFile(handle)
    except zipfile.BadZipFile as exc:
        if src.head(4) == b"PK\x03\x04":  # a local file header, but no end of the archive: it was cut
            raise TruncatedTraceError(
                f"{src.label}: the NPZ archive has no central directory at its end: the file is truncated"
            ) from exc
        raise
    with zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            with zf.open(info) as member:
                head = io.BytesIO(member.read(65536))
            what = f"array {info.filename[:-4]!r}"
            total += npy_claim(head, src.label, what, src.max_bytes, info.file_size)
            checks.check_claim(total, None, src.max_bytes, src.label, f"{what} with the others")
    handle = src.handle()
    with _HEADER_LOCK, np.load(handle, allow_pickle=False) as z:
        named = {k: z[k] for k in z.files}
    scalars = {k: v for k, v in named.items() if np.asarray(v).size == 1}
    return from_named(named, scalars, channel, src.label)

