"""Channel and column names: normalised, without their unit, recognised as time or voltage."""

from __future__ import annotations

import re

from diagnostics import trace_checks as checks

#: Normalised names of a time axis and of a voltage channel.
TIME_KEYS = ("time", "time_s", "t", "t_s", "times", "timestamp", "seconds", "time_sec", "zeit")
VOLTAGE_KEYS = ("voltage", "voltage_v", "volts", "v", "signal", "trace", "data", "x", "y")


def norm_name(name: str) -> str:
    return re.sub(r"[\s\-\[\]()]+", "_", name.strip().lower()).strip("_")


def strip_unit(name: str) -> str:
    n = norm_name(name)
    for suffix in ("_s", "_sec", "_seconds", "_v", "_volts"):
        if n.endswith(suffix) and n != suffix.strip("_"):
            return n[: -len(suffix)]
    return n


def is_time_name(name: str) -> bool:
    return (norm_name(name) in TIME_KEYS or strip_unit(name) in ("time", "t")
            or checks.time_unit_s(name)[0])


