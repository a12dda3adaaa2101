"""The fixed-level trigger's compiled pass (diagnostics._fixed_kernel) and its ahead-of-time copy.

Oracle: a straightforward numpy trigger written here (runs by ``np.diff`` of the sides, each
run's reach by ``np.logical_or.reduceat``, the states collapsed by a loop over the runs,
crossings interpolated between the two samples around each change), on pulse trains whose
edge instants are known (linear edges placed at given fractional samples), float32 and
float64, with noise, silent (dead, inside-the-band) stretches and edges at the record's ends.
The compiled copy must give the oracle's edges, numpy's extremes and the trace's own samples
around each rise bit for bit; the copy compiled ahead of time must give numba's JIT numbers;
``edges_fixed_with_range`` must give the same whether the compiled pass or the module's numpy
passes run; the edges must sit at the known instants.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import aotkernels
from diagnostics import _aot, _fixed_kernel, hysteresis
from tests.aot_modules import compiled_or_skip

LEVEL, HALF = 3.5, 0.2


def _compiled() -> object:
    return compiled_or_skip(_aot, "fixed", "fixed-level kernel")


def known_pulses(rng, n, *, noise=0.0, dtype=np.float64, ramp=4.0, start_high=False):
    """0 / 5 V pulses with linear edges of ``ramp`` samples, V, and the true crossing instants of LEVEL.

    Edge ``k`` is centred at a random fractional sample; the signal crosses LEVEL at
    ``centre + ramp * (LEVEL / 5 - 1/2)`` (rises) or ``centre - ...`` (falls).
    """
    gaps = rng.uniform(12.0, 80.0, size=n // 10)
    centres = 6.0 + np.cumsum(gaps)
    centres = centres[centres < n - 6.0]
    t = np.arange(n, dtype=np.float64)
    v = np.zeros(n) if not start_high else np.full(n, 5.0)
    rising = not start_high
    for c in centres:
        step = np.clip((t - c) / ramp + 0.5, 0.0, 1.0)
        v = v + 5.0 * step if rising else v - 5.0 * step
        rising = not rising
    shift = ramp * (LEVEL / 5.0 - 0.5)
    kinds = np.arange(centres.size) % 2 == (1 if start_high else 0)  # True: a rise
    crossings = np.where(kinds, centres + shift, centres - shift)
    v = v + noise * rng.standard_normal(n)
    return v.astype(dtype), crossings[kinds], crossings[~kinds]


def oracle(x, level, half):
    """The fixed-level Schmitt trigger, written plainly: rises, falls (nan when the trace ends high)."""
    lev, hi, lo = (np.asarray(v, dtype=np.float64).astype(x.dtype) for v in (level, level + half, level - half))
    side = x >= lev
    starts = np.concatenate(([0], np.flatnonzero(side[1:] != side[:-1]) + 1))
    reach = np.logical_or.reduceat((x >= hi) | (x <= lo), starts)
    state = bool(side[0])
    rises, falls = [], []
    for s, decisive in zip(starts, reach, strict=True):
        high = bool(side[s])
        if s == 0 or not decisive or high == state:
            continue
        state = high
        x0, x1 = float(x[s - 1]), float(x[s])
        t = (s - 1) + (min(max((level - x0) / (x1 - x0), 0.0), 1.0) if x1 != x0 else 0.5)
        if high:
            rises.append(t)
            falls.append(np.nan)
        elif rises:
            falls[-1] = t
    return np.array(rises), np.array(falls)


def _run(function, x, level=LEVEL, half=HALF, cap=None):
    """Call the kernel ``function`` (the JIT's or the compiled module's) as hysteresis does."""
    int_type, _, mask = hysteresis._KEYS[x.dtype.type]
    info = np.iinfo(int_type)
    keys = np.array([mask, info.max, info.min], dtype=int_type)
    levels = np.array([level, level + half, level - half]).astype(x.dtype)
    cap = x.size + 1 if cap is None else cap
    out = [np.empty(cap, dtype=np.int64), np.empty(cap), np.empty(cap),
           np.empty((cap // 2 + 1, _fixed_kernel.WINDOW)), np.empty(2, dtype=int_type)]
    count = function(x, x.view(int_type), keys, levels, *out)
    return count, out


def _numpy_passes(x, level=LEVEL, half=HALF):
    """edges_fixed_with_range by the module's numpy passes (the compiled pass declined)."""
    saved = hysteresis._fixed_compiled
    hysteresis._fixed_compiled = lambda *a, **k: None
    try:
        return hysteresis.edges_fixed_with_range(x, level, half, windows=True)
    finally:
        hysteresis._fixed_compiled = saved


