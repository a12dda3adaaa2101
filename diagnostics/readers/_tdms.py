"""NI TDMS files: channels ``group/channel``, the rate from ``wf_increment``."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import InvalidTraceError, TruncatedTraceError
from diagnostics.readers._channels import select_channel
from diagnostics.readers._names import is_time_name
from diagnostics.readers._rates import rate_from_scalars
from diagnostics.readers._source import Result, Source


def read_tdms(src: Source, channel: str | int | None) -> Result:
    from nptdms import TdmsFile

    # the segments' lead-ins say how long the file is: a shorter one was cut (npTDMS would
    # read what is left of the last segment and warn)
    with (io.BytesIO(src.data) if src.data is not None else open(src.path or "", "rb")) as fh:
        claim = checks.tdms_segments_claim(fh, src.size)
    if claim is not None and claim[0] > claim[1]:
        raise TruncatedTraceError(
            f"{src.label}: the TDMS file's segments end at "
            + ("an unfinished segment" if claim[0] == float("inf") else f"byte {int(claim[0])}")
            + f" but the file has {claim[1]} bytes: the file is truncated"
        )
    meta = TdmsFile.read_metadata(src.handle())
    claimed = 0.0
    for group in meta.groups():
        for ch in group.channels():
            itemsize = getattr(getattr(ch, "dtype", None), "itemsize", 8) or 8
            claimed += float(len(ch)) * itemsize
            checks.check_claim(claimed, None, src.max_bytes, src.label,
                               f"channel {group.name}/{ch.name}")
    handle = src.handle()
    tdms = TdmsFile.read(handle)
    chans: dict[str, Any] = {}
    for group in tdms.groups():
        for ch in group.channels():
            if ch.data_type is not None and len(ch) >= 2:
                chans[f"{group.name}/{ch.name}"] = ch
    candidates = {k: v for k, v in chans.items() if not is_time_name(k.rsplit("/", 1)[-1])}
    name, ch = select_channel(candidates, channel, src.label)
    data = np.asarray(ch[:])
    if data.dtype.kind not in "fiu":
        raise InvalidTraceError(f"{src.label}: channel {name!r} is not numeric ({data.dtype})")
    inc = ch.properties.get("wf_increment")
    rate = 1.0 / float(inc) if inc is not None and float(inc) > 0 else None
    if rate is None:
        rate = rate_from_scalars(dict(ch.properties))
    return data, rate, None if len(candidates) == 1 else name

