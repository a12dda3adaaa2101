"""Memory of an upload's analysis: peak bytes per sample, and eight adversarial uploads at once.

1. Peak memory per sample of :func:`service.pipeline.analysis.analyse_trace` (read, extract,
   diagnose) on float64 NPY traces at 102.4 kHz: a driven-encoder square wave, a flywheel-pickup
   sine, and the adversarial case — Gaussian noise around the encoder's 3.5 V trigger level (an
   edge every few samples) of σ 0.5 and 3 V, for the encoder and the pickup. Each run in a fresh
   subprocess: the tracemalloc peak and the growth of the peak RSS over the RSS before the
   analysis, per sample. Target: every figure ≤ ``PEAK_BYTES_PER_SAMPLE`` (the constant the
   admission reserves).
2. Eight concurrent analyses of adversarial noise at the upload size limit (``--samples``)
   through one :class:`~service.intake.admission.AnalysisGate` whose budget holds three, in
   one process (threads, as the API runs them): the peak RSS growth against the budget, and
   the RSS after the last one against the RSS before (memory returned: ``malloc_trim``, which the
   gate runs once idle for ``TRIM_IDLE_S``; here at once, ``AnalysisGate.settle``).
   Target: peak growth ≤ budget; RSS after ≤ RSS before + 10 % of the budget (printed beside
   the same run without ``malloc_trim``).

Run: ``python benchmarks/bench_upload_memory.py [--sizes 1e6 4e6] [--samples 4e6]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap

_PROBE = textwrap.dedent(
    """
    import json, resource, sys, tempfile, time, tracemalloc
    from pathlib import Path
    import numpy as np
    from service.pipeline import analysis

    kind, n, std = sys.argv[1], int(float(sys.argv[2])), float(sys.argv[3])
    fs = 102400.0
    rng = np.random.default_rng(1)
    t = np.arange(n) / fs
    if kind == "encoder":
        preset, x = "driven-encoder", np.where((60 * 9.36 * t) % 1.0 < 0.5, 5.0, 0.2) + 0.01 * rng.standard_normal(n)
    elif kind == "pickup":
        preset, x = "flywheel-pickup", 2.0 * np.sin(2 * np.pi * 86 * 20.0 * t) + 0.01 * rng.standard_normal(n)
    else:
        preset = "driven-encoder" if kind == "noise-encoder" else "flywheel-pickup"
        x = 3.5 + std * rng.standard_normal(n)
    path = Path(tempfile.mkdtemp()) / "trace.npy"
    np.save(path, x)
    del x, t
    spec = analysis.SensorSpec.of_preset(preset)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # The generator's temporaries set the high-water mark: only a larger analysis peak shows in RSS.
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        analysis.analyse_trace(path, spec=spec, baseline=None, sample_rate_hz=fs)
        outcome = "analysed"
    except Exception as exc:
        outcome = exc.__class__.__name__
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    path.unlink()
    print(json.dumps({"traced": peak / n, "rss": max(0, rss - base) * 1024 / n, "s": time.perf_counter() - t0,
                      "outcome": outcome}))
    """
)

_CONCURRENT = textwrap.dedent(
    """
    import json, resource, sys, tempfile, threading
    from pathlib import Path
    import numpy as np
    from service.errors import ServiceUnavailable
    from service.intake import admission
    from service.intake.admission import AnalysisGate, gated
    from service.pipeline import analysis

    n = int(float(sys.argv[1]))
    if sys.argv[2] == "0":  # the same without giving the heap back, for comparison
        admission.release_memory = lambda: False
    def rss_now():
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
        return 0
    tmp = Path(tempfile.mkdtemp())
    paths = []
    for i in range(8):
        p = tmp / f"n{i}.npy"
        np.save(p, 3.5 + 3.0 * np.random.default_rng(i).standard_normal(n))
        paths.append(p)
    spec = analysis.SensorSpec.of_preset("driven-encoder")
    budget = 3 * analysis.analysis_bytes(n)
    gate = AnalysisGate(budget, 8)
    run = gated(analysis.analyse_trace, gate)
    before = rss_now()
    peak_base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    outcomes = []
    def one(p):
        try:
            run(p, spec=spec, baseline=None, sample_rate_hz=102400.0)
            outcomes.append("analysed")
        except ServiceUnavailable:
            outcomes.append("503")
        except Exception as exc:
            outcomes.append(exc.__class__.__name__)
    threads = [threading.Thread(target=one, args=(p,)) for p in paths]
    for t in threads: t.start()
    for t in threads: t.join()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    gate.settle()  # the heap is given back once the gate is idle (TRIM_IDLE_S); here, now
    after = rss_now()
    print(json.dumps({"budget": budget, "peak_growth": max(0, peak - max(peak_base, before)),
                      "reserved_peak": gate.peak_reserved_bytes, "before": before, "after": after,
                      "outcomes": sorted(outcomes)}))
    """
)


def _run(code: str, *args: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> int:
    from service.pipeline.analysis import PEAK_BYTES_PER_SAMPLE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["1e6", "4e6"], help="samples per trace of part 1")
    ap.add_argument("--samples", default="4e6", help="samples of each of the eight traces of part 2")
    args = ap.parse_args()
    print(f"1. peak memory per sample of analyse_trace (target <= {PEAK_BYTES_PER_SAMPLE} B/sample)")
    worst = 0.0
    cases = [("encoder", "0"), ("pickup", "0"), ("noise-encoder", "0.5"), ("noise-encoder", "3"),
             ("noise-pickup", "0.5"), ("noise-pickup", "3")]
    for kind, std in cases:
        for n in args.sizes:
            r = _run(_PROBE, kind, n, std)
            traced, rss = float(r["traced"]), float(r["rss"])  # type: ignore[arg-type]
            worst = max(worst, traced, rss)
            label = f"{kind} (sigma {std} V)" if kind.startswith("noise") else kind
            print(f"   {label:26s} {float(n):>10.0f} samples: traced {traced:5.1f} B, RSS {rss:5.1f} B "
                  f"per sample, {float(r['s']):5.1f} s ({r['outcome']})")  # type: ignore[arg-type]
    print(f"   worst {worst:.1f} B/sample: {'OK' if worst <= PEAK_BYTES_PER_SAMPLE else 'OVER THE CONSTANT'}")
    untrimmed = _run(_CONCURRENT, args.samples, "0")
    r = _run(_CONCURRENT, args.samples, "1")
    budget, growth = int(r["budget"]), int(r["peak_growth"])  # type: ignore[call-overload]
    before, after = int(r["before"]), int(r["after"])  # type: ignore[call-overload]
    print(f"2. eight concurrent adversarial analyses of {float(args.samples):.0f} samples, budget for three "
          f"({budget / 2**20:.0f} MiB): outcomes {r['outcomes']}")
    print(f"   peak RSS growth {growth / 2**20:.0f} MiB (target <= {budget / 2**20:.0f} MiB): "
          f"{'OK' if growth <= budget else 'OVER'}; reserved at most {int(r['reserved_peak']) / 2**20:.0f} MiB")  # type: ignore[call-overload]
    print(f"   RSS before {before / 2**20:.0f} MiB, after {after / 2**20:.0f} MiB (target <= "
          f"{(before + budget / 10) / 2**20:.0f} MiB): {'OK' if after <= before + budget / 10 else 'NOT RETURNED'}; "
          f"without malloc_trim {int(untrimmed['after']) / 2**20:.0f} MiB after "  # type: ignore[call-overload]
          f"{int(untrimmed['before']) / 2**20:.0f} MiB")  # type: ignore[call-overload]
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
