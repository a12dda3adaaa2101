"""The request schema and the commands that simulate take their defaults from ``simulator.OperatingPoint``."""

from __future__ import annotations

from simulator import OperatingPoint


def test_the_service_schema_and_the_cli_take_its_defaults() -> None:
    """The baseline request and the commands that simulate default to ``OperatingPoint()``."""
    from service.cli._common import DEFAULT_OPERATING_POINT
    from service.schemas import BaselineSimulate

    body = BaselineSimulate(asset="a", sensor="s")
    assert body.operating_point == OperatingPoint() == DEFAULT_OPERATING_POINT
    loaded = BaselineSimulate(asset="a", sensor="s", mean_load="propeller", backlash_um=103.0)
    assert loaded.operating_point == OperatingPoint("propeller", 103.0)
