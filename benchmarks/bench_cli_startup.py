"""Start-up time of the ``iasmon`` commands, each against ``python -c "import numpy"`` in the same run.

Every figure is a whole command in a new process (the console script of this venv), timed from
start to exit: the median wall time of REPEATS runs and, in brackets, the median CPU time (user +
system) of the process, which moves less when the machine is shared. The runs are interleaved (one
of each figure per round, after one unmeasured round that fills the caches), so that a burst of load
hits every figure alike; the ratio of each to ``python -c "import numpy"`` (the floor of any command
that computes) is what the targets are about. A ratio passes when both its wall and its CPU ratio
meet it: on a loaded machine (2 cores, load 20) the wall time of a short process is mostly its wait
for a core, and the wall ratios then fall towards 1 whatever the command does. The simulate figure
passes on its CPU time, which is the wall time of an idle machine for a process of one thread:

| figure | target |
|---|--:|
| ``iasmon extract TRACE --json`` ÷ numpy | ≤ 1.5 |
| ``iasmon diagnose TRACE --baseline B --json`` ÷ numpy | ≤ 1.7 |
| ``iasmon --help`` ÷ numpy | ≤ 2 |
| ``iasmon simulate --speed-hz 20 --duration-s 2 --trace-out x.wav --quiet``, whole | ≤ 0.35 s |

TRACE is 4 s of the paper's machine at 20 Hz through the driven encoder (``iasmon simulate
--trace-out``, 102.4 kHz WAV), B a baseline of 4 variants at 20 Hz (``iasmon baseline simulate``),
both made once at the start. Beside the targets, as information: ``iasmon extract --help``, the
extract command with the BLAS thread pool that main() now avoids (``OPENBLAS_NUM_THREADS`` set to
the core count, as numpy starts it by default), and, with ``--alternatives``, what the option parsing
costs: the same ``extract`` (its 14 options, one BLAS thread) as the iasmon command (click, with the
lazy loading of ``service.cli``), as a bare click script, with argparse and with no option parsing
at all, each doing the same extraction and JSON and, as ``service.cli.main`` does, ``gc.freeze()``
before exit; and ``import click`` alone. Each prints through ``service.cli._common.echo_json``, so
each imports click with the CLI package: "no CLI" is the command without option parsing, not without
click's import. (The CLI was on typer until 2026-12: typer 0.29, with the pydantic type adapters it
builds for every option, cost about 100 ms more than click at start-up, which is why it went.)

The children run without ``PYTHONDONTWRITEBYTECODE`` (the first round writes the project's
bytecode caches, as any installed copy has them): a process that compiles every module from source
measures the compiler, not the start-up.

Run: ``nice -n 10 .venv/bin/python benchmarks/bench_cli_startup.py [--repeats N] [--alternatives]``
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IASMON = Path(sys.executable).with_name("iasmon")
REPEATS = 7
#: Ratio to ``python -c "import numpy"`` (wall time) of each command with a relative target.
RATIO_TARGETS = {"extract --json": 1.5, "diagnose --json": 1.7, "--help": 2.0}
#: Whole wall time of ``simulate --duration-s 2 --trace-out``, s.
SIMULATE_TARGET_S = 0.35

#: The extract command's options declared with click in one script, without iasmon's CLI package.
_CLICK_EXTRACT = '''
import sys
from pathlib import Path
import click

@click.command("extract")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--sensor", default="driven-encoder")
@click.option("--pulses-per-rev", type=int)
@click.option("--threshold-v", type=float)
@click.option("--adaptive-threshold", is_flag=True)
@click.option("--hysteresis-v", type=float)
@click.option("--crank-ratio", type=float)
@click.option("--sample-rate-hz", type=float)
@click.option("--channel")
@click.option("--scale-v", type=click.FloatRange(min=0.0))
@click.option("--calibration", type=click.Path(path_type=Path))
@click.option("--ias-out", type=click.Path(path_type=Path))
@click.option("--order-map", "order_map", type=click.Path(path_type=Path))
@click.option("--json", "json_out", is_flag=True)
def extract_cmd(file, sensor, sample_rate_hz, scale_v, **_):
    from diagnostics import extract, read_trace, sensor_config
    from service.cli._common import echo_json
    trace = read_trace(file, sample_rate_hz=sample_rate_hz, scale_v=scale_v)
    echo_json(extract(trace, sensor_config(sensor)).to_dict())
    import gc
    gc.freeze()

extract_cmd(sys.argv[1:])
'''
#: The same with argparse.
_ARGPARSE_EXTRACT = '''
import argparse, sys
from pathlib import Path
p = argparse.ArgumentParser("iasmon extract")
p.add_argument("file", type=Path)
p.add_argument("--sensor", default="driven-encoder")
p.add_argument("--pulses-per-rev", type=int)
for name in ("--threshold-v", "--hysteresis-v", "--crank-ratio", "--sample-rate-hz", "--scale-v"):
    p.add_argument(name, type=float)
p.add_argument("--adaptive-threshold", action="store_true")
p.add_argument("--channel")
for name in ("--calibration", "--ias-out", "--order-map"):
    p.add_argument(name, type=Path)
p.add_argument("--json", action="store_true")
a = p.parse_args(sys.argv[1:])
from diagnostics import extract, read_trace, sensor_config
from service.cli._common import echo_json
trace = read_trace(a.file, sample_rate_hz=a.sample_rate_hz, scale_v=a.scale_v)
echo_json(extract(trace, sensor_config(a.sensor)).to_dict())
import gc
gc.freeze()
'''
#: The same extraction and JSON with no option parsing at all: the floor of any CLI library.
_NO_CLI_EXTRACT = '''
import sys
from pathlib import Path
from diagnostics import extract, read_trace, sensor_config
from service.cli._common import echo_json
echo_json(extract(read_trace(Path(sys.argv[1])), sensor_config("driven-encoder")).to_dict())
import gc
gc.freeze()
'''

Run = tuple[list[str], dict[str, str]]


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, **extra}


def _time(run: Run, cwd: Path) -> tuple[float, float]:
    """Wall time of one process from start to exit, and the CPU time (user + system) it used, s."""
    argv, env = run
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env(env), cwd=cwd)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _inputs(folder: Path) -> tuple[Path, Path]:
    """The trace and the baseline of the extract and diagnose figures, made with the CLI."""
    trace, baseline = folder / "trace.wav", folder / "baseline.json"
    subprocess.run([str(IASMON), "simulate", "--speed-hz", "20", "--duration-s", "4", "--trace-out", str(trace),
                    "--quiet"], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([str(IASMON), "baseline", "simulate", "--speeds-hz", "20", "--variants", "4", "--duration-s", "4",
                    "--out", str(baseline), "--quiet"], check=True, stdout=subprocess.DEVNULL)
    return trace, baseline


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--alternatives", action="store_true",
                    help="also time extract as a bare click script, with argparse, with no CLI")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        trace, baseline = _inputs(folder)
        py, ias = sys.executable, str(IASMON)
        cores = str(os.cpu_count() or 1)
        runs: dict[str, Run] = {
            "numpy": ([py, "-c", "import numpy"], {}),
            "extract --json": ([ias, "extract", str(trace), "--json"], {}),
            "diagnose --json": ([ias, "diagnose", str(trace), "--baseline", str(baseline), "--json"], {}),
            "--help": ([ias, "--help"], {}),
            "extract --help": ([ias, "extract", "--help"], {}),
            "simulate --trace-out": ([ias, "simulate", "--speed-hz", "20", "--duration-s", "2", "--trace-out",
                                      str(folder / "x.wav"), "--quiet"], {}),
            "extract, BLAS pool": ([ias, "extract", str(trace), "--json"], {"OPENBLAS_NUM_THREADS": cores}),
        }
        if args.alternatives:
            one = {"OPENBLAS_NUM_THREADS": "1"}
            runs |= {
                "extract via iasmon (click)": ([ias, "extract", str(trace), "--json"], one),
                "extract via a click script": ([py, "-c", _CLICK_EXTRACT, str(trace), "--json"], one),
                "extract via argparse": ([py, "-c", _ARGPARSE_EXTRACT, str(trace), "--json"], one),
                "extract, no CLI": ([py, "-c", _NO_CLI_EXTRACT, str(trace)], one),
                "import click": ([py, "-c", "import click"], {}),
            }
        load_before = os.getloadavg()
        for run in runs.values():
            _time(run, ROOT)  # writes the bytecode caches, fills the page cache and numba's
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
        for _ in range(args.repeats):
            for name, run in runs.items():
                times[name].append(_time(run, ROOT))
    wall = {name: statistics.median(w for w, _ in v) for name, v in times.items()}
    cpu = {name: statistics.median(c for _, c in v) for name, v in times.items()}
    load_after = os.getloadavg()
    print(f"machine load (1, 5, 15-minute averages) before: {', '.join(f'{x:.1f}' for x in load_before)}; "
          f"after: {', '.join(f'{x:.1f}' for x in load_after)}; {os.cpu_count()} cores")
    print(f"medians of {args.repeats} interleaved runs; wall ms (CPU ms); ratios to python -c 'import numpy'\n")
    ref_w, ref_c = wall["numpy"], cpu["numpy"]
    ok = True
    print(f"{'figure':<30} {'wall ms':>8} {'(CPU ms)':>9} {'ratio':>6} {'CPU ratio':>9}  target")
    for name in runs:
        line = (f"{name:<30} {wall[name] * 1e3:8.1f} ({cpu[name] * 1e3:7.1f}) {wall[name] / ref_w:6.2f} "
                f"{cpu[name] / ref_c:9.2f}")
        if name in RATIO_TARGETS:
            met = max(wall[name] / ref_w, cpu[name] / ref_c) <= RATIO_TARGETS[name]
            ok &= met
            line += f"  <= {RATIO_TARGETS[name]:g}x numpy  {'PASS' if met else 'MISS'}"
        elif name == "simulate --trace-out":
            met = cpu[name] <= SIMULATE_TARGET_S
            ok &= met
            line += f"  <= {SIMULATE_TARGET_S * 1e3:.0f} ms whole  {'PASS' if met else 'MISS'}"
        elif name == "numpy":
            line += "  (the reference)"
        print(line)
    print("\nverdicts: a ratio passes when both its wall and its CPU ratio meet the target (a loaded machine "
          "stretches the wall times\nof short processes unevenly); the simulate figure passes on its CPU time, "
          "the wall time of an idle machine for a\nprocess of one thread (its wall time here includes the wait "
          "for a core)")
    print("\nall start-up targets met" if ok else "\nSTART-UP TARGETS MISSED")
    return 0


if __name__ == "__main__":
    sys.exit(main())
