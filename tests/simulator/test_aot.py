"""The ahead-of-time compiled kernels (simulator._aot) against numba's JIT of the same source.

The oracle of the integrator is the JIT kernel (:func:`simulator._kernel.single`), itself tested
against the plain dense loop and closed forms in ``test_newmark.py`` and
``test_machine.py``: the compiled copy must give the same numbers bit for bit,
with the machine's options on (contact loss, transmission error, coupling
modulation, rotation crack, speed set point, mean load) and with the breathing
twist crack, and it must be what a one-run simulation uses. The encoder's compiled
copy is held to its JIT in ``test_encoder_kernel.py`` and ``test_encoder.py``; the
mechanism both share (key, build, marker, pruning, argument checks) is tested here.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import aotkernels
from simulator import _aot, _kernel
from simulator.assembly import DrivetrainModel
from simulator.encoder import synthesize_trace
from simulator.imperfections import Imperfections
from simulator.machine import machine_inputs, static_deflection
from simulator.newmark import KernelInputs, integrate_batch_states, kernel_inputs
from simulator.presets import load_parameter_set
from simulator.response import Condition, steady_state_initial
from tests.aot_modules import compiled_or_skip


def _compiled(name: str = "newmark") -> object:
    return compiled_or_skip(_aot, name, f"{name} kernel")


def _case(name: str) -> tuple[KernelInputs, np.ndarray, np.ndarray]:
    paper = load_parameter_set("paper")
    if name == "rotation-loaded":
        imp = Imperfections(backlash_um=103.0, pinion_te_um=8.0, gear_te_um=12.0, gear_te_phase_deg=40.0,
                            coupling_modulation=0.02, coupling_order=2, hunting=0.003, speed_ramp=0.004)
        cond = Condition(24.0, crack_stiffness_ratio=0.5, crack_model="rotation", crack_breathing="cosine",
                         crack_phase_deg=30.0, mean_load="propeller", mean_load_nm=30.0, misfire_cylinder=2,
                         misfire_fraction=0.5, imperfections=imp)
    elif name == "twist-rattling":
        cond = Condition(20.0, crack_stiffness_ratio=0.5, imperfections=Imperfections(backlash_um=103.0))
    else:  # the paper's kernel: twist crack, no machine option
        cond = Condition(20.0, crack_stiffness_ratio=0.5)
    model = DrivetrainModel(paper, crack=cond.crack(paper))
    base = kernel_inputs(model, cond.speed_hz, firing=cond.firing(), gas_model=cond.gas_model)
    x0, v0 = steady_state_initial(model, cond)
    if cond.machine().is_default:
        return base, x0, v0
    mi = machine_inputs(model, base, cond.machine(), speed_hz=cond.speed_hz, firing=cond.firing(),
                        healthy_firing=cond.healthy_firing(), gas_model=cond.gas_model, record_start_s=0.0,
                        record_s=0.5)
    return mi.inputs, x0 + static_deflection(model, mi.inputs.scalars), v0


def _arguments(inputs: KernelInputs, x0: np.ndarray, v0: np.ndarray, n: int, skip: int) -> tuple:
    def row(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[None])

    kept = n - skip
    return (row(inputs.scalars), row(inputs.torque1), row(inputs.torque2), row(inputs.mesh),
            row(inputs.load_orders), row(inputs.load_amplitudes), row(inputs.breathing), 1e-4, n, skip,
            row(x0), row(v0), np.zeros((1, kept, 8)), np.zeros((1, kept, 8)), np.zeros((1, kept), np.int8),
            np.zeros((1, kept), np.int8), np.zeros((1, 1), np.int64))


OUTPUTS = slice(12, 17)


@pytest.mark.parametrize("case", ["paper-twist", "rotation-loaded", "twist-rattling"])
def test_compiled_kernel_equals_the_jit_bit_for_bit(case: str) -> None:
    _compiled()
    inputs, x0, v0 = _case(case)
    aot = _arguments(inputs, x0, v0, 6000, 1000)
    jit = _arguments(inputs, x0, v0, 6000, 1000)
    assert _aot.run_single(aot)
    _kernel.single(*jit)
    for a, b in zip(aot[OUTPUTS], jit[OUTPUTS], strict=True):
        assert np.array_equal(a, b)
    x, crack_open, mesh_state = aot[12][0], aot[14][0], aot[15][0]
    assert np.all(np.isfinite(x)) and np.abs(x).max() > 0
    assert aot[16][0, 0] == 6000  # the progress counter, advanced every 1000 steps
    if case == "paper-twist":
        assert 0 < crack_open.mean() < 1  # the twist crack really breathes
    else:
        assert len(np.unique(mesh_state)) >= 2  # contact really switches


def test_one_run_takes_the_compiled_kernel_and_gives_the_jit_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    _compiled()
    inputs, x0, v0 = _case("twist-rattling")
    used = []
    real = _aot.run_single
    monkeypatch.setattr(_aot, "run_single", lambda args: used.append(real(args)) or used[-1])
    one = integrate_batch_states([inputs], 1e-4, 3000, 500, x0[None], v0[None])
    assert used == [True]
    # the same run through the JIT, without the compiled kernel (as with IASMON_AOT=off)
    monkeypatch.setattr(_aot, "run_single", lambda args: False)
    jit = integrate_batch_states([inputs], 1e-4, 3000, 500, x0[None], v0[None])
    for a, b in zip((one.x, one.v, one.crack_open, one.mesh_state), (jit.x, jit.v, jit.crack_open, jit.mesh_state),
                    strict=True):
        assert np.array_equal(a, b)


def test_arguments_of_other_types_are_refused_not_reinterpreted() -> None:
    _compiled()
    inputs, x0, v0 = _case("paper-twist")
    good = _arguments(inputs, x0, v0, 200, 0)
    ints = list(good)
    ints[16] = np.zeros((1, 1), np.int32)  # int32 progress counter: another binary layout
    strided = list(good)
    strided[1] = np.repeat(good[1], 2, axis=1)[:, ::2]  # same values, not C-contiguous
    single = list(good)
    single[10] = good[10][0]  # no run axis
    float_steps = list(good)
    float_steps[8] = 200.0
    for args in (ints, strided, single, float_steps):
        assert not _aot.run_single(args)
        assert not np.any(args[12])  # nothing written


def test_signatures_are_numbas() -> None:
    assert _aot.KERNELS["newmark"].export("integrate_kernel").signature == (
        "void(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8, i8, i8, f8[::1], f8[::1],"
        " f8[:, ::1], f8[:, ::1], i1[::1], i1[::1], i8[::1])")
    assert _aot.KERNELS["encoder"].export("solve_tridiagonal").signature == "i8(f8[::1], f8[::1], f8[::1], f8[::1])"
    volts = _aot.KERNELS["encoder"].export("sensor_volts").signature
    assert volts.startswith("f8[::1](f8, f8, i8, f8[::1], f8[:, ::1], f8, i8, f8[::1], b1, i8, f8,")
    with pytest.raises(KeyError, match="exports no"):
        _aot.KERNELS["encoder"].export("integrate_kernel")


def test_off_switch_and_key(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IASMON_AOT", "off")
    assert _aot.module_path("newmark") is None and _aot.module_path("encoder") is None
    monkeypatch.delenv("IASMON_AOT")
    path = _aot.module_path("newmark")
    encoder = _aot.module_path("encoder")
    assert path is not None and path.name.startswith("newmark_") and path.parent.name == "iasmon-kernel"
    assert encoder is not None and encoder.name.startswith("encoder_") and encoder.parent == path.parent
    # the key follows the kernel's exports and sources: another signature, another module
    kernel = _aot.KERNELS["newmark"]
    (export,) = kernel.exports
    other = dataclasses.replace(kernel, exports=(dataclasses.replace(export, returns=int),))
    monkeypatch.setitem(_aot.KERNELS, "newmark", other)
    assert _aot.module_path("newmark") != path
    monkeypatch.setitem(_aot.KERNELS, "newmark", dataclasses.replace(kernel, sources=kernel.sources[:-1]))
    assert _aot.module_path("newmark") != path
    assert _aot.module_path("encoder") == encoder


def test_call_refuses_arguments_of_other_types_and_falls_back_without_a_module(
        monkeypatch: pytest.MonkeyPatch) -> None:
    _compiled("encoder")

    def system() -> list[object]:
        return [np.ones(3), np.full(4, 4.0), np.ones(3), np.arange(4.0)]

    done, info = _aot.call("encoder", "solve_tridiagonal", system())
    assert done and info == 0
    read_only = system()
    read_only[3].flags.writeable = False  # type: ignore[union-attr]
    as_float32 = system()
    as_float32[1] = np.full(4, 4.0, np.float32)
    strided = system()
    strided[1] = np.full(8, 4.0)[::2]
    for args in (read_only, as_float32, strided, system()[:3]):
        assert _aot.call("encoder", "solve_tridiagonal", args) == (False, None)
    assert np.array_equal(read_only[3], np.arange(4.0))  # nothing written
    # scalars: a bool is no int, an int no float
    assert aotkernels.converted(True, int) == (False, None) and aotkernels.converted(1, float) == (False, None)
    assert aotkernels.converted(np.int64(3), int) == (True, 3)
    assert aotkernels.converted(np.bool_(True), bool) == (True, True)
    assert aotkernels.converted(np.float32(0.5), float) == (True, 0.5)
    # no compiled module: the caller is told to run the JIT
    monkeypatch.setattr(_aot, "compiled", lambda name: None)
    assert _aot.call("encoder", "solve_tridiagonal", system()) == (False, None)


def test_failed_build_leaves_a_marker_and_falls_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    python = sys.executable
    t = np.arange(0.0, 0.05, 1e-4)
    angle = 2 * np.pi * 20.0 * t + 0.01 * np.sin(2 * np.pi * 40.0 * t)
    expected = synthesize_trace(t, angle, "driven-encoder")  # the compiled copy's where there is one
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # a cache folder without a compiled kernel
    monkeypatch.setattr(sys, "executable", shutil.which("false"))  # a builder that fails
    _aot.compiled.cache_clear()
    try:
        assert _aot.compiled("newmark") is None
        folder = tmp_path / "iasmon-kernel"
        (marker,) = folder.glob("newmark_*.failed")
        assert "exited with status 1" in marker.read_text()
        assert not list(folder.glob("newmark_*.so"))
        # a later process does not retry the build, though its builder would now succeed; the JIT runs the run
        monkeypatch.setattr(sys, "executable", python)
        _aot.compiled.cache_clear()
        assert _aot.compiled("newmark") is None
        assert not list(folder.glob("newmark_*.so"))
        inputs, x0, v0 = _case("paper-twist")
        args = _arguments(inputs, x0, v0, 300, 0)
        assert not _aot.run_single(args)
        r = integrate_batch_states([inputs], 1e-4, 300, 0, x0[None], v0[None])
        _kernel.single(*args)
        assert np.array_equal(r.v, args[13])
        # the encoder's kernel too: its marker, then the JIT's samples, those of the compiled copy
        monkeypatch.setattr(sys, "executable", shutil.which("false"))
        assert np.array_equal(synthesize_trace(t, angle, "driven-encoder"), expected)
        (marker,) = folder.glob("encoder_*.failed")
        assert "exited with status 1" in marker.read_text()
    finally:
        _aot.compiled.cache_clear()


@pytest.mark.parametrize("trace", [False, True])
def test_simulate_command_loads_neither_numba_nor_scipy(tmp_path: Path, trace: bool) -> None:
    """``iasmon simulate`` (one run, no progress bar) runs on the compiled kernels: no numba, no scipy,
    with ``--trace-out`` too (the encoder's kernel, the spline's solve and the WAV writer)."""
    _compiled()
    if trace:
        _compiled("encoder")
    heavy = ("numba", "llvmlite", "scipy")
    extra = f", '--trace-out', {str(tmp_path / 'x.wav')!r}" if trace else ""
    probe = ("import atexit, json, sys\n"
             f"heavy = {heavy!r}\n"
             "atexit.register(lambda: print(json.dumps(sorted({m.split('.')[0] for m in sys.modules "
             "if m.split('.')[0] in heavy})), file=sys.stderr))\n"
             f"sys.argv = ['iasmon', 'simulate', '--speed-hz', '20', '--duration-s', '2', '--quiet', '--json'{extra}]\n"
             "from service.cli import main\n"
             "main()\n")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                         env={k: v for k, v in os.environ.items() if k != "IASMON_AOT"})
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["speed_hz"] == 20.0
    assert ("trace" in out) == trace and (tmp_path / "x.wav").is_file() == trace
    assert json.loads(res.stderr.strip().splitlines()[-1]) == []


def test_old_modules_are_pruned(tmp_path: Path) -> None:
    for i in range(_aot.KEEP + 3):
        f = tmp_path / f"newmark_{i:024d}.so"
        f.write_bytes(b"")
        os.utime(f, ns=(i * 10**9, i * 10**9))
    (tmp_path / "newmark_x-build").mkdir()  # a build in progress in another process
    other = tmp_path / f"encoder_{0:024d}.so"  # another kernel's module, older than all: not newmark's to prune
    other.write_bytes(b"")
    os.utime(other, ns=(0, 0))
    _aot._prune(tmp_path, "newmark")
    left = sorted(f.name for f in tmp_path.iterdir())
    assert left == [other.name] + [f"newmark_{i:024d}.so" for i in range(3, _aot.KEEP + 3)] + ["newmark_x-build"]


@pytest.mark.slow
def test_builder_from_scratch_gives_a_module_with_the_jit_numbers(tmp_path: Path) -> None:
    """The builder itself (what the child process runs), into an empty folder, then loaded."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: numba.pycc cannot link a module here")
    path = tmp_path / f"newmark_{'0' * 24}{_aot.importlib.machinery.EXTENSION_SUFFIXES[0]}"
    _aot.build("newmark", path)
    assert [f.name for f in tmp_path.iterdir()] == [path.name]  # no build folder left behind
    module = _aot._load(path)
    assert module is not None
    compiled = module.integrate_kernel
    inputs, x0, v0 = _case("twist-rattling")
    aot = _arguments(inputs, x0, v0, 2000, 0)
    jit = _arguments(inputs, x0, v0, 2000, 0)
    compiled(*(a[0] if isinstance(a, np.ndarray) else a for a in aot))
    _kernel.single(*jit)
    for a, b in zip(aot[OUTPUTS], jit[OUTPUTS], strict=True):
        assert np.array_equal(a, b)


def test_simulate_trace_out_loads_neither_scipy_interpolate_nor_scipy_io(tmp_path: Path) -> None:
    """``iasmon simulate --trace-out x.wav`` synthesises with its own spline and WAV writer, on numba's
    JIT as well (``IASMON_AOT=off``, or no compiled kernel: numba imports ``scipy.linalg``, no more)."""
    heavy = ("scipy.interpolate", "scipy.io")
    probe = ("import atexit, json, sys\n"
             f"heavy = {heavy!r}\n"
             "atexit.register(lambda: print(json.dumps(sorted({h for m in sys.modules for h in heavy "
             "if m == h or m.startswith(h + '.')})), file=sys.stderr))\n"
             "sys.argv = ['iasmon', 'simulate', '--speed-hz', '20', '--duration-s', '2', '--quiet', '--json', "
             f"'--trace-out', {str(tmp_path / 'x.wav')!r}]\n"
             "from service.cli import main\n"
             "main()\n")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "IASMON_AOT": "off"})
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["trace"]["sensor"] == "driven-encoder"
    assert json.loads(res.stderr.strip().splitlines()[-1]) == []

