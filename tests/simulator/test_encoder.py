"""Encoder signal synthesis: pulses per revolution, levels, faults, files.

Edge instants are found here with a plain threshold crossing (independent of
the diagnostics package) and compared with the angles where the holes are.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from simulator.encoder import ENCODER_PRESETS, EncoderSpec, synthesize_trace, write_trace
from simulator.errors import ParameterError

FS = 102400.0


def crossings(v: np.ndarray, level: float) -> np.ndarray:
    """Upward crossings of ``level``, linearly interpolated, in samples."""
    x = v.astype(np.float64)
    i = np.flatnonzero((x[:-1] < level) & (x[1:] >= level))
    return i + (level - x[i]) / (x[i + 1] - x[i])


def steady(shaft_hz: float, duration_s: float, start_rad: float = 0.0):
    t = np.arange(0.0, duration_s, 1e-4)
    return t, start_rad + 2 * np.pi * shaft_hz * t


@pytest.mark.parametrize("name", ["driven-encoder", "flywheel-pickup"])
def test_pulses_per_revolution(name):
    n = ENCODER_PRESETS[name].pulses_per_rev
    t, a = steady(7.3, 2.0, start_rad=0.1)
    v = synthesize_trace(t, a, name)
    assert v.dtype == np.float32 and v.size == int(np.floor((t[-1] - t[0]) * FS)) + 1
    level = 3.5 if name == "driven-encoder" else 0.0
    edges = crossings(v, level) / FS
    revs = (a[-1] - a[0]) / (2 * np.pi)
    assert abs(edges.size - n * revs) <= 1
    # successive edges one pitch apart at constant speed
    assert_allclose(np.diff(edges), 1.0 / (n * 7.3), rtol=1e-3)


def test_photoelectric_levels_and_rise_time():
    t, a = steady(10.0, 0.5)
    v = synthesize_trace(t, a, "driven-encoder")
    spec = ENCODER_PRESETS["driven-encoder"]
    assert_allclose(v.max(), spec.high_v, rtol=1e-6)
    assert_allclose(v.min(), spec.low_v, rtol=1e-6)
    on_ramp = np.count_nonzero((v > 0.5) & (v < 4.5))
    ramps = 2 * crossings(v, 3.5).size
    # 80 % of a 20 us edge at 102.4 kHz is 1.64 samples per edge
    assert_allclose(on_ramp / ramps, 0.8 * spec.rise_time_s * FS, rtol=0.1)


def test_magnetic_amplitude_grows_with_speed():
    amps = []
    for f in (10.0, 40.0):
        t, a = steady(f, 0.5)
        v = synthesize_trace(t, a, "flywheel-pickup")
        amps.append(0.5 * (v.max() - v.min()))
    assert_allclose(amps[1] / amps[0], 4.0, rtol=0.01)


def test_edges_sit_at_the_hole_angles_with_geometric_error():
    n = 60
    err = np.random.default_rng(3).uniform(-0.3, 0.3, n) * 2 * np.pi / n
    f = 5.0
    t, a = steady(f, 1.0, start_rad=0.2)
    v = synthesize_trace(t, a, "driven-encoder", geometric_error_rad=err)
    edge_angle = 0.2 + 2 * np.pi * f * crossings(v, 2.525) / FS  # mid-ramp level
    m = np.round((edge_angle - err[np.round(edge_angle * n / (2 * np.pi)).astype(int) % n])
                 * n / (2 * np.pi)).astype(int)
    assert_allclose(edge_angle, 2 * np.pi * m / n + err[m % n], atol=2e-5)
    assert np.all(np.diff(m) == 1)


def test_dropped_pulses_are_missing():
    t, a = steady(10.0, 1.0, start_rad=0.05)  # pulses counted from the first edge after t0
    clean = crossings(synthesize_trace(t, a, "driven-encoder"), 3.5)
    v = synthesize_trace(t, a, "driven-encoder", dropped_pulses=[3, 10, 11])
    got = crossings(v, 3.5)
    assert_allclose(got, np.delete(clean, [3, 10, 11]), atol=1e-9)
    mag = synthesize_trace(t, a, "flywheel-pickup", dropped_pulses=[5])
    full = crossings(synthesize_trace(t, a, "flywheel-pickup"), 0.3)
    assert crossings(mag, 0.3).size == full.size - 1


def test_noise_offset_and_seed():
    t, a = steady(10.0, 0.2)
    base = synthesize_trace(t, a, "driven-encoder")
    v1 = synthesize_trace(t, a, "driven-encoder", noise_v=0.1, dc_offset_v=0.5, seed=7)
    v2 = synthesize_trace(t, a, "driven-encoder", noise_v=0.1, dc_offset_v=0.5, seed=7)
    assert_array_equal(v1, v2)
    resid = v1.astype(np.float64) - base - 0.5
    assert_allclose(resid.std(), 0.1, rtol=0.02)
    assert abs(resid.mean()) < 0.005
    drift = np.linspace(0, 1, base.size)
    v3 = synthesize_trace(t, a, "driven-encoder", dc_offset_v=drift)
    assert_allclose(v3 - base, drift, atol=1e-6)


def test_interpolates_a_varying_speed_smoothly():
    """A 10 kHz angle grid is interpolated (cubic) to 102.4 kHz: edges follow the true angle."""
    t = np.arange(0.0, 1.0, 1e-4)
    f, amp, ft = 8.0, 0.02, 7.0
    angle = 2 * np.pi * f * t + amp * np.sin(2 * np.pi * ft * t)
    v = synthesize_trace(t, angle, "driven-encoder")
    edges = crossings(v, 2.525) / FS
    true = 2 * np.pi * f * edges + amp * np.sin(2 * np.pi * ft * edges)
    k = np.round(true * 60 / (2 * np.pi))
    assert_allclose(true, 2 * np.pi * k / 60, atol=1e-5)


@pytest.mark.parametrize("suffix", [".wav", ".npz"])
def test_write_trace(tmp_path, suffix):
    v = np.linspace(-1, 5, 1000).astype(np.float32)
    p = write_trace(tmp_path / f"trace{suffix}", v, 102400.0)
    if suffix == ".wav":  # read back with another library than the writer's (scipy): libsndfile
        import soundfile

        data, rate = soundfile.read(p, dtype="float32")
        assert rate == 102400 and soundfile.info(str(p)).subtype == "FLOAT"
        # Reproducible bytes: no chunk beyond the format and the samples (libsndfile's PEAK
        # chunk holds a time stamp, so the same trace written twice had other bytes).
        raw = p.read_bytes()
        chunks, at = [], 12
        while at < len(raw):
            chunks.append(raw[at:at + 4])
            at += 8 + int.from_bytes(raw[at + 4:at + 8], "little")
        assert set(chunks) <= {b"fmt ", b"fact", b"data"} and b"data" in chunks
    else:
        with np.load(p) as z:
            data, rate = z["voltage"], float(z["sample_rate_hz"])
        assert rate == 102400.0
    assert_array_equal(data, v)


def test_bad_options(tmp_path):
    t, a = steady(10.0, 0.1)
    with pytest.raises(ParameterError, match="unknown sensor"):
        synthesize_trace(t, a, "tacho")
    with pytest.raises(ParameterError, match="increase"):
        synthesize_trace(t[::-1], a, "driven-encoder")
    with pytest.raises(ParameterError, match="60 values"):
        synthesize_trace(t, a, "driven-encoder", geometric_error_rad=np.zeros(5))
    with pytest.raises(ParameterError, match="half a pitch"):
        synthesize_trace(t, a, "driven-encoder", geometric_error_rad=np.full(60, 0.06))
    with pytest.raises(ParameterError, match="suffix"):
        write_trace(tmp_path / "x.mp3", np.ones(10), 1000.0)
    with pytest.raises(ParameterError, match="whole number"):
        write_trace(tmp_path / "x.wav", np.ones(10), 1000.5)
    with pytest.raises(ParameterError, match="duty"):
        EncoderSpec(name="x", kind="photoelectric", pulses_per_rev=10, duty=1.2)


@pytest.mark.parametrize("n", [4, 5, 17, 3001])
def test_the_spline_is_scipys_cubic_spline_to_the_bit(n: int) -> None:
    """``not_a_knot_spline`` gives scipy.interpolate.CubicSpline's coefficients exactly (uneven knots)."""
    from scipy.interpolate import CubicSpline

    from simulator.encoder import not_a_knot_spline

    rng = np.random.default_rng(n)
    x = np.cumsum(rng.uniform(0.1, 2.0, n))
    y = np.cumsum(rng.normal(size=n))
    c = not_a_knot_spline(x, y)
    assert c.flags.c_contiguous
    assert_array_equal(c, CubicSpline(x, y).c)


