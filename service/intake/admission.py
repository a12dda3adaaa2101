"""Analyses of uploads admitted against a memory budget, and their memory given back after.

An upload is analysed in the API process that took it (its commit waits for the verdict).
Each analysis reserves its peak memory (:func:`service.pipeline.analysis.analysis_bytes`:
:data:`~service.pipeline.analysis.PEAK_BYTES_PER_SAMPLE` per sample) from the process's
:class:`AnalysisGate` *before the file is read* — the sample count its header declares
(:func:`~service.pipeline.analysis.claimed_samples`), else one per 8 bytes of file — and
again, exactly, once the trace is decoded and before the extraction. When the budget
(``IASMON_ANALYSIS_MEMORY_BYTES``, default a quarter of the machine's memory) or the number
of analyses at once (``IASMON_MAX_CONCURRENT_ANALYSES``) is taken, the upload is refused
with 503 and ``Retry-After`` (code ``analysis-busy``) and nothing is stored; a trace whose
analysis alone needs more than the whole budget is refused with 413
(``trace-exceeds-memory-budget``). The figures recomputed from a stored trace (the report
page, ``/recordings/{id}/ias`` and ``/spectrum``) are admitted by the same gate
(:func:`admitted_trace`). The scope is one API process: N processes on a machine
may use N budgets (size them so, ``docs/deployment.md``).

After an analysis that reserved more than :data:`TRIM_ABOVE_BYTES`, the C heap's free
pages are returned to the system (glibc ``malloc_trim``), so the process's resident size
falls back instead of staying at the peak — once no analysis has run for
:data:`TRIM_IDLE_S`: uploads that follow each other reuse the pages the last one freed (given
back and touched again, a 40 s trace's pages cost about 10 ms of system time in page faults).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import logging
import os
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from service.config import Settings
from service.errors import PayloadTooLarge, ServiceUnavailable
from service.pipeline import analysis

__all__ = [
    "BUSY_RETRY_AFTER_S",
    "MMAP_THRESHOLD_BYTES",
    "TRIM_ABOVE_BYTES",
    "TRIM_IDLE_S",
    "AnalysisGate",
    "Reservation",
    "admitted_trace",
    "analysis_gate",
    "gated",
    "keep_freed_heap",
    "physical_memory_bytes",
    "release_memory",
]

log = logging.getLogger(__name__)

#: ``Retry-After`` of an upload refused because the analyses take the budget, s (about one
#: analysis of a large adversarial trace on this machine).
BUSY_RETRY_AFTER_S = 15
#: Reservations above this give the C heap back to the system when they end, bytes.
TRIM_ABOVE_BYTES = 64 * 2**20
#: The heap is given back once no analysis has run for this long, s: longer than the gap between
#: uploads sent one after another, short against the minutes a quiet process then spends small.
TRIM_IDLE_S = 2.0
#: File bytes per sample assumed for a file whose header declares no count (float64).
BYTES_PER_SAMPLE_UNKNOWN = 8


def physical_memory_bytes() -> int | None:
    """The machine's physical memory, bytes (``os.sysconf``); None where it cannot be read."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def _size(n: float) -> str:
    return f"{n / 2**20:.0f} MiB" if n < 2**30 else f"{n / 2**30:.2f} GiB"


class AnalysisGate:
    """Admission of analyses in one process: at most ``budget_bytes`` reserved, ``max_concurrent`` at once.

    Parameters
    ----------
    budget_bytes : int
        Memory the analyses of this process may take together, bytes.
    max_concurrent : int
        Analyses at once.

    Attributes
    ----------
    reserved_bytes : int
        Reserved now, bytes.
    peak_reserved_bytes : int
        The most ever reserved at once, bytes.
    running : int
        Analyses admitted now.
    """

    def __init__(self, budget_bytes: int, max_concurrent: int):
        if budget_bytes <= 0 or max_concurrent < 1:
            raise ValueError("the analysis budget and concurrency must be positive")
        self.budget_bytes = int(budget_bytes)
        self.max_concurrent = int(max_concurrent)
        self.reserved_bytes = 0
        self.peak_reserved_bytes = 0
        self.running = 0
        self._lock = threading.Lock()
        self._trim_due = False  # a large analysis ended since the heap was last given back
        self._trim_timer: threading.Timer | None = None

    @contextmanager
    def admitted(self, need_bytes: int, label: str = "the trace") -> Iterator[Reservation]:
        """Reserve ``need_bytes`` for one analysis for the duration of the block.

        Raises
        ------
        service.errors.PayloadTooLarge
            413 ``trace-exceeds-memory-budget``: more than the whole budget.
        service.errors.ServiceUnavailable
            503 ``analysis-busy`` with ``Retry-After``: not now (the budget or the concurrency is taken).
        """
        res = Reservation(self, label)
        with self._lock:
            if self.running >= self.max_concurrent:
                raise ServiceUnavailable(
                    f"{self.running} analyses are running (the limit is {self.max_concurrent}); nothing was "
                    "stored, try again later", retry_after_s=BUSY_RETRY_AFTER_S, code="analysis-busy")
            self._take(res, need_bytes)
            self.running += 1
            if self._trim_timer is not None:  # this analysis reuses the pages the last one freed
                self._trim_timer.cancel()
                self._trim_timer = None
        try:
            yield res
        finally:
            with self._lock:
                self.running -= 1
                self.reserved_bytes -= res.bytes
                self._trim_due = self._trim_due or res.bytes > TRIM_ABOVE_BYTES
                if self._trim_due and self.running == 0:
                    self._trim_timer = threading.Timer(TRIM_IDLE_S, self._trim_if_idle)
                    self._trim_timer.daemon = True
                    self._trim_timer.start()
            res.bytes = 0

    def _trim_if_idle(self) -> None:
        """Give the heap back if no analysis ran since the timer started (:data:`TRIM_IDLE_S`)."""
        with self._lock:
            if self.running or not self._trim_due:
                return
            self._trim_due = False
            self._trim_timer = None
        release_memory()

    def settle(self) -> None:
        """Give the heap back now if a large analysis left it unreturned and none is running (for tests
        and benchmarks that read the resident size right after the last analysis)."""
        with self._lock:
            if self._trim_timer is not None:
                self._trim_timer.cancel()
                self._trim_timer = None
        self._trim_if_idle()

    def _take(self, res: Reservation, need_bytes: int) -> None:
        """Grow ``res`` to ``need_bytes`` (under the lock)."""
        need = int(need_bytes)
        if need > self.budget_bytes:
            raise PayloadTooLarge(
                f"{res.label} needs about {_size(need)} of memory to analyse, more than the "
                f"{_size(self.budget_bytes)} this service may use for analyses (IASMON_ANALYSIS_MEMORY_BYTES); "
                "send a shorter record", field="file", code="trace-exceeds-memory-budget")
        extra = need - res.bytes
        if extra <= 0:
            return
        if self.reserved_bytes + extra > self.budget_bytes:
            raise ServiceUnavailable(
                f"the analyses running now take {_size(self.reserved_bytes)} of the "
                f"{_size(self.budget_bytes)} memory budget; {res.label} needs {_size(need)}. Nothing was "
                "stored, try again later", retry_after_s=BUSY_RETRY_AFTER_S, code="analysis-busy")
        self.reserved_bytes += extra
        self.peak_reserved_bytes = max(self.peak_reserved_bytes, self.reserved_bytes)
        res.bytes = need


