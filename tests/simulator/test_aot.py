"""The ahead-of-time compiled kernel (simulator._aot) against numba's JIT of the same source.

The oracle is the JIT kernel (:func:`simulator._kernel.single`), itself tested
against the plain dense loop and closed forms in ``test_newmark.py`` and
``test_machine.py``: the compiled copy must give the same numbers bit for bit,
with the machine's options on (contact loss, transmission error, coupling
modulation, rotation crack, speed set point, mean load) and with the breathing
twist crack, and it must be what a one-run simulation uses.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from simulator import _aot, _kernel
from simulator.assembly import DrivetrainModel
from simulator.imperfections import Imperfections
from simulator.machine import machine_inputs, static_deflection
from simulator.newmark import KernelInputs, integrate_batch_states, kernel_inputs
from simulator.presets import load_parameter_set
from simulator.response import Condition, steady_state_initial


def _compiled() -> object:
    fn = _aot.kernel()
    if fn is None:
        path = _aot.module_path()
        failed = None if path is None else path.parent / f"{path.name.split('.')[0]}.failed"
        reason = failed.read_text() if failed is not None and failed.is_file() else "IASMON_AOT off or no cache folder"
        pytest.skip(f"no ahead-of-time compiled kernel here: {reason}")
    return fn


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


def test_off_switch_and_key(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IASMON_AOT", "off")
    assert _aot.module_path() is None
    monkeypatch.delenv("IASMON_AOT")
    path = _aot.module_path()
    assert path is not None and path.name.startswith("newmark_") and path.parent.name == "iasmon-kernel"
    # the key follows the kernel's source: another source, another module
    monkeypatch.setattr(_aot, "SIGNATURE", _aot.SIGNATURE.replace("void", "none"))
    assert _aot.module_path() != path


def test_failed_build_leaves_a_marker_and_falls_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    python = sys.executable
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # a cache folder without a compiled kernel
    monkeypatch.setattr(sys, "executable", shutil.which("false"))  # a builder that fails
    _aot.kernel.cache_clear()
    try:
        assert _aot.kernel() is None
        folder = tmp_path / "iasmon-kernel"
        (marker,) = folder.glob("newmark_*.failed")
        assert "exited with status 1" in marker.read_text()
        assert not list(folder.glob("newmark_*.so"))
        # a later process does not retry the build, though its builder would now succeed; the JIT runs the run
        monkeypatch.setattr(sys, "executable", python)
        _aot.kernel.cache_clear()
        assert _aot.kernel() is None
        assert not list(folder.glob("newmark_*.so"))
        inputs, x0, v0 = _case("paper-twist")
        args = _arguments(inputs, x0, v0, 300, 0)
        assert not _aot.run_single(args)
        r = integrate_batch_states([inputs], 1e-4, 300, 0, x0[None], v0[None])
        _kernel.single(*args)
        assert np.array_equal(r.v, args[13])
    finally:
        _aot.kernel.cache_clear()


def test_simulate_command_loads_neither_numba_nor_scipy() -> None:
    """``iasmon simulate`` (one run, no progress bar) runs on the compiled kernel: no numba, no scipy."""
    _compiled()
    heavy = ("numba", "llvmlite", "scipy")
    probe = ("import atexit, json, sys\n"
             f"heavy = {heavy!r}\n"
             "atexit.register(lambda: print(json.dumps(sorted({m.split('.')[0] for m in sys.modules "
             "if m.split('.')[0] in heavy})), file=sys.stderr))\n"
             "sys.argv = ['iasmon', 'simulate', '--speed-hz', '20', '--duration-s', '2', '--quiet', '--json']\n"
             "from service.cli import main\n"
             "main()\n")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                         env={k: v for k, v in os.environ.items() if k != "IASMON_AOT"})
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["speed_hz"] == 20.0
    assert json.loads(res.stderr.strip().splitlines()[-1]) == []


def test_old_modules_are_pruned(tmp_path: Path) -> None:
    for i in range(_aot.KEEP + 3):
        f = tmp_path / f"newmark_{i:024d}.so"
        f.write_bytes(b"")
        os.utime(f, ns=(i * 10**9, i * 10**9))
    (tmp_path / "newmark_x-build").mkdir()  # a build in progress in another process
    _aot._prune(tmp_path)
    left = sorted(f.name for f in tmp_path.iterdir())
    assert left == [f"newmark_{i:024d}.so" for i in range(3, _aot.KEEP + 3)] + ["newmark_x-build"]


@pytest.mark.slow
def test_builder_from_scratch_gives_a_module_with_the_jit_numbers(tmp_path: Path) -> None:
    """The builder itself (what the child process runs), into an empty folder, then loaded."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: numba.pycc cannot link a module here")
    path = tmp_path / f"newmark_{'0' * 24}{_aot.importlib.machinery.EXTENSION_SUFFIXES[0]}"
    _aot.build(path)
    assert [f.name for f in tmp_path.iterdir()] == [path.name]  # no build folder left behind
    compiled = _aot._load(path)
    assert compiled is not None
    inputs, x0, v0 = _case("twist-rattling")
    aot = _arguments(inputs, x0, v0, 2000, 0)
    jit = _arguments(inputs, x0, v0, 2000, 0)
    compiled(*(a[0] if isinstance(a, np.ndarray) else a for a in aot))
    _kernel.single(*jit)
    for a, b in zip(aot[OUTPUTS], jit[OUTPUTS], strict=True):
        assert np.array_equal(a, b)


def test_simulate_trace_out_loads_neither_scipy_interpolate_nor_scipy_io(tmp_path: Path) -> None:
    """``iasmon simulate --trace-out x.wav`` synthesises with its own spline and WAV writer."""
    _compiled()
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
                         env={k: v for k, v in os.environ.items() if k != "IASMON_AOT"})
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["trace"]["sensor"] == "driven-encoder"
    assert json.loads(res.stderr.strip().splitlines()[-1]) == []

