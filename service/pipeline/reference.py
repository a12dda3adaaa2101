"""The reference asset's baselines, shipped as generated data.

The reference rig (``beta14-tmc40p``, seeded by migration 0002) is judged
against simulated baselines built by one fixed recipe (:data:`RECIPE`): the
``paper`` parameter set, the default speed grid, 20 healthy variants per speed,
seed 0 — the same job the service used to run on its first start (136 s for the
driven encoder, 282 s for both sensors). ``scripts/make_reference_baselines.py``
runs the recipe and writes one JSON file per sensor into
``service/data/reference-baselines/``; the service installs them on start, so a
fresh service diagnoses its first upload at once. A test rebuilds the recipe's
lowest grid speed and compares its bands with the shipped file.

Each file is ``{"format": "iasmon-reference-baseline", "version": 1, "asset",
"sensor", "recipe", "generated_at", "generator", "libraries", "baseline"}``;
``baseline`` is :meth:`diagnostics.baseline.Baseline.to_dict` as plain JSON.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any, get_args

from diagnostics import DEFAULT_GRID_HZ
from service.schemas import SensorPreset

__all__ = [
    "FORMAT",
    "RECIPE",
    "REFERENCE_ASSET",
    "REFERENCE_SENSORS",
    "ShippedBaseline",
    "build_reference",
    "load_shipped",
    "shipped_file_text",
]

FORMAT = "iasmon-reference-baseline"
VERSION = 1
#: The reference asset (migration 0002) and its sensors, by preset name.
REFERENCE_ASSET = "beta14-tmc40p"
REFERENCE_SENSORS: tuple[str, ...] = get_args(SensorPreset)
#: How the shipped baselines are built (the service's former start-up job).
RECIPE: dict[str, Any] = {
    "parameters": "paper",                       # simulator parameter set of the reference asset
    "speeds_hz": list(DEFAULT_GRID_HZ),
    "variants": 20,                              # healthy variants per grid speed
    "seed": 0,
    "duration_s": 10.0,                          # record length of each variant, s
    "with_severity": True,
}


def build_reference(
    sensor: str,
    *,
    speeds_hz: Sequence[float] | None = None,
    with_severity: bool | None = None,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run the recipe for one sensor; the baseline as plain JSON.

    Parameters
    ----------
    sensor : {"driven-encoder", "flywheel-pickup"}
    speeds_hz : sequence of float, optional
        A subset of the recipe's grid (a check builds one speed); default all.
        Variants are seeded per (seed, grid index, variant), so a subset must
        start at the recipe's first speed for its bands to match.
    with_severity : bool, optional
        Default the recipe's.
    progress : callable, optional
        Called with the fraction done (0-1).

    Returns
    -------
    dict
        :meth:`diagnostics.baseline.Baseline.to_dict` of the result, plain JSON.
    """
    from service.pipeline import simulated  # the simulator loads only here
    from service.pipeline.plain import plain

    baseline = simulated.simulate_baseline(
        {"asset": REFERENCE_ASSET, "parameters": RECIPE["parameters"]},
        sensor,
        list(RECIPE["speeds_hz"] if speeds_hz is None else speeds_hz),
        RECIPE["variants"],
        RECIPE["seed"],
        progress,
        duration_s=RECIPE["duration_s"],
        with_severity=RECIPE["with_severity"] if with_severity is None else with_severity,
    )
    data: dict[str, Any] = plain(baseline.to_dict())
    return data


def shipped_document(sensor: str, baseline: dict[str, Any], libraries: dict[str, str]) -> dict[str, Any]:
    """The file written for one sensor (see the module docstring)."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "asset": REFERENCE_ASSET,
        "sensor": sensor,
        "recipe": dict(RECIPE),
        "generated_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z"),
        "generator": "scripts/make_reference_baselines.py",
        "libraries": libraries,
        "baseline": baseline,
    }


def shipped_file_text(sensor: str) -> str | None:
    """The shipped file of ``sensor`` as text, or None when this build ships none."""
    node = resources.files("service").joinpath("data", "reference-baselines", f"{sensor}.json")
    if not node.is_file():
        return None
    return node.read_text(encoding="utf-8")


@dataclass(frozen=True)
class ShippedBaseline:
    """One shipped reference baseline, checked on load.

    Attributes
    ----------
    asset, sensor : str
    data : dict
        The baseline (plain JSON, as stored in a baseline row).
    provenance : dict
        What a baseline row records about it: the recipe, the file's SHA-256,
        when and by what it was generated.
    """

    asset: str
    sensor: str
    data: dict[str, Any]
    provenance: dict[str, Any]


def load_shipped(sensor: str) -> ShippedBaseline | None:
    """The shipped baseline of a reference sensor, or None when none is shipped.

    Raises
    ------
    ValueError
        The file is not a reference baseline of this sensor (a broken build).
    """
    text = shipped_file_text(sensor)
    if text is None:
        return None
    doc = json.loads(text)
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise ValueError(f"reference-baselines/{sensor}.json is not a {FORMAT} v{VERSION} file")
    if doc.get("sensor") != sensor or doc.get("asset") != REFERENCE_ASSET:
        raise ValueError(f"reference-baselines/{sensor}.json holds {doc.get('asset')}/{doc.get('sensor')}")
    baseline = doc["baseline"]
    recipe = doc["recipe"]
    provenance = {
        "source": "simulation",
        "shipped": f"service/data/reference-baselines/{sensor}.json",
        "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
        "generated_at": doc.get("generated_at"),
        "generator": doc.get("generator"),
        "libraries": doc.get("libraries", {}),
        "asset": REFERENCE_ASSET,
        "sensor": sensor,
        "speeds_hz": recipe["speeds_hz"],
        "variants": recipe["variants"],
        "seed": recipe["seed"],
        "asset_params": {"parameter_set": recipe["parameters"]},
        "library": baseline.get("provenance"),
    }
    return ShippedBaseline(asset=REFERENCE_ASSET, sensor=sensor, data=baseline, provenance=provenance)
