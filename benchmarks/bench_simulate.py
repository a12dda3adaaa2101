"""Speed of the time integrator (issue: fast integrator).

Prints, all measured in this run on this machine:

- the wall time of 10 simulated seconds of the cracked coupled system at
  dt = 1e-4 with the numba kernel (median of several runs, JIT warm-up
  excluded and reported apart), end to end (``simulate``) and kernel only;
- the plain Python per-step loop (``integrate_reference``) timed on a
  shorter run and scaled per step, and the ratio;
- the largest relative difference between kernel and plain loop;
- a sweep of 6 speeds x 3 conditions x 10 s through ``simulate_many`` (both cores);
- start-up that matches the work (issue 11): the whole ``iasmon simulate
  --duration-s D --quiet`` command in a new process, median of several runs
  at D = 2 s and 22 s, its marginal cost per simulated second, and the same
  22 s command with the on-disk table cache off and with the ahead-of-time
  compiled kernel off (``IASMON_AOT=off``: numba's JIT, as before); beside
  them, as the noise reference of this run, the process time of
  ``python -c "import numpy"``, and the floor of each kernel technology (the
  cached tables through 10 steps of the kernel, nothing else);
- a sensor trace as well: the whole ``iasmon simulate --speed-hz 20
  --duration-s 2 --trace-out x.wav --quiet`` in a new process (target <= 0.35 s,
  the line of ``benchmarks/bench_cli_startup.py``), the same on numba's JIT
  (``IASMON_AOT=off``: the encoder's kernel as well as the integrator's), and a
  plain ``python -c`` script calling the library functions the command calls
  (:data:`_TRACE_LIBRARY`, the same WAV bytes, one BLAS thread as the command
  sets it): the difference is what the CLI's own start-up (its option parsing,
  its modules) adds.

The kernel figures are given for both copies of the kernel: the one compiled
ahead of time (``simulator._aot``, what a single run in the caller's thread
uses) and numba's JIT of the same source (``simulator._kernel.single``, what a
run with a progress callback uses; batches use its parallel form).

Targets: <= 0.2 s per 10 simulated seconds (>= 80x the plain loop); sweep <= 4 s;
agreement with the plain loop to 1e-6 relative; the whole 22 s simulate <= 0.6 s
and its marginal cost <= 10 ms per simulated second.

Section "machine" (issue 12): the kernel with backlash (tooth contact loss
resolved within the step) and the breathing twist-sign crack, no mean load
(both switch), 10 simulated seconds, median of several runs, against the same plain-loop baseline
measured in this run. Target >= 80x.

``python benchmarks/bench_simulate.py --startup`` runs the start-up part alone;
``--startup --before TREE`` also times the same command from another source tree
of the project (e.g. ``git archive <commit> | tar -x -C TREE``) in the same run,
interleaved, so that a before/after ratio is measured under the same load;
``--startup --before-venv VENV`` times the trace command and the library script
with another checkout's virtual environment (its own ``iasmon``, its own compiled
kernels; e.g. ``/work/main/.venv``), interleaved the same way.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from simulator import _aot, _kernel
from simulator.assembly import DrivetrainModel
from simulator.crack import CrackStiffness
from simulator.errors import UnsteadyResponseWarning
from simulator.imperfections import Imperfections
from simulator.machine import machine_inputs, static_deflection
from simulator.newmark import integrate_batch, integrate_batch_states, integrate_reference, kernel_inputs
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate, simulate_many, steady_state_initial

DT = 1e-4
STEPS = 100_000  # 10 simulated seconds
REFERENCE_STEPS = 5_000
REPEATS = 7
#: Runs per start-up figure (after one unmeasured run that fills the caches).
STARTUP_REPEATS = 7
STARTUP_TARGET_S = 0.6
MARGINAL_TARGET_S = 0.010
#: Whole ``iasmon simulate --speed-hz 20 --duration-s 2 --trace-out x.wav --quiet``, s (CPU time:
#: the wall time of an idle machine for a process of one thread, as bench_cli_startup.py judges it).
TRACE_TARGET_S = 0.35
_IASMON = Path(sys.executable).with_name("iasmon")
#: The paper's drivetrain (cached tables) through the cached numba kernel for 10 steps, nothing else:
#: what the kernel's technology (numba's import and first dispatch) costs a process.
_KERNEL_ONLY = """
import numpy as np
from simulator.assembly import DrivetrainModel
from simulator.newmark import integrate_batch, kernel_inputs
from simulator.presets import load_parameter_set
k = kernel_inputs(DrivetrainModel(load_parameter_set("paper")), 20.0)
integrate_batch([k], 1e-4, 10, 0, np.zeros((1, 8)), np.zeros((1, 8)))
"""


#: What ``iasmon simulate --speed-hz 20 --duration-s 2 --trace-out PATH --quiet`` computes, through the
#: same library calls (service/cli/simulate.py: parameters, condition, simulate, the components it reports,
#: the encoder's hole errors, synthesis, WAV), without the CLI: the same bytes in PATH (argv[1]).
_TRACE_LIBRARY = """
import sys, warnings
from diagnostics import read_components
from simulator import (ENCODER_PRESETS, SENSOR_NODE, Condition, Imperfections, SimulatorWarning,
                       encoder_geometric_errors, load_parameter_set, simulate, synthesize_trace, write_trace)
