"""The ripple index and tone amplitudes run without scipy (the diagnose path imports none).

A fresh interpreter blocks every ``scipy`` import, loads the modules below
without the package's ``__init__`` (which imports every module, some still
with scipy) and runs :func:`ripple_measures` and :func:`tone_amplitudes`.
Any scipy import on the way fails the test with the importing line in the
traceback; no scipy module may be loaded at the end.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent(
    """
    import importlib.abc
    import sys
    import types

    class BlockScipy(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "scipy" or name.startswith("scipy."):
                raise ImportError(f"{name} imported on the scipy-free path")
            return None

    sys.meta_path.insert(0, BlockScipy())
    package = types.ModuleType("diagnostics")
    package.__path__ = [sys.argv[1]]
    sys.modules["diagnostics"] = package

    import numpy as np

    import diagnostics.fftlen
    import diagnostics.peaks
    import diagnostics.spectrum
    from diagnostics.ripple import ripple_measures
    from diagnostics.spectrum import tone_amplitudes

    fs, f = 4000.0, 25.0
    u = f * np.arange(int(12 * fs)) / fs
    rng = np.random.default_rng(0)
    x = 3000.0 + 100.0 * np.cos(np.pi * u) + 20.0 * np.cos(2 * np.pi * u + 1.0)
    x += 0.3 * rng.standard_normal(u.size)
    m = ripple_measures(x, fs, f)
    assert m.extrema_count > 0, m
    amps = tone_amplitudes(x, fs, [0.5 * f, f])
    assert abs(amps[0] - 100.0) < 0.1 and abs(amps[1] - 20.0) < 0.1, amps
    loaded = sorted(k for k in sys.modules if k == "scipy" or k.startswith("scipy."))
    assert not loaded, loaded
    print("ok")
    """
)


def test_ripple_and_tone_amplitudes_import_no_scipy() -> None:
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT / "diagnostics")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