def _signals():
    rng = np.random.default_rng(11)
    for dtype in (np.float32, np.float64):
        yield f"clean-{np.dtype(dtype).name}", known_pulses(rng, 30_000, dtype=dtype)[0]
        yield f"noisy-{np.dtype(dtype).name}", known_pulses(rng, 30_000, noise=0.15, dtype=dtype)[0]
        # noise across the band: chatter, runs that never reach their band edge
        x = known_pulses(rng, 30_000, noise=0.6, dtype=dtype)[0]
        yield f"chatter-{np.dtype(dtype).name}", x
        # dead stretches: at the level (inside the band), at 0 V, and one chunk boundary crossed
        x = known_pulses(rng, 30_000, noise=0.05, dtype=dtype, start_high=True)[0]
        x[3000:9000] = LEVEL
        x[12_000:13_100] = 0.0
        x[20_000:20_700] = LEVEL + 0.5 * HALF
        yield f"silent-{np.dtype(dtype).name}", x
        # slow edges (1500 samples): a run that waits for its band edge over chunk boundaries
        knots = np.arange(0, 40_001, 1500)
        x = np.interp(np.arange(40_000), knots, np.resize([0.0, 0.0, 5.0, 5.0], knots.size))
        x = (x + 0.01 * rng.standard_normal(x.size)).astype(dtype)
        yield f"slow-{np.dtype(dtype).name}", x
        # edges at the record's ends: a rise on sample 1, a fall on the last sample
        x = known_pulses(rng, 5_000, dtype=dtype)[0]
        x[0], x[1:40] = 0.0, 5.0
        x[-60:-1], x[-1] = 5.0, 0.0
        yield f"ends-{np.dtype(dtype).name}", x
        yield f"short-{np.dtype(dtype).name}", np.array([0.0, 5.0, 0.0], dtype=dtype)


SIGNALS = list(_signals())


@pytest.mark.parametrize(("name", "x"), SIGNALS, ids=[s[0] for s in SIGNALS])
def test_jit_kernel_gives_the_oracles_edges_extremes_and_windows(name, x):
    rises, falls = oracle(x, LEVEL, HALF)
    count, (starts, before, after, windows, extremes) = _run(_fixed_kernel.fixed_changes, x)
    assert count >= 0
    instants = hysteresis._crossings(before[:count], after[:count], starts[:count] - 1, LEVEL)
    r0 = 1 if x[0] >= np.asarray(LEVEL).astype(x.dtype) else 0
    np.testing.assert_array_equal(instants[r0::2], rises)
    np.testing.assert_array_equal(instants[r0 + 1 :: 2], falls[: instants[r0 + 1 :: 2].size])
    # the keys of the extremes map back to numpy's min and max
    int_type, shift, mask = hysteresis._KEYS[x.dtype.type]
    back = (extremes ^ ((extremes >> shift) & np.array(mask, dtype=int_type))).view(x.dtype)
    assert back[0] == x.min() and back[1] == x.max()
    # each rise's window: the trace's samples s - 7 .. s + 7, nan outside it
    s = starts[:count][r0::2]
    for r, start in enumerate(s):
        t = start - _fixed_kernel.WINDOW // 2 + np.arange(_fixed_kernel.WINDOW)
        inside = (t >= 0) & (t < x.size)
        np.testing.assert_array_equal(windows[r, inside], x[t[inside]].astype(np.float64))
        assert np.all(np.isnan(windows[r, ~inside]))


@pytest.mark.parametrize(("name", "x"), SIGNALS, ids=[s[0] for s in SIGNALS])
def test_compiled_copy_gives_the_jit_numbers(name, x):
    module = _compiled()
    function = "fixed_changes_f4" if x.dtype == np.float32 else "fixed_changes_f8"
    count, jit = _run(_fixed_kernel.fixed_changes, x)
    again, aot = _run(getattr(module, function), x)
    assert again == count
    rises = (count + 1) // 2 if x[0] < np.asarray(LEVEL).astype(x.dtype) else count // 2
    for a, b in zip(jit[:3], aot[:3], strict=True):  # run starts, the samples around them
        np.testing.assert_array_equal(a[:count], b[:count])
    np.testing.assert_array_equal(jit[3][:rises], aot[3][:rises])  # the windows
    np.testing.assert_array_equal(jit[4], aot[4])  # the extremes' keys


