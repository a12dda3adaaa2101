"""diagnostics.fftlen.next_fast_len against scipy.fft.next_fast_len (the truth it replaces)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import fft as sfft

from diagnostics.fftlen import next_fast_len


@pytest.mark.parametrize("real", [True, False])
def test_every_length_up_to_50000(real: bool) -> None:
    got = [next_fast_len(n, real=real) for n in range(50_001)]
    assert got == [sfft.next_fast_len(n, real=real) for n in range(50_001)]


@pytest.mark.parametrize("real", [True, False])
def test_random_large_lengths(real: bool) -> None:
    for n in [*np.random.default_rng(3).integers(50_000, 10**13, 500).tolist(), 2**40 + 1, 3**20 - 1]:
        assert next_fast_len(n, real=real) == sfft.next_fast_len(n, real=real)


def test_factors() -> None:
    assert next_fast_len(1025, real=True) == 1080  # 2^3 3^3 5
    assert next_fast_len(1025) == 1029  # 3 7^3: 7 and 11 only for complex transforms
    assert next_fast_len(np.int64(1024)) == 1024


@pytest.mark.parametrize("bad", [-1, 2.5, "8"])
def test_bad_target(bad: object) -> None:
    with pytest.raises(ValueError, match="target"):
        next_fast_len(bad)  # type: ignore[arg-type]
