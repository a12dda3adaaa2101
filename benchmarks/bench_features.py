"""Benchmark: ripple index + rule engine for a 40 s IAS record.

The issue's target is ``iasmon diagnose`` on a 40 s trace in ≤ 0.5 s, of
which extraction (issue 4) takes its own ≤ 50 ms; this script times the
feature and rule part on uniformly sampled IAS at several rates, with one
real FFT of the same length timed in the same run as the reference.

Run: ``python benchmarks/bench_features.py``
"""

from __future__ import annotations

import statistics
import sys
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import fft as sfft

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.features import features_from_ias
from diagnostics.rules import diagnose

CRANK_HZ = 20.0
DURATION_S = 40.0
BUDGET_S = 0.5 - 0.05  # diagnose target less the extraction target
RUNS = 5


def _median_time(fn: Callable[[], object]) -> float:
    return statistics.median(timeit.repeat(fn, setup="gc.enable()", number=1, repeat=RUNS))


def _ias(fs: float) -> np.ndarray:
    rng = np.random.default_rng(0)
    u = CRANK_HZ * np.arange(int(DURATION_S * fs)) / fs
    x = 3400.0 + 110.0 * np.cos(np.pi * u) + 20.0 * np.cos(2 * np.pi * u + 1.0)
    return x + 0.5 * rng.standard_normal(u.size)


def main() -> None:
    bands = {name: Band(0.0, 1e3, 1.0, 1.0, 20) for name in ("0.5x", "5fd")}
    bands["ripple_index"] = Band(-0.01, 0.01, 0.0, 0.005, 20)
    baseline = Baseline(asset="bench", sensor="driven-encoder",
                        grid=(GridPoint(10.0, bands), GridPoint(40.0, bands)),
                        provenance=Provenance(source="simulation", seed=0))
    comps = {"0.5x": 110.0, "5fd": 1.9}
    print(f"ripple index + diagnose, {DURATION_S:g} s IAS at f = {CRANK_HZ:g} Hz, "
          f"median of {RUNS} runs")
    print(f"{'IAS rate':>10} {'limit':>10} {'samples':>9} {'features':>10} {'rfft ref':>9} "
          f"{'ratio':>6} {'budget':>8}")
    for fs, limit in ((5_000.0, None), (10_000.0, None), (10_000.0, 15 * CRANK_HZ * 22 / 47),
                      (51_200.0, None), (51_200.0, 15 * CRANK_HZ * 22 / 47)):
        x = _ias(fs)
        t_feat = _median_time(lambda x=x, fs=fs, limit=limit: diagnose(
            features_from_ias(CRANK_HZ, comps, x, fs, ripple_max_hz=limit), baseline))
        t_ref = _median_time(lambda x=x: sfft.rfft(x))
        ok = "ok" if t_feat <= BUDGET_S else "OVER"
        lim = "0.9 Nyq" if limit is None else f"{limit:.0f} Hz"
        print(f"{fs:>10.0f} {lim:>10} {x.size:>9d} {1e3 * t_feat:>8.1f}ms {1e3 * t_ref:>7.1f}ms "
              f"{t_feat / t_ref:>6.1f} {ok:>8}")
    print(f"target: features + rules within the {1e3 * BUDGET_S:.0f} ms left of the 0.5 s "
          "diagnose budget after extraction")


if __name__ == "__main__":
    main()