@pytest.mark.parametrize(("name", "x"), SIGNALS, ids=[s[0] for s in SIGNALS])
def test_compiled_pass_and_numpy_passes_agree_bit_for_bit(name, x):
    _compiled()
    compiled = hysteresis.edges_fixed_with_range(x, LEVEL, HALF, windows=True)
    assert hysteresis._fixed_compiled(x, LEVEL, HALF, settle=True) is not None  # it ran
    plain = _numpy_passes(x)
    np.testing.assert_array_equal(compiled[0], plain[0])
    np.testing.assert_array_equal(compiled[1], plain[1])
    assert (compiled[2], compiled[3]) == (plain[2], plain[3])
    assert np.array_equal(hysteresis.edges_fixed(x, LEVEL, HALF)[0], plain[0])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_edges_fall_at_the_known_crossings(dtype):
    x, true_rises, true_falls = known_pulses(np.random.default_rng(3), 60_000, dtype=dtype)
    rises, falls, vmin, vmax = hysteresis.edges_fixed_with_range(x, LEVEL, HALF)
    assert rises.size == true_rises.size and (vmin, vmax) == (0.0, 5.0)
    # a linear edge over four samples: the two samples around the level lie on it (float32: the
    # samples' rounding, ~5e-7 V over a 1.25 V/sample slope)
    tol = 1e-9 if dtype == np.float64 else 1e-5
    np.testing.assert_allclose(rises, true_rises, atol=tol, rtol=0)
    np.testing.assert_allclose(falls[: true_falls.size], true_falls, atol=tol, rtol=0)


def test_a_nan_sample_gives_no_range_and_no_edges():
    _compiled()
    x = known_pulses(np.random.default_rng(4), 10_000, dtype=np.float32)[0]
    for bad in (np.nan, -np.nan):
        y = x.copy()
        y[5000] = bad
        rises, _, vmin, vmax = hysteresis.edges_fixed_with_range(y, LEVEL, HALF)
        assert rises.size == 0 and np.isnan(vmin) and np.isnan(vmax)
    y = x.copy()
    y[10] = np.inf  # infinite: the range says so
    assert hysteresis.edges_fixed_with_range(y, LEVEL, HALF)[3] == np.inf


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_extremes_keys_are_the_smallest_and_largest_samples_keys(dtype):
    """Any bits (NaNs and infinities of both signs, -0.0, all negative, none negative): the keys of
    the smallest and the largest sample, each sample's key computed here by the formula."""
    int_type, shift, mask = hysteresis._KEYS[dtype]
    info = np.iinfo(int_type)
    rng = np.random.default_rng(12)
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 1.5, -2.5], dtype=dtype).view(int_type)
    cases = [special, special[special >= 0], special[special < 0], np.array([info.min, info.min], int_type)]
    for _ in range(40):
        bits = rng.integers(info.min, info.max, size=int(rng.integers(2, 3000)), dtype=int_type, endpoint=True)
        cases += [bits, bits & info.max, bits | np.array(info.min, dtype=int_type)]
    for bits in cases:
        x = bits.view(dtype)
        extremes = _run(_fixed_kernel.fixed_changes, x)[1][4]
        key = bits ^ ((bits >> shift) & np.array(mask, dtype=int_type))
        assert (extremes[0], extremes[1]) == (key.min(), key.max())


def test_kernel_reports_full_buffers_and_the_caller_retries():
    x = known_pulses(np.random.default_rng(5), 20_000, noise=0.5, dtype=np.float32)[0]
    rises, falls = oracle(x, LEVEL, HALF)
    changes = rises.size + np.count_nonzero(np.isfinite(falls))
    assert changes > 10
    # full: the changes still counted to the end, as -1 - their number
    assert _run(_fixed_kernel.fixed_changes, x, cap=10)[0] == -1 - changes
    assert _run(_fixed_kernel.fixed_changes, x, cap=changes)[0] == changes  # exactly their size is enough
    # white noise across a narrow band: more changes than the first buffer (n / 16) holds
    noise = np.random.default_rng(6).standard_normal(50_000).astype(np.float32)
    rises = hysteresis.edges_fixed_with_range(noise, 0.0, 0.01)[0]
    assert rises.size > noise.size // 32
    np.testing.assert_array_equal(rises, oracle(noise, 0.0, 0.01)[0])


