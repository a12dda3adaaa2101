"""The compiled synthesis against the array expressions it replaced, sample for sample.

:func:`tests.simulator.numpy_synthesis.reference_trace` is
``simulator.encoder.synthesize_trace`` as it was written with numpy array
expressions (validated by ``test_encoder.py`` and the extraction tests, which it
passed); the compiled pass (:mod:`simulator._encoder_kernel`) must give the same
float32 samples, bit for bit, on every branch: both sensor kinds, hole errors (positive and negative,
so the edge moves either side of the nominal pitch), dropped pulses, noise and
offset, a zero rise time, an irregular time grid and an angle that starts below zero.
The copy compiled ahead of time (:mod:`simulator._aot`, what the main thread uses) must give
numba's JIT samples bit for bit on the same branches.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from simulator.encoder import ENCODER_PRESETS, EncoderSpec, synthesize_trace
from tests.simulator.numpy_synthesis import reference_trace


def _shaft(duration_s=1.5, start_rad=0.3, irregular=False):
    """A driven-shaft angle with a 0.5x-like fluctuation and a slow ramp (rad), on a 10 kHz grid."""
    t = np.arange(0.0, duration_s, 1e-4)
    if irregular:
        t = t + np.random.default_rng(5).uniform(0.0, 4e-5, t.size)
    a = start_rad + 2 * np.pi * 9.35 * t * (1 + 0.01 * t) + 0.03 * np.sin(2 * np.pi * 10.0 * t)
    return t, a


CASES = {
    "plain": {},
    "hole errors": {"errors": 0.4},
    "dropped": {"dropped_pulses": [0, 3, 10, 11, 200]},
    "hole errors, dropped": {"errors": 0.45, "dropped_pulses": [1, 2, 3, 77]},
    "noise, offset": {"noise_v": 0.05, "seed": 3, "dc_offset_v": 0.2},
}


@pytest.mark.parametrize("sensor", ["driven-encoder", "flywheel-pickup"])
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_synthesis_equals_the_array_expressions(sensor, case):
    sp = ENCODER_PRESETS[sensor]
    kw = dict(CASES[case])
    fraction = kw.pop("errors", None)
    if fraction is not None:  # up to `fraction` of half a pitch either way
        rng = np.random.default_rng(11)
        kw["geometric_error_rad"] = fraction * (math.pi / sp.pulses_per_rev) * rng.uniform(-1, 1, sp.pulses_per_rev)
    t, a = _shaft()
    assert_array_equal(synthesize_trace(t, a, sensor, **kw), reference_trace(t, a, sp, **kw))


@pytest.mark.parametrize("rise_s", [0.0, 20e-6, 60e-6])
def test_compiled_synthesis_equals_on_any_edge_and_grid(rise_s):
    sp = EncoderSpec(name="test", kind="photoelectric", pulses_per_rev=36, rise_time_s=rise_s, duty=0.3)
    t, a = _shaft(start_rad=-1.7, irregular=True)
    err = np.linspace(-0.5, 0.5, 36) * (math.pi / 36)
    assert_array_equal(synthesize_trace(t, a, sp, sample_rate_hz=51200.0, geometric_error_rad=err),
                       reference_trace(t, a, sp, sample_rate_hz=51200.0, geometric_error_rad=err))


def test_threads_give_the_serial_traces():
    t, a = _shaft()
    seeds = list(range(4))
    serial = [synthesize_trace(t, a + 0.1 * s, "driven-encoder", noise_v=0.02, seed=s) for s in seeds]
    with ThreadPoolExecutor(2) as pool:
        threaded = list(pool.map(lambda s: synthesize_trace(t, a + 0.1 * s, "driven-encoder", noise_v=0.02, seed=s),
                                 seeds))
    for x, y in zip(serial, threaded, strict=True):
        assert_array_equal(x, y)


BRANCHES = [
    ("driven-encoder", False, (), 20e-6),
    ("driven-encoder", True, (2.0, 5.0, 6.0), 20e-6),
    ("driven-encoder", True, (), 0.0),
    ("flywheel-pickup", True, (4.0,), 20e-6),
    ("flywheel-pickup", False, (), 20e-6),
]


def _kernel_args(sensor, errors, dropped, rise_s, duration_s=0.06, count=5000):
    from scipy.interpolate import CubicSpline

    from simulator._encoder_layout import MAGNETIC, PHOTOELECTRIC

    sp = ENCODER_PRESETS[sensor]
    n = sp.pulses_per_rev
    t, a = _shaft(duration_s=duration_s, start_rad=-0.2)
    spline = CubicSpline(t, a)
    err = np.random.default_rng(2).uniform(-0.45, 0.45, n)
    return (float(t[0]), 102400.0, count, spline.x, np.ascontiguousarray(spline.c), n / (2 * math.pi), n, err,
            errors, PHOTOELECTRIC if sp.kind == "photoelectric" else MAGNETIC, sp.duty, rise_s, sp.low_v, sp.high_v,
            sp.amplitude_v_per_hz, sp.max_amplitude_v, sp.harmonic, np.asarray(dropped, dtype=np.float64))


@pytest.mark.parametrize("sensor, errors, dropped, rise_s", BRANCHES)
def test_compiled_pass_runs_as_its_python_source(sensor, errors, dropped, rise_s):
    """numba's arithmetic (integer modulo of negative pulses, floor, branches) is Python's on the same source."""
    from simulator._encoder_kernel import sensor_volts

    args = _kernel_args(sensor, errors, dropped, rise_s)
    assert_array_equal(sensor_volts(*args), sensor_volts.py_func(*args))


def _compiled_encoder():
    from simulator import _aot

    if _aot.compiled("encoder") is None:
        pytest.skip("no ahead-of-time compiled encoder kernel here (IASMON_AOT off, no C compiler or cache folder)")


@pytest.mark.parametrize("sensor, errors, dropped, rise_s", BRANCHES)
def test_ahead_of_time_copy_gives_the_jits_samples(sensor, errors, dropped, rise_s):
    """The kernel compiled ahead of time (simulator._aot) against numba's JIT: the same samples to the bit."""
    from simulator import _aot
    from simulator._encoder_kernel import sensor_volts

    _compiled_encoder()
    args = _kernel_args(sensor, errors, dropped, rise_s, duration_s=1.0, count=100_000)
    done, volts = _aot.call("encoder", "sensor_volts", args)
    assert done
    expected = sensor_volts(*args)
    assert volts.dtype == np.float64 and volts.shape == (100_000,)
    assert_array_equal(volts, expected)