class Reservation:
    """The memory one admitted analysis holds (:meth:`AnalysisGate.admitted`)."""

    def __init__(self, gate: AnalysisGate, label: str):
        self.gate = gate
        self.label = label
        self.bytes = 0

    def need_samples(self, samples: int) -> None:
        """Hold the memory of analysing ``samples`` values (the decoded count); 503 or 413 if it cannot."""
        with self.gate._lock:
            self.gate._take(self, analysis.analysis_bytes(samples))


@functools.cache
def _gate(budget_bytes: int, max_concurrent: int) -> AnalysisGate:
    return AnalysisGate(budget_bytes, max_concurrent)


def analysis_gate(settings: Settings) -> AnalysisGate:
    """This process's gate for ``settings``' budget and concurrency (one per distinct pair)."""
    budget = settings.analysis_memory_bytes
    if budget is None:
        physical = physical_memory_bytes()
        budget = physical // 4 if physical else 2 * 2**30
    return _gate(int(budget), settings.max_concurrent_analyses)


Analyse = Callable[..., analysis.AnalysisResult]


@contextmanager
def admitted_trace(gate: AnalysisGate, path: Path, label: str = "the trace") -> Iterator[Callable[[int], None]]:
    """Hold ``gate``'s memory for analysing the trace file ``path``; yields the ``admit`` callback.

    Reserved before the file is read (the header's sample count, else one sample per 8 bytes);
    the callback, given the decoded count before the extraction, makes the reservation exact.
    """
    claimed = analysis.claimed_samples(path)
    if claimed is None:
        claimed = Path(path).stat().st_size // BYTES_PER_SAMPLE_UNKNOWN
    with gate.admitted(analysis.analysis_bytes(claimed), label) as res:
        yield res.need_samples


def gated(analyse: Analyse, gate: AnalysisGate) -> Analyse:
    """``analyse`` admitted by ``gate`` (:func:`admitted_trace`)."""

    def run(path: Path, **kw: Any) -> analysis.AnalysisResult:
        label = repr(kw["filename"]) if kw.get("filename") else "the uploaded trace"
        with admitted_trace(gate, path, label) as admit:
            return analyse(path, admit=admit, **kw)

    return run


@functools.cache
def _libc() -> Any:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        libc.malloc_trim  # noqa: B018  # glibc's: the functions used here exist
        libc.mallopt  # noqa: B018
    except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to call
        return None
    return libc


def _malloc_trim() -> Callable[[int], int] | None:
    libc = _libc()
    return None if libc is None else libc.malloc_trim


#: glibc ``mallopt`` parameters (``malloc.h``).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Blocks at least this large are mapped and unmapped one by one, bytes: glibc's largest setting
#: (half its 64 MiB heap), above a 40 s, 102.4 kHz trace in float64 (31.25 MiB).
MMAP_THRESHOLD_BYTES = 32 * 2**20


def keep_freed_heap(limit_bytes: int) -> bool:
    """Let this process's C heap keep up to ``limit_bytes`` of freed memory (glibc ``mallopt``); False
    if unavailable.

    By default glibc maps an analysis's large arrays one by one and hands freed heap back to the
    system at once, so every upload's analysis faults its pages in afresh (about 5000 page
    faults, 10–15 ms of system time, for a 40 s trace; ``benchmarks/bench_upload_path.py``).
    Kept, the next analysis reuses them; :class:`AnalysisGate` gives them back once the
    process is idle (:data:`TRIM_IDLE_S`). Call once, at start.
    """
    libc = _libc()
    if libc is None:
        return False
    libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    libc.mallopt(_M_TRIM_THRESHOLD, int(min(limit_bytes, 2**31 - 1)))
    return True


def release_memory() -> bool:
    """Give the C heap's free pages back to the system (glibc ``malloc_trim(0)``); False if unavailable."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
