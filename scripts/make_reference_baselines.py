"""Regenerate the reference asset's shipped baselines (service/data/reference-baselines/).

Runs :data:`service.pipeline.reference.RECIPE` for each reference sensor (seeded:
the same code gives the same bands) and writes ``<sensor>.json``. About 30 s of
CPU per sensor (both sensors: 57 s user + system on this 2-core machine).

    .venv/bin/python scripts/make_reference_baselines.py [--sensor driven-encoder]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import metadata
from pathlib import Path

from service.pipeline import reference

OUT = Path(__file__).resolve().parents[1] / "service" / "data" / "reference-baselines"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensor", choices=reference.REFERENCE_SENSORS, action="append",
                        help="only this sensor (repeatable); default both")
    parser.add_argument("--out", type=Path, default=OUT, help=f"directory (default {OUT})")
    args = parser.parse_args()
    libraries = {name: metadata.version(name) for name in ("numpy", "scipy", "numba")}
    args.out.mkdir(parents=True, exist_ok=True)
    for sensor in args.sensor or reference.REFERENCE_SENSORS:
        start = time.perf_counter()
        data = reference.build_reference(sensor)
        doc = reference.shipped_document(sensor, data, libraries)
        path = args.out / f"{sensor}.json"
        path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
        print(f"{path}: {path.stat().st_size} bytes in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