def _tridiagonal(n: int, seed: int, dominant: bool) -> tuple[np.ndarray, np.ndarray]:
    """A banded (upper, diagonal, lower) tridiagonal matrix and a right-hand side; not diagonally
    dominant unless ``dominant``, so that elimination swaps rows."""
    rng = np.random.default_rng(seed)
    band = rng.normal(size=(3, n)) * rng.choice([1e-3, 1.0, 1e3], size=(3, n))
    if dominant:
        band[1] = np.abs(band[0]) + np.abs(band[2]) + 1.0
    return band, rng.normal(size=n)


class TestSolveTridiagonal:
    """``solve_tridiagonal`` is LAPACK's ``dgtsv`` as ``scipy.linalg.solve_banded((1, 1), ...)`` calls it."""

    @staticmethod
    def _solve(band: np.ndarray, b: np.ndarray, how: str) -> tuple[int, np.ndarray]:
        from simulator import _aot, _encoder_kernel

        args = (band[2, :-1].copy(), band[1].copy(), band[0, 1:].copy(), b.copy())
        if how == "aot":
            done, info = _aot.call("encoder", "solve_tridiagonal", args)
            if not done:
                pytest.skip("no ahead-of-time compiled encoder kernel here")
        elif how == "jit":
            info = _encoder_kernel.solve_tridiagonal(*args)
        else:
            info = _encoder_kernel.solve_tridiagonal.py_func(*args)
        return info, args[3]

    @pytest.mark.parametrize("how", ["aot", "jit", "python"])
    @pytest.mark.parametrize("n, seed, dominant", [(1, 0, False), (2, 1, False), (3, 2, False), (9, 3, False),
                                                   (9, 4, True), (500, 5, False), (20_001, 6, True)])
    def test_scipys_solution_to_the_bit(self, how: str, n: int, seed: int, dominant: bool) -> None:
        from scipy.linalg import solve_banded

        band, b = _tridiagonal(n, seed, dominant)
        info, x = self._solve(band, b, how)
        assert info == 0
        assert_array_equal(x, solve_banded((1, 1), band, b, check_finite=False))

    def test_solves_a_known_system(self) -> None:
        """The second-difference matrix tridiag(-1, 2, -1) of order n: x_i = i (n + 1 - i) / 2 for b = 1."""
        n = 50
        band = np.array([np.full(n, -1.0), np.full(n, 2.0), np.full(n, -1.0)])
        info, x = self._solve(band, np.ones(n), "python")
        i = np.arange(1, n + 1)
        assert info == 0
        assert_allclose(x, i * (n + 1 - i) / 2, rtol=1e-12)

    @pytest.mark.parametrize("how", ["aot", "jit", "python"])
    @pytest.mark.parametrize("band", [
        [[0.0, 1.0, 0.0], [1.0, 1.0, 1.0], [1.0, 1.0, 0.0]],  # rows 1 and 2 equal: a zero pivot after a swap
        [[0.0, 0.0, 0.0], [0.0, 1.0, 1.0], [1.0, 1.0, 0.0]],  # column 1 only in row 2: zero pivot at the end
        [[0.0, 1.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 0.0]],  # column 1 empty: the first pivot is zero
    ])
    def test_singular_matrix_gives_lapacks_info(self, how: str, band: list[list[float]]) -> None:
        from scipy.linalg.lapack import dgtsv

        ab = np.array(band)
        info, _ = self._solve(ab, np.ones(3), how)
        *_, lapack_info = dgtsv(ab[2, :-1], ab[1], ab[0, 1:], np.ones(3))
        assert lapack_info > 0 and info == lapack_info


def test_a_singular_spline_system_is_a_parameter_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from simulator import encoder

    monkeypatch.setattr(encoder, "_kernel", lambda function, args: 2)  # the solver's info for pivot 2
    with pytest.raises(ParameterError, match="singular"):
        encoder.not_a_knot_spline(np.arange(5.0), np.arange(5.0))


@pytest.mark.parametrize("n", [1, 7, 10_240])
def test_a_wav_trace_has_scipys_bytes(tmp_path, n: int) -> None:
    """``write_trace`` writes the bytes ``scipy.io.wavfile.write`` writes for the same float32 samples."""
    from scipy.io import wavfile

    v = np.random.default_rng(n).normal(size=n).astype(np.float32)
    ours = write_trace(tmp_path / "ours.wav", v, 102_400)
    wavfile.write(tmp_path / "scipy.wav", 102_400, v)
    assert ours.read_bytes() == (tmp_path / "scipy.wav").read_bytes()
    rate, back = wavfile.read(ours)
    assert rate == 102_400 and back.dtype == np.float32
    assert_array_equal(back, v)
