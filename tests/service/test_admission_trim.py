"""The analysis gate gives the C heap back once idle, not between uploads that follow each other."""

from __future__ import annotations

import threading
import time

import pytest

from service.intake import admission
from service.intake.admission import TRIM_ABOVE_BYTES, AnalysisGate

LARGE = TRIM_ABOVE_BYTES + 1


@pytest.fixture
def trims(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """The times ``release_memory`` was called, with a short idle delay."""
    calls: list[float] = []
    monkeypatch.setattr(admission, "TRIM_IDLE_S", 0.2)

    def release() -> bool:
        calls.append(time.monotonic())
        return True

    monkeypatch.setattr(admission, "release_memory", release)
    return calls


def test_back_to_back_analyses_trim_once_after_idle(trims: list[float]) -> None:
    gate = AnalysisGate(10 * LARGE, 2)
    for _ in range(3):  # each starts well within the idle delay of the last one's end
        with gate.admitted(LARGE):
            pass
    assert trims == []
    ended = time.monotonic()
    deadline = ended + 5.0
    while not trims and time.monotonic() < deadline:
        time.sleep(0.02)
    assert len(trims) == 1
    assert trims[0] - ended >= 0.2 - 0.02
    time.sleep(0.4)
    assert len(trims) == 1  # one trim for the whole run


def test_no_trim_while_an_analysis_runs(trims: list[float]) -> None:
    gate = AnalysisGate(10 * LARGE, 2)
    release = threading.Event()

    def long_one() -> None:
        with gate.admitted(LARGE):
            release.wait(5)

    with gate.admitted(LARGE):
        t = threading.Thread(target=long_one)
        t.start()
        time.sleep(0.05)
    time.sleep(0.5)  # the first ended long ago, but the second still runs
    assert trims == []
    release.set()
    t.join()
    gate.settle()
    assert len(trims) == 1


def test_small_analyses_never_trim(trims: list[float]) -> None:
    gate = AnalysisGate(10 * LARGE, 2)
    with gate.admitted(TRIM_ABOVE_BYTES):
        pass
    gate.settle()
    time.sleep(0.4)
    assert trims == []


def test_settle_trims_now(trims: list[float]) -> None:
    gate = AnalysisGate(10 * LARGE, 2)
    with gate.admitted(LARGE):
        pass
    gate.settle()
    assert len(trims) == 1
    time.sleep(0.4)
    assert len(trims) == 1  # the timer was cancelled
