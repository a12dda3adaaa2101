"""Accuracy of ``extract`` against closed-form truth versus sensor noise (issue 4's targets).

For each sensor, a 40 s, 102.4 kHz trace of a shaft whose IAS carries a known mix
of components (strong tones >= 10 deg/s, weak 2 deg/s tones, the rest absent) is
synthesised at increasing white-noise levels; the worst errors per target class
are printed with the first noise level that breaks each target:

- mean shaft speed within 0.01 %;
- a tone >= 10 deg/s within 1 %;
- a 2 deg/s tone within 5 %;
- components not in the signal below 0.2 deg/s.

Run: ``python scripts/extraction_accuracy.py`` (about a minute).
"""

from __future__ import annotations

import numpy as np

from diagnostics import Trace, component_frequencies, extract, sensor_config
from diagnostics.errors import DiagnosticsError
from simulator.encoder import synthesize_trace

FS = 102400.0
MIX = (("0.5x", 120.0), ("1x", 40.0), ("2.5x", 10.0), ("5x", 12.0), ("2fd", 15.0),
       ("5fd", 2.0), ("9fd", 2.0))
NOISE = {
    "driven-encoder": (0.02, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0),
    "flywheel-pickup": (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5),
}
RATIO = {"driven-encoder": 47.0 / 22.0, "flywheel-pickup": 1.0}
LIMITS = {"speed": 1e-4, "strong": 0.01, "weak": 0.05, "absent": 0.2}


def run(sensor: str, crank_hz: float, noise_v: float, seed: int = 1) -> dict[str, float]:
    fr = component_frequencies(crank_hz)
    shaft = crank_hz / RATIO[sensor]
    t = np.arange(0.0, 40.0 + 1e-9, 1e-4)
    rng = np.random.default_rng(seed)
    angle = 2 * np.pi * shaft * t
    for label, amp in MIX:
        angle += np.deg2rad(amp) / (2 * np.pi * fr[label]) * np.sin(
            2 * np.pi * fr[label] * t + rng.uniform(0, 2 * np.pi)
        )
    v = synthesize_trace(t, angle, sensor, noise_v=noise_v, seed=seed)
    try:
        r = extract(Trace(v, FS), sensor_config(sensor))
    except DiagnosticsError as exc:
        return {"error": str(exc)}  # type: ignore[dict-item]
    truth = dict(MIX)
    c = r.components
    return {
        "speed": abs(r.shaft_hz / shaft - 1),
        "strong": max(abs(c[k] / a - 1) for k, a in truth.items() if a >= 10),
        "weak": max(abs(c[k] / a - 1) for k, a in truth.items() if a < 10),
        "absent": max(c[k] for k in c if k not in truth),
        "rejected": r.quality.pulses_rejected,
        "repaired": r.quality.pulses_repaired,
        "timing_noise_us": r.quality.timing_noise_s * 1e6,
    }


def main() -> None:
    for sensor, levels in NOISE.items():
        crank = 20.0137
        print(f"\n{sensor}, f = {crank} Hz, 40 s at 102.4 kHz")
        print(f"{'noise V':>8} {'speed':>9} {'>=10 deg/s':>11} {'2 deg/s':>9} {'absent':>9} "
              f"{'rejected':>9} {'repaired':>9} {'timing us':>10}")
        broken: dict[str, float] = {}
        for noise in levels:
            m = run(sensor, crank, noise)
            if "error" in m:
                print(f"{noise:8.3g}  extraction failed: {m['error']}")
                for key in LIMITS:
                    broken.setdefault(key, noise)
                continue
            print(f"{noise:8.3g} {m['speed']:9.2e} {m['strong']:11.2e} {m['weak']:9.2e} "
                  f"{m['absent']:9.3f} {m['rejected']:9d} {m['repaired']:9d} "
                  f"{m['timing_noise_us']:10.3g}")
            for key, lim in LIMITS.items():
                if m[key] > lim:
                    broken.setdefault(key, noise)
        for key, lim in LIMITS.items():
            where = f"first broken at {broken[key]:g} V RMS" if key in broken else "never broken"
            print(f"  target {key:>6} (<= {lim:g}): {where}")


if __name__ == "__main__":
    main()
