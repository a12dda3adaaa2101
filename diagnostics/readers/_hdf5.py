"""HDF5 files: numeric datasets by path, the rate from attributes, scalars or a time dataset."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.readers._channels import select_channel, split_columns
from diagnostics.readers._names import is_time_name
from diagnostics.readers._rates import rate_from_scalars, rate_from_time
from diagnostics.readers._source import Result, Source


def h5_claim(ds: Any, src: Source, name: str) -> None:
    """Check a dataset's decoded size (fill-value and compressed ones included) before reading."""
    claimed = float(math.prod(int(d) for d in ds.shape)) * ds.dtype.itemsize
    present: float | None = None
    if ds.chunks is None and ds.compression is None:
        offset = ds.id.get_offset()
        if offset is not None:
            present = float(src.size - offset)
    checks.check_claim(claimed, present, src.max_bytes, src.label, f"dataset {name!r}")


def read_hdf5(src: Source, channel: str | int | None) -> Result:
    import h5py

    handle = src.handle()
    with h5py.File(handle, "r") as f:
        datasets: dict[str, Any] = {}
        scalars: dict[str, Any] = {k: v for k, v in f.attrs.items()}

        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiu":
                if obj.size is None:
                    return
                if obj.size == 1:
                    scalars.setdefault(name.rsplit("/", 1)[-1], obj[()])
                elif obj.size >= 2:
                    datasets[name] = obj

        f.visititems(visit)
        candidates = {
            k: v for k, v in datasets.items() if not is_time_name(k.rsplit("/", 1)[-1])
        }
        lazy: dict[str, Any] = {}
        for key, ds in candidates.items():
            if ds.ndim == 2 and 1 not in ds.shape:
                h5_claim(ds, src, key)
                lazy.update(split_columns(ds[()], key))
            elif ds.ndim <= 2:
                lazy[key] = ds
        name, ds = select_channel(lazy, channel, src.label)
        if hasattr(ds, "id"):
            h5_claim(ds, src, name)
        voltage = np.asarray(ds[()] if hasattr(ds, "id") else ds).reshape(-1)
        attrs: dict[str, Any] = {}
        if hasattr(ds, "attrs"):
            attrs.update(ds.attrs.items())
            attrs.update({k: v for k, v in ds.parent.attrs.items() if k not in attrs})
        rate = rate_from_scalars(attrs) or rate_from_scalars(scalars)
        if rate is None:
            times = [v for k, v in datasets.items() if is_time_name(k.rsplit("/", 1)[-1])]
            for t in times:
                if t.size == voltage.size:
                    h5_claim(t, src, t.name)
                    rate = rate_from_time(t[()], src.label, t.name.rsplit("/", 1)[-1])
                    break
        chan = None if len(lazy) == 1 else name
    return voltage, rate, chan

