"""Where a reader reads from: a file path or an upload's bytes, with the decoded-size limit."""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from diagnostics import trace_checks as checks


@dataclass(frozen=True)
class Source:
    """A trace file's bytes or path, its name for messages, its size limit and the flags its reader raises."""

    data: bytes | None
    path: Path | None
    label: str
    max_bytes: int = checks.DEFAULT_MAX_BYTES
    flags: set[str] = field(default_factory=set)

    @property
    def size(self) -> int:
        """The file's size, bytes."""
        if self.data is not None:
            return len(self.data)
        return self.path.stat().st_size if self.path is not None else 0

    def head(self, n: int) -> bytes:
        """The first ``n`` bytes."""
        if self.data is not None:
            return self.data[:n]
        if self.path is None:
            return b""
        with self.path.open("rb") as fh:
            return fh.read(n)

    def handle(self) -> Any:
        """A binary file object (the caller closes it) or the path."""
        if self.data is not None:
            return io.BytesIO(self.data)
        return self.path


Result = tuple[np.ndarray, float | None, str | None]
Reader = Callable[[Source, str | int | None], Result]

