"""Every compiled loop an extraction calls takes the arrays it is handed, whatever file the trace came from.

A compiled loop declines an array it was not compiled for (another dtype, read-only, strided) and its
numpy or JIT version runs instead, with the same numbers: no figure shows the decline, only the time
(a read-only NPY map sent the fixed-level trigger to its numpy passes: 13 against 9 ms for a 40 s
encoder trace). The traces here come from the tests' own generator, written as each format a user
uploads that is memory-mapped or read whole.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

import aotkernels
from diagnostics import _aot, extract, read_trace, sensor_config
from simulator.encoder import write_trace
from tests.aot_modules import compiled_or_skip
from tests.diagnostics.signals import FS, MIX, component_trace


def _written(trace_v: np.ndarray, path: Path) -> Path:
    if path.name.endswith("-two.npy"):  # the trace and a second channel: its column is strided in the file
        np.save(path, np.column_stack([trace_v, np.zeros_like(trace_v)]))
    elif path.suffix == ".npy":
        np.save(path, trace_v)
    elif path.suffix == ".csv":  # time and voltage columns: the reader's table is row-major, each column strided
        t = np.arange(trace_v.size) / FS
        np.savetxt(path, np.column_stack([t, trace_v]), fmt=("%.9f", "%.6f"), delimiter=",",
                   header="time_s,voltage_v", comments="")
    else:  # WAV (float32, the rate in its header) or NPZ, as `iasmon simulate` writes them
        write_trace(path, trace_v, FS)
    return path


@pytest.mark.parametrize("suffix", [".npy", "-two.npy", ".wav", ".npz", ".csv"])
@pytest.mark.parametrize(("sensor", "kernel", "trigger"), [("driven-encoder", "fixed", "fixed_changes_f4"),
                                                       ("flywheel-pickup", "trigger", "adaptive_changes_f4")])
def test_no_compiled_loop_declines_the_trace(sensor: str, kernel: str, trigger: str, suffix: str, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    compiled_or_skip(_aot, kernel, f"{kernel} kernel")
    trace, _ = component_trace(sensor, 20.0, MIX, duration_s=4.0, seed=3)
    path = _written(trace.voltage, tmp_path / f"trace{suffix}")
    channel = 0 if suffix == "-two.npy" else None
    ran: list[str] = []
    declined: list[str] = []
    real = aotkernels.call

    def watched(export: aotkernels.Export, load: Callable[[], ModuleType | None],
                args: Sequence[Any]) -> tuple[bool, Any]:
        done = real(export, load, args)
        (ran if done[0] else declined).append(export.name)  # the compiled module is there (above)
        return done

    monkeypatch.setattr(aotkernels, "call", watched)
    read = read_trace(path, sample_rate_hz=FS if suffix.endswith(".npy") else None, channel=channel)
    extract(read, sensor_config(sensor))
    assert declined == []
    if suffix == ".csv":  # text parsed to float64 samples: the trigger's float64 copy
        trigger = trigger.replace("_f4", "_f8")
    assert trigger in ran  # the trigger's compiled pass over the samples ran
