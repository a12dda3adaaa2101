"""Fixtures shared by the pipeline tests."""

from __future__ import annotations

import pytest

from diagnostics import Baseline
from service.pipeline.reference import load_shipped


@pytest.fixture(scope="module")
def reference() -> Baseline:
    """The shipped reference baseline of the driven encoder (``service/data/reference-baselines``)."""
    shipped = load_shipped("driven-encoder")
    assert shipped is not None
    return Baseline.from_dict(shipped.data)