params = load_parameter_set(None)
imp = Imperfections.from_dict({})
cond = Condition(speed_hz=20.0, imperfections=imp)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", SimulatorWarning)
    r = simulate(params, cond, duration_s=2.0, dt=1e-4, warmup_s=2.0)
components = {n: read_components(r.ias_deg_s(n), r.sample_rate_hz, r.speed_hz, gear_ratio=r.ratio)
              for n in ("flywheel", "driven")}
sensor = "driven-encoder"
holes = encoder_geometric_errors(imp, ENCODER_PRESETS[sensor].pulses_per_rev)
v = synthesize_trace(r.time_s, r.absolute_angle(SENSOR_NODE[sensor]), sensor, noise_v=0.0, seed=None,
                     geometric_error_rad=holes)
write_trace(sys.argv[1], v, 102400.0)
"""
#: What ``iasmon simulate`` sets before numpy is imported (``service.cli.single_threaded_blas``): without
#: it the script would pay numpy's BLAS thread pool (~40 ms of CPU on 2 cores), which the command does not.
_ONE_BLAS_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _process_time(argv: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> tuple[float, float]:
    """Wall time of one process from start to exit, and the CPU time (user + system) it used, s.

    The child runs without ``PYTHONDONTWRITEBYTECODE`` (the unmeasured first run writes the
    project's bytecode caches, as an installed copy has them), as in ``bench_cli_startup.py``:
    a process that compiles every module from source measures the compiler, not the start-up.
    """
    inherited = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env={**inherited, **(env or {})}, cwd=cwd)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def startup(before: Path | None = None, before_venv: Path | None = None) -> bool:
    """Time the whole ``iasmon simulate`` command in new processes; print figures and targets.

    Each figure is the median wall time and, in brackets, the median CPU time of the
    process: on a machine shared with other work the CPU time is the steadier figure.
    """
    def cmd(duration_s: float) -> list[str]:
        return [str(_IASMON), "simulate", "--speed-hz", "20", "--duration-s", f"{duration_s:g}", "--quiet"]

    # The same command from another tree: its packages first on the path, run from there.
    before_cmd = [sys.executable, "-c", "import sys; from service.cli import main; sys.argv[0] = 'iasmon'; main()",
                  *cmd(22.0)[1:]]
    runs: dict[str, tuple[list[str], dict[str, str] | None, Path | None]] = {
        "numpy": ([sys.executable, "-c", "import numpy"], None, None),
        "floor": ([sys.executable, "-c", _KERNEL_ONLY], None, None),
        "2 s": (cmd(2.0), None, None),
        "22 s": (cmd(22.0), None, None),
        "22 s, no table cache": (cmd(22.0), {"IASMON_TABLE_CACHE": "off"}, None),
        "jit floor": ([sys.executable, "-c", _KERNEL_ONLY], {"IASMON_AOT": "off"}, None),
        "22 s, jit": (cmd(22.0), {"IASMON_AOT": "off"}, None),
    }
    if before is not None:
        runs["before"] = (before_cmd, {"PYTHONPATH": str(before)}, before)
    work = Path(tempfile.mkdtemp(prefix="bench-simulate-"))
    wav = {name: work / f"{name}.wav" for name in ("cli", "library", "jit", "cli before", "library before")}

    def trace_cmd(iasmon: Path, out: Path) -> list[str]:
        return [str(iasmon), "simulate", "--speed-hz", "20", "--duration-s", "2", "--trace-out", str(out), "--quiet"]

    # Run from an empty folder: ``python -c`` puts the working folder first on the path, and each
    # interpreter must import its own checkout's packages (those its venv installed).
    runs["trace"] = (trace_cmd(_IASMON, wav["cli"]), None, work)
    runs["trace, library"] = ([sys.executable, "-c", _TRACE_LIBRARY, str(wav["library"])], _ONE_BLAS_THREAD, work)
    runs["trace, jit"] = (trace_cmd(_IASMON, wav["jit"]), {"IASMON_AOT": "off"}, work)
    if before_venv is not None:
        runs["trace before"] = (trace_cmd(before_venv / "bin" / "iasmon", wav["cli before"]), None, work)
        runs["trace, library before"] = ([str(before_venv / "bin" / "python"), "-c", _TRACE_LIBRARY,
                                          str(wav["library before"])], _ONE_BLAS_THREAD, work)
    load_before = os.getloadavg()[0]
    for argv, env, cwd in runs.values():
        _process_time(argv, env, cwd)  # fills numba's and the tables' caches
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
    for _ in range(STARTUP_REPEATS):  # interleaved, so that a burst of load hits every figure alike
        for name, (argv, env, cwd) in runs.items():
            times[name].append(_process_time(argv, env, cwd))
    wall = {name: statistics.median(w for w, _ in v) for name, v in times.items()}
    cpu = {name: statistics.median(c for _, c in v) for name, v in times.items()}

    def fig(name: str) -> str:
        return f"median {wall[name] * 1e3:7.1f} ms ({cpu[name] * 1e3:6.1f} ms CPU) of {STARTUP_REPEATS}"

    marginal = (wall["22 s"] - wall["2 s"]) / 20.0
    marginal_cpu = (cpu["22 s"] - cpu["2 s"]) / 20.0
    print(f"machine load (1-minute average) before / after: {load_before:.1f} / {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores (wall times grow with it; CPU times much less)")
    print(f"noise reference: python -c 'import numpy'         {fig('numpy')}")
    print(f"floor: compiled kernel, 10 steps, nothing else    {fig('floor')}")
    print(f"floor: numba JIT (cached), 10 steps, nothing else {fig('jit floor')}")
    print(f"iasmon simulate --duration-s 2 (new process):     {fig('2 s')}")
    print(f"iasmon simulate --duration-s 22 (new process):    {fig('22 s')}"
          f"  (target <= {STARTUP_TARGET_S * 1e3:.0f} ms)")
    print(f"  the same with the table cache off:               {fig('22 s, no table cache')}")
    print(f"  the same on numba's JIT (IASMON_AOT=off):        {fig('22 s, jit')}")
    print(f"  ratios to python -c 'import numpy': 22 s {wall['22 s'] / wall['numpy']:.2f} wall, "
          f"{cpu['22 s'] / cpu['numpy']:.2f} CPU; on the JIT {wall['22 s, jit'] / wall['numpy']:.2f} wall, "
          f"{cpu['22 s, jit'] / cpu['numpy']:.2f} CPU")
    print(f"marginal cost per simulated second: {marginal * 1e3:5.1f} ms ({marginal_cpu * 1e3:5.1f} ms CPU)"
          f"  (target <= {MARGINAL_TARGET_S * 1e3:.0f} ms)")
    if before is not None:
        print(f"the same 22 s command from {before}:  {fig('before')}")
        print(f"  this tree takes {wall['22 s'] / wall['before']:.2f} of its wall time, "
              f"{cpu['22 s'] / cpu['before']:.2f} of its CPU time")
    same = {name: wav[name].read_bytes() == wav["cli"].read_bytes() for name in wav if wav[name].is_file()}
    shutil.rmtree(work, ignore_errors=True)
    trace_ok = cpu["trace"] <= TRACE_TARGET_S
    print(f"iasmon simulate --duration-s 2 --trace-out x.wav:  {fig('trace')}"
          f"  (target <= {TRACE_TARGET_S * 1e3:.0f} ms CPU: {'met' if trace_ok else 'MISSED'})")
    print(f"  the same on numba's JIT (IASMON_AOT=off):        {fig('trace, jit')}")
    print(f"  the library calls alone (python -c, no CLI):     {fig('trace, library')}")
    print(f"  left for the CLI's own start-up: {(wall['trace'] - wall['trace, library']) * 1e3:5.1f} ms wall, "
          f"{(cpu['trace'] - cpu['trace, library']) * 1e3:5.1f} ms CPU; trace files equal to the command's: "
          f"{', '.join(f'{k} {v}' for k, v in same.items() if k != 'cli')}")
    if before_venv is not None:
        print(f"the trace command of {before_venv}:  {fig('trace before')}")
        print(f"  its library calls alone:                         {fig('trace, library before')}")
        print(f"  this tree takes {wall['trace'] / wall['trace before']:.2f} of its wall time, "
              f"{cpu['trace'] / cpu['trace before']:.2f} of its CPU time; the library calls "
              f"{cpu['trace, library'] / cpu['trace, library before']:.2f} of theirs (CPU)")
    ok = wall["22 s"] <= STARTUP_TARGET_S and marginal <= MARGINAL_TARGET_S and trace_ok
    print("start-up targets met" if ok else "START-UP TARGETS MISSED")
    return ok


def _jit_times(inputs, x0, v0) -> float:
    """Median wall time of STEPS steps of numba's JIT copy of the kernel (the serial one, no threads), s."""
    def row(a):
        return np.ascontiguousarray(np.asarray(a)[None])

    args = (row(inputs.scalars), row(inputs.torque1), row(inputs.torque2), row(inputs.mesh), row(inputs.load_orders),
            row(inputs.load_amplitudes), row(inputs.breathing), DT, STEPS, 0, row(x0), row(v0),
            np.empty((1, STEPS, 8)), np.empty((1, STEPS, 8)), np.empty((1, STEPS), np.int8),
            np.empty((1, STEPS), np.int8), np.zeros((1, 1), np.int64))
    _kernel.single(*args[:8], 10, 0, *args[10:])  # compiles or loads the JIT's cache
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        _kernel.single(*args)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> int:
    # The kernel figures start from t = 0 (warmup_s=0): their records are not meant to be steady.
    warnings.simplefilter("ignore", UnsteadyResponseWarning)
    if "--startup" in sys.argv[1:]:
        args = sys.argv[1:]
        before = Path(args[args.index("--before") + 1]) if "--before" in args else None
        venv = Path(args[args.index("--before-venv") + 1]) if "--before-venv" in args else None
        startup(before, venv)
        return 0
    params = load_parameter_set("paper")
    cond = Condition(20.0, crack_stiffness_ratio=0.5)
    model = DrivetrainModel(params, crack=CrackStiffness.from_ratio(0.5, params.shaft))
    inputs = kernel_inputs(model, 20.0)
    x0, v0 = steady_state_initial(model, cond)

    t = time.perf_counter()
    integrate_batch([inputs], DT, 10, 0, x0[None], v0[None])
    warmup = time.perf_counter() - t
    compiled = _aot.compiled("newmark") is not None  # one run takes the ahead-of-time compiled kernel when there is one

    kernel_times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        integrate_batch([inputs], DT, STEPS, 0, x0[None], v0[None])
        kernel_times.append(time.perf_counter() - t)
    e2e_times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        simulate(params, cond, duration_s=10.0, warmup_s=0.0, dt=DT)
        e2e_times.append(time.perf_counter() - t)

    ref_times = []
    for _ in range(3):
        t = time.perf_counter()
        _xr, vr, _ = integrate_reference(model, inputs, DT, REFERENCE_STEPS, x0, v0)
        ref_times.append(time.perf_counter() - t)
    ref_per_step = statistics.median(ref_times) / REFERENCE_STEPS
    ref_10s = ref_per_step * STEPS
    _xk, vk, _ = integrate_batch([inputs], DT, REFERENCE_STEPS, 0, x0[None], v0[None])
    rel = float(np.max(np.abs(vk[0] - vr)) / np.max(np.abs(vr)))

    speeds = [20.0, 24.0, 28.0, 32.0, 36.0, 40.0]
    conds = []
    for s in speeds:
        conds += [Condition(s), Condition(s, misfire_cylinder=1), Condition(s, crack_stiffness_ratio=0.5)]
    simulate_many(params, conds[:2], duration_s=0.01, warmup_s=0.0)
    sweep_times = []
    for _ in range(3):
        t = time.perf_counter()
        simulate_many(params, conds, duration_s=10.0, warmup_s=0.0)
        sweep_times.append(time.perf_counter() - t)

    k_med, e_med, s_med = (statistics.median(v) for v in (kernel_times, e2e_times, sweep_times))
    j_med = _jit_times(inputs, x0, v0)
    print(f"first call (build or cache load): {warmup:.2f} s; one run takes "
          f"{'the ahead-of-time compiled kernel' if compiled else 'numba JIT (no compiled kernel here)'}")
    print(f"kernel, 10 simulated s, cracked system:   median {k_med * 1e3:7.1f} ms of {REPEATS}  (target <= 200 ms)")
    print(f"  numba's JIT of the same kernel:         median {j_med * 1e3:7.1f} ms of {REPEATS}  (target <= 200 ms)")
    print(f"simulate() end to end, 10 simulated s:    median {e_med * 1e3:7.1f} ms of {REPEATS}")
    print(f"plain Python loop: {ref_per_step * 1e6:6.1f} us/step -> {ref_10s:6.2f} s per 10 simulated s "
          f"(median of 3 x {REFERENCE_STEPS} steps)")
    print(f"speed-up kernel / plain loop: {ref_10s / k_med:6.0f}x, JIT {ref_10s / j_med:6.0f}x  (target >= 80x); "
          f"end to end: {ref_10s / e_med:6.0f}x")
    print(f"largest relative difference kernel vs plain loop over {REFERENCE_STEPS} steps: {rel:.2e} (target <= 1e-6)")
    print(f"sweep 6 speeds x 3 conditions x 10 s: median {s_med:5.2f} s of 3 (target <= 4 s)")
    ok = max(k_med, j_med) <= 0.2 and ref_10s / max(k_med, j_med) >= 80 and rel <= 1e-6 and s_med <= 4.0
    ok = machine_section(params, ref_10s) and ok
    print("targets met" if ok else "TARGETS MISSED")
    startup()
    return 0


def machine_section(params, ref_10s: float) -> bool:
    """Kernel with backlash + breathing twist crack, against the plain loop (issue 12)."""
    # no mean load: the crack breathes and the teeth rattle, both switch (the costly case)
    cond = Condition(20.0, crack_stiffness_ratio=0.5, imperfections=Imperfections(backlash_um=103.0))
    model = DrivetrainModel(params, crack=CrackStiffness.from_ratio(0.5, params.shaft))
    base = kernel_inputs(model, 20.0)
    mi = machine_inputs(model, base, cond.machine(), speed_hz=20.0, firing=(1.0, 1.0), healthy_firing=(1.0, 1.0),
                        gas_model="motored", record_start_s=0.0, record_s=STEPS * DT)
    x0, v0 = steady_state_initial(model, cond)
    x0 = x0 + static_deflection(model, mi.inputs.scalars)
    integrate_batch_states([mi.inputs], DT, 10, 0, x0[None], v0[None])
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        r = integrate_batch_states([mi.inputs], DT, STEPS, 0, x0[None], v0[None])
        times.append(time.perf_counter() - t)
    med = statistics.median(times)
    jit = _jit_times(mi.inputs, x0, v0)
    loss = float(np.mean(r.mesh_state[0] == 0))
    print(f"machine: kernel with backlash + twist crack, 10 simulated s: median {med * 1e3:7.1f} ms "
          f"of {REPEATS} (contact loss {100 * loss:.1f} %, crack open {100 * r.crack_open[0].mean():.1f} %); "
          f"numba's JIT {jit * 1e3:7.1f} ms")
    print(f"machine: speed-up over the plain loop: {ref_10s / med:6.0f}x, JIT {ref_10s / jit:6.0f}x  (target >= 80x)")
    return ref_10s / max(med, jit) >= 80


if __name__ == "__main__":
    raise SystemExit(main())
