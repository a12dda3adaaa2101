"""MATLAB files: v5 through scipy.io, v7.3 (HDF5) through the HDF5 reader."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.readers._channels import from_named
from diagnostics.readers._hdf5 import read_hdf5
from diagnostics.readers._source import Result, Source


def read_mat(src: Source, channel: str | int | None) -> Result:
    head = (src.data or b"")[:128] if src.data is not None else mat_head(src.path)
    if head[:10] == b"MATLAB 7.3" or (len(head) > 0 and b"HDF" in head[:8]):
        return read_hdf5(src, channel)
    from scipy.io import loadmat, whosmat

    claimed = 0.0
    for var, shape, cls in whosmat(src.handle()):
        claimed += float(math.prod(int(d) for d in shape)) * _MAT_ITEMSIZE.get(cls, 8)
        checks.check_claim(claimed, None, src.max_bytes, src.label, f"variable {var!r}")
    handle = src.handle()
    mat = loadmat(handle, squeeze_me=True, mat_dtype=False)
    named = {k: v for k, v in mat.items() if not k.startswith("__") and isinstance(v, np.ndarray)}
    named.update(
        {
            k: np.asarray(v)
            for k, v in mat.items()
            if isinstance(v, int | float) and not k.startswith("__")
        }
    )
    scalars = {k: v for k, v in named.items() if np.asarray(v).size == 1}
    return from_named(named, scalars, channel, src.label)


_MAT_ITEMSIZE = {"double": 8, "single": 4, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
                 "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "logical": 1, "char": 2}


def mat_head(path: Path | None) -> bytes:
    if path is None:
        return b""
    with path.open("rb") as fh:
        return fh.read(128)

