"""Re-derive the shipped parameter sets ``paper`` and ``physical``.

1. identify Ip, Ig, Ic, Id, Kc and the face width against Table 5
   (``simulator.identify``) — their values are also the code defaults;
2. calibrate pressure scale, absorber and coupling damping against the normal
   0.5x rows of Table 7 (``simulator.calibrate``);
3. write ``simulator/data/beta14-tmc40p-paper.json`` (fitted scale) and
   ``-physical.json`` (scale 1, same damping).

Run: ``python scripts/derive_parameters.py`` (about two minutes).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from simulator.calibrate import CALIBRATED, calibrate  # noqa: E402
from simulator.identify import identify  # noqa: E402
from simulator.parameters import DrivetrainParameters  # noqa: E402
from simulator.presets import parameter_set_path  # noqa: E402

CALIBRATED_SOURCE = "fitted: scripts/derive_parameters.py, paper Table 7 normal 0.5x rows"


def main() -> int:
    """Identify, calibrate, write both sets."""
    base = DrivetrainParameters()
    ident = identify(base)
    identified = ident.apply(base)
    print("identified:", json.dumps(ident.values))
    cal = calibrate(identified)
    print("calibrated:", json.dumps(cal.values))
    paper = identified.with_values(cal.values, CALIBRATED_SOURCE)
    paper.description = (
        "Reference drivetrain, identified against Table 5 and calibrated against Table 7 "
        f"with an effective gas-torque scale of {cal.values['pressure.scale']:.3f} (fitted)."
    )
    physical = paper.with_values({"pressure.scale": 1.0}, "assumed: physical engine (IMEP ~7.4 bar)")
    physical.description = (
        "Reference drivetrain with the plausible pressure curve (scale 1) and the paper set's damping."
    )
    for name, params in (("paper", paper), ("physical", physical)):
        params.name = f"beta14-tmc40p-{name}"
        params.save(parameter_set_path(name))
        print("wrote", parameter_set_path(name))
    for row in cal.fit:
        print(f"paper    {row['speed_hz']:g} Hz {row['node']:8s} 0.5x {row['model']:8.2f} vs {row['paper']:8.2f} "
              f"({100 * row['error']:+.1f} %)")
    for row in cal.physical_fit:
        print(f"physical {row['speed_hz']:g} Hz {row['node']:8s} 0.5x {row['model']:8.2f} vs {row['paper']:8.2f} "
              f"({100 * row['error']:+.1f} %)")
    assert set(CALIBRATED) == set(cal.values)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