def test_arguments_of_another_type_decline():
    _compiled()
    x = known_pulses(np.random.default_rng(7), 5_000, dtype=np.float32)[0]
    args: list[object] = []
    _run(lambda *a: args.extend(a) or 0, x)  # the float32 export's arguments
    assert _aot.call("fixed", "fixed_changes_f4", args)[0]
    assert _aot.call("fixed", "fixed_changes_f8", args) == (False, None)  # another dtype: declined
    # read-only or strided traces take the numpy passes, with the same edges
    ro = x.copy()
    ro.flags.writeable = False
    assert hysteresis._fixed_compiled(ro, LEVEL, HALF, settle=True) is None
    np.testing.assert_array_equal(hysteresis.edges_fixed(ro, LEVEL, HALF)[0], oracle(x, LEVEL, HALF)[0])
    assert hysteresis._fixed_compiled(x[::2], LEVEL, HALF, settle=True) is None


def test_a_trace_read_from_npy_takes_the_compiled_pass(tmp_path):
    # an NPY file is memory-mapped: the mapping must be one the compiled pass takes
    from diagnostics import read_trace

    _compiled()
    x, rises, _ = known_pulses(np.random.default_rng(11), 20_000, dtype=np.float32)
    path = tmp_path / "pulses.npy"
    np.save(path, x)
    mapped = read_trace(path, sample_rate_hz=1e5).voltage
    done = hysteresis._fixed_compiled(mapped, LEVEL, HALF, settle=True)
    assert done is not None
    np.testing.assert_array_equal(done[0], oracle(x, LEVEL, HALF)[0])
    np.testing.assert_allclose(done[0], rises, atol=1e-3)


def test_the_key_of_a_host_cpu_kernel_holds_the_cpu(monkeypatch):
    package = _aot._PACKAGE_DIR
    fixed = _aot.KERNELS["fixed"]
    generic = dataclasses.replace(fixed, host_cpu=False)
    assert fixed.host_cpu and _aot.KERNELS["trigger"].host_cpu
    before = aotkernels.key(fixed, package), aotkernels.key(generic, package)
    assert before[0] != before[1]
    monkeypatch.setattr(aotkernels, "cpu_identity", lambda: "another CPU")
    # another CPU: a new module for the host-CPU kernel (never one built with instructions it
    # may lack); a generic kernel's module is shared
    assert aotkernels.key(fixed, package) != before[0]
    assert aotkernels.key(generic, package) == before[1]


def test_a_builder_that_sees_another_cpu_than_the_caller_builds_nothing(monkeypatch, tmp_path):
    # an emulator (valgrind) hides extensions from the caller, not from the builder it spawns
    monkeypatch.setenv("IASMON_AOT_CPU", "the emulated CPU")
    with pytest.raises(RuntimeError, match="another"):
        aotkernels.build(_aot.KERNELS["fixed"], tmp_path / "fixed_x.so")
    assert not list(tmp_path.iterdir())


def test_cpu_identity_names_this_cpus_extensions():
    from numpy._core._multiarray_umath import __cpu_features__

    identity = aotkernels.cpu_identity()
    on = [name for name, present in __cpu_features__.items() if present]
    assert on and all(name in identity for name in on)


def test_extracting_an_encoder_trace_loads_no_numba(tmp_path):
    _compiled()
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from diagnostics import Trace, extract, sensor_config
        from diagnostics import _aot
        fs, n, f_shaft = 102400.0, 60, 10.0
        t = np.arange(int(2 * fs)) / fs
        v = np.where((t * f_shaft * n) % 1.0 < 0.5, 5.0, 0.0).astype(np.float32)
        r = extract(Trace(v, fs), sensor_config("driven-encoder"), components=False)
        assert abs(r.shaft_hz - 10.0) < 1e-3, r.shaft_hz
        assert _aot.compiled("fixed") is not None
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("numba", "llvmlite")))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_de_bruijn_table_gives_the_lowest_set_bit():
    """The change scan finds a word's change bytes by the index of its lowest set bit: every bit."""
    for b in range(64):
        low = np.uint64(1) << np.uint64(b)
        with np.errstate(over="ignore"):  # the product wraps modulo 2**64, as the kernel's does
            product = low * _fixed_kernel._DE_BRUIJN
        assert _fixed_kernel._CTZ[int(product >> np.uint64(58))] == b