def test_main_thread_takes_the_compiled_copy_other_threads_the_jit(monkeypatch):
    """synthesize_trace uses the compiled copy (holds the GIL) only in the main thread; the same samples."""
    from simulator import _aot

    _compiled_encoder()
    calls = []
    real = _aot.call
    monkeypatch.setattr(_aot, "call", lambda *a: calls.append(a[1]) or real(*a))
    t, a = _shaft()
    here = synthesize_trace(t, a, "driven-encoder", noise_v=0.01, seed=1)
    assert calls == ["solve_tridiagonal", "sensor_volts"]
    with ThreadPoolExecutor(1) as pool:
        there = pool.submit(synthesize_trace, t, a, "driven-encoder", noise_v=0.01, seed=1).result()
    assert calls == ["solve_tridiagonal", "sensor_volts"]  # no call from the other thread
    assert_array_equal(here, there)


def test_read_only_and_strided_inputs_give_the_same_trace():
    """Inputs the compiled copy does not take as they are (read-only, strided) are copied, not refused."""
    t, a = _shaft()
    expected = synthesize_trace(t, a, "driven-encoder")
    t2, a2 = np.repeat(t, 2)[::2], np.repeat(a, 2)[::2]
    t2.flags.writeable = False
    assert_array_equal(synthesize_trace(t2, a2, "driven-encoder"), expected)
