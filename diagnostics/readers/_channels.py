"""Choosing the voltage channel among a file's named arrays (NPZ, MAT, HDF5, TDMS, CSV columns)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from diagnostics.errors import ChannelError, InvalidTraceError
from diagnostics.readers._names import VOLTAGE_KEYS, is_time_name, norm_name, strip_unit
from diagnostics.readers._rates import rate_from_scalars, rate_from_time
from diagnostics.readers._source import Result


def select_channel(
    arrays: Mapping[str, Any],
    channel: str | int | None,
    label: str,
    *,
    loader: Callable[[Any], np.ndarray] = np.asarray,
) -> tuple[str, Any]:
    """Pick the voltage channel among named arrays (time arrays and scalars excluded)."""
    names = list(arrays)
    if not names:
        raise InvalidTraceError(f"{label}: the file holds no numeric arrays")
    if isinstance(channel, str):
        if channel in arrays:
            return channel, arrays[channel]
        by_base = [n for n in names if n.rsplit("/", 1)[-1] == channel]
        if len(by_base) == 1:
            return by_base[0], arrays[by_base[0]]
        by_norm = [n for n in names if norm_name(n.rsplit("/", 1)[-1]) == norm_name(channel)]
        if len(by_norm) == 1:
            return by_norm[0], arrays[by_norm[0]]
        raise ChannelError(f"{label}: no channel {channel!r}; channels: {', '.join(names)}")
    if channel is not None:
        if isinstance(channel, bool) or not isinstance(channel, int | np.integer):
            raise ChannelError(f"channel must be a name or an index, got {channel!r}")
        if not 0 <= int(channel) < len(names):
            raise ChannelError(
                f"{label}: channel index {channel} out of range; {len(names)} channel(s): "
                f"{', '.join(names)}"
            )
        name = names[int(channel)]
        return name, arrays[name]
    if len(names) == 1:
        return names[0], arrays[names[0]]
    preferred = [n for n in names if strip_unit(n.rsplit("/", 1)[-1]) in VOLTAGE_KEYS]
    if len(preferred) == 1:
        return preferred[0], arrays[preferred[0]]
    raise ChannelError(
        f"{label}: several channels ({', '.join(names)}); choose one (channel / --channel)"
    )


def split_columns(arr: np.ndarray, base: str) -> dict[str, np.ndarray]:
    """A 1-D array is one channel; a 2-D one has channels along its short axis."""
    if arr.ndim == 1:
        return {base: arr}
    if arr.ndim == 2:
        if 1 in arr.shape:
            return {base: arr.reshape(-1)}
        cols = arr if arr.shape[0] >= arr.shape[1] else arr.T
        return {f"{base}[{i}]" if base else str(i): cols[:, i] for i in range(cols.shape[1])}
    raise InvalidTraceError(f"array {base!r} has {arr.ndim} dimensions; a trace is 1-D or 2-D")


def from_named(
    named: Mapping[str, Any],
    scalars: Mapping[str, Any],
    channel: str | int | None,
    label: str,
) -> Result:
    """Common logic for containers of named arrays (NPZ, MAT, HDF5)."""
    times = {k: v for k, v in named.items() if is_time_name(k.rsplit("/", 1)[-1])}
    candidates: dict[str, np.ndarray] = {}
    for key, val in named.items():
        if key in times:
            continue
        arr = np.asarray(val) if not hasattr(val, "shape") else val
        if arr.ndim == 0 or arr.size < 2 or getattr(arr, "dtype", np.dtype("O")).kind not in "fiub":
            continue
        if arr.ndim > 2:
            continue
        if arr.ndim == 2 and 1 not in arr.shape:
            candidates.update(split_columns(np.asarray(arr), key))
        else:
            candidates[key] = arr
    name, arr = select_channel(candidates, channel, label)
    voltage = np.asarray(arr).reshape(-1)
    rate = rate_from_scalars(scalars)
    if rate is None and times:
        if len(times) > 1:
            times = {k: v for k, v in times.items() if np.asarray(v).size == voltage.size} or times
        tname, tval = next(iter(times.items()))
        t = np.asarray(tval).reshape(-1)
        if t.size == voltage.size:
            rate = rate_from_time(t, label, tname.rsplit("/", 1)[-1])
    chan = None if len(candidates) == 1 else name
    return voltage, rate, chan


# --------------------------------------------------------------------------- formats

