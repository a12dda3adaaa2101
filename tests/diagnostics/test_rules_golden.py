"""Golden outputs of :func:`diagnostics.rules.diagnose`: the rules pinned to themselves.

A few fixed feature sets (``golden/rules_features.json``: simulated healthy recordings of the
reference and of the ``physical`` machine, and edits of them that make each rule fire or a
condition hold) are diagnosed against the shipped reference baselines with both rule presets;
the diagnoses' JSON must equal ``golden/rules_expected.json``. Moving code inside the rule
engine keeps them; a change of behaviour shows here and regenerates them on purpose::

    .venv/bin/python -m tests.diagnostics.test_rules_golden --regenerate

This is the golden-file tier (the code pinned to itself at a tight rtol); the rules' truth
from outside the code is in ``test_rules.py`` and ``test_fit_check.py``.
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest

from diagnostics.baseline import Baseline
from diagnostics.features import Features
from diagnostics.rules import RULE_PRESETS, diagnose
from service.pipeline.reference import load_shipped

GOLDEN = Path(__file__).resolve().parent / "golden"
FEATURES = GOLDEN / "rules_features.json"
EXPECTED = GOLDEN / "rules_expected.json"
RTOL = 1e-12


def _baseline(sensor: str) -> Baseline:
    shipped = load_shipped(sensor)
    assert shipped is not None
    return Baseline.from_dict(shipped.data)


def _cases() -> list[dict[str, Any]]:
    cases: list[dict[str, Any]] = json.loads(FEATURES.read_text())
    return cases


def _diagnoses() -> dict[str, Any]:
    baseline = _baseline("driven-encoder")
    out: dict[str, Any] = {}
    for case in _cases():
        feats = Features.from_dict(case["features"])
        for preset, cfg in RULE_PRESETS.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out[f"{case['name']} / {preset}"] = diagnose(feats, baseline, rules=cfg).to_dict()
    return out


def _same(a: Any, b: Any, where: str) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{where}: {a!r} != {b!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool) and isinstance(b, int | float):
        assert math.isclose(a, b, rel_tol=RTOL, abs_tol=1e-300), f"{where}: {a!r} != {b!r}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.parametrize("name", sorted(f"{c['name']} / {p}" for c in _cases() for p in RULE_PRESETS))
def test_diagnosis_unchanged(name: str, request: pytest.FixtureRequest) -> None:
    cache = request.config.stash.setdefault(_KEY, {})  # diagnose every case once per session
    if not cache:
        cache.update(_diagnoses())
    expected = json.loads(EXPECTED.read_text())[name]
    _same(json.loads(json.dumps(cache[name])), expected, name)


def test_every_case_is_pinned() -> None:
    names = {f"{c['name']} / {p}" for c in _cases() for p in RULE_PRESETS}
    assert names == set(json.loads(EXPECTED.read_text()))


_KEY = pytest.StashKey[dict[str, Any]]()

if __name__ == "__main__" and sys.argv[1:] == ["--regenerate"]:
    EXPECTED.write_text(json.dumps(_diagnoses(), indent=1, sort_keys=True) + "\n")
